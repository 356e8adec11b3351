//! The speed schedule and the gait curves, as analytic functions of time.
//!
//! Speed `s(t)` is piecewise constant with quintic (C²) blends between segments; the stride
//! phase `φ(t) = ∫ f(s) dt` with stride frequency `f(s) = c·(0.475 + 0.175·s)` Hz (0.65 Hz at
//! 1 mph, 1.35 Hz at 5 mph) is integrated in closed form; the gait onset after standing is a
//! C² amplitude ramp `a(t)`. Joint angles are sums of periodic von Mises bumps over the phase,
//! `c + Σ Aᵢ·exp(κᵢ·(cos 2π(φ − μᵢ) − 1))`, whose parameters move linearly with speed within
//! walking and blend to a running template through a C² walk–run fraction.

use crate::config::{M_S_PER_MPH, Path, SimConfig};
use crate::jet::{Jet, smootherstep_integral, smootherstep3};

/// Stride frequency at 0 mph (extrapolated), Hz.
const STRIDE_HZ_AT_0: f64 = 0.475;
/// Stride frequency slope, Hz per mph.
const STRIDE_HZ_PER_MPH: f64 = 0.175;
/// Walk–run transition: running fraction goes 0 → 1 (C²) between these speeds, mph.
const RUN_FROM_MPH: f64 = 4.3;
const RUN_TO_MPH: f64 = 4.7;

#[derive(Debug, Clone, Copy, PartialEq)]
enum PieceKind {
    /// Standing still: amplitude 0.
    Standing,
    /// Gait onset: amplitude ramps 0 → 1 at constant speed.
    Onset,
    /// Stopping: amplitude ramps 1 → 0 at constant speed (before a standing segment).
    Stop,
    /// Constant speed.
    Steady,
    /// Speed blends from `s_from` to `s_to`.
    Blend,
}

#[derive(Debug, Clone, Copy)]
struct Piece {
    kind: PieceKind,
    t0_s: f64,
    len_s: f64,
    s_from_mph: f64,
    s_to_mph: f64,
    phase0: f64,
    dist0_m: f64,
    /// The time stood so far since the gait started, s (at the piece's start).
    paused0_s: f64,
    /// Whether the subject stands, or stops or starts again around a stand, part-way
    /// through: the turns' clock then runs at the gait amplitude's rate, `1 − paused'`.
    paused: bool,
}

/// Schedule quantities at one instant.
#[derive(Debug, Clone, Copy)]
pub struct ScheduleState {
    /// Belt speed, mph.
    pub speed_mph: Jet,
    /// Stride phase, cycles (heel strike of the instrumented leg at integers).
    pub phase: Jet,
    /// Gait amplitude, 0 standing … 1 walking.
    pub amplitude: Jet,
    /// Distance travelled, m.
    pub distance_m: Jet,
    /// The time stood since the gait started (each stop and restart counted as `1 − a` of its
    /// time), s: the turns of [`Path::Turns`] keep to the time walked, `t − gait start − paused`,
    /// and wait while the subject stands part-way through. 0 on a schedule without a standing
    /// segment.
    pub paused_s: Jet,
}

/// The speed schedule of a [`SimConfig`], evaluated in closed form.
#[derive(Debug, Clone)]
pub struct Schedule {
    pieces: Vec<Piece>,
    cadence_scale: f64,
    standing_s: f64,
    bounds_s: Vec<f64>,
    speeds_mph: Vec<f64>,
}

impl Schedule {
    /// Build the pieces of a (validated) config.
    pub fn new(cfg: &SimConfig) -> Schedule {
        let c = cfg.subject.cadence_scale;
        let v1 = cfg.segments.first().map(|s| s.speed_mph).unwrap_or(0.0);
        let mut pieces = vec![Piece {
            kind: PieceKind::Standing,
            t0_s: 0.0,
            len_s: cfg.standing_s,
            s_from_mph: v1,
            s_to_mph: v1,
            phase0: 0.0,
            dist0_m: 0.0,
            paused0_s: 0.0,
            paused: false,
        }];
        let mut t = cfg.standing_s;
        let (mut phase, mut dist, mut paused) = (0.0, 0.0, 0.0);
        let mut bounds_s = vec![0.0];
        let mut speeds_mph = vec![0.0];
        let mut prev = v1;
        // Whether the subject is walking at the end of the last segment.
        let mut moving = false;
        for seg in &cfg.segments {
            bounds_s.push(t);
            speeds_mph.push(seg.speed_mph);
            let standing = seg.speed_mph == 0.0;
            // A standing segment: stopping (when walking before), then standing; walking after
            // standing starts with an onset, after walking with a speed blend.
            let (kind, lead, steady) = match (moving, standing) {
                (true, true) => (PieceKind::Stop, cfg.onset_s, PieceKind::Standing),
                (false, true) => (PieceKind::Standing, 0.0, PieceKind::Standing),
                (false, false) => (PieceKind::Onset, cfg.onset_s, PieceKind::Steady),
                (true, false) => (PieceKind::Blend, cfg.transition_s, PieceKind::Steady),
            };
            let mut push =
                |kind, len: f64, a: f64, b: f64, t: &mut f64, phase: &mut f64, dist: &mut f64, paused: &mut f64| {
                    // Every piece of a stand part-way through, but the gait's first onset
                    // (straight after the standing window, whose time the clock starts at).
                    let stand = match kind {
                        PieceKind::Stop | PieceKind::Standing => true,
                        PieceKind::Onset => pieces.len() > 1,
                        PieceKind::Steady | PieceKind::Blend => false,
                    };
                    let p = Piece {
                        kind,
                        t0_s: *t,
                        len_s: len,
                        s_from_mph: a,
                        s_to_mph: b,
                        phase0: *phase,
                        dist0_m: *dist,
                        paused0_s: *paused,
                        paused: stand,
                    };
                    let end = eval_piece(&p, *t + len, c);
                    pieces.push(p);
                    *t += len;
                    *phase = end.phase.v;
                    *dist = end.distance_m.v;
                    *paused = end.paused_s.v;
                };
            // (A stop keeps the speed it stops from; standing keeps it too, at zero amplitude.)
            let to = if standing { prev } else { seg.speed_mph };
            if lead > 0.0 {
                push(kind, lead, prev, to, &mut t, &mut phase, &mut dist, &mut paused);
            }
            push(steady, seg.duration_s - lead, to, to, &mut t, &mut phase, &mut dist, &mut paused);
            prev = to;
            moving = !standing;
        }
        Schedule {
            pieces,
            cadence_scale: c,
            standing_s: cfg.standing_s,
            bounds_s,
            speeds_mph,
        }
    }

    /// Speed, phase, amplitude and distance at time `t_s` (clamped to the schedule's ends).
    pub fn at(&self, t_s: f64) -> ScheduleState {
        let i = self
            .pieces
            .partition_point(|p| p.t0_s <= t_s)
            .saturating_sub(1);
        eval_piece(&self.pieces[i], t_s, self.cadence_scale)
    }

    /// End of the standing window, s.
    pub fn standing_end_s(&self) -> f64 {
        self.standing_s
    }

    /// The schedule segment at `t_s`: 0 for standing, k ≥ 1 for the k-th speed segment; and
    /// its nominal (belt setting) speed, mph.
    pub fn segment_at(&self, t_s: f64) -> (u32, f64) {
        let i = self
            .bounds_s
            .partition_point(|&b| b <= t_s)
            .saturating_sub(1);
        (i as u32, self.speeds_mph[i])
    }
}

fn eval_piece(p: &Piece, t_s: f64, cadence_scale: f64) -> ScheduleState {
    let mut state = eval_motion(p, t_s, cadence_scale);
    state.paused_s = if p.paused {
        // ∫(1 − a) dt from the piece's start: all of a stand, the part of a stop or a
        // restart that the amplitude is below 1.
        let tau = (t_s - p.t0_s).max(0.0);
        let a = state.amplitude;
        let stood = match p.kind {
            PieceKind::Stop => p.len_s * smootherstep_integral((tau / p.len_s).min(1.0)),
            PieceKind::Onset => tau.min(p.len_s) - p.len_s * smootherstep_integral((tau / p.len_s).min(1.0)),
            _ => tau,
        };
        Jet::new(p.paused0_s + stood, 1.0 - a.v, -a.d)
    } else {
        Jet::constant(p.paused0_s)
    };
    state
}

/// A piece's speed, phase, amplitude and distance (`paused_s` left at 0).
fn eval_motion(p: &Piece, t_s: f64, cadence_scale: f64) -> ScheduleState {
    let f = |s: f64| cadence_scale * (STRIDE_HZ_AT_0 + STRIDE_HZ_PER_MPH * s);
    let tau = (t_s - p.t0_s).max(0.0);
    let k = M_S_PER_MPH;
    match p.kind {
        PieceKind::Standing => ScheduleState {
            speed_mph: Jet::constant(p.s_from_mph),
            phase: Jet::constant(p.phase0),
            amplitude: Jet::constant(0.0),
            distance_m: Jet::constant(p.dist0_m),
            paused_s: Jet::constant(0.0),
        },
        PieceKind::Stop => {
            let x = (tau / p.len_s).min(1.0);
            let (s0, s1, s2) = smootherstep3(x);
            let v = p.s_from_mph;
            let amplitude = Jet::new(1.0 - s0, -s1 / p.len_s, -s2 / (p.len_s * p.len_s));
            ScheduleState {
                speed_mph: Jet::constant(v),
                // The stride goes on as the gait dies down, and the body slows: ḋ = a·v.
                phase: Jet::new(p.phase0 + f(v) * tau, f(v), 0.0),
                amplitude,
                distance_m: Jet::new(
                    p.dist0_m + k * v * (tau.min(p.len_s) - p.len_s * smootherstep_integral(x)),
                    k * v * amplitude.v,
                    k * v * amplitude.d,
                ),
                paused_s: Jet::constant(0.0),
            }
        }
        PieceKind::Steady => ScheduleState {
            speed_mph: Jet::constant(p.s_to_mph),
            phase: Jet::new(p.phase0 + f(p.s_to_mph) * tau, f(p.s_to_mph), 0.0),
            amplitude: Jet::constant(1.0),
            distance_m: Jet::new(p.dist0_m + k * p.s_to_mph * tau, k * p.s_to_mph, 0.0),
            paused_s: Jet::constant(0.0),
        },
        PieceKind::Onset => {
            let x = (tau / p.len_s).min(1.0);
            let (s0, s1, s2) = smootherstep3(x);
            let v = p.s_to_mph;
            let amplitude = Jet::new(s0, s1 / p.len_s, s2 / (p.len_s * p.len_s));
            ScheduleState {
                speed_mph: Jet::constant(v),
                phase: Jet::new(p.phase0 + f(v) * tau, f(v), 0.0),
                amplitude,
                // The body moves forward as the gait builds up: ḋ = a·v.
                distance_m: Jet::new(
                    p.dist0_m + k * v * p.len_s * smootherstep_integral(x),
                    k * v * amplitude.v,
                    k * v * amplitude.d,
                ),
                paused_s: Jet::constant(0.0),
            }
        }
        PieceKind::Blend => {
            let x = (tau / p.len_s).min(1.0);
            let (s0, s1, s2) = smootherstep3(x);
            let (va, dv) = (p.s_from_mph, p.s_to_mph - p.s_from_mph);
            let speed = Jet::new(
                va + dv * s0,
                dv * s1 / p.len_s,
                dv * s2 / (p.len_s * p.len_s),
            );
            let big = p.len_s * smootherstep_integral(x);
            ScheduleState {
                speed_mph: speed,
                phase: Jet::new(
                    p.phase0 + f(va) * tau + cadence_scale * STRIDE_HZ_PER_MPH * dv * big,
                    f(speed.v),
                    cadence_scale * STRIDE_HZ_PER_MPH * speed.d,
                ),
                amplitude: Jet::constant(1.0),
                distance_m: Jet::new(
                    p.dist0_m + k * (va * tau + dv * big),
                    k * speed.v,
                    k * speed.d,
                ),
                paused_s: Jet::constant(0.0),
            }
        }
    }
}

/// Heading (rotation of the walking direction about the vertical), rad, for a path.
pub fn heading_rad(path: &Path, sched: &ScheduleState, t_s: f64, gait_start_s: f64) -> Jet {
    match *path {
        Path::Treadmill | Path::Straight => Jet::constant(0.0),
        Path::Circle { radius_m, left } => {
            sched.distance_m * (if left { 1.0 } else { -1.0 } / radius_m)
        }
        Path::Turns {
            turn_deg,
            interval_s,
            turn_s,
        } => {
            // Turn j (j ≥ 1) starts when the subject has walked j·interval since the gait
            // started (the time stood part-way through not counted).
            let since = Jet::new(t_s - gait_start_s, 1.0, 0.0) - sched.paused_s;
            if since.v < interval_s {
                return Jet::constant(0.0);
            }
            let j = (since.v / interval_s).floor();
            let into = since.v - j * interval_s;
            let x = Jet::new(into / turn_s, since.d / turn_s, since.dd / turn_s).smootherstep();
            (x + (j - 1.0)) * turn_deg.to_radians()
        }
    }
}

/// A gait parameter: its value when walking at 1 mph and 4 mph (linear in speed in between
/// and beyond), and when running.
#[derive(Debug, Clone, Copy)]
struct P(f64, f64, f64);

impl P {
    fn at(self, speed_mph: Jet, run: Jet) -> Jet {
        let walk = (speed_mph + (-1.0)) * ((self.1 - self.0) / 3.0) + self.0;
        walk * (Jet::constant(1.0) - run) + run * self.2
    }
}

/// One von Mises bump over the stride: amplitude, centre (cycles), concentration.
#[derive(Debug, Clone, Copy)]
struct Bump {
    amp: P,
    centre: P,
    kappa: P,
}

fn bumps(base: P, list: &[Bump], speed: Jet, run: Jet, phase: Jet) -> Jet {
    let mut out = base.at(speed, run);
    for b in list {
        let arg = (phase - b.centre.at(speed, run)) * std::f64::consts::TAU;
        let e = (b.kappa.at(speed, run) * (arg.cos() + (-1.0))).exp();
        out = out + b.amp.at(speed, run) * e;
    }
    out
}

/// `A·cos(2π·k·(φ − μ))`.
fn harmonic(amp: P, k: f64, centre: P, speed: Jet, run: Jet, phase: Jet) -> Jet {
    amp.at(speed, run) * ((phase - centre.at(speed, run)) * (std::f64::consts::TAU * k)).cos()
}

/// Knee flexion over the stride, degrees: loading response, pre-swing and swing bumps.
const KNEE_BASE: P = P(1.0, 1.0, 15.0);
const KNEE_BUMPS: [Bump; 3] = [
    Bump {
        amp: P(7.0, 19.0, 30.0),
        centre: P(0.13, 0.13, 0.16),
        kappa: P(14.0, 14.0, 10.0),
    },
    Bump {
        amp: P(10.0, 14.0, 6.0),
        centre: P(0.58, 0.57, 0.45),
        kappa: P(12.0, 12.0, 10.0),
    },
    Bump {
        amp: P(50.0, 62.0, 83.0),
        centre: P(0.73, 0.71, 0.68),
        kappa: P(3.0, 3.5, 3.5),
    },
];

/// Joint angles and pelvis motion at one instant. Angles in rad, displacements in m.
#[derive(Debug, Clone, Copy)]
pub struct GaitState {
    /// Knee flexion (shank relative to thigh, right-handed about the subject's left), rad.
    pub knee_rad: Jet,
    /// Hip flexion (thigh forward of the pelvis' vertical), rad.
    pub hip_flexion_rad: Jet,
    /// Hip adduction (knee towards the midline), rad.
    pub hip_adduction_rad: Jet,
    /// Pelvis rotation about the vertical (right hip forward positive), rad.
    pub pelvis_rotation_rad: Jet,
    /// Pelvis obliquity (about the forward axis), rad.
    pub pelvis_obliquity_rad: Jet,
    /// Pelvis tilt (about the left axis), rad.
    pub pelvis_tilt_rad: Jet,
    /// Pelvis displacement in the heading frame (forward, left, up), m.
    pub pelvis_offset_m: [Jet; 3],
    /// Running fraction, 0 walking … 1 running.
    pub running: Jet,
}

/// Running fraction at a speed: C² blend from 0 at 4.3 mph to 1 at 4.7 mph.
pub fn running_fraction(speed_mph: Jet) -> Jet {
    ((speed_mph + (-RUN_FROM_MPH)) * (1.0 / (RUN_TO_MPH - RUN_FROM_MPH))).smootherstep()
}

/// The gait at one instant of the schedule, scaled by the subject's factors and the onset
/// amplitude.
pub fn gait(s: &ScheduleState, knee_scale: f64, hip_scale: f64) -> GaitState {
    let (v, ph, a) = (s.speed_mph, s.phase, s.amplitude);
    let run = running_fraction(v);
    let deg = std::f64::consts::PI / 180.0;
    let knee = bumps(KNEE_BASE, &KNEE_BUMPS, v, run, ph);
    let hip = P(5.0, 8.0, 12.0).at(v, run)
        + harmonic(P(12.0, 21.0, 28.0), 1.0, P(0.92, 0.90, 0.86), v, run, ph)
        + harmonic(P(2.0, 3.0, 3.0), 2.0, P(0.1, 0.1, 0.1), v, run, ph);
    let adduction = harmonic(P(2.0, 4.0, 5.0), 1.0, P(0.15, 0.15, 0.15), v, run, ph);
    let rotation = harmonic(P(3.0, 6.0, 8.0), 1.0, P(0.0, 0.0, 0.0), v, run, ph);
    let obliquity = harmonic(P(2.0, 4.0, 5.0), 1.0, P(0.25, 0.25, 0.25), v, run, ph);
    let tilt = harmonic(P(1.0, 2.0, 3.0), 2.0, P(0.0, 0.0, 0.0), v, run, ph);
    let fore = harmonic(P(0.005, 0.012, 0.01), 2.0, P(0.1, 0.1, 0.1), v, run, ph);
    let lateral = harmonic(P(0.02, 0.02, 0.01), 1.0, P(0.25, 0.25, 0.25), v, run, ph);
    // Lowest at double support when walking, at mid-stance when running.
    let vertical = -harmonic(P(0.008, 0.018, 0.035), 2.0, P(0.05, 0.05, 0.2), v, run, ph);
    let ang = |j: Jet, k: f64| a * j * (deg * k);
    GaitState {
        knee_rad: ang(knee, knee_scale),
        hip_flexion_rad: ang(hip, hip_scale),
        hip_adduction_rad: ang(adduction, hip_scale),
        pelvis_rotation_rad: ang(rotation, 1.0),
        pelvis_obliquity_rad: ang(obliquity, 1.0),
        pelvis_tilt_rad: ang(tilt, 1.0),
        pelvis_offset_m: [a * fore, a * lateral, a * vertical],
        running: run,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn schedule_is_continuous_and_its_derivatives_match() {
        let cfg = SimConfig::paper_protocol(1);
        let sched = Schedule::new(&cfg);
        // Around every piece boundary and inside pieces.
        for &t in &[
            9.999, 10.0005, 11.0, 12.0001, 69.9, 70.0, 71.5, 72.99, 73.01, 250.0, 251.5, 309.0,
        ] {
            let h = 1e-4;
            let (a, b, c) = (sched.at(t - h), sched.at(t), sched.at(t + h));
            for (name, ja, jb, jc) in [
                ("phase", a.phase, b.phase, c.phase),
                ("speed", a.speed_mph, b.speed_mph, c.speed_mph),
                ("amplitude", a.amplitude, b.amplitude, c.amplitude),
                ("distance", a.distance_m, b.distance_m, c.distance_m),
            ] {
                let d = (jc.v - ja.v) / (2.0 * h);
                assert!(
                    (d - jb.d).abs() < 1e-6 * (1.0 + jb.d.abs()),
                    "{name} rate at {t}: {d} vs {}",
                    jb.d
                );
                let dd = (jc.d - ja.d) / (2.0 * h);
                assert!(
                    (dd - jb.dd).abs() < 1e-4 * (1.0 + jb.dd.abs()),
                    "{name} accel at {t}: {dd} vs {}",
                    jb.dd
                );
            }
        }
        assert_eq!(sched.segment_at(5.0), (0, 0.0));
        assert_eq!(sched.segment_at(10.0), (1, 1.0));
        assert_eq!(sched.segment_at(309.9), (5, 5.0));
        // Stride frequency: 0.65 Hz at 1 mph, 1.35 Hz at 5 mph.
        assert!((sched.at(40.0).phase.d - 0.65).abs() < 1e-12);
        assert!((sched.at(300.0).phase.d - 1.35).abs() < 1e-12);
    }

    /// The paper's protocol as 3 mph for 20 s, standing for 15 s, 2 mph for 20 s: stop 30–32 s,
    /// standing 32–45 s, onset 45–47 s.
    fn with_a_stand() -> SimConfig {
        let mut cfg = SimConfig::paper_protocol(1);
        cfg.segments = vec![
            crate::SpeedSegment { speed_mph: 3.0, duration_s: 20.0 },
            crate::SpeedSegment { speed_mph: 0.0, duration_s: 15.0 },
            crate::SpeedSegment { speed_mph: 2.0, duration_s: 20.0 },
        ];
        cfg.validate().unwrap();
        cfg
    }

    /// A standing segment between two speeds: the gait dies down over a stop, stands (knee 0,
    /// no movement) and starts again; the joint angles stay C² through it (the stride phase's
    /// own rate jumps where the amplitude is 0).
    #[test]
    fn a_standing_segment_stops_stands_and_starts_again() {
        let mut cfg = with_a_stand();
        let sched = Schedule::new(&cfg);
        // Stop 30–32 s, standing 32–45 s, onset 45–47 s.
        for &t in &[29.999, 30.0005, 31.0, 31.9999, 32.0001, 40.0, 44.9999, 45.0001, 46.0, 47.0001, 55.0] {
            let h = 1e-4;
            let g = |t: f64| gait(&sched.at(t), 1.0, 1.0);
            let (a, b, c) = (g(t - h), g(t), g(t + h));
            for (name, ja, jb, jc) in [
                ("knee", a.knee_rad, b.knee_rad, c.knee_rad),
                ("hip", a.hip_flexion_rad, b.hip_flexion_rad, c.hip_flexion_rad),
                ("pelvis up", a.pelvis_offset_m[2], b.pelvis_offset_m[2], c.pelvis_offset_m[2]),
            ] {
                let d = (jc.v - ja.v) / (2.0 * h);
                assert!((d - jb.d).abs() < 1e-5 * (1.0 + jb.d.abs()), "{name} rate at {t}: {d} vs {}", jb.d);
                let dd = (jc.d - ja.d) / (2.0 * h);
                assert!((dd - jb.dd).abs() < 1e-3 * (1.0 + jb.dd.abs()), "{name} accel at {t}: {dd} vs {}", jb.dd);
            }
        }
        let (mid, walking) = (sched.at(40.0), sched.at(25.0));
        assert_eq!((mid.amplitude.v, mid.phase.d, mid.distance_m.d), (0.0, 0.0, 0.0));
        assert_eq!(gait(&mid, 1.0, 1.0).knee_rad.v, 0.0);
        assert_eq!(walking.amplitude.v, 1.0);
        assert!((sched.at(31.0).amplitude.v - 0.5).abs() < 1e-12);
        assert_eq!(sched.segment_at(40.0), (2, 0.0));
        assert_eq!(sched.segment_at(50.0), (3, 2.0));
        // The strides at each speed's own rate: 1.0 Hz at 3 mph, 0.825 Hz at 2 mph.
        assert!((sched.at(25.0).phase.d - 1.0).abs() < 1e-12 && (sched.at(55.0).phase.d - 0.825).abs() < 1e-12);
        // A stop needs onset_s within its segment.
        cfg.segments[1].duration_s = 1.0;
        assert!(cfg.validate().unwrap_err().to_string().contains("onset_s"));
    }

    /// The turns keep to the time walked: none while the subject stands part-way through, the
    /// heading C² through the stop and the restart, and on a schedule without a stand the
    /// clock is the time since the gait started, to the bit.
    #[test]
    fn turns_wait_while_the_subject_stands() {
        let path = Path::Turns { turn_deg: 90.0, interval_s: 6.5, turn_s: 4.0 };
        let cfg = with_a_stand();
        let sched = Schedule::new(&cfg);
        let start = sched.standing_end_s();
        let psi = |t: f64| heading_rad(&path, &sched.at(t), t, start);
        // Stop 30–32 s, standing 32–45 s, onset 45–47 s: the third turn (walked 19.5–23.5 s)
        // is under way when the stop comes (at walked 20 s), waits at walked 21 s while the
        // subject stands, and finishes after the restart.
        let standing = psi(33.0);
        let quarter = std::f64::consts::FRAC_PI_2;
        assert!(standing.v > 2.0 * quarter + 0.1 && standing.v < 3.0 * quarter - 0.1, "{standing:?}");
        for t in [33.0, 38.0, 44.9] {
            let h = psi(t);
            assert_eq!((h.v, h.d, h.dd), (standing.v, 0.0, 0.0), "turning while standing at {t} s");
        }
        assert!(psi(46.5).d.abs() > 0.0, "the turn goes on after the restart");
        for &t in &[29.0, 30.0005, 31.0, 31.9999, 32.0001, 44.9999, 45.0001, 46.0, 47.0001, 50.0] {
            let h = 1e-4;
            let (a, b, c) = (psi(t - h), psi(t), psi(t + h));
            let d = (c.v - a.v) / (2.0 * h);
            assert!((d - b.d).abs() < 1e-5 * (1.0 + b.d.abs()), "heading rate at {t}: {d} vs {}", b.d);
            let dd = (c.d - a.d) / (2.0 * h);
            assert!((dd - b.dd).abs() < 1e-3 * (1.0 + b.dd.abs()), "heading accel at {t}: {dd} vs {}", b.dd);
        }
        // The clock stood for the stand (stop and restart counted by their amplitude).
        let stood = sched.at(50.0).paused_s;
        assert!((stood.v - 15.0).abs() < 1e-9 && stood.d == 0.0, "{stood:?}");
        // Without a stand: the time since the gait started, to the bit.
        let plain = Schedule::new(&SimConfig::paper_protocol(1));
        for t in [5.0, 11.0, 17.5, 19.0, 40.0, 123.456] {
            let s = plain.at(t);
            assert_eq!(s.paused_s, Jet::constant(0.0));
            let since = t - start;
            let expect = if since < 6.5 {
                0.0
            } else {
                let j = (since / 6.5).floor();
                (Jet::new((since - j * 6.5) / 4.0, 1.0 / 4.0, 0.0).smootherstep() + (j - 1.0)).v * 90f64.to_radians()
            };
            assert_eq!(heading_rad(&path, &s, t, start).v, expect, "{t}");
        }
    }

    #[test]
    fn gait_derivatives_match_finite_differences() {
        let cfg = SimConfig::paper_protocol(1);
        let sched = Schedule::new(&cfg);
        let g = |t: f64| gait(&sched.at(t), 1.0, 1.0);
        // Inside the 4 → 5 mph transition (walk–run blend) and in steady running.
        for &t in &[250.7, 251.3, 280.0, 10.7] {
            let h = 1e-4;
            let (a, b, c) = (g(t - h), g(t), g(t + h));
            for (ja, jb, jc) in [
                (a.knee_rad, b.knee_rad, c.knee_rad),
                (a.hip_flexion_rad, b.hip_flexion_rad, c.hip_flexion_rad),
                (
                    a.pelvis_offset_m[2],
                    b.pelvis_offset_m[2],
                    c.pelvis_offset_m[2],
                ),
            ] {
                let d = (jc.v - ja.v) / (2.0 * h);
                let dd = (jc.v - 2.0 * jb.v + ja.v) / (h * h);
                assert!(
                    (d - jb.d).abs() < 1e-5 * (1.0 + jb.d.abs()),
                    "rate at {t}: {d} vs {}",
                    jb.d
                );
                assert!(
                    (dd - jb.dd).abs() < 1e-2 * (1.0 + jb.dd.abs()),
                    "accel at {t}: {dd} vs {}",
                    jb.dd
                );
            }
        }
    }
}
