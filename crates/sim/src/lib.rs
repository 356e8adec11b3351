//! kneel-sim — a gait and body-worn IMU simulator with exact ground truth.
//!
//! A two-segment leg (thigh, shank, hinge knee) is driven by analytic gait curves for walking
//! and running at a treadmill speed, after a still standing period (the calibration window).
//! Two IMUs are fixed on the segments with a mounting rotation and a lever arm; their angular
//! rate and specific force are exact (second-order time derivatives carried analytically, see
//! [`jet`]), then pass through a sensor error model ([`config::SensorErrors`]). Everything is
//! seeded and deterministic.
//!
//! ```
//! let cfg = kneel_sim::SimConfig::walking(3.0, 5.0, 7);
//! let rec = kneel_sim::simulate(&cfg).unwrap();
//! assert_eq!(rec.thigh.label, "THIGH");
//! assert_eq!(rec.thigh.len(), rec.truth.len());
//! ```
//!
//! Conventions (DESIGN §1, §3): inertial z up; `up` = inertial z in the sensor frame; the
//! accelerometer measures `f_b = R_bᵀ·(a + g·e_z)`; the hinge axis points to the subject's left
//! and flexion is a right-handed rotation of the shank relative to the thigh about it; the
//! knee angle is 0 in the standing pose. See `docs/simulator.md` for the model.

pub mod config;
pub mod error;
pub mod gait;
pub mod imul;
pub mod jet;
pub mod model;
pub mod recording;
mod sensor;
pub mod stats;

pub use config::{
    Bursts, M_S_PER_MPH, Mounting, Path, STANDARD_GRAVITY_M_S2, SensorErrors, SimConfig, Slip,
    SpeedSegment, Subject, UnitConfig,
};
pub use error::{Error, Result};
pub use imul::{ImulOptions, ImulRecording, to_imul, write_imul};
pub use model::{LegModel, LegState, SensorState, TrueCalibration};
pub use recording::{
    Recording, Truth, simulate, write_calibration_json, write_heel_strikes_csv, write_recording,
    write_truth_csv,
};
