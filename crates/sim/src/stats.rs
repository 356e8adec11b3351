//! Per-speed signal statistics of a recording: knee range and peak sensor magnitudes.

use serde::{Deserialize, Serialize};

use kneel_sdlog::ImuStream;

use crate::config::STANDARD_GRAVITY_M_S2;
use crate::recording::Recording;

/// Statistics of one speed segment, over its steady part (after the onset or transition).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentStats {
    /// Segment index (1-based, as in [`crate::Truth::segment`]).
    pub segment: u32,
    /// Belt speed, mph.
    pub speed_mph: f64,
    /// Steady window `(start_s, end_s)`.
    pub window_s: (f64, f64),
    /// Smallest true knee angle, degrees.
    pub knee_min_deg: f64,
    /// Largest true knee angle, degrees.
    pub knee_max_deg: f64,
    /// Largest |gyro| of the thigh stream, °/s.
    pub thigh_gyro_peak_dps: f64,
    /// Largest |gyro| of the shank stream, °/s.
    pub shank_gyro_peak_dps: f64,
    /// Largest |accel| of the thigh stream, g.
    pub thigh_accel_peak_g: f64,
    /// Largest |accel| of the shank stream, g.
    pub shank_accel_peak_g: f64,
    /// Samples flagged saturated in either stream.
    pub saturated_samples: usize,
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn peaks(s: &ImuStream, window_s: (f64, f64)) -> (f64, f64, usize) {
    let (mut g, mut a, mut sat) = (0.0_f64, 0.0_f64, 0usize);
    for i in 0..s.len() {
        if s.t_s[i] >= window_s.0 && s.t_s[i] < window_s.1 {
            g = g.max(norm(&s.gyro_rad_s[i]));
            a = a.max(norm(&s.accel_m_s2[i]));
            sat += usize::from(s.flags[i].0 != 0);
        }
    }
    (g.to_degrees(), a / STANDARD_GRAVITY_M_S2, sat)
}

/// Statistics of every speed segment of a recording.
pub fn segment_stats(rec: &Recording) -> Vec<SegmentStats> {
    let cfg = &rec.config;
    let mut out = Vec::new();
    let mut start_s = cfg.standing_s;
    for (i, seg) in cfg.segments.iter().enumerate() {
        let lead = if i == 0 {
            cfg.onset_s
        } else {
            cfg.transition_s
        };
        let window_s = (start_s + lead, start_s + seg.duration_s);
        start_s += seg.duration_s;
        let (mut kmin, mut kmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for (t, k) in rec.truth.t_s.iter().zip(&rec.truth.knee_deg) {
            if *t >= window_s.0 && *t < window_s.1 {
                kmin = kmin.min(*k);
                kmax = kmax.max(*k);
            }
        }
        let (tg, ta, ts) = peaks(&rec.thigh, window_s);
        let (sg, sa, ss) = peaks(&rec.shank, window_s);
        out.push(SegmentStats {
            segment: i as u32 + 1,
            speed_mph: seg.speed_mph,
            window_s,
            knee_min_deg: kmin,
            knee_max_deg: kmax,
            thigh_gyro_peak_dps: tg,
            shank_gyro_peak_dps: sg,
            thigh_accel_peak_g: ta,
            shank_accel_peak_g: sa,
            saturated_samples: ts + ss,
        });
    }
    out
}
