//! The command line's grammar (clap derive): every subcommand, its inputs, units and outputs.

use std::path::PathBuf;
use std::str::FromStr;

use clap::{ArgGroup, Args, Parser, Subcommand, ValueEnum};

/// kneel: knee flexion/extension angle from a thigh and a shank IMU (gyro + accelerometer, no
/// magnetometer), by the method of Cooper et al. 2009.
#[derive(Debug, Parser)]
#[command(
    name = "kneel",
    version,
    propagate_version = true,
    max_term_width = 100
)]
#[command(
    after_help = "Units: time in s, gyro in rad/s, accelerometer in m/s² unless --time-unit/--gyro-unit/--acc-unit \
say otherwise (CSV inputs); angles in degrees. Messages and progress go to stderr, data to files (or stdout with `-o -`).\n\
Exit codes: 0 success, 1 error, 2 usage error, 3 finished but with data loss (listed on stderr)."
)]
pub struct Cli {
    /// Options every subcommand accepts.
    #[command(flatten)]
    pub global: GlobalArgs,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by all subcommands.
#[derive(Debug, Clone, Args)]
pub struct GlobalArgs {
    /// No progress bars and no informational messages (warnings and errors still go to stderr).
    #[arg(short, long, global = true, help_heading = "Global options")]
    pub quiet: bool,
    /// Overwrite output files that already exist.
    #[arg(short, long, global = true, help_heading = "Global options")]
    pub force: bool,
    /// Parameter file (TOML, sections [ekf], [knee], [fusion], [calibrate]; `kneel config`
    /// prints the defaults). Missing keys take their defaults; unknown keys are an error.
    #[arg(
        long,
        global = true,
        help_heading = "Global options",
        value_name = "params.toml"
    )]
    pub config: Option<PathBuf>,
    /// Override one parameter after --config, e.g. `--set ekf.accel_std_m_s2=2.5` (repeatable).
    #[arg(
        long = "set",
        global = true,
        help_heading = "Global options",
        value_name = "SECTION.KEY=VALUE"
    )]
    pub set: Vec<String>,
}

/// The subcommands of DESIGN §4.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate the paper's protocol end to end and print a Table-2-style report.
    ///
    /// Simulates standing then 1–5 mph on a treadmill (one minute each), writes both units'
    /// IMUL logs (with clock drift and sync pulses), decodes and aligns them, runs both
    /// inclination filters, calibrates from the IMUs alone (standing window + walking),
    /// estimates the knee angle (paper estimator and gyro-aided fusion) and scores everything
    /// against the simulator's truth. Writes into --out: the logs, decoded IMU CSVs,
    /// inclination and knee CSVs, calib.json, report.json, table.csv, report.md and plots.
    /// The table goes to stdout.
    Demo(DemoArgs),
    /// Simulate a recording with ground truth.
    ///
    /// Writes into --out: thigh and shank IMU CSVs (t s, gyro rad/s, accelerometer m/s²) or
    /// IMUL logs (`--format imul`, with clock drift and sync pulses), truth.csv
    /// (t,knee_deg,speed_mph,up1_*,up2_*; for IMUL on the thigh unit's clock),
    /// calibration.json (the true calibration) and config.json (everything the simulator used).
    Simulate(SimulateArgs),
    /// Decode raw logs (IMUL, Axivity CWA, or IMU CSV) into aligned IMU CSVs.
    ///
    /// Several logs are put on the first log's clock by their sync pulses (two without a
    /// common pulse by the knee's motion, with --align-by-motion) and resampled onto one grid
    /// (--rate, default the first log's nominal rate); a single log keeps its own samples.
    /// Writes DIR/<label>.csv per unit (t s, gyro rad/s, accelerometer m/s², flags)
    /// and DIR/report.json (records, CRC failures, gaps, sync, clock maps). Exits 3 when data
    /// was lost or repaired, listing what.
    Decode(DecodeArgs),
    /// Inclination (roll, pitch, up vector) of one IMU by the extended Kalman filter.
    ///
    /// Input: an IMU CSV (t,gx,gy,gz,ax,ay,az; s, rad/s, m/s²) or a raw log; `-` reads stdin.
    /// Output: t,roll_deg,pitch_deg,seq,up_x,up_y,up_z,sigma_deg,flags (`-o -` for stdout).
    Incline(InclineArgs),
    /// Calibrate the knee from the IMUs alone: hinge axis from movement, M12_0 from standing.
    ///
    /// Inputs: thigh and shank IMU CSVs on one time base (or raw logs, decoded together), a
    /// still standing window (--static A:B, seconds of the streams' time, or --static auto to
    /// find it) and optionally the movement window (--functional C:D, default everything after
    /// the static window). Output: the calibration JSON (hinge_thigh, hinge_shank, m12_0,
    /// knee0_deg); --quality also writes the fit's quality report.
    Calibrate(CalibrateArgs),
    /// Knee flexion angle from a thigh and a shank IMU.
    ///
    /// Inputs: thigh and shank IMU CSVs on one time base or raw logs (decoded together), and
    /// either a calibration file (--calib) or a standing window to calibrate from (--static
    /// A:B, or --static auto to find it).
    /// Output: t,knee_deg,sigma_deg,observability,flags (degrees; `-o -` for stdout).
    #[command(group(ArgGroup::new("calibration").required(true).args(["calib", "static_s"])))]
    Angle(AngleArgs),
    /// Check that the units stayed where they were calibrated (a strap that slipped).
    ///
    /// Fits the hinge axes again in each window of movement (--set
    /// calibrate.mounting_window_s, default 30 s) and compares them with the calibration's: a
    /// unit turned on its segment moves the axis in its frame by the turn. Every still stretch
    /// whose pose passes as standing is compared with the calibration pose: a unit turned about
    /// the knee's axis shows there as knee angle. Prints a table per window; warnings (above
    /// calibrate.max_axis_change_deg and calibrate.max_standing_change_deg, 5°) go to stderr;
    /// -o writes the whole report as JSON. `kneel angle` runs the same check and warns.
    #[command(group(ArgGroup::new("calibration").required(true).args(["calib", "static_s"])))]
    Check(CheckArgs),
    /// Gait cycles: the instrumented leg's strides and the knee over each one.
    ///
    /// Finds each initial contact in the shank unit's gyro (--shank, with the calibration whose
    /// hinge axis tells the swing's direction) or takes them from a file (--contacts: a foot
    /// switch, a force plate), cuts the knee CSV into strides from contact to contact, and
    /// writes one row per stride: duration, cadence, the knee at contact, the peak and least
    /// flexion of stance, the peak of swing and its timing, the range of motion. Prints the
    /// mean ± SD of each; strides left out (a pause, a gap, a missed swing) are listed on
    /// stderr. --cycles writes each stride's knee at 0–100 % of the cycle. `--set
    /// gait.contact=impact` times each contact by the landing's impact in the shank's
    /// accelerometer instead, where one stands out (docs/knee.md, "Gait cycles").
    #[command(group(ArgGroup::new("events").required(true).args(["shank", "contacts"])))]
    Gait(GaitArgs),
    /// Score an estimate against a reference: RMS error overall and per group.
    ///
    /// The estimate is a knee CSV (knee_deg) or an inclination CSV (up_x,up_y,up_z, with
    /// --segment); the reference is a truth CSV (t,knee_deg,up1_*,up2_*, …, or one IMU's
    /// t,up_x,up_y,up_z), interpolated
    /// onto the estimate's times. Knee error = knee_est − (knee_ref − knee_ref at calibration);
    /// inclination error = angle between the up vectors. Prints the table to stdout; --json
    /// and --csv write it to files.
    Eval(EvalArgs),
    /// Plot a knee or inclination CSV (and the reference and the error beneath), or a mounting
    /// report, as PNG or SVG.
    ///
    /// A knee CSV (knee_deg) is drawn as the knee angle; an inclination CSV from `kneel
    /// incline` as its roll and pitch (broken where the Euler sequence switches), with the
    /// reference's in the same sequence and the angle between the up vectors as the error. The
    /// format follows the extension of -o (.png or .svg). Each --window adds one panel pair
    /// (angles above, error below) for that time range; without one the whole recording.
    Plot(PlotArgs),
    /// Print the parameters as TOML: the defaults, or the result of --config and --set.
    Config,
    /// Process every recording in a folder tree, in parallel.
    ///
    /// A recording is a folder holding a thigh and a shank log or IMU CSV: files whose names
    /// contain `thigh` and `shank` (.csv, .imul, .cwa), or the files named in a `kneel.toml`
    /// manifest there (thigh, shank, static = [A, B], functional, calib, method, truth; `static =
    /// [[A, B], [C, D]]` calibrates again at each standing window, as `kneel angle --static A:B
    /// --static C:D`). Writes one result folder per recording under --out (inclination,
    /// calibration, knee CSV, mounting check, decode and eval reports) and summary.csv. A
    /// recording that fails is reported and the rest go on; the exit code is then 1 (3 when
    /// some only lost data).
    Batch(BatchArgs),
    /// Measure this machine's throughput (samples/s) per stage on simulated data.
    ///
    /// Stages: the inclination filter per IMU, the knee estimators, the IMU-only calibration,
    /// the mounting check, decoding IMUL logs, and the whole pipeline (decode, two filters, calibration, fused knee angle). Prints a
    /// table; --json prints JSON instead.
    Bench(BenchArgs),
}

/// A time range `A:B` in seconds of a stream's own time axis; an empty end is open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeRange {
    /// Start, s.
    pub start_s: f64,
    /// End, s (infinite when open).
    pub end_s: f64,
}

impl TimeRange {
    /// Whether `t_s` lies in the range (both ends included).
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s <= self.end_s
    }
}

impl std::fmt::Display for TimeRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Millisecond resolution is plenty for messages.
        let r = |x: f64| (x * 1000.0).round() / 1000.0;
        let a = if self.start_s.is_infinite() {
            String::new()
        } else {
            r(self.start_s).to_string()
        };
        let b = if self.end_s.is_infinite() {
            String::new()
        } else {
            r(self.end_s).to_string()
        };
        write!(f, "{a}:{b}")
    }
}

impl FromStr for TimeRange {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (a, b) = s
            .split_once(':')
            .ok_or_else(|| format!("expected a time range A:B in seconds, found `{s}`"))?;
        let parse = |x: &str, open: f64| -> Result<f64, String> {
            let x = x.trim();
            if x.is_empty() {
                return Ok(open);
            }
            x.parse::<f64>()
                .map_err(|_| format!("expected a number of seconds, found `{x}` in `{s}`"))
        };
        let start_s = parse(a, f64::NEG_INFINITY)?;
        let end_s = parse(b, f64::INFINITY)?;
        if start_s.is_nan() || end_s.is_nan() || end_s <= start_s {
            return Err(format!("expected A < B in the time range, found `{s}`"));
        }
        Ok(TimeRange { start_s, end_s })
    }
}

/// `kneel simulate --slip UNIT:AT:DEG[:AXIS]`: a unit turning on its segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipArg {
    /// Which unit: false thigh, true shank.
    pub shank: bool,
    /// The simulator's slip.
    pub slip: kneel_sim::Slip,
}

impl FromStr for SlipArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(':').map(str::trim).collect();
        let usage = || format!("expected UNIT:AT:DEG[:AXIS] (thigh or shank, s, degrees, x|y|z of the segment), found `{s}`");
        if !(3..=4).contains(&parts.len()) {
            return Err(usage());
        }
        let shank = match parts[0].to_ascii_lowercase().as_str() {
            "thigh" => false,
            "shank" => true,
            _ => return Err(format!("expected the unit `thigh` or `shank`, found `{}` in `{s}`", parts[0])),
        };
        let num = |x: &str, what: &str| x.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("expected {what}, found `{x}` in `{s}`"));
        let at_s = num(parts[1], "a time in seconds")?;
        let angle_deg = num(parts[2], "an angle in degrees")?;
        let axis = match parts.get(3).map(|a| a.to_ascii_lowercase()) {
            None => [0.0, 0.0, 1.0],
            Some(a) if a == "x" => [1.0, 0.0, 0.0],
            Some(a) if a == "y" => [0.0, 1.0, 0.0],
            Some(a) if a == "z" => [0.0, 0.0, 1.0],
            Some(a) => return Err(format!("expected the axis x, y or z (of the segment: forward, the knee's axis, along it), found `{a}` in `{s}`")),
        };
        Ok(SlipArg { shank, slip: kneel_sim::Slip { at_s, angle_deg, axis, ..Default::default() } })
    }
}

/// The still standing window: a time range, or `auto` to find it in the recording
/// (`kneel_knee::find_standing`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StaticWindow {
    /// `A:B`, s.
    Range(TimeRange),
    /// `auto`.
    Auto,
}

impl StaticWindow {
    /// The same window as the knee crate takes it.
    pub fn to_knee(self) -> kneel_knee::StaticWindow {
        match self {
            StaticWindow::Range(r) => kneel_knee::StaticWindow::Range([r.start_s, r.end_s]),
            StaticWindow::Auto => kneel_knee::StaticWindow::Auto,
        }
    }
}

impl std::fmt::Display for StaticWindow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StaticWindow::Range(r) => r.fmt(f),
            StaticWindow::Auto => f.write_str("auto"),
        }
    }
}

impl FromStr for StaticWindow {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Ok(StaticWindow::Auto);
        }
        s.parse::<TimeRange>()
            .map(StaticWindow::Range)
            .map_err(|e| format!("{e} (or `auto` to find the standing window)"))
    }
}

/// Gyro column unit of CSV inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GyroUnitArg {
    /// rad/s.
    Rad,
    /// °/s.
    Dps,
}

/// Accelerometer column unit of CSV inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AccUnitArg {
    /// m/s².
    Ms2,
    /// Standard gravities.
    G,
}

/// Time column unit of CSV inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TimeUnitArg {
    /// Seconds.
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds.
    Ns,
}

/// How raw inputs are read.
#[derive(Debug, Clone, Args)]
pub struct InputArgs {
    /// Unit of the gyro columns of CSV inputs.
    #[arg(long, value_enum, default_value_t = GyroUnitArg::Rad)]
    pub gyro_unit: GyroUnitArg,
    /// Unit of the accelerometer columns of CSV inputs.
    #[arg(long, value_enum, default_value_t = AccUnitArg::Ms2)]
    pub acc_unit: AccUnitArg,
    /// Unit of the time column `t` of CSV inputs (exported logs often count milliseconds,
    /// phones nanoseconds).
    #[arg(long, value_enum, default_value_t = TimeUnitArg::S)]
    pub time_unit: TimeUnitArg,
    /// Column map of CSV inputs whose header names differ from t,gx,gy,gz,ax,ay,az,flags:
    /// KEY=NAME pairs, comma-separated, e.g. `t=SampleTimeFine,gx=Gyr_X,gy=Gyr_Y,gz=Gyr_Z,
    /// ax=Acc_X,ay=Acc_Y,az=Acc_Z` (columns not named keep their names).
    #[arg(long, value_name = "KEY=NAME,…", value_parser = kneel_sdlog::CsvColumns::parse)]
    pub columns: Option<kneel_sdlog::CsvColumns>,
    /// Raw logs: stop at the first bad record instead of recovering (and counting) the rest.
    #[arg(long)]
    pub strict: bool,
    /// Raw logs: resample onto this rate, Hz (default: the first log's nominal rate when
    /// several logs are aligned; a single log keeps its own samples).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Raw logs without a matching sync pulse: align by the units' start times (with a
    /// warning) instead of failing.
    #[arg(long)]
    pub align_by_start_time: bool,
    /// Two units that saw no common sync pulse (two Axivity logs, or CSVs each on its own
    /// clock): align the second (the shank) to the first (the thigh) by the knee's own motion,
    /// with the clocks' drift. Sync pulses align to a fraction of a millisecond, the motion to a
    /// few (on five simulated minutes the knee angle's RMS error grows from 0.1–0.4° to 0.2–0.8°). The
    /// recording needs the knee to move with some start, stop or turn in it (steady strides
    /// alone repeat). Units whose sync pulses match keep the pulses' alignment.
    #[arg(long)]
    pub align_by_motion: bool,
    /// With --align-by-motion: the largest lag looked for either way, s (how far apart the
    /// units' start times, or their first samples when the start times are unknown, may be).
    #[arg(long, value_name = "S", default_value_t = 5.0, requires = "align_by_motion")]
    pub max_lag: f64,
}

/// The knee estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Gyro-aided fusion of the hinge angle with the knee rate the gyros measure.
    Fused,
    /// The paper's estimator: the hinge angle from the two inclinations alone.
    Paper,
}

impl Method {
    /// The knee crate's estimator with the configuration's settings; `smooth`: the fusion's
    /// RTS smoother (the paper estimator has nothing to smooth).
    pub fn estimator(self, cfg: &crate::config::Config, smooth: bool) -> kneel_knee::Estimator {
        match self {
            Method::Fused => kneel_knee::Estimator::Fused { params: cfg.fusion, smooth },
            Method::Paper => kneel_knee::Estimator::Paper(cfg.knee),
        }
    }

    /// `fused` or `paper`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Fused => "fused",
            Method::Paper => "paper",
        }
    }
}

/// `kneel demo`.
#[derive(Debug, Clone, Args)]
pub struct DemoArgs {
    /// Output folder (default: a new folder kneel-demo-<unix time> in the current directory).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Seed of the simulation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Duration of each speed, s.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub segment_s: f64,
}

/// Simulated protocols.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Protocol {
    /// The paper's: standing, then each --speeds for --segment-s on a treadmill.
    Treadmill,
    /// Like treadmill, over ground with a 90° turn every 20 s.
    Turns,
}

/// Output formats of `simulate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SimFormat {
    /// IMU CSVs thigh.csv and shank.csv (true sample times).
    Csv,
    /// IMUL logs thigh.imul and shank.imul (unit clocks with drift, sync pulses).
    Imul,
}

/// `kneel simulate`.
#[derive(Debug, Clone, Args)]
pub struct SimulateArgs {
    /// Output folder (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The movement protocol.
    #[arg(long, value_enum, default_value_t = Protocol::Treadmill)]
    pub protocol: Protocol,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// IMU CSVs or IMUL logs.
    #[arg(long, value_enum, default_value_t = SimFormat::Csv)]
    pub format: SimFormat,
    /// IMUL logs without sync pulses, as two loggers that never saw a common pulse write them
    /// (their clocks still drift, and the shank's starts 4.2 s before the thigh's): to be
    /// aligned with `--align-by-motion`.
    #[arg(long)]
    pub no_sync: bool,
    /// Treadmill speeds after standing, mph (comma separated; running from about 4.5 mph; 0
    /// stands still for the segment, e.g. `2,0,3`).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5", value_name = "MPH")]
    pub speeds: Vec<f64>,
    /// Duration of each speed, s.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub segment_s: f64,
    /// Still standing period at the start, s.
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub standing_s: f64,
    /// Output sample rate, Hz.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    pub rate: f64,
    /// Mount both sensors in random orientations (default: x along the segment).
    #[arg(long)]
    pub random_mountings: bool,
    /// Perfect sensors: no noise, bias, scale error, saturation or vibration, and samples that
    /// are the exact values at their time stamps (the EKF's `angle_integration = "midpoint"`
    /// rule is the exact one for them).
    #[arg(long)]
    pub ideal: bool,
    /// A unit turning on its segment (a strap that slips): UNIT:AT:DEG[:AXIS], e.g.
    /// `shank:100:10` turns the shank unit by 10° about the segment's long axis at 100 s (over
    /// 0.5 s); AXIS x (forward), y (the knee's axis) or z (along the segment, the default).
    /// Repeat for the other unit. The truth's calibration is the one before.
    #[arg(long, value_name = "UNIT:AT:DEG[:AXIS]")]
    pub slip: Vec<SlipArg>,
    /// A full simulator configuration (JSON or TOML, as in the config.json it writes) instead
    /// of the protocol options above; keys left out take their defaults.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["protocol", "seed", "speeds", "segment_s", "standing_s", "rate", "random_mountings", "ideal", "slip"])]
    pub sim_config: Option<PathBuf>,
}

/// `kneel decode`.
#[derive(Debug, Clone, Args)]
pub struct DecodeArgs {
    /// The logs (IMUL, CWA or IMU CSV); the first one is the reference clock.
    #[arg(required = true, value_name = "LOG")]
    pub logs: Vec<PathBuf>,
    /// Output folder (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Input options.
    #[command(flatten)]
    pub input: InputArgs,
}

/// `kneel incline`.
#[derive(Debug, Clone, Args)]
pub struct InclineArgs {
    /// The IMU CSV or raw log (`-` for stdin).
    #[arg(value_name = "IMU")]
    pub input: PathBuf,
    /// The inclination CSV to write (`-` for stdout).
    #[arg(short, long, value_name = "OUT.csv")]
    pub output: PathBuf,
    /// Offline: the smoother (forward and time-reversed filters combined, then the zero-phase
    /// gyro stage) instead of the causal filter; more accurate, not usable in real time.
    #[arg(long)]
    pub smooth: bool,
    /// Input options.
    #[command(flatten)]
    pub input_opts: InputArgs,
}

/// `kneel calibrate`.
#[derive(Debug, Clone, Args)]
pub struct CalibrateArgs {
    /// Thigh IMU CSV or raw log.
    #[arg(long, value_name = "T")]
    pub thigh: PathBuf,
    /// Shank IMU CSV or raw log.
    #[arg(long, value_name = "S")]
    pub shank: PathBuf,
    /// Still standing window A:B, s (knee angle 0 by definition), or `auto`: the first
    /// stretch of at least 2 s in which both units are still and whose pose passes as standing.
    #[arg(long = "static", value_name = "A:B|auto")]
    pub static_s: StaticWindow,
    /// Movement window C:D, s, for the hinge axis (default: after the static window).
    #[arg(long, value_name = "C:D")]
    pub functional: Option<TimeRange>,
    /// The calibration JSON to write (`-` for stdout).
    #[arg(short, long, value_name = "calib.json")]
    pub output: PathBuf,
    /// Also write the calibration's quality report here (JSON: the fit's figures, the
    /// windows used, the standing checks).
    #[arg(long, value_name = "quality.json")]
    pub quality: Option<PathBuf>,
    /// Input options.
    #[command(flatten)]
    pub input: InputArgs,
}

/// `kneel angle`.
#[derive(Debug, Clone, Args)]
pub struct AngleArgs {
    /// Thigh IMU CSV or raw log.
    #[arg(long, value_name = "T")]
    pub thigh: PathBuf,
    /// Shank IMU CSV or raw log.
    #[arg(long, value_name = "S")]
    pub shank: PathBuf,
    /// Calibration file (as written by `kneel calibrate` or `kneel simulate`).
    #[arg(long, value_name = "calib.json")]
    pub calib: Option<PathBuf>,
    /// Calibrate from this still standing window A:B, s, instead of a file; `auto` finds it
    /// (as `kneel calibrate --static auto`). Repeat it to calibrate again part-way through
    /// (after a unit was strapped on again, or moved: `kneel check`): each window's calibration
    /// serves from its start to the next window's.
    #[arg(long = "static", value_name = "A:B|auto", conflicts_with = "calib")]
    pub static_s: Vec<StaticWindow>,
    /// Movement window C:D, s, for the hinge axis with --static (default: after it, up to the
    /// next --static); one per --static when given with several.
    #[arg(long, value_name = "C:D", requires = "static_s")]
    pub functional: Vec<TimeRange>,
    /// With --static: also write the calibration found here.
    #[arg(long, value_name = "calib.json", requires = "static_s")]
    pub save_calib: Option<PathBuf>,
    /// With --static: also write the calibration's quality report here (as `kneel calibrate
    /// --quality`).
    #[arg(long, value_name = "quality.json", requires = "static_s")]
    pub quality: Option<PathBuf>,
    /// The knee estimator.
    #[arg(long, value_enum, default_value_t = Method::Fused)]
    pub method: Method,
    /// The knee CSV to write (`-` for stdout).
    #[arg(short, long, value_name = "knee.csv")]
    pub output: PathBuf,
    /// Offline smoothing, the default for whole files: the smoother for the inclinations
    /// (forward and time-reversed filters combined, then the zero-phase gyro stage) and the RTS
    /// smoother of the knee fusion.
    #[arg(long, overrides_with = "causal")]
    pub smooth: bool,
    /// Causal filters only, each sample from the samples before it (what a real-time device
    /// would compute); less accurate than the default smoothing.
    #[arg(long, overrides_with = "smooth")]
    pub causal: bool,
    /// Input options.
    #[command(flatten)]
    pub input: InputArgs,
}

/// `kneel check`.
#[derive(Debug, Clone, Args)]
pub struct CheckArgs {
    /// Thigh IMU CSV or raw log.
    #[arg(long, value_name = "T")]
    pub thigh: PathBuf,
    /// Shank IMU CSV or raw log.
    #[arg(long, value_name = "S")]
    pub shank: PathBuf,
    /// The calibration to check (as written by `kneel calibrate`).
    #[arg(long, value_name = "calib.json")]
    pub calib: Option<PathBuf>,
    /// Calibrate from this still standing window A:B, s, first (or `auto`), and check that.
    /// Repeat it to check the parts of a recording calibrated again part-way through, as
    /// `kneel angle --static A:B --static C:D` calibrates them.
    #[arg(long = "static", value_name = "A:B|auto", conflicts_with = "calib")]
    pub static_s: Vec<StaticWindow>,
    /// Movement window C:D, s, for the hinge axis with --static (default: after it, up to the
    /// next --static); one per --static when given with several.
    #[arg(long, value_name = "C:D", requires = "static_s")]
    pub functional: Vec<TimeRange>,
    /// Also write the report here (JSON: every window, every standing pose, the warnings);
    /// with several --static windows, one file per part: check.json, check_2.json, …
    #[arg(short, long, value_name = "check.json")]
    pub output: Option<PathBuf>,
    /// Input options.
    #[command(flatten)]
    pub input: InputArgs,
}

impl AngleArgs {
    /// Whether to smooth: yes unless `--causal` is the last of the two flags given.
    pub fn smoothing(&self) -> bool {
        !self.causal
    }
}

/// Which IMU an inclination estimate belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SegmentArg {
    /// IMU 1 (truth columns up1_*).
    Thigh,
    /// IMU 2 (truth columns up2_*).
    Shank,
}

/// `kneel gait`.
#[derive(Debug, Clone, Args)]
pub struct GaitArgs {
    /// The knee CSV (t, knee_deg and, as `kneel angle` writes it, flags: samples held over an
    /// invalid input leave their stride out).
    #[arg(long, value_name = "knee.csv")]
    pub knee: PathBuf,
    /// The shank IMU CSV the knee was computed from, on the knee CSV's time base (as `kneel
    /// decode` writes it; a raw log alone is on its unit's own clock and is refused): its gyro
    /// gives the initial contacts. Needs --calib.
    #[arg(long, value_name = "S", requires = "calib")]
    pub shank: Option<PathBuf>,
    /// The knee's calibration (as `kneel calibrate` or `kneel angle --save-calib` writes it):
    /// its hinge axis in the shank frame gives the shank's forward rate.
    #[arg(long, value_name = "calib.json")]
    pub calib: Option<PathBuf>,
    /// Initial contacts of the instrumented leg measured otherwise (a foot switch, a force
    /// plate): a CSV with a column t, s, on the knee CSV's time base, one row per contact.
    /// Instead of --shank.
    #[arg(long, value_name = "contacts.csv", conflicts_with_all = ["shank", "calib"])]
    pub contacts: Option<PathBuf>,
    /// Only the strides wholly inside this time range A:B, s. Repeat it for a summary per
    /// window (the speeds of a treadmill protocol, the trials of a session), then over all.
    #[arg(long, value_name = "A:B")]
    pub window: Vec<TimeRange>,
    /// The strides CSV to write (`-` for stdout): stride, start_s, end_s, duration_s,
    /// cadence_spm, knee_contact_deg, stance_peak_deg, stance_peak_pct, stance_min_deg,
    /// stance_min_pct, swing_peak_deg, swing_peak_pct, rom_deg, swing_rate_rad_s.
    #[arg(short, long, value_name = "strides.csv")]
    pub output: PathBuf,
    /// Also write each stride's knee at 0–100 % of its cycle (gait.cycle_points points, 101 by
    /// default: columns p0 … p100), a row per stride.
    #[arg(long, value_name = "cycles.csv")]
    pub cycles: Option<PathBuf>,
    /// Also write a JSON report: the mean ± SD of every parameter and the mean cycle, every
    /// stride, the strides left out and why, the events.
    #[arg(long, value_name = "gait.json")]
    pub json: Option<PathBuf>,
    /// Input options (for --shank).
    #[command(flatten)]
    pub input_opts: InputArgs,
}

/// `kneel eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// The estimate: a knee CSV, or an inclination CSV with --segment.
    #[arg(long, value_name = "knee.csv")]
    pub estimate: PathBuf,
    /// The reference: a truth CSV with t and knee_deg (and up1_*/up2_* for inclinations).
    #[arg(long, value_name = "truth.csv")]
    pub reference: PathBuf,
    /// Also score per value of this reference column (e.g. speed_mph).
    #[arg(long, value_name = "COLUMN")]
    pub by: Option<String>,
    /// For an inclination estimate against a two-IMU truth: which IMU it is (a reference with
    /// plain up_x,up_y,up_z needs none).
    #[arg(long, value_enum)]
    pub segment: Option<SegmentArg>,
    /// Score only the samples in this time range A:B, s.
    #[arg(long, value_name = "A:B")]
    pub window: Option<TimeRange>,
    /// The calibration window A:B, s: the reference's mean knee angle there is the knee_ref
    /// at calibration (default 0, as for the simulator's truth).
    #[arg(long, value_name = "A:B")]
    pub zero: Option<TimeRange>,
    /// Write the table as JSON (`-` for stdout instead of the text table).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write the table as CSV (`-` for stdout instead of the text table).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

/// `kneel plot`.
#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// The knee CSV (t, knee_deg) or inclination CSV (t, roll_deg, pitch_deg, seq, up_x,
    /// up_y, up_z) to plot, a cycles CSV (`kneel gait --cycles`: every stride over its cycle
    /// and their mean ± SD), or a mounting report (`kneel check -o`, a batch's mounting.json:
    /// each window's hinge-axis change against the warning limit).
    #[arg(value_name = "knee.csv")]
    pub input: PathBuf,
    /// A reference to draw beside it, with the error beneath: a truth CSV (t, knee_deg, and
    /// up1_*/up2_* for inclinations) or one IMU's t,up_x,up_y,up_z, as for `kneel eval`; for
    /// a cycles CSV, another one (its mean ± SD is drawn).
    #[arg(long, value_name = "truth.csv")]
    pub reference: Option<PathBuf>,
    /// For an inclination against a two-IMU truth: which IMU it is (as for `kneel eval`).
    #[arg(long, value_enum)]
    pub segment: Option<SegmentArg>,
    /// For a knee plot: the reference is drawn less its mean over this window A:B, s (as
    /// `kneel eval --zero`; default as it is).
    #[arg(long, value_name = "A:B")]
    pub zero: Option<TimeRange>,
    /// Time range A:B, s, of one panel (repeatable: one panel per range).
    #[arg(long, value_name = "A:B")]
    pub window: Vec<TimeRange>,
    /// Title above the plot.
    #[arg(long)]
    pub title: Option<String>,
    /// Image size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1600x900", value_name = "WxH")]
    pub size: String,
    /// The image to write: .png or .svg.
    #[arg(short, long, value_name = "knee.png")]
    pub output: PathBuf,
}

/// `kneel batch`.
#[derive(Debug, Clone, Args)]
pub struct BatchArgs {
    /// The folder tree to search for recordings.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Output folder: one result folder per recording (same relative path) and summary.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Still standing window A:B, s, or `auto` (found per recording), for recordings whose
    /// manifest names none.
    #[arg(long = "static", value_name = "A:B|auto")]
    pub static_s: Option<StaticWindow>,
    /// Movement window C:D, s, for the hinge axis (default: after the static window).
    #[arg(long, value_name = "C:D")]
    pub functional: Option<TimeRange>,
    /// The knee estimator (a manifest may choose another).
    #[arg(long, value_enum, default_value_t = Method::Fused)]
    pub method: Method,
    /// Offline smoothing (the default): the inclination smoother (two filters and the gyro
    /// stage) and the RTS smoother of the knee fusion.
    #[arg(long, overrides_with = "causal")]
    pub smooth: bool,
    /// Causal filters only (what a real-time device would compute).
    #[arg(long, overrides_with = "smooth")]
    pub causal: bool,
    /// Worker threads (default: one per core).
    #[arg(long, short = 'j', value_name = "N")]
    pub jobs: Option<usize>,
    /// Input options.
    #[command(flatten)]
    pub input: InputArgs,
}

/// `kneel bench`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Length of the simulated walking, s (the recording starts with 10 s of standing).
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub seconds: f64,
    /// Sample rate of the simulated recording, Hz.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    pub rate: f64,
    /// Least time spent measuring each stage, s.
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    pub min_time_s: f64,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn command_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("kneel").chain(args.iter().copied()))
    }

    #[test]
    fn time_ranges_parse_and_reject_nonsense() {
        let r: TimeRange = "1.5:9".parse().unwrap();
        assert_eq!((r.start_s, r.end_s), (1.5, 9.0));
        let open: TimeRange = "10:".parse().unwrap();
        assert!(open.end_s.is_infinite() && open.contains(1e9) && !open.contains(9.9));
        assert!("9:1".parse::<TimeRange>().unwrap_err().contains("A < B"));
        assert!("5".parse::<TimeRange>().unwrap_err().contains("A:B"));
        assert!("a:b".parse::<TimeRange>().unwrap_err().contains("`a`"));
    }

    #[test]
    fn angle_needs_exactly_one_calibration_source() {
        let base = [
            "angle", "--thigh", "t.csv", "--shank", "s.csv", "-o", "k.csv",
        ];
        let e = parse(&base).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::MissingRequiredArgument);
        let mut both = base.to_vec();
        both.extend(["--calib", "c.json", "--static", "0:5"]);
        assert_eq!(
            parse(&both).unwrap_err().kind(),
            clap::error::ErrorKind::ArgumentConflict
        );
        let mut ok = base.to_vec();
        ok.extend(["--static", "1:9", "--method", "paper", "--gyro-unit", "dps"]);
        let cli = parse(&ok).unwrap();
        let Command::Angle(a) = cli.command else {
            panic!("not angle")
        };
        assert_eq!(
            a.static_s,
            vec![StaticWindow::Range(TimeRange {
                start_s: 1.0,
                end_s: 9.0
            })]
        );
        assert_eq!(a.method, Method::Paper);
        assert_eq!(a.input.gyro_unit, GyroUnitArg::Dps);
        let mut auto = base.to_vec();
        auto.extend(["--static", "Auto"]);
        let Command::Angle(a) = parse(&auto).unwrap().command else {
            panic!("not angle")
        };
        assert_eq!(a.static_s, vec![StaticWindow::Auto]);
        let mut two = base.to_vec();
        two.extend(["--static", "1:9", "--static", "40:50", "--functional", "10:39", "--functional", "51:"]);
        let Command::Angle(a) = parse(&two).unwrap().command else {
            panic!("not angle")
        };
        assert_eq!((a.static_s.len(), a.functional.len()), (2, 2));
    }

    #[test]
    fn globals_work_after_the_subcommand_and_bad_values_are_usage_errors() {
        let cli = parse(&[
            "incline",
            "x.csv",
            "-o",
            "-",
            "--quiet",
            "--force",
            "--set",
            "ekf.gravity_m_s2=9.81",
        ])
        .unwrap();
        assert!(cli.global.quiet && cli.global.force);
        assert_eq!(cli.global.set, vec!["ekf.gravity_m_s2=9.81".to_string()]);
        let e = parse(&[
            "calibrate",
            "--thigh",
            "t",
            "--shank",
            "s",
            "--static",
            "oops",
            "-o",
            "c.json",
        ])
        .unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::ValueValidation);
        assert_eq!(e.exit_code(), 2);
        let cli = parse(&[
            "simulate", "--out", "d", "--speeds", "2,4.5", "--format", "imul",
        ])
        .unwrap();
        let Command::Simulate(s) = cli.command else {
            panic!("not simulate")
        };
        assert_eq!(s.speeds, vec![2.0, 4.5]);
        assert_eq!(s.format, SimFormat::Imul);
        assert!(parse(&["decode", "--out", "d"]).is_err());
    }

    #[test]
    fn the_speeds_default_is_shown_as_the_option_takes_it() {
        let Command::Simulate(s) = parse(&["simulate", "--out", "d"]).unwrap().command else {
            panic!("not simulate")
        };
        assert_eq!(s.speeds, vec![1.0, 2.0, 3.0, 4.0, 5.0]);
        let help = Cli::command()
            .find_subcommand_mut("simulate")
            .unwrap()
            .render_long_help()
            .to_string();
        assert!(help.contains("[default: 1,2,3,4,5]"), "{help}");
    }
}
