//! `vtol-sitl run`, `plant` and `autopilot`: the two sides over UDP MAVLink, in one process
//! (one current-thread tokio runtime: both tasks on one thread, so a HIL round trip is a few
//! microseconds) or each on its own.
//!
//! Ports (shifted by `--instance N`): plant 4560, autopilot HIL 4580; ground endpoints
//! 18570 → 14550 (QGC, MAVProxy: not shifted, as PX4's multi-vehicle SITL sends every
//! instance there, told apart by MAV_SYS_ID = N + 1) and 14580 → 14540 (MAVSDK).

use std::net::SocketAddr;
use std::path::PathBuf;

use mission::geo::Geo;
use mission::items::validate;
use sitl::{Plant, State};
use tokio::sync::watch;

use crate::control::ControllerKind;
use crate::link::frame::text_of;
use crate::link::hil::{
    decode_actuators, decode_notice, decode_state, encode_notice, encode_outputs,
};
use crate::link::task::{LinkConfig, LinkError, LinkSockets, serve};
use crate::params::ParamError;
use crate::plant_link::{
    self, HilConfig, HilError, SensorLink, Speedup, actuator_command, notices, state_messages,
};
use crate::sim::params_for_vehicle;
use crate::time::SimTime;
use crate::vehicle::{Mode, Snapshot, Vehicle, VehicleCommand};

mod bench;
pub use bench::{RunBench, bench, bench_mission};

/// Options of `run` (and of the two halves).
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub vehicle: sitl::Vehicle,
    pub controller: ControllerKind,
    pub speedup: Speedup,
    pub home: Geo,
    pub hil_rate_hz: u32,
    pub duration_s: Option<f64>,
    pub log: Option<PathBuf>,
    pub vtol_type: bool,
    /// Fly the built-in two-release mission with no ground station and report the speed.
    pub bench: bool,
    /// MAVLink 2 signing key of the ground links (`None`: off).
    pub signing_key: Option<[u8; 32]>,
    /// Where the sockets are: the instance's standard ports, or free ones.
    pub ports: Ports,
    /// The ground hold ([`crate::link::hold`]): sim time waits while disarmed on the ground.
    pub hold_on_ground: bool,
    /// Told the ports once every socket is bound (`run` prints them as one JSON line).
    pub on_bound: Option<fn(&BoundPorts)>,
}

/// Which ports a run uses.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Ports {
    /// The standard ports plus `--instance N` (PX4's 14550 / 14540 for instance 0). Instances
    /// 10, 20, 30 or 40 apart share ports: for many vehicles, use `Auto`.
    Instance(u16),
    /// The instance's ports, the ground endpoints sending first to these peers instead of the
    /// standard ones (`None`: the standard one): `run --instance N --ground-peer ADDR`.
    InstancePeers {
        instance: u16,
        gcs_peer: Option<SocketAddr>,
        api_peer: Option<SocketAddr>,
    },
    /// Every socket on a free port; the ground endpoints send first to these peers (if any),
    /// else only to whoever writes to them.
    Auto {
        gcs_peer: Option<SocketAddr>,
        api_peer: Option<SocketAddr>,
    },
}

/// The ports a run bound, as `run` prints them (one JSON line on stdout).
#[derive(Copy, Clone, Debug, PartialEq, serde::Serialize)]
pub struct BoundPorts {
    /// The ground endpoint (QGC, MAVProxy, pymavlink: `udpout:` here, or listen on its peer).
    pub ground: SocketAddr,
    /// The API endpoint (MAVSDK).
    pub api: SocketAddr,
    /// Where the ground endpoint sends first (`udpin:` there), if anywhere.
    pub ground_peer: Option<SocketAddr>,
    pub api_peer: Option<SocketAddr>,
    pub autopilot_hil: SocketAddr,
    pub plant_hil: SocketAddr,
}

/// Ports of an instance.
#[must_use]
pub fn plant_addr(instance: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], plant_link::PLANT_PORT_BASE + instance))
}

/// What a run did.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RunSummary {
    pub sim_s: f64,
    pub wall_s: f64,
    pub final_state: State,
    /// The vehicle when the run ended.
    pub vehicle: Snapshot,
}

/// The autopilot for `run` and [`fly_direct`]: parameters from the vehicle; with `bench`, the
/// bench mission loaded in MISSION mode, arming at the first state.
fn autopilot_for(opts: &RunOptions) -> Result<Vehicle, RunError> {
    let mut params = params_for_vehicle(&opts.vehicle, opts.controller)?;
    // PX4's multi-vehicle SITL: instance N is system N + 1.
    if let Ports::Instance(n) | Ports::InstancePeers { instance: n, .. } = opts.ports {
        params.set("MAV_SYS_ID", f64::from(n) + 1.0)?;
    }
    let mut v = Vehicle::new(params)?;
    if opts.bench {
        let raw = bench_mission(&opts.home);
        let items = validate(&raw).map_err(|(s, e)| RunError::Bench(format!("item {s}: {e}")))?;
        let setup = [
            VehicleCommand::SetMission {
                items,
                plan_id: mission::items::plan_id(&raw),
            },
            VehicleCommand::SetMode(Mode::Mission),
        ];
        for c in setup {
            v.apply(c).map_err(|e| RunError::Bench(e.to_string()))?;
        }
        v.arm_when_ready();
    }
    Ok(v)
}

/// Why `run`, `plant` or `autopilot` stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("bench mission: {0}")]
    Bench(String),
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Hil(#[from] HilError),
    #[error("log {path}: {source}")]
    Log {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("interrupted")]
    Interrupted,
    #[error("a SITL task ended abnormally: {0}")]
    Task(tokio::task::JoinError),
    #[error("tokio runtime: {0}")]
    Runtime(#[source] std::io::Error),
}

fn log_line(s: &State) -> String {
    let q = s.attitude;
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
        s.time_us,
        s.pos_ned_m.x,
        s.pos_ned_m.y,
        s.pos_ned_m.z,
        s.vel_ned_mps.x,
        s.vel_ned_mps.y,
        s.vel_ned_mps.z,
        q.w,
        q.i,
        q.j,
        q.k,
        s.attached.bits(),
        u8::from(s.on_ground)
    )
}

fn open_log(opts: &RunOptions) -> Result<Option<std::io::BufWriter<std::fs::File>>, RunError> {
    use std::io::Write;
    let Some(dir) = &opts.log else {
        return Ok(None);
    };
    let path = dir.join("plant.csv");
    let err = |source| RunError::Log {
        path: path.clone(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(err)?;
    let mut l = std::io::BufWriter::new(std::fs::File::create(&path).map_err(err)?);
    l.write_all(b"time_us,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,attached,on_ground\n")
        .map_err(err)?;
    Ok(Some(l))
}

/// Binds the plant's and the autopilot's sockets (both before either starts: lockstep from
/// t = 0) and tells `opts.on_bound` where they are.
async fn bind_all(
    opts: &RunOptions,
) -> Result<(LinkConfig, LinkSockets, tokio::net::UdpSocket), RunError> {
    let (base, plant_bind) = match opts.ports {
        Ports::Instance(n) => (LinkConfig::for_instance(n), plant_addr(n)),
        Ports::InstancePeers {
            instance,
            gcs_peer,
            api_peer,
        } => (
            LinkConfig::for_instance(instance).with_peers(gcs_peer, api_peer),
            plant_addr(instance),
        ),
        Ports::Auto { gcs_peer, api_peer } => (
            LinkConfig::auto(gcs_peer, api_peer),
            SocketAddr::from(([127, 0, 0, 1], 0)),
        ),
    };
    let plant_socket = plant_link::bind(plant_bind).await?;
    let plant_at = plant_socket.local_addr().unwrap_or(plant_bind);
    let mut link = LinkConfig {
        vtol_type: opts.vtol_type,
        // The autopilot answers only its plant.
        plant: Some(plant_at),
        signing_key: opts.signing_key,
        hold_on_ground: opts.hold_on_ground,
        ..base
    };
    let sockets = LinkSockets::bind(&link).await?;
    // A socket bound to every address is reached at loopback.
    let at = |s: &tokio::net::UdpSocket, f: SocketAddr| {
        let mut a = s.local_addr().unwrap_or(f);
        if a.ip().is_unspecified() {
            a.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
        }
        a
    };
    link.hil_bind = at(&sockets.hil, link.hil_bind);
    let bound = BoundPorts {
        ground: at(&sockets.gcs, link.gcs_bind),
        api: at(&sockets.api, link.api_bind),
        ground_peer: link.gcs_peer,
        api_peer: link.api_peer,
        autopilot_hil: link.hil_bind,
        plant_hil: plant_at,
    };
    if let Some(f) = opts.on_bound {
        f(&bound);
    }
    Ok((link, sockets, plant_socket))
}

/// Runs the plant and the autopilot in this thread until the duration, the bench mission's
/// end, or Ctrl-C.
pub async fn run(opts: RunOptions) -> Result<RunSummary, RunError> {
    let v = autopilot_for(&opts)?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let (link, sockets, plant_socket) = bind_all(&opts).await?;
    let hil = HilConfig {
        autopilot: link.hil_bind,
        rate_hz: opts.hil_rate_hz,
        speedup: opts.speedup,
        home: opts.home,
        duration_s: opts.duration_s,
        lockstep_from_start: true,
    };
    let mut log = open_log(&opts)?;
    let plant = Plant::new(opts.vehicle.clone());
    let bench = opts.bench;
    let start = std::time::Instant::now();
    let stop_plant = stop_tx.clone();
    let mut armed_once = false;
    let plant_task = async move {
        let r = plant_link::serve(plant, plant_socket, hil, stop_rx.clone(), |s| {
            if let Some(l) = &mut log {
                use std::io::Write;
                if let Err(e) = l.write_all(log_line(s).as_bytes()) {
                    tracing::warn!(error = %e, "plant log write failed");
                }
            }
            // The bench ends when the mission has landed the vehicle.
            if bench && !s.on_ground {
                armed_once = true;
            }
            if bench && armed_once && s.on_ground && s.attached.is_empty() {
                let _ = stop_plant.send(true);
            }
        })
        .await;
        if let Some(l) = &mut log {
            use std::io::Write;
            if let Err(e) = l.flush() {
                tracing::warn!(error = %e, "plant log flush failed");
            }
        }
        // The autopilot stops with the plant.
        let _ = stop_plant.send(true);
        r
    };
    let autopilot_task = serve(v, sockets, link, stop_tx.subscribe());
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::warn!(error = %e, "no Ctrl-C handler");
            std::future::pending::<()>().await;
        }
    };
    // Two tasks, not one joined future: the plant yields after sending each state so that the
    // autopilot's task runs first and the answer is waiting when the plant reads (a joined
    // future would poll the plant's receive first, find nothing, and wait for the reactor).
    let plant_task = tokio::spawn(plant_task);
    let autopilot_task = tokio::spawn(autopilot_task);
    let (plant_res, ap_res) = tokio::select! {
        r = async { tokio::join!(plant_task, autopilot_task) } => r,
        () = ctrl_c => return Err(RunError::Interrupted),
    };
    let summary = plant_res.map_err(RunError::Task)??;
    let link = ap_res.map_err(RunError::Task)??;
    Ok(RunSummary {
        sim_s: summary.final_state.time_us as f64 * 1e-6,
        wall_s: start.elapsed().as_secs_f64(),
        final_state: summary.final_state,
        vehicle: link.vehicle,
    })
}

/// `vtol-sitl plant`: the plant alone, for an external autopilot.
pub async fn plant_only(
    vehicle: sitl::Vehicle,
    instance: u16,
    autopilot: SocketAddr,
    speedup: Speedup,
    home: Geo,
    rate_hz: u32,
    duration_s: Option<f64>,
) -> Result<State, RunError> {
    let (tx, rx) = watch::channel(false);
    let hil = HilConfig {
        autopilot,
        rate_hz,
        speedup,
        home,
        duration_s,
        lockstep_from_start: false,
    };
    let socket = plant_link::bind(plant_addr(instance)).await?;
    let task = plant_link::serve(Plant::new(vehicle), socket, hil, rx, |_| {});
    tokio::select! {
        r = task => Ok(r?.final_state),
        _ = tokio::signal::ctrl_c() => { let _ = tx.send(true); Err(RunError::Interrupted) }
    }
}

/// `vtol-sitl autopilot`: the autopilot alone, against an external plant.
pub async fn autopilot_only(
    vehicle: &sitl::Vehicle,
    controller: ControllerKind,
    instance: u16,
    vtol_type: bool,
    signing_key: Option<[u8; 32]>,
    hold_on_ground: bool,
) -> Result<(), RunError> {
    let v = Vehicle::new(params_for_vehicle(vehicle, controller)?)?;
    let (tx, rx) = watch::channel(false);
    let link = LinkConfig {
        vtol_type,
        signing_key,
        hold_on_ground,
        ..LinkConfig::for_instance(instance)
    };
    let sockets = LinkSockets::bind(&link).await?;
    tokio::select! {
        r = serve(v, sockets, link, rx) => { r?; Ok(()) }
        _ = tokio::signal::ctrl_c() => { let _ = tx.send(true); Ok(()) }
    }
}

/// The same flight as `run --bench`, with no sockets: the plant's state, the autopilot's
/// outputs and the plant's notices go through the same HIL codec, in the same order, so it
/// must match `run` to the bit, crashes included. Returns every plant state (as `run --log`
/// writes them) and the vehicle at the end.
pub fn fly_direct(opts: &RunOptions) -> Result<DirectFlight, RunError> {
    fly_direct_with(opts, &[])
}

/// [`fly_direct`] with parameters set on the autopilot before the flight (`EST_MODE` 1, say).
///
/// # Errors
/// As [`fly_direct`], and a parameter the table refuses.
pub fn fly_direct_with(
    opts: &RunOptions,
    params: &[(&str, f64)],
) -> Result<DirectFlight, RunError> {
    use mavlink::dialects::common::MavMessage;
    let mut v = autopilot_for(opts)?;
    for (name, value) in params {
        v.apply(VehicleCommand::SetParam {
            name: (*name).to_string(),
            value: *value,
        })
        .map_err(|e| RunError::Bench(format!("{name}: {e}")))?;
    }
    let mut plant = Plant::new(opts.vehicle.clone());
    let mut sensors = SensorLink::new(plant.vehicle(), &opts.home, opts.hil_rate_hz);
    let dt_us = u64::from(1_000_000 / opts.hil_rate_hz);
    let end_us = opts.duration_s.map(|d| (d * 1e6) as u64);
    let mut state = plant.state();
    let mut out = Vec::new();
    let mut flown = Vec::new();
    let mut flew = false;
    loop {
        if end_us.is_some_and(|e| state.time_us >= e) {
            break;
        }
        // The datagram `run`'s plant sends, taken in the order the link task takes it.
        let mut outputs = None;
        for m in state_messages(&mut sensors, &state, &opts.home) {
            match m {
                MavMessage::HIL_STATE_QUATERNION(msg) => {
                    v.set_origin(Geo::from_int(msg.lat, msg.lon, msg.alt));
                    let origin = v.home();
                    let o = v.step(decode_state(&msg, &origin), SimTime::from_us(msg.time_usec));
                    outputs = Some((o, msg.time_usec));
                }
                m => crate::link::hil_sensor::feed(&mut v, &m),
            }
        }
        let Some((o, time_usec)) = outputs else {
            break;
        };
        let snap = v.snapshot();
        flown.extend(snap.state);
        let act = encode_outputs(&o, snap.rotor_speed_max_radps, time_usec, snap.armed);
        let cmd = actuator_command(&decode_actuators(&act), plant.vehicle());
        let before = state;
        state = plant.step(&cmd, dt_us);
        out.push(state);
        for n in notices(&before, &state, plant.vehicle()) {
            if let MavMessage::STATUSTEXT(t) = encode_notice(&n)
                && let Some(n) = decode_notice(&text_of(&t.text))
            {
                v.on_notice(n);
            }
        }
        v.take_events();
        flew |= !state.on_ground;
        if opts.bench && flew && state.on_ground && state.attached.is_empty() {
            break;
        }
    }
    Ok(DirectFlight {
        states: out,
        flown,
        vehicle: v.snapshot(),
    })
}

/// What [`fly_direct`] flew.
#[derive(Clone, Debug)]
pub struct DirectFlight {
    /// Every plant state.
    pub states: Vec<State>,
    /// What the vehicle flew on at each step (the estimate, on the estimator): `flown[k]` is
    /// its view of the plant state before `states[k]` (`states[k - 1]`, the start for 0).
    pub flown: Vec<crate::control::VehicleState>,
    /// The vehicle at the end.
    pub vehicle: Snapshot,
}

/// A plant state as `run --log` writes it.
#[must_use]
pub fn log_row(s: &State) -> String {
    log_line(s)
}
