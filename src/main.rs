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

mod fly_cmd;
use fly_cmd::{FlyArgs, fly_command};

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
    /// The SITL: plant and autopilot in one process over UDP MAVLink, ground stations on
    /// 14550 (QGC, MAVProxy) and 14540 (MAVSDK), ports shifted by --instance.
    Run(RunCmdArgs),
    /// Fly a mission file (.plan or WPL 110 .waypoints) against a vehicle and record it:
    /// upload, read back, arm, start, follow until landed and disarmed. Exits non-zero with the
    /// reason in one line when the flight goes wrong.
    Fly(FlyArgs),
    /// The plant alone, behind its HIL socket (for an external autopilot).
    Plant(PlantArgs),
    /// The autopilot alone (for an external plant speaking the same HIL messages).
    Autopilot {
        #[command(flatten)]
        common: RunArgs,
    },
    /// Fly a scenario in-process (no sockets, deterministic) and write its records.
    Sim(SimArgs),
    /// Fly many variants of a scenario in parallel.
    Sweep {
        #[command(subcommand)]
        what: SweepCommand,
    },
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
struct RunCmdArgs {
    #[command(flatten)]
    common: RunArgs,
    /// Log every plant state to DIR/plant.csv.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Stop after this much simulated time, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Fly a built-in mission with two releases (no ground station needed) at the given
    /// speed-up and print simulated seconds per wall second.
    #[arg(long)]
    bench: bool,
}

#[derive(clap::Args)]
struct PlantArgs {
    #[command(flatten)]
    common: RunArgs,
    /// Where the autopilot's HIL socket is (default 127.0.0.1:4580+instance).
    #[arg(long)]
    autopilot: Option<std::net::SocketAddr>,
    /// Stop after this much simulated time, s.
    #[arg(long)]
    duration: Option<f64>,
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
    /// Only measure speed: fly the scenario repeatedly, write nothing, print simulated
    /// seconds per wall second.
    #[arg(long)]
    bench: bool,
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// Vehicle file (default: sitl/vehicles/paper.toml).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Sim time per wall time: a factor (1 = real time) or max.
    #[arg(long, default_value = "1")]
    speedup: vtol_sitl::plant_link::Speedup,
    /// Instance number: every port + N.
    #[arg(long, default_value_t = 0)]
    instance: u16,
    /// Home LAT,LON,ALT (degrees, degrees, m AMSL).
    #[arg(long, value_parser = parse_home)]
    home: Option<mission::geo::Geo>,
    /// Flight controller: cascade or paper.
    #[arg(long, default_value = "cascade")]
    controller: ControllerKind,
    /// HIL exchange rate, Hz.
    #[arg(long, default_value_t = 250)]
    hil_rate: u32,
    /// Report MAV_TYPE_VTOL_FIXEDROTOR in the heartbeat instead of QUADROTOR.
    #[arg(long)]
    vtol_type: bool,
    /// MAVLink 2 signing key of the ground links: 64 hex digits, or a passphrase (hashed
    /// with SHA-256, as MAVProxy's `signing setup`). With a key, only signed frames are obeyed.
    #[arg(long, value_parser = vtol_sitl::link::signing::parse_key, conflicts_with = "signing_key_file")]
    signing_key: Option<[u8; 32]>,
    /// Read the signing key (as --signing-key) from this file.
    #[arg(long)]
    signing_key_file: Option<PathBuf>,
}

impl RunArgs {
    /// The signing key, from --signing-key or --signing-key-file.
    fn signing_key(&self) -> anyhow::Result<Option<[u8; 32]>> {
        if let Some(k) = self.signing_key {
            return Ok(Some(k));
        }
        let Some(f) = &self.signing_key_file else {
            return Ok(None);
        };
        let text = std::fs::read_to_string(f)
            .with_context(|| format!("reading the signing key {}", f.display()))?;
        vtol_sitl::link::signing::parse_key(&text)
            .map(Some)
            .map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))
    }
}

fn parse_home(s: &str) -> Result<mission::geo::Geo, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected LAT,LON,ALT"))?;
    match v.as_slice() {
        [lat, lon, alt]
            if (-90.0..=90.0).contains(lat)
                && (-180.0..=180.0).contains(lon)
                && alt.is_finite() =>
        {
            Ok(mission::geo::Geo {
                lat_deg: *lat,
                lon_deg: *lon,
                alt_m: *alt,
            })
        }
        _ => Err(format!(
            "{s:?}: expected LAT,LON,ALT with -90<=LAT<=90, -180<=LON<=180"
        )),
    }
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?)
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Move the second release of SCENARIO to first + interval for each interval and report
    /// the error at the second release and the worst error after it.
    ReleaseInterval {
        scenario: PathBuf,
        #[arg(long, default_value_t = 5.0)]
        from: f64,
        #[arg(long, default_value_t = 60.0)]
        to: f64,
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
fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

fn parse_param(s: &str) -> Result<(String, f64), String> {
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

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Sim(a) => sim_command(a),
        Command::Sweep { what } => sweep_command(what),
        Command::Run(a) => run_command(a),
        Command::Fly(a) => fly_command(a),
        Command::Plant(a) => plant_command(a),
        Command::Autopilot { common } => autopilot_command(common),
        Command::Vehicle { file, json } => vehicle_command(file, json),
    }
}

fn sim_command(a: SimArgs) -> anyhow::Result<()> {
    let SimArgs {
        scenario,
        vehicle,
        controller,
        out,
        band,
        rate,
        params,
        bench,
    } = a;
    let (scenario, vehicle) = load_scenario(&scenario, vehicle)?;
    let mut opts = sim_options(&scenario, controller, band);
    opts.control_rate_hz = rate;
    opts.params = params.into_iter().collect();
    if bench {
        return write_stdout(&sim::bench(&scenario, &vehicle, &opts, 5)?.to_string());
    }
    let start = std::time::Instant::now();
    let mut flight = sim::fly(&scenario, &vehicle, &opts)?;
    flight.summary.wall_time_s = start.elapsed().as_secs_f64();
    let dir = out.unwrap_or_else(|| PathBuf::from(format!("flights/sim-{}", scenario.name)));
    records::write(&dir, &flight).with_context(|| format!("writing {}", dir.display()))?;
    vtol_sitl::records::plot::write_all(&dir, &flight)?;
    write_stdout(&format!(
        "{}  records: {}\n",
        records::table(&flight.summary),
        dir.display()
    ))?;
    Ok(())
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
    let bar = indicatif::ProgressBar::new(list.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} flights {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let result =
        vtol_sitl::sim::sweep::release_interval(&scenario, &vehicle, &opts, &list, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let text = if json {
        serde_json::to_string_pretty(&result).context("writing the result")? + "\n"
    } else {
        result.to_string()
    };
    write_stdout(&text)?;
    Ok(())
}

fn run_command(a: RunCmdArgs) -> anyhow::Result<()> {
    let RunCmdArgs {
        common,
        log,
        duration,
        bench,
    } = a;
    let vehicle = load_vehicle(common.vehicle.clone())?;
    let opts = vtol_sitl::run::RunOptions {
        vehicle,
        controller: common.controller,
        speedup: common.speedup,
        instance: common.instance,
        home: common.home.unwrap_or(mission::geo::DEFAULT_HOME),
        hil_rate_hz: common.hil_rate,
        duration_s: duration,
        log,
        vtol_type: common.vtol_type,
        bench,
        signing_key: common.signing_key()?,
    };
    eprintln!(
        "vtol-sitl run: instance {}, ground on udp 127.0.0.1:{} and :{} (speed-up {:?})",
        common.instance,
        14550 + common.instance,
        14540 + common.instance,
        common.speedup
    );
    if bench {
        write_stdout(&vtol_sitl::run::bench(&opts, 3)?.to_string())?;
    } else {
        runtime()?.block_on(vtol_sitl::run::run(opts))?;
    }
    Ok(())
}

fn plant_command(a: PlantArgs) -> anyhow::Result<()> {
    let PlantArgs {
        common,
        autopilot,
        duration,
    } = a;
    let vehicle = load_vehicle(common.vehicle.clone())?;
    let to = autopilot.unwrap_or_else(|| {
        vtol_sitl::link::task::LinkConfig::for_instance(common.instance).hil_bind
    });
    let home = common.home.unwrap_or(mission::geo::DEFAULT_HOME);
    runtime()?.block_on(vtol_sitl::run::plant_only(
        vehicle,
        common.instance,
        to,
        common.speedup,
        home,
        common.hil_rate,
        duration,
    ))?;
    Ok(())
}

fn autopilot_command(common: RunArgs) -> anyhow::Result<()> {
    let vehicle = load_vehicle(common.vehicle.clone())?;
    runtime()?.block_on(vtol_sitl::run::autopilot_only(
        &vehicle,
        common.controller,
        common.instance,
        common.vtol_type,
        common.signing_key()?,
    ))?;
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
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vtol-sitl: {e:#}");
            ExitCode::FAILURE
        }
    }
}
