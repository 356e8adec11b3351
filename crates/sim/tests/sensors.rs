//! The sensor error model: determinism, noise, saturation, bursts, unit clocks.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sdlog::SampleFlags;
use kneel_sim::{LegModel, SensorErrors, SimConfig, simulate};

fn residuals(measured: &[[f64; 3]], truth: &[[f64; 3]]) -> Vec<f64> {
    measured
        .iter()
        .zip(truth)
        .flat_map(|(m, t)| (0..3).map(move |k| m[k] - t[k]))
        .collect()
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (
        mean,
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}

#[test]
fn same_seed_gives_identical_output_and_different_seeds_different_noise() {
    let a = simulate(&SimConfig::walking(3.0, 20.0, 21)).unwrap();
    let b = simulate(&SimConfig::walking(3.0, 20.0, 21)).unwrap();
    assert_eq!(a, b);
    // Fixed mountings so that only the sensor errors can differ between seeds.
    let fixed = |seed| {
        let mut c = SimConfig::walking(3.0, 20.0, seed);
        for u in [&mut c.thigh, &mut c.shank] {
            u.mounting = kneel_sim::Mounting::AlongSegment {
                twist_max_deg: 0.0,
                tilt_max_deg: 0.0,
            };
        }
        simulate(&c).unwrap()
    };
    let (c, d) = (fixed(22), fixed(23));
    assert_eq!(c.truth, d.truth);
    let rc = residuals(&c.shank.gyro_rad_s, &c.truth.gyro_shank_rad_s);
    let rd = residuals(&d.shank.gyro_rad_s, &d.truth.gyro_shank_rad_s);
    let differ = rc.iter().zip(&rd).filter(|(x, y)| x != y).count();
    assert!(differ as f64 > 0.99 * rc.len() as f64);
    // Noise of different seeds is uncorrelated: per axis, standing window (no bursts), after
    // removing each axis' constant part (bias, scale error on gravity).
    for k in 0..3 {
        let xa: Vec<f64> = (0..1000).map(|i| rc[3 * i + k]).collect();
        let xb: Vec<f64> = (0..1000).map(|i| rd[3 * i + k]).collect();
        let (ma, sa) = mean_std(&xa);
        let (mb, sb) = mean_std(&xb);
        let corr = xa
            .iter()
            .zip(&xb)
            .map(|(x, y)| (x - ma) * (y - mb))
            .sum::<f64>()
            / (999.0 * sa * sb);
        assert!(
            corr.abs() < 0.15,
            "axis {k}: noise of seeds 22 and 23 correlates: {corr}"
        );
        assert_ne!(ma, mb, "axis {k}: same bias for different seeds");
    }
}

#[test]
fn white_noise_has_the_documented_standard_deviation() {
    let mut cfg = SimConfig::paper_protocol(24).with_ideal_sensors();
    cfg.segments.clear();
    cfg.standing_s = 100.0;
    for u in [&mut cfg.thigh, &mut cfg.shank] {
        u.errors.gyro_noise_std_rad_s = 0.01;
        u.errors.accel_noise_std_m_s2 = 0.05;
    }
    let rec = simulate(&cfg).unwrap();
    for (stream, gyro, accel) in [
        (
            &rec.thigh,
            &rec.truth.gyro_thigh_rad_s,
            &rec.truth.accel_thigh_m_s2,
        ),
        (
            &rec.shank,
            &rec.truth.gyro_shank_rad_s,
            &rec.truth.accel_shank_m_s2,
        ),
    ] {
        let (gm, gs) = mean_std(&residuals(&stream.gyro_rad_s, gyro));
        let (am, as_) = mean_std(&residuals(&stream.accel_m_s2, accel));
        // 30 000 values: the sample std is within ±3 % of σ with overwhelming probability.
        assert!(
            (gs / 0.01 - 1.0).abs() < 0.03 && gm.abs() < 0.01 * 0.05,
            "gyro noise {gm} ± {gs}"
        );
        assert!(
            (as_ / 0.05 - 1.0).abs() < 0.03 && am.abs() < 0.05 * 0.05,
            "accel noise {am} ± {as_}"
        );
    }
}

#[test]
fn biases_and_their_random_walk_follow_their_sigmas() {
    // Over many seeds, the constant bias per axis has the configured σ; the walk grows as √t.
    let mut biases = Vec::new();
    let mut walks = Vec::new();
    for seed in 0..40 {
        let mut cfg = SimConfig::paper_protocol(seed).with_ideal_sensors();
        cfg.segments.clear();
        cfg.standing_s = 100.0;
        cfg.rate_hz = 20.0;
        cfg.thigh.errors.gyro_bias_std_rad_s = 0.02;
        cfg.thigh.errors.gyro_bias_walk_rad_s_per_sqrt_s = 1e-3;
        let rec = simulate(&cfg).unwrap();
        let r = residuals(&rec.thigh.gyro_rad_s, &rec.truth.gyro_thigh_rad_s);
        let last = r.len() - 3;
        for k in 0..3 {
            biases.push(r[k]);
            walks.push(r[last + k] - r[k]);
        }
    }
    let (_, bias_std) = mean_std(&biases);
    let (_, walk_std) = mean_std(&walks);
    // 120 draws: the sample std is within ±25 % of σ.
    assert!((bias_std / 0.02 - 1.0).abs() < 0.25, "bias std {bias_std}");
    let expected = 1e-3 * 100.0_f64.sqrt();
    assert!(
        (walk_std / expected - 1.0).abs() < 0.25,
        "walk std {walk_std} after 100 s, expected {expected}"
    );
}

#[test]
fn saturation_clips_at_the_range_and_flags_the_sample() {
    let mut cfg = SimConfig::walking(5.0, 20.0, 25).with_ideal_sensors();
    cfg.shank.errors.saturate = true;
    cfg.shank.errors.accel_range_m_s2 = 2.0 * 9.80665;
    cfg.shank.errors.gyro_range_rad_s = 400.0_f64.to_radians();
    let rec = simulate(&cfg).unwrap();
    let (mut acc_sat, mut gyr_sat) = (0, 0);
    for i in 0..rec.shank.len() {
        let (a, g, f) = (
            rec.shank.accel_m_s2[i],
            rec.shank.gyro_rad_s[i],
            rec.shank.flags[i],
        );
        let (ta, tg) = (rec.truth.accel_shank_m_s2[i], rec.truth.gyro_shank_rad_s[i]);
        let a_over = ta
            .iter()
            .any(|v| v.abs() >= cfg.shank.errors.accel_range_m_s2);
        let g_over = tg
            .iter()
            .any(|v| v.abs() >= cfg.shank.errors.gyro_range_rad_s);
        assert_eq!(
            f.contains(SampleFlags::ACCEL_SATURATED),
            a_over,
            "sample {i}"
        );
        assert_eq!(
            f.contains(SampleFlags::GYRO_SATURATED),
            g_over,
            "sample {i}"
        );
        for k in 0..3 {
            assert!(
                a[k].abs() <= cfg.shank.errors.accel_range_m_s2
                    && g[k].abs() <= cfg.shank.errors.gyro_range_rad_s
            );
            if ta[k].abs() < cfg.shank.errors.accel_range_m_s2 {
                assert_eq!(a[k], ta[k]);
            }
        }
        acc_sat += usize::from(a_over);
        gyr_sat += usize::from(g_over);
    }
    assert!(
        acc_sat > 50 && gyr_sat > 50,
        "running must exceed 2 g and 400 °/s: {acc_sat}, {gyr_sat}"
    );
    assert!(
        rec.thigh.flags.iter().all(|f| f.0 == 0),
        "the thigh unit does not saturate"
    );
}

#[test]
fn heel_strike_bursts_are_stronger_on_the_shank_and_when_running() {
    // Only bursts on: the residual against the noise-free truth is the burst alone.
    let burst_rms = |speed: f64| {
        let mut cfg = SimConfig::walking(speed, 30.0, 26).with_ideal_sensors();
        cfg.thigh.errors.bursts = true;
        cfg.shank.errors.bursts = true;
        let rec = simulate(&cfg).unwrap();
        let rms = |m: &[[f64; 3]], t: &[[f64; 3]]| {
            let r = residuals(&m[1500..], &t[1500..]);
            (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt()
        };
        // Nothing while standing.
        assert!(
            residuals(
                &rec.shank.accel_m_s2[..1000],
                &rec.truth.accel_shank_m_s2[..1000]
            )
            .iter()
            .all(|x| *x == 0.0)
        );
        (
            rms(&rec.thigh.accel_m_s2, &rec.truth.accel_thigh_m_s2),
            rms(&rec.shank.accel_m_s2, &rec.truth.accel_shank_m_s2),
            rms(&rec.shank.gyro_rad_s, &rec.truth.gyro_shank_rad_s),
        )
    };
    let (thigh_walk, shank_walk, gyro_walk) = burst_rms(2.0);
    let (thigh_run, shank_run, _) = burst_rms(5.0);
    assert!(
        shank_walk > 2.0 * thigh_walk && shank_run > 2.0 * thigh_run,
        "shank {shank_walk}/{shank_run}, thigh {thigh_walk}/{thigh_run}"
    );
    assert!(
        shank_run > 3.0 * shank_walk,
        "running {shank_run} vs walking {shank_walk}"
    );
    assert!(gyro_walk > 0.0);
}

#[test]
fn units_sample_at_their_own_rate_and_offset() {
    let mut cfg = SimConfig::walking(3.0, 30.0, 27).with_ideal_sensors();
    cfg.thigh.rate_error = 0.015;
    cfg.shank.rate_error = -0.02;
    cfg.shank.start_offset_s = 0.1234;
    let rec = simulate(&cfg).unwrap();
    let model = LegModel::new(&cfg).unwrap();
    let end_s = cfg.duration_s();
    for (stream, rate_hz, offset_s, thigh) in [
        (&rec.thigh, 101.5, 0.0, true),
        (&rec.shank, 98.0, 0.1234, false),
    ] {
        assert_eq!(stream.t_s[0], offset_s);
        let expected_len = ((end_s - offset_s) * rate_hz).ceil() as usize;
        assert_eq!(stream.len(), expected_len, "{}", stream.label);
        for i in (0..stream.len()).step_by(97) {
            assert!((stream.t_s[i] - (offset_s + i as f64 / rate_hz)).abs() < 1e-9);
            // The values are the exact kinematics at the unit's own true instants.
            let s = model.state(stream.t_s[i]);
            let s = if thigh { s.thigh } else { s.shank };
            for k in 0..3 {
                assert_eq!(stream.gyro_rad_s[i][k], s.gyro_rad_s[k]);
                assert_eq!(stream.accel_m_s2[i][k], s.accel_m_s2[k]);
            }
        }
        stream.validate().unwrap();
    }
    // The truth stays on the nominal grid.
    assert_eq!(rec.truth.len(), 4000);
    assert_eq!(rec.truth.t_s[123], 1.23);
}

#[test]
fn invalid_configs_are_errors_that_name_the_field() {
    let mut cfg = SimConfig::paper_protocol(1);
    cfg.segments[2].duration_s = 1.0;
    let msg = simulate(&cfg).unwrap_err().to_string();
    assert!(
        msg.contains("segments[2].duration_s") && msg.contains("transition_s"),
        "{msg}"
    );
    let mut cfg = SimConfig::paper_protocol(1);
    cfg.shank.rate_error = 0.1;
    let msg = simulate(&cfg).unwrap_err().to_string();
    assert!(
        msg.contains("shank.rate_error") && msg.contains("0.1"),
        "{msg}"
    );
    let mut cfg = SimConfig::paper_protocol(1);
    cfg.rate_hz = f64::NAN;
    assert!(simulate(&cfg).unwrap_err().to_string().contains("rate_hz"));
    let mut cfg = SimConfig::paper_protocol(1);
    cfg.thigh.errors = SensorErrors {
        gyro_noise_std_rad_s: -1.0,
        ..SensorErrors::default()
    };
    assert!(
        simulate(&cfg)
            .unwrap_err()
            .to_string()
            .contains("thigh.errors.gyro_noise_std_rad_s")
    );
}

#[test]
fn heel_strikes_come_once_per_stride_and_start_the_bursts() {
    let mut cfg = SimConfig::walking(2.0, 30.0, 28).with_ideal_sensors();
    cfg.shank.errors.bursts = true;
    let rec = simulate(&cfg).unwrap();
    let hs = &rec.heel_strikes_s;
    // 2 mph: 0.825 strides per second, from the end of standing.
    let stride_s = 1.0 / 0.825;
    assert_eq!(hs.len(), (30.0 / stride_s) as usize);
    assert!(
        (hs[0] - (cfg.standing_s + stride_s)).abs() < 1e-8,
        "first strike {}",
        hs[0]
    );
    for w in hs.windows(2) {
        assert!((w[1] - w[0] - stride_s).abs() < 1e-8);
    }
    // The shank's burst begins at the first strike: nothing before, something right after.
    let residual = |i: usize| {
        (0..3)
            .map(|k| (rec.shank.accel_m_s2[i][k] - rec.truth.accel_shank_m_s2[i][k]).abs())
            .sum::<f64>()
    };
    let first = rec.shank.t_s.partition_point(|&t| t <= hs[0]);
    assert!((0..first).all(|i| residual(i) == 0.0));
    assert!((first..first + 5).any(|i| residual(i) > 0.5));
    // Heel strikes do not depend on the sensor error settings.
    assert_eq!(
        simulate(&SimConfig::walking(2.0, 30.0, 28))
            .unwrap()
            .heel_strikes_s,
        *hs
    );
}

#[test]
fn anti_aliasing_passes_the_gait_and_damps_the_bursts() {
    let run = |cutoff_hz: f64, bursts: bool| {
        let mut cfg = SimConfig::walking(3.0, 8.0, 29).with_ideal_sensors();
        for u in [&mut cfg.thigh, &mut cfg.shank] {
            u.errors.anti_alias_hz = cutoff_hz;
            u.errors.bursts = bursts;
        }
        simulate(&cfg).unwrap()
    };
    let rms = |a: &[[f64; 3]], b: &[[f64; 3]]| {
        let r = residuals(a, b);
        (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt()
    };
    let plain = run(0.0, false);
    let filtered = run(40.0, false);
    // Still: the filter at rest passes the constant exactly.
    for i in 0..1000 {
        for k in 0..3 {
            assert!((filtered.shank.accel_m_s2[i][k] - plain.shank.accel_m_s2[i][k]).abs() < 1e-12);
        }
    }
    // Gait content is well below 40 Hz: a small difference (mostly the ~6 ms group delay).
    let walk = 1300..plain.truth.len();
    let diff = rms(
        &filtered.shank.gyro_rad_s[walk.clone()],
        &plain.shank.gyro_rad_s[walk.clone()],
    );
    let zero = vec![[0.0; 3]; walk.len()];
    let signal = rms(&plain.shank.gyro_rad_s[walk.clone()], &zero);
    assert!(
        diff > 0.0 && diff < 0.1 * signal,
        "filtered gait differs by {diff} (signal {signal})"
    );
    // The 28 Hz shank bursts lose most of their energy behind a 12 Hz cut-off.
    let burst_raw = rms(
        &run(0.0, true).shank.accel_m_s2[walk.clone()],
        &plain.shank.accel_m_s2[walk.clone()],
    );
    let burst_filtered = rms(
        &run(12.0, true).shank.accel_m_s2[walk.clone()],
        &run(12.0, false).shank.accel_m_s2[walk],
    );
    assert!(
        burst_filtered < 0.5 * burst_raw,
        "bursts {burst_raw} → {burst_filtered}"
    );
    // The internal step must be fine enough.
    let mut cfg = SimConfig::walking(3.0, 8.0, 29);
    cfg.thigh.errors.anti_alias_hz = 100.0;
    let msg = simulate(&cfg).unwrap_err().to_string();
    assert!(
        msg.contains("thigh.errors.internal_rate_hz") && msg.contains("2000"),
        "{msg}"
    );
}
