//! kneel-sdlog — IMU streams in and out of files.
//!
//! - [`stream`]: the in-memory IMU stream ([`ImuStream`]) that every other part of kneel
//!   consumes, and the IMU CSV format of DESIGN §4.
//! - [`imul`]: IMUL v1, the project's SD-card log format (`docs/imul-v1.md`): a sans-IO
//!   decoder over byte slices ([`imul::decode`], strict or lossy), a writer
//!   ([`imul::Writer`]) and a model of the logger firmware ([`imul::logger`]) that the
//!   simulator and the tests use to write logs with known clocks, sync pulses and faults.
//! - [`cwa`]: the Axivity CWA reader (AX3, AX6).
//! - [`sync`]: sync pulses (debounced level bits, edge captures), train codes, train
//!   matching and clock maps `t_ref = a · t_unit + b`.
//! - [`align`]: the entry points: format detection, [`read_unit`] for one log,
//!   [`decode_logs`] / [`decode_files`] for several logs on one time base, resampled onto one
//!   grid, with the decode report ([`report`]).
//!
//! Units: time in s, gyro in rad/s, accelerometer in m/s², unless a name says otherwise.

#![cfg_attr(test, allow(clippy::unwrap_used))]
// `!(a < b)` is how a NaN fails a check on input values: keep that form.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod align;
pub mod cwa;
pub mod error;
pub mod imul;
pub mod report;
pub mod shortest;
pub mod stream;
pub mod sync;
pub mod units;

pub use align::{
    LagLine, decode_logs_realigned,
    Aligned, DecodeOptions, FileBytes, Format, LogInput, UnitLog, decode_files, decode_logs,
    read_unit, resample,
};
pub use error::{Error, Result};
pub use imul::Mode;
pub use report::{DecodeReport, UnitReport};
pub use stream::{AccelUnit, CsvColumns, CsvUnits, GyroUnit, ImuStream, SampleFlags, TimeUnit};
pub use units::{TimeFinding, UnitFinding, time_finding, unit_findings};
