//! The IMUL writer: a header, then 32-byte records, to any `Write`.

use std::io::Write;

use super::format::{
    AnchorRecord, EdgeRecord, EndRecord, Header, RECORD_SIZE, SampleRecord, marker_to_bytes,
};

/// Writes an IMUL v1 log: the header on creation, then one record per call.
#[derive(Debug)]
pub struct Writer<W: Write> {
    out: W,
    records: u64,
}

impl<W: Write> Writer<W> {
    /// Write `header` and return a writer for the records.
    pub fn new(mut out: W, header: &Header) -> std::io::Result<Self> {
        out.write_all(&header.to_bytes())?;
        Ok(Self { out, records: 0 })
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Write one already-encoded record (or any 32 bytes, e.g. to inject a fault).
    pub fn raw(&mut self, record: &[u8; RECORD_SIZE]) -> std::io::Result<()> {
        self.records += 1;
        self.out.write_all(record)
    }

    /// Write a 0x01 sample record.
    pub fn sample(&mut self, r: &SampleRecord) -> std::io::Result<()> {
        self.raw(&r.to_bytes())
    }

    /// Write a 0x02 sync-edge record.
    pub fn edge(&mut self, r: &EdgeRecord) -> std::io::Result<()> {
        self.raw(&r.to_bytes())
    }

    /// Write a 0x03 time-anchor record.
    pub fn anchor(&mut self, r: &AnchorRecord) -> std::io::Result<()> {
        self.raw(&r.to_bytes())
    }

    /// Write a 0x04 marker record (reserved in v1; decoders skip it).
    pub fn marker(&mut self, text: &str) -> std::io::Result<()> {
        self.raw(&marker_to_bytes(text))
    }

    /// Write the 0x0E end-of-session record.
    pub fn end(&mut self, r: &EndRecord) -> std::io::Result<()> {
        self.raw(&r.to_bytes())
    }

    /// Flush and return the inner writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

impl Writer<Vec<u8>> {
    /// A writer into memory.
    pub fn to_vec(header: &Header) -> Self {
        let mut out = Vec::with_capacity(1 << 16);
        out.extend_from_slice(&header.to_bytes());
        Self { out, records: 0 }
    }

    /// The bytes written so far.
    pub fn bytes(&self) -> &[u8] {
        &self.out
    }

    /// The finished bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.out
    }
}
