//! `vtol-sitl test` and `vtol-sitl fleet`: flight tests and many missions, in parallel
//! (the library side is `vtol_sitl::flighttest`).

use std::path::PathBuf;

use anyhow::Context;
use vtol_sitl::flighttest::{self, FlightTest};

use super::write_stdout;

/// `vtol-sitl test`'s arguments.
#[derive(clap::Args)]
pub(crate) struct TestArgs {
    /// Test files (TOML) or folders of them.
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Flights at once (default: the number of CPUs).
    #[arg(long)]
    jobs: Option<usize>,
    /// Write a JUnit XML report here.
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Records folder (default flights/test-<time>/), one subfolder per test.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// `vtol-sitl fleet`'s arguments.
#[derive(clap::Args)]
pub(crate) struct FleetArgs {
    /// Mission files, each flown on its own spawned vehicle.
    #[arg(required = true)]
    missions: Vec<PathBuf>,
    /// Flights at once (default: the number of CPUs).
    #[arg(long)]
    jobs: Option<usize>,
    /// Each vehicle's speed-up (a factor or max).
    #[arg(long, default_value = "max")]
    speedup: String,
    /// Write a JUnit XML report here.
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Records folder (default flights/fleet-<time>/), one subfolder per mission.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn jobs(j: Option<usize>) -> usize {
    j.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, usize::from))
}

fn run(
    suite: &str,
    tests: &[FlightTest],
    jobs: usize,
    out: Option<PathBuf>,
    junit: Option<PathBuf>,
) -> anyhow::Result<bool> {
    let out = match out {
        Some(o) => o,
        None => vtol_sitl::records::new_flight_dir(std::path::Path::new("flights"), suite)?,
    };
    let start = std::time::Instant::now();
    let outcomes = flighttest::run_all(tests, jobs, &out).map_err(anyhow::Error::msg)?;
    let wall = start.elapsed().as_secs_f64();
    let sim: f64 = outcomes.iter().map(|o| o.measured.flight_time_s).sum();
    write_stdout(&format!(
        "{}{:.1} s wall, {jobs} at once: {:.0} simulated s per wall s in all; records: {}\n",
        flighttest::table(&outcomes),
        wall,
        sim / wall.max(1e-9),
        out.display()
    ))?;
    if let Some(j) = junit {
        std::fs::write(&j, flighttest::junit::report(suite, &outcomes))
            .with_context(|| format!("writing {}", j.display()))?;
    }
    Ok(outcomes.iter().all(flighttest::Outcome::passed))
}

/// Runs the tests; `Ok(false)` when any failed.
pub(crate) fn test_command(a: TestArgs) -> anyhow::Result<bool> {
    let tests = flighttest::collect(&a.paths).map_err(anyhow::Error::msg)?;
    run("test", &tests, jobs(a.jobs), a.out, a.junit)
}

/// Flies the missions; `Ok(false)` when any did not complete.
pub(crate) fn fleet_command(a: FleetArgs) -> anyhow::Result<bool> {
    for m in &a.missions {
        mission::files::MissionFile::load(m)?;
    }
    let tests: Vec<FlightTest> = a
        .missions
        .iter()
        .map(|m| FlightTest::of_mission(m, &a.speedup))
        .collect();
    run("fleet", &tests, jobs(a.jobs), a.out, a.junit)
}
