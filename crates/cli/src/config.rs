//! The parameter file: one TOML document with a section per library, `--set` overrides.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::exit::usage;

/// Every tunable the command line passes to the libraries.
///
/// Missing sections and keys take their defaults; unknown ones are an error (a typo must not
/// fall back to a default silently).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// The inclination filter (kneel-ekf).
    pub ekf: kneel_ekf::Params,
    /// The paper's knee estimator.
    pub knee: kneel_knee::PaperParams,
    /// The gyro-aided knee fusion.
    pub fusion: kneel_knee::FusionParams,
    /// The IMU-only calibration.
    pub calibrate: kneel_knee::ImuCalibParams,
    /// The gait cycles (`kneel gait`).
    pub gait: kneel_knee::GaitParams,
}

/// Printed above the defaults by `kneel config`.
const HEADER: &str = "\
# kneel parameters. Pass a copy with --config FILE; keys left out take these defaults,
# unknown keys are an error. Override single keys with --set SECTION.KEY=VALUE.
# Units are in the names (_s, _rad_s, _m_s2, _deg, _dps, _g); see docs/cli.md.
";

impl Config {
    /// The TOML text of this configuration, with a short header.
    pub fn to_toml(&self) -> Result<String> {
        Ok(format!(
            "{HEADER}\n{}",
            toml::to_string(self).context("serialising the parameters")?
        ))
    }

    /// Defaults, then the file (if any), then each `SECTION.KEY=VALUE` override in order.
    pub fn load(file: Option<&Path>, overrides: &[String]) -> Result<Config> {
        let mut table = match file {
            Some(path) => {
                let text = std::fs::read_to_string(path).with_context(|| {
                    format!("{}: cannot read the parameter file", path.display())
                })?;
                text.parse::<toml::Table>()
                    .with_context(|| format!("{}: not valid TOML", path.display()))?
            }
            None => toml::Table::new(),
        };
        for item in overrides {
            apply_override(&mut table, item)?;
        }
        let what = match file {
            Some(p) => format!("{}", p.display()),
            None => "parameters".to_string(),
        };
        // Without a file, every key came from --set: a bad one is a usage error.
        let bad = |e: anyhow::Error, section: &str| -> anyhow::Error {
            let e = e.context(format!("{what}: {section}"));
            if file.is_none() { usage(crate::exit::describe(&e)) } else { e }
        };
        let mut cfg: Config = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.into(), "invalid parameters"))?;
        cfg.ekf.validate().map_err(|e| bad(e.into(), "[ekf]"))?;
        cfg.knee.validate().map_err(|e| bad(e.into(), "[knee]"))?;
        cfg.fusion.validate().map_err(|e| bad(e.into(), "[fusion]"))?;
        cfg.calibrate.validate().map_err(|e| bad(e.into(), "[calibrate]"))?;
        cfg.gait.validate().map_err(|e| bad(e.into(), "[gait]"))?;
        // The fusion's gyro range is the inclination filter's (not a key of its own).
        cfg.fusion.gyro_range_dps = cfg.ekf.gyro_range_dps;
        // ... and so is what a gyro sample is.
        cfg.fusion.gyro_samples_are_means = cfg.ekf.samples_are_means();
        Ok(cfg)
    }
}

/// Parse `SECTION.KEY=VALUE` into the table. The value is read as TOML (a number, a bool, a
/// quoted string, an array) and, failing that, as a bare string.
fn apply_override(table: &mut toml::Table, item: &str) -> Result<()> {
    let (key, value) = item
        .split_once('=')
        .ok_or_else(|| usage(format!("--set: expected SECTION.KEY=VALUE, found `{item}`")))?;
    let path: Vec<&str> = key.trim().split('.').map(str::trim).collect();
    if path.len() != 2 || path.iter().any(|p| p.is_empty()) {
        return Err(usage(format!(
            "--set: expected a key of the form SECTION.KEY (e.g. ekf.gravity_m_s2), found `{key}`"
        )));
    }
    let value = value.trim();
    let parsed = format!("v = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let section = table
        .entry(path[0].to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let toml::Value::Table(section) = section else {
        return Err(usage(format!(
            "--set {key}: `{}` is not a section",
            path[0]
        )));
    };
    section.insert(path[1].to_string(), parsed);
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_the_printed_toml() {
        let text = Config::default().to_toml().unwrap();
        for section in ["[ekf]", "[knee]", "[fusion]", "[calibrate]"] {
            assert!(text.contains(section), "{text}");
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.toml");
        std::fs::write(&p, &text).unwrap();
        assert_eq!(Config::load(Some(&p), &[]).unwrap(), Config::default());
    }

    #[test]
    fn overrides_apply_in_order_and_errors_name_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.toml");
        std::fs::write(&p, "[ekf]\naccel_std_m_s2 = 2.5\n").unwrap();
        let c = Config::load(
            Some(&p),
            &[
                "ekf.gravity_m_s2=9.81".into(),
                "fusion.gate_sigma = 4".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.ekf.accel_std_m_s2, 2.5);
        assert_eq!(c.ekf.gravity_m_s2, 9.81);
        assert_eq!(c.fusion.gate_sigma, 4.0);
        let c = Config::load(None, &["ekf.angle_integration=paper".into()]).unwrap();
        assert_eq!(c.ekf.angle_integration, kneel_ekf::AngleIntegration::Paper);

        let e = Config::load(None, &["ekf.acel_std_m_s2=1".into()]).unwrap_err();
        assert!(format!("{e:#}").contains("acel_std_m_s2"), "{e:#}");
        let e = Config::load(None, &["ekf.gravity_m_s2=-1".into()]).unwrap_err();
        assert!(format!("{e:#}").contains("gravity_m_s2"), "{e:#}");
        let e = Config::load(None, &["gravity".into()]).unwrap_err();
        assert!(e.downcast_ref::<crate::exit::UsageError>().is_some());
        std::fs::write(&p, "[ekf\n").unwrap();
        let e = Config::load(Some(&p), &[]).unwrap_err();
        assert!(format!("{e:#}").contains("p.toml"), "{e:#}");
    }
}
