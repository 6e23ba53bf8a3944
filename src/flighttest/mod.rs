//! Flight tests: a TOML file names a flight (a mission, flown through the real link against a
//! spawned SITL, or a scenario, flown in-process) and what must hold ([`Expect`]);
//! `vtol-sitl test FILE_OR_DIR... [--jobs N] [--junit out.xml]` runs them in parallel, prints a
//! table with the measured figures, writes JUnit XML and exits non-zero when any fails.
//! `vtol-sitl fleet MISSION...` is the same with missions and no expectations but completion.
//!
//! ```toml
//! mission = "../../mission/plans/paper-staggered.plan"   # or scenario = "...toml"
//! vehicle = "../../sitl/vehicles/paper.toml"              # optional
//! controller = "cascade"                                   # optional
//! speedup = "max"                                          # a mission's SITL speed-up
//! timeout_s = 1800                                         # flight time limit
//! wind = { velocity_ned_mps = [2, 0, 0], gust_intensity_mps = 0.5, seed = 7 }
//! [expect]
//! releases = 2
//! max_altitude_excursion_m = 0.1
//! landed_within_m = 2.0
//! ```
//! Paths are relative to the test file.

pub mod expect;
pub mod junit;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Deserialize;

pub use expect::{Check, Expect, Measured, ReleaseFigures};

/// Wind in a test file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindSpec {
    pub velocity_ned_mps: [f64; 3],
    #[serde(default)]
    pub gust_intensity_mps: f64,
    #[serde(default = "one")]
    pub seed: u64,
}

fn one() -> u64 {
    1
}

/// A flight test file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestFile {
    pub name: Option<String>,
    pub mission: Option<PathBuf>,
    pub scenario: Option<PathBuf>,
    pub vehicle: Option<PathBuf>,
    pub controller: Option<String>,
    pub speedup: Option<String>,
    pub timeout_s: Option<f64>,
    pub wind: Option<WindSpec>,
    /// The band a release's recovery is measured into, m (default 0.05).
    pub recovery_band_m: Option<f64>,
    #[serde(default)]
    pub expect: Expect,
    /// A Monte Carlo study's section (`vtol-sitl montecarlo` reads it).
    #[serde(default)]
    pub montecarlo: Option<toml::Value>,
}

/// What to fly.
#[derive(Clone, Debug, PartialEq)]
pub enum Flight {
    Mission(PathBuf),
    Scenario(PathBuf),
}

/// A loaded test, its paths resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct FlightTest {
    pub name: String,
    pub source: PathBuf,
    pub flight: Flight,
    pub vehicle: Option<PathBuf>,
    pub controller: Option<String>,
    pub speedup: String,
    pub timeout_s: f64,
    pub wind: Option<WindSpec>,
    pub recovery_band_m: f64,
    pub expect: Expect,
}

impl FlightTest {
    /// Reads and checks a test file.
    pub fn load(path: &Path) -> Result<FlightTest, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let f: TestFile =
            toml::from_str(&text).map_err(|e| format!("{}: {}", path.display(), e.message()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let flight = match (&f.mission, &f.scenario) {
            (Some(m), None) => Flight::Mission(dir.join(m)),
            (None, Some(s)) => Flight::Scenario(dir.join(s)),
            _ => {
                return Err(format!(
                    "{}: name exactly one of mission or scenario",
                    path.display()
                ));
            }
        };
        if let Some(t) = f.timeout_s
            && !(t.is_finite() && t > 0.0)
        {
            return Err(format!("{}: timeout_s must be > 0", path.display()));
        }
        let recovery_band_m = f.recovery_band_m.unwrap_or(0.05);
        if !(recovery_band_m.is_finite() && recovery_band_m > 0.0) {
            return Err(format!("{}: recovery_band_m must be > 0", path.display()));
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("test");
        Ok(FlightTest {
            name: f.name.unwrap_or_else(|| stem.to_string()),
            source: path.to_path_buf(),
            flight,
            vehicle: f.vehicle.map(|v| dir.join(v)),
            controller: f.controller,
            speedup: f.speedup.unwrap_or_else(|| "max".into()),
            timeout_s: f.timeout_s.unwrap_or(1800.0),
            wind: f.wind,
            recovery_band_m,
            expect: f.expect,
        })
    }

    /// A mission flown with no expectation but completion (`fleet`).
    #[must_use]
    pub fn of_mission(path: &Path, speedup: &str) -> FlightTest {
        FlightTest {
            name: path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("mission")
                .to_string(),
            source: path.to_path_buf(),
            flight: Flight::Mission(path.to_path_buf()),
            vehicle: None,
            controller: None,
            speedup: speedup.to_string(),
            timeout_s: 1800.0,
            wind: None,
            recovery_band_m: 0.05,
            expect: Expect::default(),
        }
    }
}

/// The test files named: files as they are, folders' `*.toml` (sorted).
pub fn collect(paths: &[PathBuf]) -> Result<Vec<FlightTest>, String> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let rd = std::fs::read_dir(p).map_err(|e| format!("{}: {e}", p.display()))?;
            let mut in_dir: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "toml"))
                .collect();
            in_dir.sort();
            files.extend(in_dir);
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err("no test files".into());
    }
    files.iter().map(|f| FlightTest::load(f)).collect()
}

/// One test's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub test: FlightTest,
    pub measured: Measured,
    pub checks: Vec<Check>,
    pub records: PathBuf,
}

impl Outcome {
    #[must_use]
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.ok)
    }
}

/// Runs one test, its records in `records`.
#[must_use]
pub fn run_one(t: &FlightTest, records: &Path) -> Outcome {
    let start = Instant::now();
    let mut measured = match &t.flight {
        Flight::Mission(m) => fly_mission(t, m, records),
        Flight::Scenario(s) => fly_scenario(t, s, records),
    }
    .unwrap_or_else(|why| Measured {
        result: crate::ground::FlightOutcome::Failed(why),
        ..Measured::default()
    });
    measured.wall_s = start.elapsed().as_secs_f64();
    Outcome {
        checks: t.expect.check(&measured),
        test: t.clone(),
        measured,
        records: records.to_path_buf(),
    }
}

fn fly_mission(t: &FlightTest, path: &Path, out: &Path) -> Result<Measured, String> {
    use crate::ground::spawn::{SpawnOptions, SpawnedSitl};
    let file = mission::files::MissionFile::load(path).map_err(|e| e.to_string())?;
    let mut extra = Vec::new();
    if let Some(w) = &t.wind {
        let [n, e, d] = w.velocity_ned_mps;
        extra.push("--wind".into());
        extra.push(format!("{n},{e},{d},{},{}", w.gust_intensity_mps, w.seed));
    }
    let mut sitl = SpawnedSitl::start(
        &SpawnOptions {
            speedup: t.speedup.clone(),
            duration_s: t.timeout_s * 2.0 + 600.0,
            vehicle: t.vehicle.clone(),
            controller: t.controller.clone(),
            signing_key: None,
            extra_args: extra,
        },
        15.0,
    )
    .map_err(|e| e.to_string())?;
    let opts = crate::ground::FlyOptions {
        listen: sitl.socket.local_addr().map_err(|e| e.to_string())?,
        wait_s: 15.0,
        timeout_s: t.timeout_s,
        stall_s: 600.0,
        band_m: t.recovery_band_m,
        out: out.to_path_buf(),
        progress: None,
        signing_key: None,
        socket: Some(std::sync::Arc::clone(&sitl.socket)),
        tlog_wall_clock: false,
    };
    let s = crate::ground::fly_summary(path, &file, &opts).map_err(|e| sitl.explain(&e))?;
    Ok(Measured::from(&s))
}

fn fly_scenario(t: &FlightTest, path: &Path, out: &Path) -> Result<Measured, String> {
    let scenario = mission::Scenario::load(path).map_err(|e| e.to_string())?;
    let wind = t
        .wind
        .as_ref()
        .map(|w| (w.velocity_ned_mps, w.gust_intensity_mps, w.seed));
    let vehicle =
        crate::sim::load_vehicle(t.vehicle.as_deref().unwrap_or(&scenario.vehicle), wind)?;
    let mut opts = crate::sim::SimOptions::for_scenario(&scenario);
    if let Some(c) = &t.controller {
        opts.controller = c.parse().map_err(|e| format!("controller {c:?}: {e}"))?;
    }
    let flight = crate::sim::fly(&scenario, &vehicle, &opts).map_err(|e| e.to_string())?;
    crate::records::write(out, &flight).map_err(|e| format!("{}: {e}", out.display()))?;
    crate::records::plot::write_all(out, &flight).map_err(|e| e.to_string())?;
    Ok(measure_sim(&flight))
}

impl From<&crate::ground::FlightSummary> for Measured {
    /// A ground-tool flight's figures (`fly`, and mission tests).
    fn from(s: &crate::ground::FlightSummary) -> Measured {
        Measured {
            result: s.result.clone(),
            crashed: s.crashed,
            flight_time_s: s.sim_time_s,
            max_tilt_deg: s.max_tilt_deg,
            landing_ned_m: s.landing_ned_m,
            releases: s
                .events
                .iter()
                .map(|e| ReleaseFigures {
                    time_s: e.time_s,
                    stations: e.stations.clone(),
                    altitude_excursion_m: e.max_altitude_excursion_m,
                    position_error_m: e.max_position_error_m,
                    recovery_s: e.recovery_time_s,
                })
                .collect(),
            wall_s: s.wall_time_s,
        }
    }
}

/// A scenario flight's figures.
#[must_use]
pub fn measure_sim(flight: &crate::sim::Flight) -> Measured {
    let s = &flight.summary;
    let tilt = flight
        .samples
        .iter()
        .map(|x| crate::ground::tilt_deg(x.attitude_rad[0], x.attitude_rad[1]))
        .fold(0.0, f64::max);
    Measured {
        result: if s.crashed {
            crate::ground::FlightOutcome::Crashed
        } else {
            crate::ground::FlightOutcome::Completed
        },
        crashed: s.crashed,
        flight_time_s: s.sim_time_s,
        max_tilt_deg: tilt,
        landing_ned_m: flight
            .samples
            .last()
            .map(|x| [x.pos_ned_m[0], x.pos_ned_m[1]]),
        releases: s
            .events
            .iter()
            .map(|e| ReleaseFigures {
                time_s: e.time_s,
                stations: e.stations.clone(),
                altitude_excursion_m: e.max_altitude_error_m,
                position_error_m: e.max_position_error_m,
                recovery_s: e.recovery_time_s,
            })
            .collect(),
        wall_s: 0.0,
    }
}

/// Runs `tests` on `jobs` threads; records under `out/<name>/`. Outcomes in the tests' order.
pub fn run_all(tests: &[FlightTest], jobs: usize, out: &Path) -> Result<Vec<Outcome>, String> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| e.to_string())?;
    let dirs = unique_dirs(tests, out);
    Ok(pool.install(|| {
        tests
            .par_iter()
            .zip(dirs.par_iter())
            .map(|(t, d)| run_one(t, d))
            .collect()
    }))
}

/// One records folder per test (a name used twice gets `-2`, ...).
fn unique_dirs(tests: &[FlightTest], out: &Path) -> Vec<PathBuf> {
    let mut seen: Vec<String> = Vec::new();
    tests
        .iter()
        .map(|t| {
            let clean: String = t
                .name
                .chars()
                .map(|c| {
                    if c.is_alphanumeric() || c == '-' || c == '_' {
                        c
                    } else {
                        '-'
                    }
                })
                .collect();
            let n = seen.iter().filter(|s| **s == clean).count();
            seen.push(clean.clone());
            if n == 0 {
                out.join(clean)
            } else {
                out.join(format!("{clean}-{}", n + 1))
            }
        })
        .collect()
}

/// The result table: one line per test with its figures, then each failed check.
#[must_use]
pub fn table(outcomes: &[Outcome]) -> String {
    let mut s = format!(
        "{:<28} {:<6} {:>9} {:>7} {:>8}  releases: altitude excursion / position error / recovery\n",
        "test", "result", "flight s", "tilt°", "wall s"
    );
    for o in outcomes {
        let m = &o.measured;
        let rel: Vec<String> = m
            .releases
            .iter()
            .map(|r| {
                let rec = r.recovery_s.map_or("never".into(), |v| format!("{v:.1} s"));
                format!(
                    "{} {:.3} m / {:.3} m / {rec}",
                    r.stations.join("+"),
                    r.altitude_excursion_m,
                    r.position_error_m
                )
            })
            .collect();
        s += &format!(
            "{:<28} {:<6} {:>9.1} {:>7.1} {:>8.1}  {}\n",
            o.test.name,
            if o.passed() { "PASS" } else { "FAIL" },
            m.flight_time_s,
            m.max_tilt_deg,
            m.wall_s,
            if rel.is_empty() {
                "-".into()
            } else {
                rel.join("; ")
            }
        );
        for c in o.checks.iter().filter(|c| !c.ok) {
            s += &format!("    failed {}: {}\n", c.what, c.detail);
        }
    }
    let failed = outcomes.iter().filter(|o| !o.passed()).count();
    s + &format!(
        "{} tests, {} passed, {failed} failed\n",
        outcomes.len(),
        outcomes.len() - failed
    )
}
