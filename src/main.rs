//! The `vtol-sitl` command line: wiring only.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use mission::Scenario;
use sitl::airframe::{PAPER_VEHICLE_PATH, Vehicle};
use sitl::report::VehicleReport;
use vtol_sitl::control::ControllerKind;
use vtol_sitl::records;
use vtol_sitl::sim::{self, SimOptions};

mod bench_cmd;
mod fly_cmd;
mod montecarlo_cmd;
mod progress_cmd;
mod run_cmd;
mod test_cmd;
use fly_cmd::{FlyArgs, fly_command};
use run_cmd::{PlantArgs, RunCmdArgs, autopilot_command, plant_command, run_command};

#[derive(Parser)]
#[command(
    name = "vtol-sitl",
    version,
    about = "SITL autopilot for a payload-releasing VTOL UAV"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The SITL: plant and autopilot in one process over UDP MAVLink; as PX4's multi-vehicle
    /// SITL, every instance's ground link to 14550 (QGC, MAVProxy) and MAVSDK's to 14540 + N,
    /// system id N + 1 (instance N).
    Run(RunCmdArgs),
    /// Fly a mission file (.plan or WPL 110 .waypoints) against a vehicle and record it:
    /// upload, read back, arm, start, follow until landed and disarmed. Exits non-zero with the
    /// reason in one line when the flight goes wrong.
    Fly(FlyArgs),
    /// The plant alone, behind its HIL socket (for an external autopilot).
    Plant(PlantArgs),
    /// The autopilot alone (for an external plant speaking the same HIL messages).
    Autopilot(run_cmd::AutopilotArgs),
    /// Fly a scenario in-process (no sockets, deterministic) and write its records.
    Sim(SimArgs),
    /// Fly a scenario many times with its uncertain inputs drawn afresh each run (payload and
    /// airframe mass and CG, inertia, wind, release timing, sensor noise, parameters), in
    /// parallel, and write the distribution of what each release did: runs.csv,
    /// summary.json (percentiles, exceedance probabilities with 95 % intervals), plots.
    Montecarlo(montecarlo_cmd::MonteCarloArgs),
    /// This machine's figures: the floor of one HIL exchange, a plant step, `sim`, `run`'s
    /// lockstep, the main job and Monte Carlo, each beside the limit it is measured against.
    Bench(bench_cmd::BenchArgs),
    /// Fly many variants of a scenario in parallel.
    Sweep {
        #[command(subcommand)]
        what: SweepCommand,
    },
    /// Run flight tests (TOML files naming a mission or scenario and what must hold), in
    /// parallel: a table of the figures, JUnit XML, non-zero exit when any fails.
    Test(test_cmd::TestArgs),
    /// Fly many missions at once, each on its own spawned vehicle, and print one table.
    Fleet(test_cmd::FleetArgs),
    /// Mass properties, inertia and hover rotor speeds of a vehicle in every payload
    /// configuration (all attached, each single release, all released).
    Vehicle {
        /// Vehicle file; default: sitl/vehicles/paper.toml (the built-in copy when the file is
        /// not there).
        file: Option<PathBuf>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct SimArgs {
    /// Scenario file (mission/scenarios/*.toml).
    scenario: PathBuf,
    /// Vehicle file instead of the scenario's.
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Controller instead of the scenario's: cascade or paper.
    #[arg(long)]
    controller: Option<ControllerKind>,
    /// Where the records go (default: flights/sim-<scenario>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Position error band for the recovery time, m.
    #[arg(long, default_value_t = 0.05)]
    band: f64,
    /// Control rate, Hz.
    #[arg(long, default_value_t = 250)]
    rate: u32,
    /// Set an autopilot parameter, NAME=VALUE (repeatable).
    #[arg(long = "param", value_parser = parse_param)]
    params: Vec<(String, f64)>,
    /// Fly on the onboard estimator fed by the plant's sensors (as --param EST_MODE=1); the
    /// figures stay the true state's.
    #[arg(long)]
    estimator: bool,
    /// Only measure speed: fly the scenario repeatedly, write nothing, print simulated
    /// seconds per wall second.
    #[arg(long)]
    bench: bool,
    /// What must hold, NAME=VALUE as a flight test's [expect] (repeatable): exit 1 if not.
    /// A crash always exits 1.
    #[arg(long)]
    expect: Vec<String>,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Move the second release of SCENARIO to first + interval for each interval and report
    /// the error at the second release and the worst error after it.
    ReleaseInterval {
        /// The scenario (TOML, mission/scenarios/) with two releases: its first stays where
        /// it is, its second moves.
        scenario: PathBuf,
        /// The shortest interval between the two releases, s.
        #[arg(long, default_value_t = 5.0)]
        from: f64,
        /// The longest interval, s.
        #[arg(long, default_value_t = 60.0)]
        to: f64,
        /// The interval's step, s (one flight per interval).
        #[arg(long, default_value_t = 1.0)]
        step: f64,
        /// Vehicle file instead of the scenario's.
        #[arg(long)]
        vehicle: Option<PathBuf>,
        /// Controller instead of the scenario's: cascade or paper.
        #[arg(long)]
        controller: Option<ControllerKind>,
        /// Position error band, m.
        #[arg(long, default_value_t = 0.05)]
        band: f64,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
}

fn load_vehicle(file: Option<PathBuf>) -> anyhow::Result<Vehicle> {
    Ok(match file {
        Some(path) => Vehicle::load(&path)?,
        None if std::path::Path::new(PAPER_VEHICLE_PATH).exists() => {
            Vehicle::load(PAPER_VEHICLE_PATH)?
        }
        None => Vehicle::paper(),
    })
}

/// Writes to stdout; a closed pipe (`| head`) is not an error.
pub(crate) fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

pub(crate) fn parse_param(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: expected NAME=VALUE"))?;
    let v: f64 = value
        .trim()
        .parse()
        .map_err(|_| format!("{s:?}: {value:?} is not a number"))?;
    Ok((name.trim().to_string(), v))
}

/// The flight options from the command line's overrides.
fn sim_options(scenario: &Scenario, controller: Option<ControllerKind>, band: f64) -> SimOptions {
    let mut opts = SimOptions::for_scenario(scenario);
    if let Some(c) = controller {
        opts.controller = c;
    }
    opts.band_m = band;
    opts
}

/// Loads a scenario and its vehicle (or the one given instead).
fn load_scenario(
    path: &std::path::Path,
    vehicle: Option<PathBuf>,
) -> anyhow::Result<(Scenario, Vehicle)> {
    let scenario = Scenario::load(path)?;
    let vehicle = Vehicle::load(vehicle.as_deref().unwrap_or(&scenario.vehicle))?;
    Ok((scenario, vehicle))
}

/// Runs the command: `Ok(false)` when a flight failed its expectations (exit 1).
fn run(cli: Cli) -> anyhow::Result<bool> {
    let done = |r: anyhow::Result<()>| r.map(|()| true);
    match cli.command {
        Command::Sim(a) => sim_command(a),
        Command::Sweep { what } => done(sweep_command(what)),
        Command::Montecarlo(a) => done(montecarlo_cmd::montecarlo_command(a)),
        Command::Bench(a) => done(bench_cmd::bench_command(a)),
        Command::Run(a) => done(run_command(a)),
        Command::Fly(a) => fly_command(a),
        Command::Plant(a) => done(plant_command(a)),
        Command::Autopilot(a) => done(autopilot_command(a)),
        Command::Test(a) => test_cmd::test_command(a),
        Command::Fleet(a) => test_cmd::fleet_command(a),
        Command::Vehicle { file, json } => done(vehicle_command(file, json)),
    }
}

/// `--expect NAME=VALUE` (repeatable), as a flight test's `[expect]`.
fn parse_expect(list: &[String]) -> anyhow::Result<vtol_sitl::flighttest::Expect> {
    let mut e = vtol_sitl::flighttest::Expect::default();
    for kv in list {
        e.set(kv).map_err(anyhow::Error::msg)?;
    }
    Ok(e)
}

/// Checks `m` against `--expect`; prints each check that failed. `true` if all held.
fn expectations_hold(list: &[String], m: &vtol_sitl::flighttest::Measured) -> anyhow::Result<bool> {
    let failed: Vec<_> = parse_expect(list)?
        .check(m)
        .into_iter()
        .filter(|c| !c.ok)
        .collect();
    for c in &failed {
        eprintln!("vtol-sitl: expectation failed: {}: {}", c.what, c.detail);
    }
    Ok(failed.is_empty())
}

fn sim_command(a: SimArgs) -> anyhow::Result<bool> {
    let SimArgs {
        scenario,
        vehicle,
        controller,
        out,
        band,
        rate,
        params,
        estimator,
        bench,
        expect,
    } = a;
    parse_expect(&expect)?;
    let (scenario, vehicle) = load_scenario(&scenario, vehicle)?;
    let mut opts = sim_options(&scenario, controller, band);
    opts.control_rate_hz = rate;
    opts.params = params.into_iter().collect();
    if estimator {
        opts.params.insert("EST_MODE".into(), 1.0);
    }
    if bench {
        write_stdout(&sim::bench(&scenario, &vehicle, &opts, 5)?.to_string())?;
        return Ok(true);
    }
    let start = std::time::Instant::now();
    let mut flight = sim::fly(&scenario, &vehicle, &opts)?;
    flight.summary.wall_time_s = start.elapsed().as_secs_f64();
    let dir = match out {
        Some(d) => d,
        None => records::new_flight_dir(
            std::path::Path::new("flights"),
            &format!("sim-{}", scenario.name),
        )?,
    };
    records::write(&dir, &flight).with_context(|| format!("writing {}", dir.display()))?;
    vtol_sitl::records::plot::write_all(&dir, &flight)?;
    write_stdout(&format!(
        "{}  records: {}\n",
        records::table(&flight.summary),
        dir.display()
    ))?;
    let measured = vtol_sitl::flighttest::measure_sim(&flight);
    if flight.summary.crashed {
        eprintln!("vtol-sitl: sim: the vehicle crashed");
    }
    Ok(expectations_hold(&expect, &measured)? && !flight.summary.crashed)
}

fn sweep_command(what: SweepCommand) -> anyhow::Result<()> {
    let SweepCommand::ReleaseInterval {
        scenario,
        from,
        to,
        step,
        vehicle,
        controller,
        band,
        json,
    } = what;
    let (scenario, vehicle) = load_scenario(&scenario, vehicle)?;
    let opts = sim_options(&scenario, controller, band);
    let list = vtol_sitl::sim::sweep::intervals(from, to, step)?;
    let bar = progress_cmd::FlightProgress::new(
        list.len(),
        "sweep",
        "{bar:40} {pos}/{len} flights {elapsed}",
    );
    let result =
        vtol_sitl::sim::sweep::release_interval(&scenario, &vehicle, &opts, &list, &|| bar.inc())?;
    bar.finish();
    let text = if json {
        serde_json::to_string_pretty(&result).context("writing the result")? + "\n"
    } else {
        result.to_string()
    };
    write_stdout(&text)?;
    Ok(())
}

fn vehicle_command(file: Option<PathBuf>, json: bool) -> anyhow::Result<()> {
    let vehicle = load_vehicle(file)?;
    let report = VehicleReport::new(&vehicle);
    let text = if json {
        serde_json::to_string_pretty(&report).context("writing the report")? + "\n"
    } else {
        report.to_string()
    };
    write_stdout(&text)?;
    Ok(())
}

fn main() -> ExitCode {
    // Logs (warnings by default) on stderr; RUST_LOG=debug for more.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("vtol-sitl: {}", one_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes, each said once: an error whose message already quotes its source
/// (`cannot read: No such file or directory (os error 2)`) does not get it again.
fn one_line(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !out.contains(&c) {
            out.push_str(": ");
            out.push_str(&c);
        }
    }
    let busy = e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::AddrInUse)
    });
    if busy {
        out.push_str(
            " (another vehicle or SITL has this instance's ports: give another --instance N \
             (run: or --ports auto, free ones))",
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn a_cause_the_message_already_quotes_is_not_repeated() {
        #[derive(Debug, thiserror::Error)]
        #[error("x.toml: cannot read: {source}")]
        struct Read {
            source: std::io::Error,
        }
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone (os error 2)");
        let e = anyhow::Error::new(Read { source: io });
        assert_eq!(one_line(&e), "x.toml: cannot read: gone (os error 2)");
        let e = anyhow::Error::new(std::io::Error::other("inner")).context("outer");
        assert_eq!(one_line(&e), "outer: inner");
    }

    #[test]
    fn a_busy_port_suggests_another_instance() {
        let io = std::io::Error::new(std::io::ErrorKind::AddrInUse, "Address already in use");
        let e = anyhow::Error::new(io).context("HIL socket 127.0.0.1:4560");
        let said = one_line(&e);
        assert!(said.starts_with("HIL socket 127.0.0.1:4560: Address already in use"));
        assert!(said.contains("--instance"), "{said}");
    }
}
