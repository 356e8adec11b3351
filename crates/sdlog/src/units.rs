//! What an IMU stream's magnitudes say about its units: the one check behind the CLI's and
//! the Python package's unit warnings.
//!
//! - Gyro: a 99th-percentile norm above 40 rad/s (2300 °/s) is beyond any body-worn gyro, so
//!   data read as rad/s is most likely in °/s; data converted from °/s whose 99th-percentile
//!   norm stays below 0.3 rad/s while the accelerometer norm varies by more than 1 m/s² (SD)
//!   was in rad/s already.
//! - Accelerometer: the median norm should be near 1 g. Near 1 (read as m/s²) means the data is
//!   in g, near 96 (converted from g) that it was in m/s², anything else far from gravity is
//!   suspect whatever the unit.
//! - Time: body-worn IMUs sample at 2 Hz to 10 kHz, so the median sample interval lies in
//!   0.1 ms – 0.5 s. Outside that range, the unit that would put the interval nearest 10 ms
//!   (100 Hz) is named: a CSV with `t` in milliseconds read as seconds has a median interval of
//!   about 10 "s".

use crate::cwa::STANDARD_GRAVITY_M_S2;
use crate::stream::{AccelUnit, GyroUnit, TimeUnit};

/// The plausible median sample interval of a body-worn IMU, s (10 kHz to 2 Hz).
pub const PLAUSIBLE_INTERVAL_S: (f64, f64) = (1e-4, 0.5);

/// What the sample times say about their unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeFinding {
    /// The median interval between consecutive samples, s (as read, in the stated unit).
    pub median_interval_s: f64,
    /// The unit the times look like they are in.
    pub looks_like: TimeUnit,
}

/// Look at the sample times (in s, converted from `unit`) for times given in another unit: a
/// median interval outside [`PLAUSIBLE_INTERVAL_S`] names the unit that would bring it nearest
/// 10 ms. None when the interval is plausible, or with fewer than two increasing times.
pub fn time_finding(t_s: &[f64], unit: TimeUnit) -> Option<TimeFinding> {
    let mut dt: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).filter(|d| d.is_finite() && *d > 0.0).collect();
    let median = percentile(&mut dt, 0.5)?;
    let (lo, hi) = PLAUSIBLE_INTERVAL_S;
    if (lo..=hi).contains(&median) {
        return None;
    }
    // The interval in the units of the file, then in each candidate unit.
    let raw = median * unit.per_second();
    let off = |u: TimeUnit| (raw / u.per_second() / 0.01).log10().abs();
    let looks_like = TimeUnit::ALL.into_iter().min_by(|a, b| off(*a).total_cmp(&off(*b)))?;
    (looks_like != unit).then_some(TimeFinding { median_interval_s: median, looks_like })
}

/// Gyro norm (rad/s) no body-worn gyro reaches: 2000 °/s, the widest common MEMS range, is
/// 35 rad/s. A stream in °/s read as rad/s exceeds it as soon as the limb moves.
pub const GYRO_IMPLAUSIBLE_RAD_S: f64 = 40.0;
/// Below this 99th-percentile gyro norm, rad/s, a recording is as good as still.
pub const GYRO_STILL_RAD_S: f64 = 0.3;
/// Above this SD of the accelerometer norm, m/s², the sensor moves (walking: several m/s²).
pub const ACC_MOVING_SD_M_S2: f64 = 1.0;

/// One thing the magnitudes say about the units (the values are those of the data as given,
/// after the conversion its stated unit implies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UnitFinding {
    /// Read as rad/s, the gyro's 99th-percentile norm is beyond any body-worn gyro: °/s.
    GyroLooksDps {
        /// 99th percentile of the gyro norm, rad/s.
        p99_rad_s: f64,
    },
    /// Converted from °/s, the gyro barely moves while the accelerometer does: rad/s already.
    GyroLooksRad {
        /// 99th percentile of the gyro norm, rad/s.
        p99_rad_s: f64,
        /// SD of the accelerometer norm, m/s².
        accel_norm_sd_m_s2: f64,
    },
    /// Read as m/s², the median accelerometer norm is about 1: g.
    AccelLooksG {
        /// Median accelerometer norm, m/s².
        median_m_s2: f64,
    },
    /// Converted from g, the median accelerometer norm is about g²: m/s² already.
    AccelLooksMs2 {
        /// Median accelerometer norm, m/s².
        median_m_s2: f64,
    },
    /// The median accelerometer norm is far from gravity in either unit.
    AccelFarFromGravity {
        /// Median accelerometer norm, m/s².
        median_m_s2: f64,
    },
}

impl UnitFinding {
    /// Whether the finding is about the gyro (else the accelerometer).
    pub fn is_gyro(&self) -> bool {
        matches!(
            self,
            UnitFinding::GyroLooksDps { .. } | UnitFinding::GyroLooksRad { .. }
        )
    }
}

/// The rank-`round((n − 1)·q)` sample of `v` (reordered), or None when empty.
fn percentile(v: &mut [f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    Some(*x)
}

/// Look at the magnitudes of a stream for data given in the wrong unit. `gyro_unit` and
/// `accel_unit` say what unit the data was stated in (and converted from); the arrays are in
/// rad/s and m/s². Non-finite samples are left out. At most one gyro and one accelerometer
/// finding.
pub fn unit_findings(
    gyro_rad_s: &[[f64; 3]],
    accel_m_s2: &[[f64; 3]],
    gyro_unit: GyroUnit,
    accel_unit: AccelUnit,
) -> Vec<UnitFinding> {
    let mut out = Vec::new();
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let mut g: Vec<f64> = gyro_rad_s
        .iter()
        .map(norm)
        .filter(|x| x.is_finite())
        .collect();
    let mut a: Vec<f64> = accel_m_s2
        .iter()
        .map(norm)
        .filter(|x| x.is_finite())
        .collect();
    let accel_norm_sd_m_s2 = {
        let n = a.len().max(1) as f64;
        let m = a.iter().sum::<f64>() / n;
        (a.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
    };
    if let Some(p99_rad_s) = percentile(&mut g, 0.99) {
        match gyro_unit {
            GyroUnit::Rad if p99_rad_s > GYRO_IMPLAUSIBLE_RAD_S => {
                out.push(UnitFinding::GyroLooksDps { p99_rad_s })
            }
            GyroUnit::Dps
                if p99_rad_s < GYRO_STILL_RAD_S && accel_norm_sd_m_s2 > ACC_MOVING_SD_M_S2 =>
            {
                out.push(UnitFinding::GyroLooksRad {
                    p99_rad_s,
                    accel_norm_sd_m_s2,
                })
            }
            _ => {}
        }
    }
    if let Some(median_m_s2) = percentile(&mut a, 0.5) {
        let g0 = STANDARD_GRAVITY_M_S2;
        if (0.5..2.0).contains(&median_m_s2) && accel_unit == AccelUnit::Ms2 {
            out.push(UnitFinding::AccelLooksG { median_m_s2 });
        } else if (0.5 * g0 * g0..2.0 * g0 * g0).contains(&median_m_s2)
            && accel_unit == AccelUnit::G
        {
            out.push(UnitFinding::AccelLooksMs2 { median_m_s2 });
        } else if !(0.5 * g0..2.0 * g0).contains(&median_m_s2) {
            out.push(UnitFinding::AccelFarFromGravity { median_m_s2 });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walk(n: usize, gyro_scale: f64, accel_scale: f64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let g: Vec<[f64; 3]> = (0..n)
            .map(|i| [gyro_scale * (i as f64 * 0.05).sin(), 0.0, 0.0])
            .collect();
        let a: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                [
                    0.0,
                    3.0 * (i as f64 * 0.05).sin() * accel_scale,
                    9.80665 * accel_scale,
                ]
            })
            .collect();
        (g, a)
    }

    #[test]
    fn times_in_another_unit_are_named() {
        let times = |n: usize, dt: f64| -> Vec<f64> { (0..n).map(|i| i as f64 * dt).collect() };
        // 100 Hz in seconds, 1 kHz and 2 Hz: plausible.
        for dt in [0.01, 0.001, 0.5, 1e-4] {
            assert_eq!(time_finding(&times(100, dt), TimeUnit::S), None, "{dt}");
        }
        // 100 Hz in ms, µs and ns read as seconds; 1 kHz in µs; 50 Hz in ms.
        for (dt, unit) in [(10.0, TimeUnit::Ms), (1e4, TimeUnit::Us), (1e7, TimeUnit::Ns), (1000.0, TimeUnit::Us), (20.0, TimeUnit::Ms)] {
            let f = time_finding(&times(100, dt), TimeUnit::S).unwrap();
            assert_eq!(f.looks_like, unit, "{dt}");
            assert_eq!(f.median_interval_s, dt);
        }
        // Seconds declared as milliseconds: 100 Hz becomes 100 kHz.
        let f = time_finding(&times(100, 0.01 / 1e3), TimeUnit::Ms).unwrap();
        assert_eq!(f.looks_like, TimeUnit::S);
        // Milliseconds declared as such: plausible.
        assert_eq!(time_finding(&times(100, 0.01), TimeUnit::Ms), None);
        // The median, not the mean: a few long gaps do not count.
        let mut t = times(100, 0.01);
        for x in t.iter_mut().skip(90) {
            *x += 1000.0;
        }
        assert_eq!(time_finding(&t, TimeUnit::S), None);
        // Too few times to say anything.
        assert_eq!(time_finding(&[0.0], TimeUnit::S), None);
        assert_eq!(time_finding(&[], TimeUnit::S), None);
    }

    #[test]
    fn right_units_give_no_finding() {
        let (g, a) = walk(1000, 5.0, 1.0);
        assert!(unit_findings(&g, &a, GyroUnit::Rad, AccelUnit::Ms2).is_empty());
    }

    #[test]
    fn degrees_per_second_and_g_read_as_si_are_found() {
        let (g, a) = walk(1000, 5.0_f64.to_degrees(), 1.0 / 9.80665);
        let f = unit_findings(&g, &a, GyroUnit::Rad, AccelUnit::Ms2);
        assert!(
            matches!(f[0], UnitFinding::GyroLooksDps { p99_rad_s } if p99_rad_s > 250.0),
            "{f:?}"
        );
        assert!(
            matches!(f[1], UnitFinding::AccelLooksG { median_m_s2 } if (median_m_s2 - 1.0).abs() < 0.1),
            "{f:?}"
        );
        assert!(f[0].is_gyro() && !f[1].is_gyro());
    }

    #[test]
    fn si_data_stated_as_degrees_per_second_and_g_is_found() {
        // The data was in rad/s and m/s² already, and the stated units converted it again.
        let (g, a) = walk(1000, 5.0_f64.to_radians(), 9.80665);
        let f = unit_findings(&g, &a, GyroUnit::Dps, AccelUnit::G);
        assert!(matches!(f[0], UnitFinding::GyroLooksRad { .. }), "{f:?}");
        assert!(matches!(f[1], UnitFinding::AccelLooksMs2 { .. }), "{f:?}");
    }

    #[test]
    fn an_accelerometer_far_from_gravity_is_found_and_nan_is_left_out() {
        let (g, mut a) = walk(1000, 1.0, 3.0);
        a[0] = [f64::NAN; 3];
        let f = unit_findings(&g, &a, GyroUnit::Rad, AccelUnit::Ms2);
        assert!(
            matches!(f[..], [UnitFinding::AccelFarFromGravity { median_m_s2 }] if median_m_s2 > 25.0),
            "{f:?}"
        );
        assert!(unit_findings(&[], &[], GyroUnit::Rad, AccelUnit::Ms2).is_empty());
    }
}
