//! kneel — knee flexion/extension angle from two body-worn IMUs.
//!
//! This root crate only re-exports the library crates so that a user (and the
//! workspace's end-to-end tests and benchmarks) can depend on one name:
//!
//! - [`ekf`]: the per-IMU inclination extended Kalman filter (paper §2.1).
//! - [`knee`]: the hinge-joint knee estimator, IMU-only calibration, gyro-aided fusion (§2.2).
//! - [`sdlog`]: IMUL v1 / Axivity CWA / CSV readers, sync pulses, clock alignment.
//! - [`sim`]: the gait and sensor simulator with ground truth.

pub use kneel_ekf as ekf;
pub use kneel_knee as knee;
pub use kneel_sdlog as sdlog;
pub use kneel_sim as sim;
