//! `vtol-sitl run`, `plant` and `autopilot`: their arguments and commands.

use std::path::PathBuf;

use anyhow::Context;
use vtol_sitl::control::ControllerKind;

use super::{load_vehicle, write_stdout};
use sitl::airframe::Vehicle;

#[derive(clap::Args)]
pub(crate) struct RunCmdArgs {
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
    /// `instance`: the standard ports plus --instance; `auto`: every socket on a free port
    /// (any number of vehicles at once); the ports are printed as one JSON line on stdout.
    #[arg(long, value_enum, default_value = "instance")]
    ports: PortsArg,
    /// Where the ground endpoint sends first (a client listening there with udpin) instead
    /// of 127.0.0.1:14550; with --ports auto and without it, the vehicle answers whoever
    /// writes to it.
    #[arg(long)]
    ground_peer: Option<std::net::SocketAddr>,
    /// Where the API endpoint (MAVSDK) sends first, instead of 127.0.0.1:14540 + N.
    #[arg(long)]
    api_peer: Option<std::net::SocketAddr>,
    #[command(flatten)]
    hold: HoldArgs,
}

#[derive(Copy, Clone, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum PortsArg {
    Instance,
    Auto,
}

/// The ground hold: sim time waits while the vehicle is disarmed on the ground, so a flight
/// does not depend on how long the ground station took to set it up. Off by default, as PX4's
/// lockstep runs its clock from boot: real clients' flows (a few seconds of telemetry before
/// arming, offboard at any speed-up) need the streams running. `fly --spawn`, `test` and
/// `fleet` ask for it (reproducibility), and so may a user with `--hold`.
#[derive(clap::Args, Clone, Copy)]
pub(crate) struct HoldArgs {
    /// Hold sim time on the ground while disarmed (for reproducible flights; `fly --spawn` uses it).
    #[arg(long, conflicts_with = "no_hold")]
    hold: bool,
    /// Let sim time run from boot, as PX4's lockstep does (the default; kept for scripts).
    #[arg(long)]
    no_hold: bool,
}

impl HoldArgs {
    /// On only with --hold (a timed run's clock runs unless --hold, as any other now; a held
    /// clock would never reach the end of a run nobody arms).
    pub(crate) fn resolve(self, _duration: Option<f64>) -> bool {
        self.hold && !self.no_hold
    }
}

#[derive(clap::Args)]
pub(crate) struct PlantArgs {
    #[command(flatten)]
    common: PlantOpts,
    /// Where the autopilot's HIL socket is (default 127.0.0.1:4580+instance).
    #[arg(long)]
    autopilot: Option<std::net::SocketAddr>,
    /// Stop after this much simulated time, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Serve PX4's simulator protocol instead: listen on TCP 4560+instance for a PX4 SITL
    /// build (simulator_mavlink), HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION out,
    /// HIL_ACTUATOR_CONTROLS in, lockstep (see the README's "PX4 against this plant").
    #[arg(long)]
    px4: bool,
}

/// The plant's options (`plant`, `run`).
#[derive(clap::Args, Clone)]
pub(crate) struct PlantOpts {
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
    /// HIL exchange rate, Hz.
    #[arg(long, default_value_t = 250)]
    hil_rate: u32,
    /// Wind instead of the vehicle file's: N,E,D m/s [,GUST m/s [,SEED]].
    #[arg(long, value_parser = parse_wind)]
    wind: Option<sitl::wind::WindParams>,
}

/// The autopilot's options (`run`, `autopilot`): not `plant`'s, which has no autopilot.
#[derive(clap::Args, Clone)]
pub(crate) struct AutopilotOpts {
    /// Flight controller: cascade or paper.
    #[arg(long, default_value = "cascade")]
    controller: ControllerKind,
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

/// `autopilot`'s arguments: the vehicle it is told about, its ports and its own options; the
/// plant's (speed-up, home, wind, HIL rate) belong to whoever runs the plant.
#[derive(clap::Args)]
pub(crate) struct AutopilotArgs {
    /// Vehicle file the autopilot's parameters are set from (mass, inertia, rotors, battery,
    /// as a PX4 airframe file sets them; default: sitl/vehicles/paper.toml).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Instance number: every port + N.
    #[arg(long, default_value_t = 0)]
    instance: u16,
    #[command(flatten)]
    autopilot: AutopilotOpts,
    #[command(flatten)]
    hold: HoldArgs,
}

/// `run`'s options: the plant's and the autopilot's.
#[derive(clap::Args, Clone)]
pub(crate) struct RunArgs {
    #[command(flatten)]
    plant: PlantOpts,
    #[command(flatten)]
    autopilot: AutopilotOpts,
}

pub(crate) fn parse_wind(s: &str) -> Result<sitl::wind::WindParams, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected N,E,D[,GUST[,SEED]]"))?;
    let ok = v.iter().all(|x| x.is_finite()) && (3..=5).contains(&v.len());
    if !ok || v[..3].iter().any(|x| x.abs() > 100.0) || v.get(3).is_some_and(|g| *g < 0.0) {
        return Err(format!(
            "{s:?}: expected N,E,D[,GUST[,SEED]], |wind| <= 100 m/s, GUST >= 0"
        ));
    }
    Ok(sitl::wind::WindParams {
        velocity_ned_mps: nalgebra::Vector3::new(v[0], v[1], v[2]),
        gust_intensity_mps: v.get(3).copied().unwrap_or(0.0),
        seed: v.get(4).map_or(1, |x| *x as u64),
        ..sitl::wind::WindParams::default()
    })
}

impl PlantOpts {
    /// The vehicle file (or the default), with --wind.
    fn vehicle(&self) -> anyhow::Result<Vehicle> {
        let mut v = load_vehicle(self.vehicle.clone())?;
        if let Some(w) = self.wind {
            v.wind = w;
        }
        Ok(v)
    }
}

impl AutopilotOpts {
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

pub(crate) fn parse_home(s: &str) -> Result<mission::geo::Geo, String> {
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

pub(crate) fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?)
}

pub(crate) fn run_command(a: RunCmdArgs) -> anyhow::Result<()> {
    let RunCmdArgs {
        common,
        log,
        duration,
        bench,
        ports,
        ground_peer,
        api_peer,
        hold,
    } = a;
    let vehicle = common.plant.vehicle()?;
    let ports = match ports {
        PortsArg::Instance if ground_peer.is_some() || api_peer.is_some() => {
            vtol_sitl::run::Ports::InstancePeers {
                instance: common.plant.instance,
                gcs_peer: ground_peer,
                api_peer,
            }
        }
        PortsArg::Instance => vtol_sitl::run::Ports::Instance(common.plant.instance),
        PortsArg::Auto => vtol_sitl::run::Ports::Auto {
            gcs_peer: ground_peer,
            api_peer,
        },
    };
    let opts = vtol_sitl::run::RunOptions {
        vehicle,
        controller: common.autopilot.controller,
        speedup: common.plant.speedup,
        ports,
        hold_on_ground: hold.resolve(duration),
        on_bound: Some(print_ports),
        home: common.plant.home.unwrap_or(mission::geo::DEFAULT_HOME),
        hil_rate_hz: common.plant.hil_rate,
        duration_s: duration,
        log,
        vtol_type: common.autopilot.vtol_type,
        bench,
        signing_key: common.autopilot.signing_key()?,
    };
    if bench {
        write_stdout(&vtol_sitl::run::bench(&opts, 3)?.to_string())?;
    } else {
        runtime()?.block_on(vtol_sitl::run::run(opts))?;
    }
    Ok(())
}

pub(crate) fn plant_command(a: PlantArgs) -> anyhow::Result<()> {
    let PlantArgs {
        common,
        autopilot,
        duration,
        px4,
    } = a;
    let vehicle = common.vehicle()?;
    if px4 {
        let home = common.home.unwrap_or(mission::geo::DEFAULT_HOME);
        runtime()?.block_on(vtol_sitl::plant_link::px4::run_px4(
            vehicle,
            common.instance,
            common.speedup,
            home,
            common.hil_rate,
            duration,
            |at| eprintln!("vtol-sitl plant: PX4 simulator protocol on tcp {at}: waiting for PX4"),
        ))?;
        return Ok(());
    }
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

/// `run`'s start-up line: the ports, as one JSON line on stdout (for scripts and `fly
/// --spawn`), and in words on stderr.
pub(crate) fn print_ports(p: &vtol_sitl::run::BoundPorts) {
    let peer =
        |p: Option<std::net::SocketAddr>| p.map_or("whoever writes".into(), |a| a.to_string());
    eprintln!(
        "vtol-sitl run: ground on udp {} (sending to {}), API on {} (sending to {})",
        p.ground,
        peer(p.ground_peer),
        p.api,
        peer(p.api_peer)
    );
    match serde_json::to_string(p) {
        Ok(line) => {
            if let Err(e) = write_stdout(&(line + "\n")) {
                tracing::warn!(error = %e, "the ports line was not written");
            }
        }
        Err(e) => tracing::warn!(error = %e, "the ports line was not written"),
    }
}

pub(crate) fn autopilot_command(a: AutopilotArgs) -> anyhow::Result<()> {
    let vehicle = load_vehicle(a.vehicle.clone())?;
    runtime()?.block_on(vtol_sitl::run::autopilot_only(
        &vehicle,
        a.autopilot.controller,
        a.instance,
        a.autopilot.vtol_type,
        a.autopilot.signing_key()?,
        a.hold.resolve(None),
    ))?;
    Ok(())
}
