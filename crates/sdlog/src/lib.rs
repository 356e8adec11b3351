//! kneel-sdlog — IMU streams in and out of files.
//!
//! - [`stream`]: the in-memory IMU stream ([`ImuStream`]) that every other part of kneel
//!   consumes, and the IMU CSV format of DESIGN §4.
//!
//! Units: time in s, gyro in rad/s, accelerometer in m/s², unless a name says otherwise.

pub mod align;
pub mod cwa;
pub mod error;
pub mod imul;
pub mod report;
pub mod stream;
pub mod sync;

pub use align::{Aligned, DecodeOptions, FileBytes, Format, LogInput, UnitLog, decode_files, decode_logs, read_unit, resample};
pub use error::{Error, Result};
pub use imul::Mode;
pub use report::{DecodeReport, UnitReport};
pub use stream::{AccelUnit, CsvUnits, GyroUnit, ImuStream, SampleFlags};
