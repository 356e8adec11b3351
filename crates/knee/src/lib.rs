//! kneel-knee: the knee flexion/extension angle from the inclinations of a thigh and a shank
//! IMU, by the hinge-joint estimator of Cooper et al. 2009 (§2.2, Appendix C).
//!
//! - [`hinge`]: `M_ROT` (eqs. A1–A2), eq. 11, the error angle ε (eq. 13) and its closed-form
//!   minimiser.
//! - [`Calibration`]: the hinge axis in both IMU frames and `M12_0`, as JSON (DESIGN §3).
//! - [`KneeEstimator`] / [`knee_paper`]: the paper's estimator, per sample, unwrapped.
//! - [`calibrate_imu_only`]: the calibration from the IMUs alone (hinge axis from the gyros
//!   during movement, `M12_0` from a still standing window).
//! - [`check_mounting`]: whether the units stayed where they were calibrated (the axes fitted
//!   again over the recording, the knee of later standing poses).
//! - [`KneeFusion`] / [`knee_fused`]: the gyro-aided estimator (knee rate `h2·ω2 − h1·ω1`
//!   fused with the inclination angle).
//! - [`motion_clock`]: how the shank unit's samples lag the thigh unit's, from the knee's motion
//!   (for units that saw no common sync pulse).
//! - [`gait_cycles`]: the instrumented leg's initial contacts from the shank's gyro, the
//!   strides between them and the knee over each (normalised cycle, peak flexions, range).
//! - [`Estimator`]: either estimator, chosen at run time, over a recording or a part of it.
//!
//! ```
//! use kneel_knee::{Calibration, KneeEstimator, PaperParams};
//! // Both IMUs aligned with the segments, hinge along y (the subject's left).
//! let calib = Calibration {
//!     hinge_thigh: [0.0, 1.0, 0.0],
//!     hinge_shank: [0.0, 1.0, 0.0],
//!     m12_0: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
//!     knee0_deg: 0.0,
//! };
//! let mut est = KneeEstimator::new(&calib, PaperParams::default())?;
//! // Thigh upright; shank flexed by 30°: gravity turns by −30° about y in the shank frame.
//! let a = 30f64.to_radians();
//! let s = est.step([0.0, 0.0, 1.0], [-a.sin(), 0.0, a.cos()]);
//! assert!((s.knee_deg - 30.0).abs() < 1e-9);
//! # Ok::<(), kneel_knee::Error>(())
//! ```
//!
//! The crate depends on no other kneel crate: it takes `up` vectors, gyro rates and sample
//! times as slices. Angles at the interface are in degrees (`knee_deg`), inside in radians.

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod calib;
mod error;
mod estimate;
mod fixed;
mod fusion;
mod gait;
pub mod hinge;
mod imu_calib;
mod motion_sync;
mod mounting;
mod paper;
pub mod snapshot;
#[cfg(test)]
mod synth;

pub use calib::Calibration;
pub use error::{Error, Result, Segment};
pub use estimate::Estimator;
pub use fixed::Fixed;
pub use gait::{ContactRule, GaitCycles, GaitEvents, GaitParams, GaitSummary, KneeSeries, ShankSeries, MeanSd, RejectedStride, Stride, gait_cycles, gait_cycles_in_parts, gait_events, gait_report_json, gait_report_text, implausible_cycle, strides_from_contacts, summarize_strides, write_cycles_csv, write_strides_csv, STRIDES_CSV_HEADER};
pub use fusion::{FusionInput, FusionParams, KneeFusion, knee_fused, knee_fused_smoothed, knee_fused_run, knee_fused_smoothed_with_reference, knee_fused_with_reference};
pub use hinge::{HingeSolution, error_angle, m_rot, predicted_up_shank, solve_hinge};
pub use imu_calib::{AxisFit, CalibrationPart, CalibrationQuality, calibration_parts, ImuCalibParams, ImuRecording, calibrate_imu_only, check_pair, find_standing, fit_hinge_axes, still_block, m12_from_gravity_and_hinge, still_windows, StaticWindow};
pub use motion_sync::{LagWindow, MotionClock, MotionSyncParams, motion_clock};
pub use mounting::{AxisWindow, MountingCheck, MountingChecker, MountingReport, MountingState, StandingPose, check_mounting, part_label};
pub use snapshot::{KneeEstimatorState, KneeFusionState};
pub use paper::{KneeEstimator, KneeFlags, KneeSample, PaperParams, knee_paper, knee_paper_with, write_knee_csv, write_knee_rows, KNEE_CSV_HEADER};
