//! The gait cycles on the simulated protocol against the simulator's truth (shared by
//! `tests/knee_gait.rs` and `examples/gait_table.rs`): the offline pipeline as `kneel angle`
//! runs it (smoothed inclinations, IMU-only calibration, smoothed fusion with the standing
//! window as reference), then `gait_cycles` on the shank's gyro with the estimated hinge axis,
//! scored against the true heel strikes and the true knee cut at them.

use kneel::ekf;
use kneel::knee::{self, FusionInput, FusionParams, GaitParams, ImuCalibParams, ImuRecording, KneeSeries, Stride};
use kneel::sim;

use super::protocol;

/// A detected contact and a true heel strike further apart than this are not the same event.
pub const MATCH_S: f64 = 0.15;

/// One speed's figures for one seed.
#[derive(Debug, Clone, Default)]
pub struct SpeedGait {
    /// Treadmill speed, mph.
    pub speed_mph: f64,
    /// True heel strikes at this speed (steady belt).
    pub true_contacts: usize,
    /// Of them, how many have a detected contact within [`MATCH_S`].
    pub matched: usize,
    /// Detected contacts with no true one within [`MATCH_S`].
    pub false_contacts: usize,
    /// Detected − true contact time of the matched ones, s.
    pub contact_errors_s: Vec<f64>,
    /// True strides (between consecutive true heel strikes at this speed).
    pub true_strides: usize,
    /// Strides kept whose start matches a true stride's.
    pub strides: usize,
    /// Per matched stride: estimated (detected events, estimated knee) − truth (true heel
    /// strikes, true knee): duration s, knee at contact, stance peak, stance minimum, swing
    /// peak, ROM (degrees), swing peak timing (% of cycle), cycle RMS (degrees).
    pub errors: Vec<[f64; 8]>,
    /// The same with the true heel strikes cutting the estimated knee: the knee's own share.
    pub errors_true_events: Vec<[f64; 8]>,
    /// [`knee::implausible_cycle`] of the strides kept at this speed.
    pub implausible: Option<String>,
}

fn diff(e: &Stride, t: &Stride) -> [f64; 8] {
    let n = e.cycle_deg.len();
    let rms = (e.cycle_deg.iter().zip(&t.cycle_deg).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / n as f64).sqrt();
    [
        e.duration_s - t.duration_s,
        e.knee_contact_deg - t.knee_contact_deg,
        e.stance_peak_deg - t.stance_peak_deg,
        e.stance_min_deg - t.stance_min_deg,
        e.swing_peak_deg - t.swing_peak_deg,
        e.rom_deg - t.rom_deg,
        e.swing_peak_pct - t.swing_peak_pct,
        rms,
    ]
}

/// One seed (the protocol of [`protocol`], `segment_s` per speed) end to end.
pub fn gait_seed(seed: u64, segment_s: f64, p: &GaitParams) -> Result<Vec<SpeedGait>, Box<dyn std::error::Error>> {
    let cfg = protocol(seed, segment_s);
    let rec = sim::simulate(&cfg)?;
    let params = ekf::Params::default();
    let sm1 = ekf::smooth(&rec.thigh.t_s, &rec.thigh.gyro_rad_s, &rec.thigh.accel_m_s2, &params)?;
    let sm2 = ekf::smooth(&rec.shank.t_s, &rec.shank.gyro_rad_s, &rec.shank.accel_m_s2, &params)?;
    let n = rec.truth.len().min(sm1.len()).min(sm2.len());
    let (up1, up2): (Vec<[f64; 3]>, Vec<[f64; 3]>) = (sm1.iter().map(|o| o.up).collect(), sm2.iter().map(|o| o.up).collect());
    let (s1, s2): (Vec<f64>, Vec<f64>) = (sm1.iter().map(|o| o.sigma_deg).collect(), sm2.iter().map(|o| o.sigma_deg).collect());
    let thigh = ImuRecording { t_s: &rec.thigh.t_s[..n], gyro_rad_s: &rec.thigh.gyro_rad_s[..n], accel_m_s2: &rec.thigh.accel_m_s2[..n], up: &up1[..n] };
    let shank = ImuRecording { t_s: &rec.shank.t_s[..n], gyro_rad_s: &rec.shank.gyro_rad_s[..n], accel_m_s2: &rec.shank.accel_m_s2[..n], up: &up2[..n] };
    let (w0, w1) = rec.standing_window_s;
    let static_s = [w0 + 1.0, w1 - 0.5];
    let (cal, _) = knee::calibrate_imu_only(&thigh, &shank, static_s, None, &ImuCalibParams::default())?;
    let input = FusionInput {
        t_s: &rec.thigh.t_s[..n],
        gyro_thigh_rad_s: &rec.thigh.gyro_rad_s[..n],
        gyro_shank_rad_s: &rec.shank.gyro_rad_s[..n],
        up_thigh: &up1[..n],
        up_shank: &up2[..n],
        sigma_thigh_deg: Some(&s1[..n]),
        sigma_shank_deg: Some(&s2[..n]),
    };
    let est = knee::knee_fused_smoothed_with_reference(&input, static_s, &cal, FusionParams::default())?;
    let est_deg: Vec<f64> = est.iter().map(|k| k.knee_deg).collect();
    let t = &rec.truth;
    let true_deg: Vec<f64> = t.knee_deg[..n].iter().map(|k| k - rec.calibration.knee0_deg).collect();
    let est_series = KneeSeries { t_s: &rec.thigh.t_s[..n], knee_deg: &est_deg, valid: None };
    let true_series = KneeSeries { t_s: &t.t_s[..n], knee_deg: &true_deg, valid: None };
    let shank = knee::ShankSeries::new(&rec.shank.t_s[..n], &rec.shank.gyro_rad_s[..n]).with_accel(&rec.shank.accel_m_s2[..n]);
    let found = knee::gait_cycles(&shank, cal.hinge_shank, &est_series, p)?;
    let hs = &rec.heel_strikes_s;
    let (true_strides, _) = knee::strides_from_contacts(hs, &true_series, p)?;
    let (est_true_events, _) = knee::strides_from_contacts(hs, &est_series, p)?;
    let contacts = found.events.initial_contacts_s();

    // The nominal speed where the belt is steady at it, else None.
    let speed_at = |x: f64| {
        let i = t.t_s.partition_point(|&v| v < x).min(t.len() - 1);
        (t.segment[i] >= 1 && (t.belt_speed_mph[i] - t.speed_mph[i]).abs() < 0.01).then_some(t.speed_mph[i])
    };
    let nearest = |set: &[f64], x: f64| set.iter().copied().min_by(|a, b| (a - x).abs().total_cmp(&(b - x).abs()));
    let mut out: Vec<SpeedGait> = cfg.segments.iter().filter(|s| s.speed_mph > 0.0).map(|s| SpeedGait { speed_mph: s.speed_mph, ..SpeedGait::default() }).collect();
    let slot = |out: &mut Vec<SpeedGait>, v: f64| out.iter().position(|g| g.speed_mph == v);
    for &h in hs {
        let Some(v) = speed_at(h) else { continue };
        let Some(k) = slot(&mut out, v) else { continue };
        out[k].true_contacts += 1;
        if let Some(c) = nearest(&contacts, h).filter(|c| (c - h).abs() <= MATCH_S) {
            out[k].matched += 1;
            out[k].contact_errors_s.push(c - h);
        }
    }
    for &c in &contacts {
        let Some(v) = speed_at(c) else { continue };
        let Some(k) = slot(&mut out, v) else { continue };
        // (A contact within MATCH_S of the end may be a heel strike just after it.)
        if nearest(hs, c).is_none_or(|h| (c - h).abs() > MATCH_S) && c < t.t_s[n - 1] - MATCH_S {
            out[k].false_contacts += 1;
        }
    }
    for (ts, te) in true_strides.iter().zip(&est_true_events) {
        let (Some(v), Some(v2)) = (speed_at(ts.start_s), speed_at(ts.end_s)) else { continue };
        if v != v2 {
            continue;
        }
        let Some(k) = slot(&mut out, v) else { continue };
        out[k].true_strides += 1;
        out[k].errors_true_events.push(diff(te, ts));
        if let Some(e) = found.strides.iter().find(|s| (s.start_s - ts.start_s).abs() <= MATCH_S) {
            out[k].strides += 1;
            out[k].errors.push(diff(e, ts));
        }
    }
    for g in &mut out {
        let v = g.speed_mph;
        let here: Vec<Stride> = found.strides.iter().filter(|s| speed_at(s.start_s) == Some(v)).cloned().collect();
        g.implausible = knee::implausible_cycle(&here);
    }
    Ok(out)
}

/// Mean and RMS of one column of a set of error rows.
pub fn mean_rms(rows: &[[f64; 8]], col: usize) -> (f64, f64) {
    let n = rows.len().max(1) as f64;
    let mean = rows.iter().map(|r| r[col]).sum::<f64>() / n;
    let rms = (rows.iter().map(|r| r[col] * r[col]).sum::<f64>() / n).sqrt();
    (mean, rms)
}
