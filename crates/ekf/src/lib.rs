//! kneel-ekf — the inclination extended Kalman filter of Cooper et al. 2009 (§2.1).
//!
//! One filter per IMU estimates roll and pitch (and so the `up` vector: the inertial z axis in
//! the sensor frame) from a 3-axis gyro and a 3-axis accelerometer, without a magnetometer.
//! The 14-entry state is `(v_p, a_p, ω_b, b_g, φ, θ)` (paper eq. 1): velocity and acceleration
//! in a pseudo-inertial frame (the inertial frame turned about gravity by an unknown angle),
//! body angular rate, gyro bias, roll and pitch. Yaw ψ̂ is propagated beside the state and
//! treated as error-free (Appendix B). The angles switch between Euler 321 and 312 near
//! singularities (Appendix A), so a sensor with an axis along the leg (pitch ≈ 90° standing)
//! is the normal case.
//!
//! No I/O and no allocation per sample. Units: s, rad, rad/s, m/s² (degrees only where a name
//! says so). See `docs/ekf.md` for the equations and how the default parameters were chosen.
//!
//! ```
//! use kneel_ekf::{Ekf, Params};
//! let mut ekf = Ekf::new(Params::default()).unwrap();
//! let g = 9.80665;
//! let mut out = ekf.step(0.0, [0.0; 3], [0.0, 0.0, g]);
//! for _ in 0..100 {
//!     out = ekf.step(0.01, [0.0; 3], [0.0, 0.0, g]);
//! }
//! assert!(out.roll_deg.abs() < 1e-6 && out.pitch_deg.abs() < 1e-6);
//! assert!((out.up[2] - 1.0).abs() < 1e-12);
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod batch;
pub mod error;
pub mod euler;
pub mod filter;
pub mod lanes;
pub mod params;
pub mod simd;
pub mod smooth;
mod trig;

pub use batch::{incline, incline_into, initial_conditions, ChunkState, ChunkedRun, InitialConditions};
pub use error::{Error, Result};
pub use euler::Sequence;
pub use lanes::{incline_many, incline_many_into, Recording};
pub use filter::{idx, Covariance, Ekf, EkfState, Flags, Output, StateVector, N_STATES};
pub use params::{AngleIntegration, Params};
pub use simd::{uses_avx2, with_baseline_build};
pub use smooth::{smooth, smooth_into, smooth_into_two_threads, smooth_many, smooth_many_into, smoother_threads};

/// Inclination error between two `up` vectors: the angle between them, degrees.
pub fn inclination_error_deg(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let va = nalgebra::Vector3::from(*a);
    let vb = nalgebra::Vector3::from(*b);
    let c = va.cross(&vb).norm();
    let d = va.dot(&vb);
    c.atan2(d).to_degrees()
}
