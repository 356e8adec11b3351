//! The two-segment leg and its sensors: exact orientation, body angular rate and specific
//! force at any instant.
//!
//! Frames (DESIGN §1): inertial z up; the heading frame is the inertial frame turned about z by
//! the heading ψ (x forward, y to the subject's left). Chain, each rotation mapping child to
//! parent coordinates:
//!
//! ```text
//! R_pelvis = Rz(ψ + rotation) · Rx(obliquity) · Ry(tilt)
//! R_thigh  = R_pelvis · Rx(adduction) · Ry(−hip_flexion)
//! R_shank  = R_thigh · Ry(knee)            (the hinge: y, to the subject's left)
//! R_imu    = R_segment · M_mount           (M_mount: sensor → segment)
//! ```
//!
//! Positions: pelvis centre on the path plus its gait displacement, the right hip joint
//! `hip_half_width` to the right of it, the knee `thigh_length` down the thigh, each sensor at
//! its lever arm from the knee centre in its segment frame. The sensor outputs are
//! `ω_b = vee(Rᵀ·Ṙ)` and `f_b = Rᵀ·(p̈ + g·e_z)`, with `Ṙ`, `R̈`, `p̈` from exact second-order
//! time derivatives ([`crate::jet`]), so tangential (`α × r`) and centripetal (`ω × (ω × r)`)
//! terms are included without any finite difference.

use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::config::{Mounting, Path, SimConfig, Slip, Subject};
use crate::error::Result;
use crate::gait::{GaitState, Schedule, gait, heading_rad};
use crate::jet::{Jet, RotJet, VecJet};

/// RNG stream numbers: every random choice has its own, so changing one model part does not
/// change the draws of another.
pub(crate) mod streams {
    pub const MOUNT_THIGH: u64 = 1;
    pub const MOUNT_SHANK: u64 = 2;
    pub const ERRORS_THIGH: u64 = 3;
    pub const ERRORS_SHANK: u64 = 4;
    pub const NOISE_THIGH: u64 = 5;
    pub const NOISE_SHANK: u64 = 6;
    pub const BURSTS: u64 = 7;
}

/// A deterministic RNG for one purpose of one seed.
pub(crate) fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// One sensor's exact state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorState {
    /// Rotation mapping sensor coordinates to inertial coordinates.
    pub rot_sensor_to_inertial: Matrix3<f64>,
    /// Angular rate in the sensor frame, rad/s (what a perfect gyro reads).
    pub gyro_rad_s: Vector3<f64>,
    /// Specific force in the sensor frame, `Rᵀ·(a + g·e_z)`, m/s² (what a perfect
    /// accelerometer reads).
    pub accel_m_s2: Vector3<f64>,
    /// Velocity of the sensor in the inertial frame (on a treadmill: relative to the room), m/s.
    pub velocity_m_s: Vector3<f64>,
}

impl SensorState {
    /// `up`: the inertial z axis in the sensor frame, `Rᵀ·e_z` (the third row of R).
    pub fn up(&self) -> Vector3<f64> {
        self.rot_sensor_to_inertial.row(2).transpose()
    }
}

/// The leg's exact state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegState {
    /// Knee flexion angle, rad (0 standing, flexion positive).
    pub knee_rad: f64,
    /// Knee flexion rate, rad/s.
    pub knee_rate_rad_s: f64,
    /// Instantaneous belt (or walking) speed, mph.
    pub speed_mph: f64,
    /// Stride phase, cycles (heel strike at integers).
    pub phase: f64,
    /// Gait amplitude, 0 standing … 1 walking.
    pub amplitude: f64,
    /// Running fraction, 0 walking … 1 running.
    pub running: f64,
    /// Heading, rad.
    pub heading_rad: f64,
    /// Thigh sensor.
    pub thigh: SensorState,
    /// Shank sensor.
    pub shank: SensorState,
}

/// The true calibration (DESIGN §3), in the calibration file's layout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueCalibration {
    /// Hinge axis (to the subject's left) in the thigh-IMU frame, unit vector.
    pub hinge_thigh: [f64; 3],
    /// Hinge axis in the shank-IMU frame, unit vector.
    pub hinge_shank: [f64; 3],
    /// Row-major rotation mapping thigh-IMU coordinates to shank-IMU coordinates at the
    /// calibration instant (standing).
    pub m12_0: [[f64; 3]; 3],
    /// Knee angle at the calibration instant, degrees (0 by definition).
    pub knee0_deg: f64,
}

/// The kinematic model of one configuration: evaluate [`LegModel::state`] at any time.
#[derive(Debug, Clone)]
pub struct LegModel {
    schedule: Schedule,
    path: Path,
    subject: Subject,
    gravity_m_s2: f64,
    mount_thigh: Matrix3<f64>,
    mount_shank: Matrix3<f64>,
    lever_thigh_m: Vector3<f64>,
    lever_shank_m: Vector3<f64>,
    slip_thigh: Option<Slip>,
    slip_shank: Option<Slip>,
}

/// The turn of a unit on its segment at `t_s` (segment coordinates), as a rotation jet: none
/// before the slip, `angle_deg` about its axis after it, a C² blend between.
fn slip_rotation(slip: &Option<Slip>, t_s: f64) -> RotJet {
    let Some(sl) = slip else { return RotJet::constant(Matrix3::identity()) };
    let axis = Vector3::from(sl.axis).normalize();
    let x = Jet::new((t_s - sl.at_s) / sl.duration_s, 1.0 / sl.duration_s, 0.0);
    let s = x.smootherstep();
    let q = sl.angle_deg.to_radians();
    RotJet::about(&axis, Jet::new(q * s.v, q * s.d, q * s.dd))
}

/// Pelvis centre height when standing, m (only positions' values use it; outputs do not).
const PELVIS_HEIGHT_M: f64 = 0.95;

impl LegModel {
    /// Validate the config and draw the mountings from its seed.
    pub fn new(cfg: &SimConfig) -> Result<LegModel> {
        cfg.validate()?;
        let mount_thigh = draw_mounting(
            &cfg.thigh.mounting,
            &mut rng_for(cfg.seed, streams::MOUNT_THIGH),
        );
        let mount_shank = draw_mounting(
            &cfg.shank.mounting,
            &mut rng_for(cfg.seed, streams::MOUNT_SHANK),
        );
        Ok(LegModel {
            schedule: Schedule::new(cfg),
            path: cfg.path,
            subject: cfg.subject,
            gravity_m_s2: cfg.gravity_m_s2,
            mount_thigh,
            mount_shank,
            lever_thigh_m: Vector3::from(cfg.thigh.lever_arm_m),
            lever_shank_m: Vector3::from(cfg.shank.lever_arm_m),
            slip_thigh: cfg.thigh.slip,
            slip_shank: cfg.shank.slip,
        })
    }

    /// The speed schedule.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// Thigh sensor mounting, sensor → thigh-segment coordinates.
    pub fn mount_thigh(&self) -> Matrix3<f64> {
        self.mount_thigh
    }

    /// Shank sensor mounting, sensor → shank-segment coordinates.
    pub fn mount_shank(&self) -> Matrix3<f64> {
        self.mount_shank
    }

    /// The true calibration: `h1 = M_thighᵀ·e_y`, `h2 = M_shankᵀ·e_y`, and
    /// `M12_0 = R_shank_imuᵀ·R_thigh_imu` at the start of the standing window (knee 0).
    pub fn calibration(&self) -> TrueCalibration {
        let s = self.state(0.0);
        let m12 = s.shank.rot_sensor_to_inertial.transpose() * s.thigh.rot_sensor_to_inertial;
        let h1 = self.mount_thigh.transpose() * Vector3::y();
        let h2 = self.mount_shank.transpose() * Vector3::y();
        TrueCalibration {
            hinge_thigh: [h1.x, h1.y, h1.z],
            hinge_shank: [h2.x, h2.y, h2.z],
            m12_0: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m12[(i, j)])),
            knee0_deg: s.knee_rad.to_degrees(),
        }
    }

    /// The gait (joint angles, pelvis motion) at `t_s`.
    pub fn gait_at(&self, t_s: f64) -> GaitState {
        gait(
            &self.schedule.at(t_s),
            self.subject.knee_scale,
            self.subject.hip_scale,
        )
    }

    /// The exact state of the leg and both sensors at `t_s`.
    pub fn state(&self, t_s: f64) -> LegState {
        let sched = self.schedule.at(t_s);
        let g = gait(&sched, self.subject.knee_scale, self.subject.hip_scale);
        let psi = heading_rad(&self.path, &sched, t_s, self.schedule.standing_end_s());

        // Path point: only its velocity and acceleration matter to the sensors.
        let path = match self.path {
            Path::Treadmill => VecJet::zero(),
            _ => {
                let (s, c) = psi.v.sin_cos();
                let (t_hat, n_hat) = (Vector3::new(c, s, 0.0), Vector3::new(-s, c, 0.0));
                let d = sched.distance_m;
                VecJet {
                    p: Vector3::zeros(),
                    dp: t_hat * d.d,
                    ddp: t_hat * d.dd + n_hat * (d.d * psi.d),
                }
            }
        };
        let heading = RotJet::rz(psi);
        let [fore, left, up] = g.pelvis_offset_m;
        let offset = VecJet::from_jets(fore, left, up + PELVIS_HEIGHT_M);
        let pelvis_pos = path + heading.apply(&offset);
        let pelvis = RotJet::rz(psi + g.pelvis_rotation_rad)
            .then(&RotJet::rx(g.pelvis_obliquity_rad))
            .then(&RotJet::ry(g.pelvis_tilt_rad));
        let hip_pos = pelvis_pos
            + pelvis.apply_const(&Vector3::new(0.0, -self.subject.hip_half_width_m, 0.0));
        let thigh = pelvis
            .then(&RotJet::rx(g.hip_adduction_rad))
            .then(&RotJet::ry(-g.hip_flexion_rad));
        let knee_pos =
            hip_pos + thigh.apply_const(&Vector3::new(0.0, 0.0, -self.subject.thigh_length_m));
        let shank = thigh.then(&RotJet::ry(g.knee_rad));

        let sensor = |seg: &RotJet, mount: &Matrix3<f64>, lever: &Vector3<f64>, slip: &Option<Slip>| {
            let pos = knee_pos + seg.apply_const(lever);
            // A slip turns the unit about its own place on the segment: its lever arm stays.
            let rot = seg.then(&slip_rotation(slip, t_s)).then(&RotJet::constant(*mount));
            let f_inertial = pos.ddp + Vector3::new(0.0, 0.0, self.gravity_m_s2);
            SensorState {
                rot_sensor_to_inertial: rot.r,
                gyro_rad_s: rot.body_rate(),
                accel_m_s2: rot.r.transpose() * f_inertial,
                velocity_m_s: pos.dp,
            }
        };
        LegState {
            knee_rad: g.knee_rad.v,
            knee_rate_rad_s: g.knee_rad.d,
            speed_mph: sched.speed_mph.v * sched.amplitude.v,
            phase: sched.phase.v,
            amplitude: sched.amplitude.v,
            running: g.running.v,
            heading_rad: psi.v,
            thigh: sensor(&thigh, &self.mount_thigh, &self.lever_thigh_m, &self.slip_thigh),
            shank: sensor(&shank, &self.mount_shank, &self.lever_shank_m, &self.slip_shank),
        }
    }
}

/// Draw a mounting rotation (sensor → segment).
fn draw_mounting(m: &Mounting, rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    match *m {
        Mounting::AlongSegment {
            twist_max_deg,
            tilt_max_deg,
        } => {
            // Columns: sensor x = segment up, sensor y = backward, sensor z = to the right.
            let base = Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0);
            let twist = (rng.random::<f64>() * 2.0 - 1.0) * twist_max_deg.to_radians();
            let tilt = rng.random::<f64>() * tilt_max_deg.to_radians();
            let tilt_dir = rng.random::<f64>() * std::f64::consts::TAU;
            let axis = Unit::new_normalize(Vector3::new(tilt_dir.cos(), tilt_dir.sin(), 0.0));
            let r_tilt = UnitQuaternion::from_axis_angle(&axis, tilt)
                .to_rotation_matrix()
                .into_inner();
            let r_twist = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), twist)
                .to_rotation_matrix()
                .into_inner();
            r_tilt * r_twist * base
        }
        Mounting::Random => {
            // A normalised 4-D Gaussian is a uniformly random unit quaternion.
            let q = loop {
                let v = Vector4::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
                if v.norm() > 1e-6 {
                    break v;
                }
            };
            let q =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
            q.to_rotation_matrix().into_inner()
        }
        Mounting::Fixed { sensor_to_segment } => {
            let m = Matrix3::from_fn(|i, j| sensor_to_segment[i][j]);
            // Re-orthonormalise the (validated, nearly orthonormal) input.
            let svd = m.svd(true, true);
            match (svd.u, svd.v_t) {
                (Some(u), Some(v_t)) => u * v_t,
                _ => m,
            }
        }
    }
}
