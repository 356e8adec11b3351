//! Clock alignment against the logger model's ground truth: two units with +30 ppm and
//! −25 ppm clocks over 10 minutes, sync trains at start and end.

#![allow(clippy::unwrap_used)] // tests fail loudly on purpose

use kneel_sdlog::imul::logger::{self, ClockModel, Fault, LoggedUnit, LoggerConfig, SyncTrain};
use kneel_sdlog::imul::{self, Header, Mode};
use kneel_sdlog::sync::ClockMethod;
use kneel_sdlog::{DecodeOptions, LogInput, decode_logs};

const DURATION_S: f64 = 600.0;

struct Setup {
    a: LoggedUnit,
    b: LoggedUnit,
}

fn setup(edge_records: bool, trains: Vec<SyncTrain>, faults_b: Vec<Fault>) -> Setup {
    setup_rates(edge_records, trains, faults_b, 101.3, 98.6)
}

fn setup_rates(
    edge_records: bool,
    trains: Vec<SyncTrain>,
    faults_b: Vec<Fault>,
    rate_a_hz: f64,
    rate_b_hz: f64,
) -> Setup {
    let header = |label: &str, id| Header {
        unit_label: label.into(),
        unit_id: id,
        session_id: 77,
        ..Header::default()
    };
    // Sensor rates 1.3 % fast and 1.4 % slow; the two units start at different true times.
    let sa = logger::smooth_motion("R_THIGH", rate_a_hz, DURATION_S, 0.0);
    let sb = logger::smooth_motion("R_SHANK", rate_b_hz, DURATION_S - 0.5, 0.37);
    let ca = LoggerConfig {
        header: header("R_THIGH", 1),
        clock: ClockModel {
            offset_s: 2.5,
            drift_ppm: 30.0,
            tick_hz: 32768,
            start_ticks: 1000,
        },
        sync: trains.clone(),
        edge_records,
        faults: vec![],
    };
    let cb = LoggerConfig {
        header: header("R_SHANK", 2),
        // Starts near 2^32 so that the tick counter wraps during the recording.
        clock: ClockModel {
            offset_s: -7.1,
            drift_ppm: -25.0,
            tick_hz: 1_000_000,
            start_ticks: u32::MAX - 50_000_000,
        },
        sync: trains,
        edge_records,
        faults: faults_b,
    };
    Setup {
        a: logger::log_unit(&sa, &ca).unwrap(),
        b: logger::log_unit(&sb, &cb).unwrap(),
    }
}

/// Max |aligned time − reference unit's true local time| over unit B's samples, and the drift
/// error, in ms and ppm.
fn errors(s: &Setup, opts: &DecodeOptions) -> (f64, f64, kneel_sdlog::Aligned) {
    let al = decode_logs(
        &[
            LogInput {
                file: "a.imul",
                bytes: &s.a.bytes,
            },
            LogInput {
                file: "b.imul",
                bytes: &s.b.bytes,
            },
        ],
        opts,
    )
    .unwrap();
    let map = al.report.units[1].clock_map;
    let log_b = imul::decode(&s.b.bytes, Mode::Lossy).unwrap();
    let mut worst = 0.0f64;
    for smp in &log_b.samples {
        let t_true = s.b.truth.true_t_s[smp.seq as usize];
        let want = s.a.truth.clock.local_s(t_true);
        worst = worst.max((map.apply(smp.t_s) - want).abs());
    }
    let (a_true, _) = s.a.truth.clock.map_from(&s.b.truth.clock);
    let drift_err = map.drift_ppm - (a_true - 1.0) * 1e6;
    (worst * 1e3, drift_err, al)
}

fn start_end() -> Vec<SyncTrain> {
    logger::start_and_end_trains(0.5, DURATION_S - 0.5)
}

#[test]
fn capture_edges_align_within_1_ms_and_drift_within_1_ppm() {
    let s = setup(true, start_end(), vec![]);
    let (err_ms, drift_err_ppm, al) = errors(&s, &DecodeOptions::default());
    let u = &al.report.units[1];
    eprintln!(
        "capture edges: max aligned-time error {err_ms:.4} ms, drift error {drift_err_ppm:.4} ppm, map {:?}",
        u.clock_map
    );
    assert_eq!(u.clock_map.method, ClockMethod::EdgesLsq);
    assert_eq!(u.sync.trains, 2);
    assert_eq!(u.sync.edges_from_capture, 12);
    assert!(err_ms <= 1.0, "aligned-time error {err_ms} ms");
    assert!(
        drift_err_ppm.abs() <= 1.0,
        "drift error {drift_err_ppm} ppm"
    );
    assert!(
        (u.clock_map.drift_ppm - 55.0).abs() < 2.0,
        "{}",
        u.clock_map.drift_ppm
    );
    assert_eq!(al.report.units[0].clock_map.method, ClockMethod::Reference);
    assert!(al.report.warnings.is_empty(), "{:?}", al.report.warnings);
    assert!(s.b.truth.true_t_s.len() > 50_000);
    assert!(
        al.report.units[1].decoder["tick_wraps"].as_u64() == Some(1),
        "{}",
        al.report.units[1].decoder["tick_wraps"]
    );
}

#[test]
fn level_bits_alone_align_within_5_ms_and_drift_within_3_ppm() {
    let s = setup(false, start_end(), vec![]);
    let (err_ms, drift_err_ppm, al) = errors(&s, &DecodeOptions::default());
    let u = &al.report.units[1];
    eprintln!(
        "level bits: max aligned-time error {err_ms:.4} ms, drift error {drift_err_ppm:.4} ppm, map {:?}",
        u.clock_map
    );
    assert_eq!(u.sync.edges_from_capture, 0);
    assert_eq!(u.sync.trains, 2);
    assert_eq!(u.sync.trains_refined, 2);
    assert!(err_ms <= 5.0, "aligned-time error {err_ms} ms");
    assert!(
        drift_err_ppm.abs() <= 3.0,
        "drift error {drift_err_ppm} ppm"
    );
}

/// Level bits alone, across sensor rates 0 to 2 % off nominal. With trains only at start and
/// end, the drift error is set by how the six edges of a train fall between samples: when
/// `0.1 s × rate` has a fractional part near a simple fraction (102 Hz: 10.2 periods per
/// 100 ms) the edges share a few phases and a 10 ms sample period bounds each train's time to
/// ±2 ms, which over 10 minutes is up to ~5 ppm. The protocol's optional train every 60 s
/// brings every case within 3 ppm.
#[test]
fn level_bits_across_sensor_rates() {
    for (ra, rb) in [
        (100.5, 99.2),
        (102.0, 98.0),
        (99.7, 100.9),
        (98.3, 101.6),
        (100.8, 100.3),
        (101.0, 99.0),
        (100.0, 100.0),
        (101.7, 98.9),
    ] {
        let s = setup_rates(false, start_end(), vec![], ra, rb);
        let (err_ms, drift_err_ppm, _) = errors(&s, &DecodeOptions::default());
        let every_minute: Vec<SyncTrain> = (0..10)
            .map(|k| SyncTrain::standard(1.0 + 60.0 * k as f64))
            .chain([SyncTrain::standard(DURATION_S - 3.0)])
            .collect();
        let s = setup_rates(false, every_minute, vec![], ra, rb);
        let (err60_ms, drift60_err_ppm, al) = errors(&s, &DecodeOptions::default());
        eprintln!(
            "level bits, {ra} / {rb} Hz: start+end {err_ms:.3} ms, {drift_err_ppm:+.3} ppm; every 60 s {err60_ms:.3} ms, {drift60_err_ppm:+.3} ppm"
        );
        assert_eq!(
            al.report.units[1].clock_map.method,
            ClockMethod::EdgesRobust
        );
        assert!(
            err_ms <= 5.0 && drift_err_ppm.abs() <= 5.0,
            "{ra}/{rb} Hz, start+end: {err_ms} ms, {drift_err_ppm} ppm"
        );
        assert!(
            err60_ms <= 5.0 && drift60_err_ppm.abs() <= 3.0,
            "{ra}/{rb} Hz, every 60 s: {err60_ms} ms, {drift60_err_ppm} ppm"
        );
    }
}

#[test]
fn one_train_gives_offset_only_with_a_bound() {
    let s = setup(true, vec![SyncTrain::standard(2.0)], vec![]);
    let (err_ms, _, al) = errors(&s, &DecodeOptions::default());
    let m = al.report.units[1].clock_map;
    assert_eq!(m.method, ClockMethod::OffsetOnly);
    let bound = m.error_bound_ms.unwrap();
    // Declared 20 + 20 ppm over ~600 s: 24 ms; the true error (55 ppm relative) is ~33 ms at the end
    // which exceeds that bound since the clocks are outside their declared tolerance.
    assert!((bound - 40e-6 * 599.5 * 1e3).abs() < 0.5, "{bound}");
    assert!(err_ms > 20.0 && err_ms < 40.0, "{err_ms}");
    assert!(
        al.report.warnings.iter().any(|w| w.contains("offset only")),
        "{:?}",
        al.report.warnings
    );
}

#[test]
fn three_trains_fit_robustly_even_with_a_glitch_and_a_gap() {
    let trains = vec![
        SyncTrain::standard(1.0),
        SyncTrain::standard(300.0),
        SyncTrain::standard(DURATION_S - 3.0),
    ];
    // A glitch on the sync line and an overrun that swallows one edge of the middle train.
    let faults = vec![
        Fault::SyncGlitch {
            at_s: 100.0,
            width_ms: 8.0,
        },
        Fault::Overrun {
            at: (300.35 * 98.6) as usize,
            count: 20,
        },
    ];
    let s = setup(true, trains, faults);
    let (err_ms, drift_err_ppm, al) = errors(&s, &DecodeOptions::default());
    let u = &al.report.units[1];
    eprintln!(
        "3 trains: {err_ms:.4} ms, {drift_err_ppm:.4} ppm, sync {:?}",
        u.sync
    );
    assert_eq!(u.sync.glitches, 1);
    assert!(u.sync.edges_rejected > 0);
    assert!(u.clock_map.trains_matched >= 2);
    assert!(err_ms <= 1.0 && drift_err_ppm.abs() <= 1.0);
    let three = setup(
        true,
        vec![
            SyncTrain::standard(1.0),
            SyncTrain::standard(300.0),
            SyncTrain::standard(DURATION_S - 3.0),
        ],
        vec![],
    );
    let (e3, d3, al3) = errors(&three, &DecodeOptions::default());
    assert_eq!(
        al3.report.units[1].clock_map.method,
        ClockMethod::EdgesRobust
    );
    assert!(e3 <= 1.0 && d3.abs() <= 1.0);
}

#[test]
fn no_sync_is_an_error_unless_start_time_alignment_is_asked_for() {
    let s = setup(true, vec![], vec![]);
    let inputs = [
        LogInput {
            file: "a.imul",
            bytes: &s.a.bytes,
        },
        LogInput {
            file: "b.imul",
            bytes: &s.b.bytes,
        },
    ];
    let e = decode_logs(&inputs, &DecodeOptions::default())
        .unwrap_err()
        .to_string();
    // The error names the unit, both files and the option (the library's and the CLI's name).
    assert!(
        e.contains("no sync train")
            && e.contains("R_SHANK")
            && e.contains("b.imul")
            && e.contains("a.imul")
            && e.contains("align_by_start_time")
            && e.contains("--align-by-start-time"),
        "{e}"
    );
    let al = decode_logs(
        &inputs,
        &DecodeOptions {
            align_by_start_time: true,
            ..DecodeOptions::default()
        },
    )
    .unwrap();
    assert_eq!(al.report.units[1].clock_map.method, ClockMethod::StartTime);
    assert!(
        al.report
            .warnings
            .iter()
            .any(|w| w.contains("R_SHANK (b.imul)") && w.contains("start time")),
        "{:?}",
        al.report.warnings
    );
}

#[test]
fn aligned_streams_share_one_grid() {
    let s = setup(true, start_end(), vec![]);
    let (_, _, al) = errors(
        &s,
        &DecodeOptions {
            rate_hz: Some(50.0),
            ..DecodeOptions::default()
        },
    );
    let g = al.report.grid.clone().unwrap();
    assert_eq!(g.rate_hz, 50.0);
    assert_eq!(al.streams.len(), 2);
    assert_eq!(al.streams[0].t_s, al.streams[1].t_s);
    assert_eq!(al.streams[0].len() as u64, g.samples);
    for st in &al.streams {
        st.validate().unwrap();
        assert!(st.flags.iter().all(|f| f.0 == 0));
    }
    // Both units sampled the same motion (a function of true time): after alignment they agree
    // to interpolation and quantisation error; 1 ms of misalignment alone would show ~0.05 m/s².
    let mut worst = 0.0f64;
    for k in 0..al.streams[0].len() {
        for ax in 0..3 {
            worst = worst
                .max((al.streams[0].accel_m_s2[k][ax] - al.streams[1].accel_m_s2[k][ax]).abs());
        }
    }
    assert!(worst < 0.05, "max accel difference {worst} m/s²");
}

#[test]
fn a_different_session_is_warned_about() {
    let s = logger::smooth_motion("A", 100.0, 20.0, 0.0);
    let mk = |label: &str, session_id| {
        let header = Header {
            unit_label: label.into(),
            session_id,
            ..Header::default()
        };
        logger::log_unit(
            &s,
            &LoggerConfig {
                header,
                sync: logger::start_and_end_trains(0.0, 20.0),
                ..LoggerConfig::default()
            },
        )
        .unwrap()
    };
    let (a, b) = (mk("A", 1), mk("B", 2));
    let al = decode_logs(
        &[
            LogInput {
                file: "a.imul",
                bytes: &a.bytes,
            },
            LogInput {
                file: "b.imul",
                bytes: &b.bytes,
            },
        ],
        &DecodeOptions::default(),
    )
    .unwrap();
    assert!(
        al.report
            .warnings
            .iter()
            .any(|w| w.contains("session id 2 differs")),
        "{:?}",
        al.report.warnings
    );
    // Same clocks, same trains: the identity map.
    let m = al.report.units[1].clock_map;
    assert!((m.a - 1.0).abs() < 1e-9 && m.b.abs() < 1e-4, "{m:?}");
}

#[test]
fn a_given_clock_map_replaces_the_start_time_alignment() {
    // The map the sync trains give, and the start-time map of the same units without trains:
    // the lag between them, given back through `clock_maps`, aligns the trainless logs as well
    // as the trains did.
    let synced = setup(true, start_end(), vec![]);
    let (_, _, al) = errors(&synced, &DecodeOptions::default());
    let ms = al.report.units[1].clock_map;
    let bare = setup(true, vec![], vec![]);
    let by_start = DecodeOptions {
        align_by_start_time: true,
        ..DecodeOptions::default()
    };
    let (start_err_ms, _, al0) = errors(&bare, &by_start);
    let m0 = al0.report.units[1].clock_map;
    assert!(start_err_ms > 1000.0, "{start_err_ms} ms");
    // u = m0(t_local), t = ms(t_local): u = t + lag + d·t.
    let d = m0.a / ms.a - 1.0;
    let lag = m0.b - m0.a * ms.b / ms.a;
    let m = m0.corrected_by_lag(lag, d * 1e6, 0.05);
    assert!((m.a - ms.a).abs() < 1e-12 && (m.b - ms.b).abs() < 1e-9, "{m:?} vs {ms:?}");
    assert_eq!(m.method, ClockMethod::Motion);
    let given = DecodeOptions {
        clock_maps: vec![None, Some(m)],
        ..by_start.clone()
    };
    let (err_ms, drift_err_ppm, al) = errors(&bare, &given);
    assert!(err_ms <= 1.0 && drift_err_ppm.abs() <= 1.0, "{err_ms} ms, {drift_err_ppm} ppm");
    let u = &al.report.units[1];
    assert_eq!(u.clock_map.method, ClockMethod::Motion);
    assert_eq!(u.clock_map.residual_rms_ms, 0.05);
    // No start-time warning for the unit that got a map.
    assert!(!al.report.warnings.iter().any(|w| w.contains("start time")), "{:?}", al.report.warnings);
    // A map for the reference, or a list of the wrong length, is refused by name.
    let inputs = [
        LogInput { file: "a.imul", bytes: &bare.a.bytes },
        LogInput { file: "b.imul", bytes: &bare.b.bytes },
    ];
    for maps in [vec![Some(m), None], vec![None]] {
        let o = DecodeOptions { clock_maps: maps, ..by_start.clone() };
        let e = decode_logs(&inputs, &o).unwrap_err().to_string();
        assert!(e.contains("clock_maps"), "{e}");
    }
    let nan = kneel_sdlog::sync::ClockMap { b: f64::NAN, ..m };
    let o = DecodeOptions { clock_maps: vec![None, Some(nan)], ..by_start };
    let e = decode_logs(&inputs, &o).unwrap_err().to_string();
    assert!(e.contains("clock_maps") && e.contains("R_SHANK"), "{e}");
}
