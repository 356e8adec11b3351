//! IMUL v1, the project's SD-card log format (`docs/imul-v1.md`): layout, a sans-IO decoder
//! over byte slices, a writer, and a model of the logger firmware that writes it.

mod decode;
mod format;
pub mod logger;
mod writer;

pub use decode::{
    Anchor, Conflict, EdgeCapture, Gap, ImulLog, ImulStats, Mode, Sample, SaturationRun, decode,
    effective_rate_hz,
};
pub use format::{
    AnchorRecord, Calibration, EdgeRecord, EndRecord, FORMAT_VERSION, HEADER_SIZE, Header, MAGIC,
    RECORD_MAGIC, RECORD_SIZE, Record, SECTOR_SIZE, SampleRecord, Slot, TEMP_NONE, crc32,
    header_flag, marker_to_bytes, parse_slot, record_type, sample_flag, sync_config,
};
pub use writer::Writer;
