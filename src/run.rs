//! `vtol-sitl run`, `plant` and `autopilot`: the two sides over UDP MAVLink, in one process
//! (one current-thread tokio runtime: both tasks on one thread, so a HIL round trip is a few
//! microseconds) or each on its own.
//!
//! Ports (all shifted by `--instance N`): plant 4560, autopilot HIL 4580; ground endpoints
//! 18570 → 14550 (QGC, MAVProxy) and 14580 → 14540 (MAVSDK).

use std::net::SocketAddr;
use std::path::PathBuf;

use mission::items::{RawItem, validate};
use sitl::geo::Geo;
use sitl::hil::{HilConfig, Speedup};
use sitl::{Plant, State, Vehicle};
use tokio::sync::watch;

use crate::autopilot::{Autopilot, Mode};
use crate::control::ControllerKind;
use crate::link::task::{LinkConfig, serve};
use crate::sim::params_for_vehicle;

/// Options of `run` (and of the two halves).
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub vehicle: Vehicle,
    pub controller: ControllerKind,
    pub speedup: Speedup,
    pub instance: u16,
    pub home: Geo,
    pub hil_rate_hz: u32,
    pub duration_s: Option<f64>,
    pub log: Option<PathBuf>,
    pub vtol_type: bool,
    /// Fly the built-in two-release mission with no ground station and report the speed.
    pub bench: bool,
}

/// Ports of an instance.
#[must_use]
pub fn plant_addr(instance: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], sitl::hil::PLANT_PORT_BASE + instance))
}

/// What a run did.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RunSummary {
    pub sim_s: f64,
    pub wall_s: f64,
    pub final_state: State,
}

/// The autopilot for `run` and [`fly_direct`]: parameters from the vehicle; with `bench`, the
/// bench mission loaded in MISSION mode, arming at the first state.
fn autopilot_for(opts: &RunOptions) -> anyhow::Result<Autopilot> {
    let params = params_for_vehicle(&opts.vehicle, opts.controller)?;
    let mut ap = Autopilot::new(params)?;
    if opts.bench {
        let items = validate(&bench_mission(&opts.home))
            .map_err(|(s, e)| anyhow::anyhow!("bench mission item {s}: {e}"))?;
        ap.set_mission(items);
        ap.mode = Mode::Mission;
        ap.arm_when_ready = true;
    }
    Ok(ap)
}

/// The mission `run --bench` flies: take off to 20 m, a waypoint 30 m north, release right,
/// 10 s, release left, land.
#[must_use]
pub fn bench_mission(home: &Geo) -> Vec<RawItem> {
    let north = home.offset(&nalgebra::Vector3::new(30.0, 0.0, 0.0));
    let (lat, lon, _) = north.to_int();
    let item =
        |seq: u16, command: u16, frame: u8, params: [f32; 4], x: i32, y: i32, z: f32| RawItem {
            seq,
            frame,
            command,
            current: 0,
            autocontinue: 1,
            params,
            x,
            y,
            z,
        };
    vec![
        item(0, 22, 3, [0.0; 4], 0, 0, 20.0),
        item(1, 16, 3, [2.0, 0.0, 0.0, 0.0], lat, lon, 20.0),
        item(2, 183, 2, [9.0, 1900.0, 0.0, 0.0], 0, 0, 0.0),
        item(3, 93, 2, [10.0, 0.0, 0.0, 0.0], 0, 0, 0.0),
        item(4, 183, 2, [10.0, 1900.0, 0.0, 0.0], 0, 0, 0.0),
        item(5, 21, 3, [0.0; 4], 0, 0, 0.0),
    ]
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

/// Runs the plant and the autopilot in this thread until the duration, the bench mission's
/// end, or Ctrl-C.
pub async fn run(opts: RunOptions) -> anyhow::Result<RunSummary> {
    let ap = autopilot_for(&opts)?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let link = LinkConfig {
        vtol_type: opts.vtol_type,
        ..LinkConfig::for_instance(opts.instance)
    };
    let hil = HilConfig {
        bind: plant_addr(opts.instance),
        autopilot: link.hil_bind,
        rate_hz: opts.hil_rate_hz,
        speedup: opts.speedup,
        home: opts.home,
        duration_s: opts.duration_s,
        lockstep_from_start: true,
    };
    let mut log = match &opts.log {
        Some(dir) => {
            std::fs::create_dir_all(dir)?;
            Some(std::io::BufWriter::new(std::fs::File::create(
                dir.join("plant.csv"),
            )?))
        }
        None => None,
    };
    if let Some(l) = &mut log {
        use std::io::Write;
        l.write_all(b"time_us,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,attached,on_ground\n")?;
    }
    let plant = Plant::new(opts.vehicle.clone());
    let bench = opts.bench;
    let start = std::time::Instant::now();
    let stop_plant = stop_tx.clone();
    let mut armed_once = false;
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let plant_rx = stop_rx.clone();
    let plant_task = async move {
        // The plant starts once the autopilot's sockets are there: lockstep from t = 0.
        let _ = ready_rx.await;
        let r = sitl::hil::serve(plant, hil, plant_rx, |s| {
            if let Some(l) = &mut log {
                use std::io::Write;
                let _ = l.write_all(log_line(s).as_bytes());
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
            let _ = l.flush();
        }
        r
    };
    let mut ap_opt = Some(ap);
    let autopilot_task = async {
        let ap = ap_opt.take().ok_or_else(|| anyhow::anyhow!("autopilot"))?;
        serve_until_stopped(ap, link, stop_rx.clone(), ready_tx).await
    };
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
        let _ = stop_tx.send(true);
    };
    let result = tokio::select! {
        r = async { tokio::join!(plant_task, autopilot_task) } => r,
        () = ctrl_c => return Err(anyhow::anyhow!("interrupted")),
    };
    let (plant_res, ap_res) = result;
    let summary = plant_res?;
    ap_res?;
    Ok(RunSummary {
        sim_s: summary.final_state.time_us as f64 * 1e-6,
        wall_s: start.elapsed().as_secs_f64(),
        final_state: summary.final_state,
    })
}

/// The autopilot task, stopping with the plant.
async fn serve_until_stopped(
    ap: Autopilot,
    cfg: LinkConfig,
    stop: watch::Receiver<bool>,
    ready: tokio::sync::oneshot::Sender<()>,
) -> anyhow::Result<()> {
    // When the plant stops, the autopilot stops too.
    let mut stop2 = stop.clone();
    let r = tokio::select! {
        r = serve(ap, cfg, stop, Some(ready)) => r.map(|_| ()).map_err(anyhow::Error::from),
        _ = async { while stop2.changed().await.is_ok() { if *stop2.borrow() { break; } } } => Ok(()),
    };
    r
}

/// `vtol-sitl plant`: the plant alone, for an external autopilot.
pub async fn plant_only(
    vehicle: Vehicle,
    instance: u16,
    autopilot: SocketAddr,
    speedup: Speedup,
    home: Geo,
    rate_hz: u32,
    duration_s: Option<f64>,
) -> anyhow::Result<State> {
    let (tx, rx) = watch::channel(false);
    let hil = HilConfig {
        bind: plant_addr(instance),
        autopilot,
        rate_hz,
        speedup,
        home,
        duration_s,
        lockstep_from_start: false,
    };
    let task = sitl::hil::serve(Plant::new(vehicle), hil, rx, |_| {});
    tokio::select! {
        r = task => Ok(r?.final_state),
        _ = tokio::signal::ctrl_c() => { let _ = tx.send(true); Err(anyhow::anyhow!("interrupted")) }
    }
}

/// `vtol-sitl autopilot`: the autopilot alone, against an external plant.
pub async fn autopilot_only(
    vehicle: &Vehicle,
    controller: ControllerKind,
    instance: u16,
    vtol_type: bool,
) -> anyhow::Result<()> {
    let ap = Autopilot::new(params_for_vehicle(vehicle, controller)?)?;
    let (tx, rx) = watch::channel(false);
    let link = LinkConfig {
        vtol_type,
        ..LinkConfig::for_instance(instance)
    };
    tokio::select! {
        r = serve(ap, link, rx, None) => { r?; Ok(()) }
        _ = tokio::signal::ctrl_c() => { let _ = tx.send(true); Ok(()) }
    }
}

/// The same flight as `run --bench`, with no sockets: the plant's state goes through the same
/// HIL encoding (`HIL_STATE_QUATERNION`) and the autopilot's outputs through the same
/// `HIL_ACTUATOR_CONTROLS` encoding, in the same order, so it must match `run` to the bit.
/// Returns every plant state (as `run --log` writes them).
pub fn fly_direct(opts: &RunOptions) -> anyhow::Result<Vec<State>> {
    let mut ap = autopilot_for(opts)?;
    let speed_max = ap.params.get("ROT_W_MAX")?;
    let mut plant = Plant::new(opts.vehicle.clone());
    let dt_us = u64::from(1_000_000 / opts.hil_rate_hz);
    let end_us = opts.duration_s.map(|d| (d * 1e6) as u64);
    let mut state = plant.state();
    let mut out = Vec::new();
    let mut flew = false;
    loop {
        if end_us.is_some_and(|e| state.time_us >= e) {
            break;
        }
        let msg = sitl::hil::encode_state(&state, &opts.home);
        let origin = *ap
            .origin
            .get_or_insert(Geo::from_int(msg.lat, msg.lon, msg.alt));
        let vs = crate::link::convert::decode_hil_state(&msg, &origin);
        let o = ap.step(vs, msg.time_usec);
        let act = crate::link::convert::encode_outputs(&o, speed_max, msg.time_usec, ap.armed);
        let cmd = sitl::hil::decode_actuators(&act, &plant.vehicle().rotors);
        let before = state.attached;
        state = plant.step(&cmd, dt_us);
        out.push(state);
        for (i, s) in plant.vehicle().stations.iter().enumerate() {
            if before.contains(i) && !state.attached.contains(i) {
                ap.on_plant_text(&format!("payload {} released", s.name));
            }
        }
        ap.events.clear();
        flew |= !state.on_ground;
        if opts.bench && flew && state.on_ground && state.attached.is_empty() {
            break;
        }
    }
    Ok(out)
}

/// A plant state as `run --log` writes it.
#[must_use]
pub fn log_row(s: &State) -> String {
    log_line(s)
}
