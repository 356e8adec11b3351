//! The in-memory IMU stream and the IMU CSV format (DESIGN §4).
//!
//! CSV header: `t,gx,gy,gz,ax,ay,az`; `t` in seconds, gyro in rad/s, accelerometer in m/s²
//! (other units by [`CsvUnits`]). Extra columns are ignored. Empty gyro cells (all three: an
//! accelerometer-only device) read as NaN; an empty, NaN or infinite accelerometer or time
//! value, and a NaN or infinite gyro value, is an error unless the row is flagged as a gap
//! (`flags` column, see [`SampleFlags`]; time must be finite even then). An empty line
//! between samples is an error (empty lines at the end are accepted); so is an empty file or
//! one that is not text, or one with no sample after the header. Comment lines (`#`, `//`)
//! and a spreadsheet's `sep=X` line before the header are skipped.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Per-sample flags carried with a stream (bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SampleFlags(pub u8);

impl SampleFlags {
    /// The gyro was at or beyond its range on at least one axis.
    pub const GYRO_SATURATED: u8 = 1 << 0;
    /// The accelerometer was at or beyond its range on at least one axis.
    pub const ACCEL_SATURATED: u8 = 1 << 1;
    /// No data: a gap longer than two samples in the source; the values are NaN.
    pub const GAP: u8 = 1 << 2;
    /// The values were interpolated across a short gap (≤ 2 samples).
    pub const INTERPOLATED: u8 = 1 << 3;

    /// Whether every bit of `mask` is set.
    pub fn contains(self, mask: u8) -> bool {
        self.0 & mask == mask
    }
}

/// One IMU's samples: time, gyro and accelerometer, in SI units.
///
/// All vectors have the same length. `t_s` is strictly increasing. Gyro values are NaN for an
/// accelerometer-only device; samples flagged [`SampleFlags::GAP`] hold NaN.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ImuStream {
    /// Unit label, e.g. `R_THIGH` (from the log header, else the file stem).
    pub label: String,
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// Angular rate in the sensor frame, rad/s.
    pub gyro_rad_s: Vec<[f64; 3]>,
    /// Specific force in the sensor frame, m/s².
    pub accel_m_s2: Vec<[f64; 3]>,
    /// Per-sample flags.
    pub flags: Vec<SampleFlags>,
}

impl ImuStream {
    /// An empty stream with a label.
    pub fn new(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            ..Self::default()
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether the stream has no samples.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Append one sample.
    pub fn push(
        &mut self,
        t_s: f64,
        gyro_rad_s: [f64; 3],
        accel_m_s2: [f64; 3],
        flags: SampleFlags,
    ) {
        self.t_s.push(t_s);
        self.gyro_rad_s.push(gyro_rad_s);
        self.accel_m_s2.push(accel_m_s2);
        self.flags.push(flags);
    }

    /// Check that the arrays have equal lengths and that time is finite and strictly increasing.
    pub fn validate(&self) -> Result<()> {
        let n = self.t_s.len();
        if self.gyro_rad_s.len() != n || self.accel_m_s2.len() != n || self.flags.len() != n {
            return Err(Error::InvalidStream {
                what: self.label.clone(),
                message: format!(
                    "array lengths differ: t {n}, gyro {}, accel {}, flags {}",
                    self.gyro_rad_s.len(),
                    self.accel_m_s2.len(),
                    self.flags.len()
                ),
            });
        }
        for (i, w) in self.t_s.windows(2).enumerate() {
            if !(w[1] > w[0]) {
                return Err(Error::InvalidStream {
                    what: self.label.clone(),
                    message: format!(
                        "time is not strictly increasing at sample {}: t = {} s after {} s",
                        i + 1,
                        w[1],
                        w[0]
                    ),
                });
            }
        }
        if let Some(i) = self.t_s.iter().position(|t| !t.is_finite()) {
            return Err(Error::InvalidStream {
                what: self.label.clone(),
                message: format!("time is not finite at sample {i}"),
            });
        }
        Ok(())
    }

    /// Median sample period, s (None with fewer than two samples).
    pub fn median_dt_s(&self) -> Option<f64> {
        if self.t_s.len() < 2 {
            return None;
        }
        let mut d: Vec<f64> = self.t_s.windows(2).map(|w| w[1] - w[0]).collect();
        let mid = d.len() / 2;
        d.select_nth_unstable_by(mid, f64::total_cmp);
        Some(d[mid])
    }

    /// Whether the stream has gyro data (not an accelerometer-only device).
    pub fn has_gyro(&self) -> bool {
        self.gyro_rad_s
            .iter()
            .any(|g| g.iter().all(|v| v.is_finite()))
    }

    /// The samples whose time lies in `[start_s, end_s]`, as a new stream.
    pub fn slice_time(&self, start_s: f64, end_s: f64) -> ImuStream {
        let a = self.t_s.partition_point(|&t| t < start_s);
        let b = self.t_s.partition_point(|&t| t <= end_s);
        ImuStream {
            label: self.label.clone(),
            t_s: self.t_s[a..b].to_vec(),
            gyro_rad_s: self.gyro_rad_s[a..b].to_vec(),
            accel_m_s2: self.accel_m_s2[a..b].to_vec(),
            flags: self.flags[a..b].to_vec(),
        }
    }
}

/// Unit of the gyro columns of an IMU CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GyroUnit {
    /// rad/s (the default).
    #[default]
    Rad,
    /// °/s.
    Dps,
}

impl GyroUnit {
    /// Factor from this unit to rad/s.
    pub fn to_rad_s(self) -> f64 {
        match self {
            GyroUnit::Rad => 1.0,
            GyroUnit::Dps => std::f64::consts::PI / 180.0,
        }
    }
}

/// Unit of the accelerometer columns of an IMU CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelUnit {
    /// m/s² (the default).
    #[default]
    Ms2,
    /// Standard gravities (9.80665 m/s²).
    G,
}

impl AccelUnit {
    /// Factor from this unit to m/s².
    pub fn to_m_s2(self) -> f64 {
        match self {
            AccelUnit::Ms2 => 1.0,
            AccelUnit::G => 9.80665,
        }
    }
}

/// Unit of the time column of an IMU CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeUnit {
    /// Seconds (the default).
    #[default]
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds (phones' sensor timestamps).
    Ns,
}

impl TimeUnit {
    /// Every unit, coarsest first.
    pub const ALL: [TimeUnit; 4] = [TimeUnit::S, TimeUnit::Ms, TimeUnit::Us, TimeUnit::Ns];

    /// How many of this unit make a second; a time in this unit divided by it is in seconds
    /// (a division, so that a time in seconds is kept bit for bit and 1500 ms is exactly 1.5 s).
    pub fn per_second(self) -> f64 {
        match self {
            TimeUnit::S => 1.0,
            TimeUnit::Ms => 1e3,
            TimeUnit::Us => 1e6,
            TimeUnit::Ns => 1e9,
        }
    }

    /// The unit's name in words: `seconds`, `milliseconds`, `microseconds`, `nanoseconds`.
    pub fn name(self) -> &'static str {
        match self {
            TimeUnit::S => "seconds",
            TimeUnit::Ms => "milliseconds",
            TimeUnit::Us => "microseconds",
            TimeUnit::Ns => "nanoseconds",
        }
    }

    /// The unit's symbol: `s`, `ms`, `us` or `ns` (as the CLI option and the Python argument
    /// spell it).
    pub fn symbol(self) -> &'static str {
        match self {
            TimeUnit::S => "s",
            TimeUnit::Ms => "ms",
            TimeUnit::Us => "us",
            TimeUnit::Ns => "ns",
        }
    }
}

/// Units of an IMU CSV's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CsvUnits {
    /// Gyro unit.
    pub gyro: GyroUnit,
    /// Accelerometer unit.
    pub accel: AccelUnit,
    /// Time unit (absent in files written before it existed: seconds).
    #[serde(default)]
    pub time: TimeUnit,
}

/// The header names an IMU CSV's columns go by: DESIGN §4's `t,gx,gy,gz,ax,ay,az,flags`, or a
/// device's or program's own export names (`gx=Gyr_X` and so on), so that such a file is read
/// as it is. The units are [`CsvUnits`]' business.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "std::collections::BTreeMap<String, String>", into = "std::collections::BTreeMap<String, String>")]
pub struct CsvColumns {
    /// The header name of `t, gx, gy, gz, ax, ay, az, flags`, in that order.
    names: [String; 8],
}

impl Default for CsvColumns {
    fn default() -> Self {
        Self {
            names: CsvColumns::KEYS.map(String::from),
        }
    }
}

impl CsvColumns {
    /// The columns' own names, in order: `t, gx, gy, gz, ax, ay, az, flags`.
    pub const KEYS: [&'static str; 8] = ["t", "gx", "gy", "gz", "ax", "ay", "az", "flags"];

    /// The standard names with some replaced: `(key, header name)` pairs, e.g.
    /// `[("gx", "Gyr_X")]`. An unknown key, a key given twice, an empty name, or one name for
    /// two columns is an error that says which.
    pub fn with<'a>(pairs: impl IntoIterator<Item = (&'a str, &'a str)>) -> std::result::Result<CsvColumns, String> {
        let mut c = CsvColumns::default();
        let mut given = [false; 8];
        for (key, name) in pairs {
            let key = key.trim();
            let name = name.trim();
            let Some(k) = Self::KEYS.iter().position(|&x| x == key) else {
                return Err(format!(
                    "unknown column `{key}`: the columns are {}",
                    Self::KEYS.join(", ")
                ));
            };
            if given[k] {
                return Err(format!("column `{key}` is given twice"));
            }
            if name.is_empty() {
                return Err(format!("column `{key}`: the header name is empty"));
            }
            given[k] = true;
            c.names[k] = name.to_string();
        }
        for i in 0..8 {
            for j in i + 1..8 {
                if c.names[i] == c.names[j] {
                    return Err(format!(
                        "columns `{}` and `{}` would both be read from `{}`",
                        Self::KEYS[i],
                        Self::KEYS[j],
                        c.names[i]
                    ));
                }
            }
        }
        Ok(c)
    }

    /// Parse `KEY=NAME[,KEY=NAME…]`, e.g. `t=SampleTimeFine,gx=Gyr_X,gy=Gyr_Y,gz=Gyr_Z`; the
    /// columns not named keep their standard names.
    pub fn parse(spec: &str) -> std::result::Result<CsvColumns, String> {
        let mut pairs = Vec::new();
        for item in spec.split(',').filter(|i| !i.trim().is_empty()) {
            let Some((k, v)) = item.split_once('=') else {
                return Err(format!("expected KEY=NAME, found `{}`", item.trim()));
            };
            pairs.push((k, v));
        }
        if pairs.is_empty() {
            return Err(format!("expected KEY=NAME[,KEY=NAME…], found `{spec}`"));
        }
        Self::with(pairs)
    }

    /// The header name of column `key` (one of [`CsvColumns::KEYS`]; an unknown key is
    /// its own name).
    pub fn name<'a>(&'a self, key: &'a str) -> &'a str {
        Self::KEYS
            .iter()
            .position(|&x| x == key)
            .map_or(key, |k| self.names[k].as_str())
    }

    /// Whether these are the standard names.
    pub fn is_standard(&self) -> bool {
        *self == CsvColumns::default()
    }

    /// The header line these names ask for (without `flags`), e.g. `t,gx,gy,gz,ax,ay,az`.
    pub fn header(&self) -> String {
        self.names[..7].join(",")
    }

    /// A column's name in messages: `Gyr_X` (gx) when renamed, else `gx`.
    fn label(&self, k: usize) -> String {
        if self.names[k] == Self::KEYS[k] {
            format!("`{}`", self.names[k])
        } else {
            format!("`{}` ({})", self.names[k], Self::KEYS[k])
        }
    }
}

impl TryFrom<std::collections::BTreeMap<String, String>> for CsvColumns {
    type Error = String;
    fn try_from(m: std::collections::BTreeMap<String, String>) -> std::result::Result<Self, String> {
        CsvColumns::with(m.iter().map(|(k, v)| (k.as_str(), v.as_str())))
    }
}

impl From<CsvColumns> for std::collections::BTreeMap<String, String> {
    fn from(c: CsvColumns) -> Self {
        CsvColumns::KEYS
            .iter()
            .zip(c.names)
            .filter(|(k, n)| **k != n.as_str())
            .map(|(k, n)| ((*k).to_string(), n))
            .collect()
    }
}

/// Bytes looked at to tell a CSV from binary data.
const SNIFF_BYTES: usize = 8192;

/// A reader that passes bytes through and notes the first empty line after the header line
/// that more data follows (1-based line number); empty lines at the end are not noted.
struct LineWatch<R> {
    inner: R,
    /// 1-based number of the line being read.
    line: u64,
    /// No byte but `\r` on the current line yet.
    line_empty: bool,
    /// The header line (the first non-empty line) is complete.
    header_done: bool,
    /// The first empty line after the header not yet followed by data.
    pending: Option<u64>,
    /// The first empty line after the header that data follows.
    blank_in_data: Option<u64>,
}

impl<R> LineWatch<R> {
    fn new(inner: R) -> Self {
        Self {
            inner,
            line: 1,
            line_empty: true,
            header_done: false,
            pending: None,
            blank_in_data: None,
        }
    }

    fn watch(&mut self, bytes: &[u8]) {
        if self.blank_in_data.is_some() {
            return;
        }
        for &b in bytes {
            match b {
                b'\n' => {
                    if !self.line_empty {
                        self.header_done = true;
                    } else if self.header_done && self.pending.is_none() {
                        self.pending = Some(self.line);
                    }
                    self.line += 1;
                    self.line_empty = true;
                }
                b'\r' => {}
                _ => {
                    if self.line_empty {
                        self.line_empty = false;
                        if let Some(p) = self.pending {
                            self.blank_in_data = Some(p);
                            return;
                        }
                    }
                }
            }
        }
    }
}

impl<R: Read> Read for LineWatch<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.watch(&buf[..n]);
        Ok(n)
    }
}

/// The first bytes, as hex.
fn hex(head: &[u8]) -> String {
    let mut s: Vec<String> = head.iter().take(8).map(|b| format!("{b:02x}")).collect();
    if head.len() > 8 {
        s.push("…".into());
    }
    s.join(" ")
}

/// The first bytes, printable ASCII kept, anything else as `.`.
fn ascii(head: &[u8]) -> String {
    head.iter()
        .take(8)
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '.'
            }
        })
        .collect()
}

/// Why bytes that are neither IMUL nor CWA are not an IMU CSV either (None when they may be
/// one): a damaged IMUL magic, a known binary format, or bytes that are not text.
pub(crate) fn not_text_reason(head: &[u8]) -> Option<String> {
    let magic = crate::imul::MAGIC;
    let what = "not an IMUL, CWA or CSV file";
    if head.len() < magic.len() && !head.is_empty() && magic.starts_with(head) {
        return Some(format!(
            "{what}: only {} bytes, the start of the IMUL magic `IMUL`: a truncated IMUL log?",
            head.len()
        ));
    }
    if head.len() >= magic.len() {
        let same = head.iter().zip(&magic).filter(|(a, b)| a == b).count();
        if same == magic.len() - 1 {
            return Some(format!(
                "{what}: it starts with `{}` ({}), not the IMUL magic `IMUL` (49 4d 55 4c): a damaged IMUL log?",
                ascii(&head[..4]),
                hex(&head[..4])
            ));
        }
    }
    let known: [(&[u8], &str); 5] = [
        (&[0x1f, 0x8b], "a gzip file: decompress it first"),
        (b"PK\x03\x04", "a zip archive: extract it first"),
        (b"BZh", "a bzip2 file: decompress it first"),
        (
            &[0xfd, b'7', b'z', b'X', b'Z'],
            "an xz file: decompress it first",
        ),
        (
            &[0x28, 0xb5, 0x2f, 0xfd],
            "a zstd file: decompress it first",
        ),
    ];
    if let Some((_, name)) = known.iter().find(|(m, _)| head.starts_with(m)) {
        return Some(format!(
            "{what}: it starts with bytes {}, {name}",
            hex(head)
        ));
    }
    let text_ok = match std::str::from_utf8(head) {
        Ok(_) => true,
        // A character cut at the end of the sniffed bytes is not an error.
        Err(e) => e.error_len().is_none(),
    };
    let control = head
        .iter()
        .position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\n' | b'\r' | 0x0c));
    if !text_ok || control.is_some() {
        return Some(format!(
            "{what}: it starts with bytes {} (`{}`), binary data (expected the IMUL magic `IMUL`, a CWA `MD` header, or a CSV header line t,gx,gy,gz,ax,ay,az)",
            hex(head),
            ascii(head)
        ));
    }
    None
}

/// The lines before an IMU CSV's header that are not data: comment lines (`#` or `//`, as
/// some exporters write their settings there) and a spreadsheet's `sep=X` line, which names
/// the field separator.
struct Preamble {
    /// Bytes of those lines, newlines included.
    bytes: usize,
    /// How many lines.
    lines: u64,
    /// The separator a `sep=` line names.
    delimiter: Option<u8>,
}

impl Preamble {
    fn of(head: &[u8]) -> Preamble {
        let mut p = Preamble { bytes: 0, lines: 0, delimiter: None };
        while let Some(nl) = head[p.bytes..].iter().position(|&b| b == b'\n') {
            let line = &head[p.bytes..p.bytes + nl];
            let line = line.strip_prefix(b"\xef\xbb\xbf".as_slice()).unwrap_or(line);
            let text = line.strip_suffix(b"\r".as_slice()).unwrap_or(line);
            let unquoted = text.strip_prefix(b"\"".as_slice()).and_then(|t| t.strip_suffix(b"\"".as_slice())).unwrap_or(text);
            let trimmed = unquoted.trim_ascii();
            let sep = (trimmed.len() == 5 && trimmed[..4].eq_ignore_ascii_case(b"sep=")).then(|| trimmed[4]).or_else(|| {
                // `sep=` followed by a tab, which trimming removed.
                (unquoted.len() == 5 && unquoted[..4].eq_ignore_ascii_case(b"sep=")).then(|| unquoted[4])
            });
            if let Some(d) = sep.filter(|_| p.delimiter.is_none()) {
                p.delimiter = Some(d);
            } else if !(trimmed.starts_with(b"#") || trimmed.starts_with(b"//")) {
                break;
            }
            p.bytes += nl + 1;
            p.lines += 1;
        }
        p
    }
}

/// The field separator of an IMU CSV, from its header line (the first line that is not
/// empty): a comma, else a tab or a semicolon when the header has one and no comma (the
/// separators spreadsheets write in locales whose decimal separator is the comma).
fn sniff_delimiter(head: &[u8]) -> u8 {
    let header = head
        .split(|&b| b == b'\n')
        .find(|l| l.iter().any(|b| !b.is_ascii_whitespace()))
        .unwrap_or(&[]);
    if header.contains(&b',') {
        b','
    } else if header.contains(&b'\t') {
        b'\t'
    } else if header.contains(&b';') {
        b';'
    } else {
        b','
    }
}

impl ImuStream {
    /// Read an IMU CSV file (comma-separated; a header separated by tabs or semicolons and no
    /// comma makes the whole file so). The label is the file stem.
    pub fn read_csv(path: &Path, units: CsvUnits) -> Result<ImuStream> {
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let label = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::read_csv_from(std::io::BufReader::new(file), path, &label, units)
    }

    /// Read an IMU CSV from any reader; `path` is only used in error messages.
    pub fn read_csv_from<R: Read>(
        reader: R,
        path: &Path,
        label: &str,
        units: CsvUnits,
    ) -> Result<ImuStream> {
        Self::read_csv_with(reader, path, label, units, &CsvColumns::default())
    }

    /// Read an IMU CSV whose columns go by the names `columns` gives; `path` is only used in
    /// error messages, which name the columns as the file does.
    pub fn read_csv_with<R: Read>(
        reader: R,
        path: &Path,
        label: &str,
        units: CsvUnits,
        columns: &CsvColumns,
    ) -> Result<ImuStream> {
        let input = |message: String| Error::Input {
            file: path.display().to_string(),
            message,
        };
        // Look at the first bytes before the CSV parser does: an empty file or binary data
        // deserves a better message than "missing column" or "invalid utf-8".
        let mut reader = std::io::BufReader::with_capacity(SNIFF_BYTES, reader);
        let head = std::io::BufRead::fill_buf(&mut reader).map_err(|source| Error::Io {
            path: PathBuf::from(path),
            source,
        })?;
        if head.is_empty() {
            return Err(input(
                "the file is empty (0 bytes): expected an IMUL or CWA log or an IMU CSV with the header t,gx,gy,gz,ax,ay,az".into(),
            ));
        }
        if let Some(why) = not_text_reason(head) {
            return Err(input(why));
        }
        // Lines before the header that are comments or a spreadsheet's `sep=` line: the CSV
        // parser starts after them, so its line numbers are offset by their count.
        let preamble = Preamble::of(head);
        let delimiter = preamble.delimiter.unwrap_or_else(|| sniff_delimiter(&head[preamble.bytes..]));
        std::io::BufRead::consume(&mut reader, preamble.bytes);
        let preamble_lines = preamble.lines;
        let err = |line: u64, message: String| Error::Csv {
            path: PathBuf::from(path),
            line: line + preamble_lines,
            message,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .delimiter(delimiter)
            // Fields are trimmed where they are read: the csv crate's own trimming copies each
            // record into a new allocation.
            .trim(csv::Trim::Headers)
            .from_reader(LineWatch::new(reader));
        let headers = rdr.headers().map_err(|e| err(1, e.to_string()))?.clone();
        if headers.iter().all(str::is_empty) {
            return Err(err(
                1,
                format!(
                    "no header line: the file holds only empty lines (expected {})",
                    columns.header()
                ),
            ));
        }
        let mut idx = [0usize; 7];
        for (k, at) in idx.iter_mut().enumerate() {
            let name = columns.name(CsvColumns::KEYS[k]);
            *at = headers.iter().position(|h| h == name).ok_or_else(|| {
                err(1, format!(
                    "missing column {}: expected a header with {}, found `{}` (a file that names its columns otherwise is read with a column map: `--columns {key}=NAME,…` on the command line, `columns={{\"{key}\": NAME, …}}` in Python)",
                    columns.label(k),
                    columns.header(),
                    headers.iter().collect::<Vec<_>>().join(","),
                    key = CsvColumns::KEYS[k]
                ))
            })?;
        }
        // A column named twice would be read from its first copy only: say so instead.
        for name in CsvColumns::KEYS.iter().map(|k| columns.name(k)) {
            let at: Vec<usize> = headers
                .iter()
                .enumerate()
                .filter(|(_, h)| *h == name)
                .map(|(i, _)| i + 1)
                .collect();
            if at.len() > 1 {
                return Err(err(
                    1,
                    format!(
                        "column `{name}` appears {} times (columns {}): each column must be named once",
                        at.len(),
                        at.iter()
                            .map(|i| i.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
        }
        let flags_idx = headers.iter().position(|h| h == columns.name("flags"));
        let g = units.gyro.to_rad_s();
        let a = units.accel.to_m_s2();
        let per_s = units.time.per_second();
        let mut s = ImuStream::new(label);
        let mut record = csv::StringRecord::new();
        // The csv crate skips empty lines; between samples one means something was lost, so
        // the reader watches the raw lines (it runs ahead of the parser, so a blank line is
        // reported once the parser has reached it, after any error before it).
        let blank = |rdr: &csv::Reader<LineWatch<_>>, line: u64| {
            rdr.get_ref()
                .blank_in_data
                .filter(|&b| line >= b)
                .map(|b| {
                    err(
                        b,
                        "empty line between samples: remove it (empty lines are accepted only at the end of the file)".into(),
                    )
                })
        };
        loop {
            let more = rdr.read_record(&mut record).map_err(|e| {
                let line = e.position().map(|p| p.line()).unwrap_or(0);
                err(line, describe_csv_error(&e))
            })?;
            if !more {
                // Empty lines at the very end are accepted.
                if let Some(e) = blank(&rdr, u64::MAX) {
                    return Err(e);
                }
                break;
            }
            let line = record.position().map(|p| p.line()).unwrap_or(0);
            if let Some(e) = blank(&rdr, line) {
                return Err(e);
            }
            // Cell `i` of the record, without surrounding whitespace ("" past its end).
            let cell = |i: usize| record.get(i).map(str::trim).unwrap_or("");
            let field = |k: usize| -> Result<f64> {
                let text = cell(idx[k]);
                if text.is_empty() {
                    return Ok(f64::NAN);
                }
                text.parse::<f64>().map_err(|_| {
                    // `0,01` in a file separated by `;` or tabs: a spreadsheet's decimal comma.
                    let hint = if delimiter != b',' && text.contains(',') {
                        " (a decimal comma? numbers take a decimal point: 0.01)"
                    } else {
                        ""
                    };
                    err(
                        line,
                        format!("column {}: expected a number, found `{text}`{hint}", columns.label(k)),
                    )
                })
            };
            let flags = match flags_idx.map(cell) {
                None | Some("") => SampleFlags::default(),
                Some(text) => SampleFlags(text.parse::<u8>().map_err(|_| {
                    err(
                        line,
                        format!("column {}: expected an integer 0-255, found `{text}`", columns.label(7)),
                    )
                })?),
            };
            let t = field(0)? / per_s;
            if !t.is_finite() {
                return Err(err(
                    line,
                    format!(
                        "column {}: expected a finite time in {}, found `{}`",
                        columns.label(0),
                        units.time.name(),
                        cell(idx[0])
                    ),
                ));
            }
            if let Some(&prev) = s.t_s.last() {
                if !(t > prev) {
                    return Err(err(
                        line,
                        format!("time is not increasing: t = {t} s after {prev} s"),
                    ));
                }
            }
            let gyro = [field(1)? * g, field(2)? * g, field(3)? * g];
            let accel = [field(4)? * a, field(5)? * a, field(6)? * a];
            if !flags.contains(SampleFlags::GAP) {
                if let Some(k) = accel.iter().position(|v| !v.is_finite()) {
                    return Err(err(
                        line,
                        format!(
                            "column {}: expected a finite accelerometer value, found `{}`",
                            columns.label(4 + k),
                            cell(idx[4 + k])
                        ),
                    ));
                }
                // Gyro cells are finite numbers, or all three empty (an accelerometer-only
                // device); a written NaN or infinity is an error, as in the accelerometer.
                let text = |k: usize| cell(idx[k]);
                if let Some(k) = (1..4).find(|&k| !text(k).is_empty() && !gyro[k - 1].is_finite()) {
                    return Err(err(
                        line,
                        format!(
                            "column {}: expected a finite gyro value (or all three gyro cells empty), found `{}`",
                            columns.label(k),
                            text(k)
                        ),
                    ));
                }
                let n_empty = (1..4).filter(|&k| text(k).is_empty()).count();
                if n_empty > 0 && n_empty < 3 {
                    let empty: Vec<String> = (1..4).filter(|&k| text(k).is_empty()).map(|k| columns.label(k)).collect();
                    let k = (1..4).find(|&k| !text(k).is_empty()).unwrap_or(1);
                    return Err(err(
                        line,
                        format!(
                            "gyro column(s) {} empty but {} is `{}`: the three gyro cells are all numbers, or all empty for an accelerometer-only device",
                            empty.join(", "),
                            columns.label(k),
                            text(k)
                        ),
                    ));
                }
            }
            s.push(t, gyro, accel, flags);
        }
        if s.is_empty() {
            return Err(err(1, "no samples after the header".into()));
        }
        Ok(s)
    }

    /// Write the stream as an IMU CSV (SI units, with a `flags` column) to any writer.
    pub fn write_csv_to<W: Write>(&self, writer: W) -> std::io::Result<()> {
        let mut w = writer;
        // Rows are formatted into a block of our own and handed on 64 KiB at a time; the
        // numbers are `{}`'s text (shortest round-trip digits) through `shortest`, which is
        // several times faster than the formatter.
        let mut block = Vec::with_capacity((1 << 16) + 256);
        block.extend_from_slice(b"t,gx,gy,gz,ax,ay,az,flags\n");
        for i in 0..self.len() {
            let gy = self.gyro_rad_s[i];
            let ac = self.accel_m_s2[i];
            let t = self.t_s[i];
            if t.is_finite() {
                crate::shortest::push_shortest(&mut block, t);
            } else {
                write!(block, "{t}")?;
            }
            for v in gy.iter().chain(ac.iter()) {
                block.push(b',');
                if v.is_finite() {
                    crate::shortest::push_shortest(&mut block, *v);
                }
            }
            writeln!(block, ",{}", self.flags.get(i).map(|f| f.0).unwrap_or(0))?;
            if block.len() >= 1 << 16 {
                w.write_all(&block)?;
                block.clear();
            }
        }
        w.write_all(&block)?;
        w.flush()
    }
}

/// What a CSV reader's error means for the person who wrote the file, without the reader's
/// internal record numbering (the caller names the file and the line).
pub fn describe_csv_error(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!(
            "the row has {len} cell{} where the header has {expected_len} (a truncated file, \
             or a row with a missing or extra comma)",
            if *len == 1 { "" } else { "s" }
        ),
        csv::ErrorKind::Utf8 { err, .. } => format!(
            "cell {} is not UTF-8 text (a binary file, or one in another encoding)",
            err.field() + 1
        ),
        _ => e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_keeps_values() {
        let mut s = ImuStream::new("x");
        s.push(
            0.0,
            [0.1, -0.2, 0.3],
            [0.0, 0.0, 9.8],
            SampleFlags::default(),
        );
        s.push(
            0.01,
            [f64::NAN; 3],
            [1.0, 2.0, 3.0],
            SampleFlags(SampleFlags::ACCEL_SATURATED),
        );
        let mut buf = Vec::new();
        s.write_csv_to(&mut buf).unwrap();
        let r = ImuStream::read_csv_from(&buf[..], Path::new("mem.csv"), "x", CsvUnits::default())
            .unwrap();
        assert_eq!(r.t_s, s.t_s);
        assert_eq!(r.accel_m_s2, s.accel_m_s2);
        assert_eq!(r.gyro_rad_s[0], s.gyro_rad_s[0]);
        assert!(r.gyro_rad_s[1].iter().all(|v| v.is_nan()));
        assert_eq!(r.flags, s.flags);
    }

    #[test]
    fn csv_text_is_the_display_text_of_each_value() {
        let mut s = ImuStream::new("x");
        for k in 0..=255u8 {
            let t = f64::from(k) * 0.01;
            let g = if k % 7 == 3 { [f64::NAN; 3] } else { [t.sin() * 3.0, -1e-7 * t, 1e17 + t] };
            s.push(t, g, [9.80665 * t.cos(), f64::from(k), -0.0], SampleFlags(k));
        }
        let mut text = Vec::new();
        s.write_csv_to(&mut text).unwrap();
        let mut expected = String::from("t,gx,gy,gz,ax,ay,az,flags\n");
        for i in 0..s.len() {
            let cell = |v: f64| if v.is_finite() { format!("{v}") } else { String::new() };
            let (g, a) = (s.gyro_rad_s[i], s.accel_m_s2[i]);
            expected += &format!(
                "{},{},{},{},{},{},{},{}\n",
                s.t_s[i], cell(g[0]), cell(g[1]), cell(g[2]), a[0], a[1], a[2], s.flags[i].0
            );
        }
        assert_eq!(String::from_utf8(text).unwrap(), expected);
    }

    #[test]
    fn csv_cells_and_header_names_may_have_surrounding_whitespace() {
        let plain = "t,gx,gy,gz,ax,ay,az,flags\n0,0.1,-0.2,0.3,0,0,9.8,0\n0.01,,,,1,2,3,16\n";
        let spaced = " t , gx,gy\t,gz,ax,ay,az , flags\n 0 ,\t0.1, -0.2 ,0.3,0,0, 9.8,0 \n0.01, , ,\t, 1,2,3 , 16\n";
        let read = |text: &str| ImuStream::read_csv_from(text.as_bytes(), Path::new("w.csv"), "w", CsvUnits::default()).unwrap();
        let (a, b) = (read(plain), read(spaced));
        assert_eq!(a.t_s, b.t_s);
        assert_eq!(a.accel_m_s2, b.accel_m_s2);
        assert_eq!(a.gyro_rad_s[0], b.gyro_rad_s[0]);
        assert!(b.gyro_rad_s[1].iter().all(|v| v.is_nan()), "blank gyro cells are an accelerometer-only sample");
        assert_eq!(a.flags, b.flags);
        // A cell of blanks between numbers is empty, and named as such.
        let e = csv_error("t,gx,gy,gz,ax,ay,az\n0,0.1, ,0.3,0,0,9.8\n", "w.csv");
        assert!(e.contains("line 2") && e.contains("`gy`") && e.contains("empty"), "{e}");
    }

    #[test]
    fn csv_broken_rows_say_what_is_wrong_with_them() {
        let head = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n";
        let e = csv_error(&format!("{head}0.01,0,0.1\n"), "cut.csv");
        assert!(
            e.contains("cut.csv") && e.contains("line 3") && e.contains("3 cells where the header has 7"),
            "{e}"
        );
        assert!(!e.contains("record 2"), "no reader-internal numbering: {e}");
        // Bytes that are not text past the first block (which is checked on its own before
        // parsing): the cell is named.
        let mut bytes = head.as_bytes().to_vec();
        let rows = SNIFF_BYTES / 10;
        for i in 1..=rows {
            bytes.extend_from_slice(format!("{:.2},0,0,0,0,0,9.8\n", i as f64 * 0.01).as_bytes());
        }
        bytes.extend_from_slice(b"9999,0,0,");
        bytes.extend_from_slice(&[0xff, 0xfe]);
        bytes.extend_from_slice(b",0,0,9.8\n");
        assert!(bytes.len() > SNIFF_BYTES + 1000);
        let e = ImuStream::read_csv_from(&bytes[..], Path::new("bin.csv"), "x", CsvUnits::default())
            .unwrap_err()
            .to_string();
        let line = format!("line {}", rows + 3);
        assert!(e.contains("bin.csv") && e.contains(&line) && e.contains("cell 4 is not UTF-8"), "{e}");
    }

    #[test]
    fn csv_units_convert() {
        let text = "t,gx,gy,gz,ax,ay,az\n0,180,0,0,0,0,1\n";
        let units = CsvUnits {
            gyro: GyroUnit::Dps,
            accel: AccelUnit::G,
            time: TimeUnit::S,
        };
        let r = ImuStream::read_csv_from(text.as_bytes(), Path::new("u.csv"), "u", units).unwrap();
        assert!((r.gyro_rad_s[0][0] - std::f64::consts::PI).abs() < 1e-12);
        assert!((r.accel_m_s2[0][2] - 9.80665).abs() < 1e-12);
    }

    #[test]
    fn tab_and_semicolon_separated_files_are_read_and_decimal_commas_explained() {
        let comma = "t,gx,gy,gz,ax,ay,az,flags\n0,0.1,0,0,0,0,9.8,0\n0.01,0.2,0,0,0,0,9.8,0\n";
        let want = ImuStream::read_csv_from(comma.as_bytes(), Path::new("c.csv"), "c", CsvUnits::default()).unwrap();
        for sep in ["\t", ";"] {
            let text = comma.replace(',', sep);
            let got = ImuStream::read_csv_from(text.as_bytes(), Path::new("s.csv"), "c", CsvUnits::default()).unwrap();
            assert_eq!(format!("{got:?}"), format!("{want:?}"), "{sep:?}");
            // A spreadsheet's decimal comma is named as such.
            let text = text.replace("0.01", "0,01");
            let e = ImuStream::read_csv_from(text.as_bytes(), Path::new("s.csv"), "c", CsvUnits::default()).unwrap_err().to_string();
            assert!(e.contains("s.csv") && e.contains("line 3") && e.contains("`0,01`") && e.contains("decimal comma"), "{e}");
        }
        // A comma in the header decides: semicolons inside a comma-separated file are data.
        let e = csv_error("t,gx,gy,gz,ax,ay,az\n0;1,0,0,0,0,0,9.8\n", "m.csv");
        assert!(e.contains("`0;1`") && !e.contains("decimal comma"), "{e}");
    }

    #[test]
    fn csv_times_convert_from_their_unit() {
        let text = "t,gx,gy,gz,ax,ay,az\n1500,0,0,0,0,0,9.8\n1510,0,0,0,0,0,9.8\n";
        for (unit, t0, t1) in [(TimeUnit::Ms, 1.5, 1.51), (TimeUnit::Us, 1.5e-3, 1.51e-3), (TimeUnit::Ns, 1.5e-6, 1.51e-6), (TimeUnit::S, 1500.0, 1510.0)] {
            let units = CsvUnits { time: unit, ..CsvUnits::default() };
            let r = ImuStream::read_csv_from(text.as_bytes(), Path::new("t.csv"), "t", units).unwrap();
            // Divided, not multiplied: 1510 ms is the double nearest 1.51 s.
            assert_eq!(r.t_s, vec![t0, t1], "{unit:?}");
        }
        let units = CsvUnits { time: TimeUnit::Ms, ..CsvUnits::default() };
        let e = ImuStream::read_csv_from("t,gx,gy,gz,ax,ay,az\ninf,0,0,0,0,0,9.8\n".as_bytes(), Path::new("t.csv"), "t", units)
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.csv") && e.contains("finite time in milliseconds"), "{e}");
        // A file's units written before the time unit existed read as seconds.
        let old: CsvUnits = serde_json::from_str(r#"{"gyro": "dps", "accel": "g"}"#).unwrap();
        assert_eq!(old.time, TimeUnit::S);
    }

    /// The message of reading `text` as the IMU CSV `file`, which must fail.
    fn csv_error(text: &str, file: &str) -> String {
        ImuStream::read_csv_from(text.as_bytes(), Path::new(file), "x", CsvUnits::default())
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn csv_errors_name_the_line() {
        let bad_number = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,zero,0,0,0,9.8\n";
        let msg = csv_error(bad_number, "b.csv");
        assert!(
            msg.contains("b.csv")
                && msg.contains("line 3")
                && msg.contains("gy")
                && msg.contains("zero"),
            "{msg}"
        );

        let missing = "t,gx,gy,ax,ay,az\n0,0,0,0,0,9.8\n";
        let msg = csv_error(missing, "m.csv");
        assert!(msg.contains("line 1") && msg.contains("gz"), "{msg}");

        let backwards = "t,gx,gy,gz,ax,ay,az\n0.02,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n";
        let msg = csv_error(backwards, "t.csv");
        assert!(
            msg.contains("line 3") && msg.contains("not increasing"),
            "{msg}"
        );

        let nan_acc = "t,gx,gy,gz,ax,ay,az\n0,0,0,0,NaN,0,9.8\n";
        let msg = csv_error(nan_acc, "n.csv");
        assert!(msg.contains("line 2") && msg.contains("ax"), "{msg}");
    }

    #[test]
    fn slice_and_median_dt() {
        let mut s = ImuStream::new("s");
        for k in 0..100 {
            s.push(
                k as f64 * 0.01,
                [0.0; 3],
                [0.0, 0.0, 9.8],
                SampleFlags::default(),
            );
        }
        assert!((s.median_dt_s().unwrap() - 0.01).abs() < 1e-12);
        let w = s.slice_time(0.1, 0.2);
        assert_eq!(w.len(), 11);
        s.validate().unwrap();
    }

    #[test]
    fn column_maps_parse_and_refuse_what_cannot_be_meant() {
        let c = CsvColumns::parse(" t=SampleTimeFine, gx=Gyr_X ,gy=Gyr_Y,gz=Gyr_Z,").unwrap();
        assert_eq!(c.header(), "SampleTimeFine,Gyr_X,Gyr_Y,Gyr_Z,ax,ay,az");
        assert_eq!(c.name("flags"), "flags");
        let renamed: std::collections::BTreeMap<String, String> = c.clone().into();
        let pairs: Vec<(&str, &str)> = renamed.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        assert_eq!(pairs, [("gx", "Gyr_X"), ("gy", "Gyr_Y"), ("gz", "Gyr_Z"), ("t", "SampleTimeFine")]);
        assert!(!c.is_standard());
        // Naming a column by its own name changes nothing.
        assert!(CsvColumns::parse("gx=gx").unwrap().is_standard());
        for (spec, words) in [
            ("gq=Gyr_X", &["unknown column `gq`", "t, gx, gy, gz, ax, ay, az, flags"][..]),
            ("gx=A,gx=B", &["`gx` is given twice"]),
            ("gx=", &["`gx`", "empty"]),
            ("gx=A,gy=A", &["`gx` and `gy`", "`A`"]),
            ("gx=gy", &["`gx` and `gy`", "`gy`"]),
            ("gx:Gyr_X", &["expected KEY=NAME", "gx:Gyr_X"]),
            (" , ", &["expected KEY=NAME"]),
        ] {
            let e = CsvColumns::parse(spec).unwrap_err();
            for w in words {
                assert!(e.contains(w), "{spec}: `{w}` not in {e}");
            }
        }
        // serde: as the map of renamed columns, checked when read.
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<CsvColumns>(&json).unwrap(), c);
        assert!(serde_json::from_str::<CsvColumns>(r#"{"gq":"x"}"#).unwrap_err().to_string().contains("gq"));
    }

    #[test]
    fn a_csv_with_its_own_column_names_reads_as_the_standard_one() {
        let standard = "t,gx,gy,gz,ax,ay,az,flags\n0,0.1,-0.2,0.3,0,0,9.8,0\n0.01,0.2,0,0,1,2,3,16\n";
        // Other names, other order, extra columns.
        let own = "PacketCounter,Acc_X,Acc_Y,Acc_Z,Gyr_X,Gyr_Y,Gyr_Z,Status,Time\n\
                   1,0,0,9.8,0.1,-0.2,0.3,0,0\n2,1,2,3,0.2,0,0,16,0.01\n";
        let map = CsvColumns::parse("t=Time,gx=Gyr_X,gy=Gyr_Y,gz=Gyr_Z,ax=Acc_X,ay=Acc_Y,az=Acc_Z,flags=Status").unwrap();
        let a = ImuStream::read_csv_from(standard.as_bytes(), Path::new("a.csv"), "a", CsvUnits::default()).unwrap();
        let b = ImuStream::read_csv_with(own.as_bytes(), Path::new("a.csv"), "a", CsvUnits::default(), &map).unwrap();
        assert_eq!(a, b);
        // Errors name the column as the file does, with its key.
        let err = |text: &str| {
            ImuStream::read_csv_with(text.as_bytes(), Path::new("x.csv"), "x", CsvUnits::default(), &map)
                .unwrap_err()
                .to_string()
        };
        let e = err("Time,Gyr_X,Gyr_Y,Acc_X,Acc_Y,Acc_Z\n0,0,0,0,0,9.8\n");
        assert!(e.contains("line 1") && e.contains("missing column `Gyr_Z` (gz)") && e.contains("Time,Gyr_X,Gyr_Y,Gyr_Z,Acc_X,Acc_Y,Acc_Z"), "{e}");
        let e = err("Time,Gyr_X,Gyr_Y,Gyr_Z,Acc_X,Acc_Y,Acc_Z\n0,0,0,0,x,0,9.8\n");
        assert!(e.contains("line 2") && e.contains("column `Acc_X` (ax): expected a number, found `x`"), "{e}");
        let e = err("Time,Gyr_X,Gyr_Y,Gyr_Z,Acc_X,Acc_Y,Acc_Z,Status\n0,0,0,0,0,0,9.8,300\n");
        assert!(e.contains("column `Status` (flags)"), "{e}");
        let e = err("Time,Gyr_X,Gyr_Y,Gyr_Z,Acc_X,Acc_Y,Acc_Z,Gyr_X\n0,0,0,0,0,0,9.8,0\n");
        assert!(e.contains("column `Gyr_X` appears 2 times"), "{e}");
        // The standard header without the map names the map in its hint.
        let e = csv_error(own, "own.csv");
        assert!(e.contains("missing column `t`") && e.contains("column map"), "{e}");
    }

    #[test]
    fn comment_lines_and_a_sep_line_before_the_header_are_skipped_and_lines_still_count() {
        let plain = "t,gx,gy,gz,ax,ay,az\n0,0.1,0,0,0,0,9.8\n0.01,0.2,0,0,0,0,9.8\n";
        let want = ImuStream::read_csv_from(plain.as_bytes(), Path::new("p.csv"), "p", CsvUnits::default()).unwrap();
        let read = |text: &str| ImuStream::read_csv_from(text.as_bytes(), Path::new("p.csv"), "p", CsvUnits::default());
        for text in [
            "sep=;\nt;gx;gy;gz;ax;ay;az\n0;0.1;0;0;0;0;9.8\n0.01;0.2;0;0;0;0;9.8\n".to_string(),
            "\"sep=,\"\r\n".to_string() + &plain.replace('\n', "\r\n"),
            "sep=\t\nt\tgx\tgy\tgz\tax\tay\taz\n0\t0.1\t0\t0\t0\t0\t9.8\n0.01\t0.2\t0\t0\t0\t0\t9.8\n".to_string(),
            "\u{feff}// exported by a program\n// Update rate: 100 Hz\n#\n".to_string() + plain,
        ] {
            assert_eq!(read(&text).unwrap(), want, "{text:?}");
        }
        // Errors name the file's own line numbers.
        let e = read("// a\n// b\nt,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,x,0,0,0,9.8\n").unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("`gy`"), "{e}");
        let e = read("sep=,\nt,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n\n0.02,0,0,0,0,0,9.8\n").unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("empty line"), "{e}");
        let e = read("# only a comment\nt,gx,gy\n0,0,0\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("missing column `gz`"), "{e}");
        // A comment after the header is not skipped: it is a row.
        let e = read("t,gx,gy,gz,ax,ay,az\n# note\n0,0,0,0,0,0,9.8\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
