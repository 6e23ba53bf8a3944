//! A study from the command line: the scenario or flight-test file, its `[montecarlo]`
//! section, and the options that override it. Which scenario a flight-test file names is the
//! caller's to resolve ([`Flown`]): the flight tests are a room above this one.

use std::path::{Path, PathBuf};

use mission::Scenario;
use sitl::Vehicle;

use super::Study;
use super::study::{IntervalSweep, StudyFile};
use crate::control::ControllerKind;
use crate::sim::SimOptions;

/// Runs when neither the file nor `--runs` says.
pub const DEFAULT_RUNS: usize = 100;

/// What the command line says of a study (`None`: the file's, or the default).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StudyArgs {
    /// A scenario (`mission/scenarios/*.toml`) or a flight test naming one.
    pub file: PathBuf,
    pub vehicle: Option<PathBuf>,
    pub controller: Option<ControllerKind>,
    /// Fly on the onboard estimator (the sensor noise then varies with the run's seed).
    pub estimator: bool,
    pub params: Vec<(String, f64)>,
    pub runs: Option<usize>,
    pub seed: Option<u64>,
    pub interval: Option<IntervalSweep>,
    /// `NAME=VALUE`, as `[montecarlo.limits]`.
    pub limits: Vec<String>,
    pub band_m: f64,
}

fn read(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

impl Study {
    /// Loads and checks a study of `a.file`, which flies `flown`.
    pub fn load(a: &StudyArgs, flown: Flown) -> Result<Study, String> {
        let name = a.file.display().to_string();
        let text = read(&a.file)?;
        let file = StudyFile::from_toml(&text, &name)?;
        let (scenario, test_vehicle, test_controller) = flown;
        let vehicle_path = a
            .vehicle
            .clone()
            .or(test_vehicle)
            .unwrap_or_else(|| scenario.vehicle.clone());
        let vehicle_file = vehicle_path.display().to_string();
        let vehicle_toml = read(&vehicle_path)?;
        let nominal =
            Vehicle::from_toml(&vehicle_toml, &vehicle_file).map_err(|e| e.to_string())?;
        let mut opts = SimOptions::for_scenario(&scenario);
        if let Some(c) = a.controller.or(test_controller) {
            opts.controller = c;
        }
        if !(a.band_m.is_finite() && a.band_m > 0.0) {
            return Err(format!("band {} m: must be > 0", a.band_m));
        }
        opts.band_m = a.band_m;
        opts.params = a.params.iter().cloned().collect();
        if a.estimator {
            opts.params.insert("EST_MODE".into(), 1.0);
        }
        let sweep = a.interval.or(file.interval);
        let intervals = match sweep {
            None => Vec::new(),
            Some(s) if scenario.releases.len() >= 2 => {
                crate::sim::sweep::intervals(s.from, s.to, s.step).map_err(|e| e.to_string())?
            }
            Some(_) => {
                return Err(format!(
                    "{}: an interval sweep needs at least two releases to move the second",
                    scenario.source
                ));
            }
        };
        let mut limits = file.limits.clone();
        for kv in &a.limits {
            limits.set_from(kv)?;
        }
        let runs = a.runs.or(file.runs).unwrap_or(DEFAULT_RUNS);
        if runs == 0 || runs.saturating_mul(intervals.len().max(1)) > 100_000_000 {
            return Err(format!(
                "runs {runs}: must be at least 1 (and at most 100 million flights in all)"
            ));
        }
        let base_params = crate::sim::params_for(&scenario, &nominal, &opts).ok();
        Ok(Study {
            base_params,
            scenario,
            vehicle_toml,
            vehicle_file,
            nominal,
            opts,
            runs,
            seed: a.seed.or(file.seed).unwrap_or(1),
            intervals,
            limits,
            uncertainty: file.uncertainty,
        })
    }
}

/// The scenario a study file flies, and the vehicle and controller a flight test names.
pub type Flown = (Scenario, Option<PathBuf>, Option<ControllerKind>);
