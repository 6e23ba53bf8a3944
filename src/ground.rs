//! `vtol-sitl fly`: the ground tool. Flies a mission file against a vehicle (ours, spawned or
//! already running, or any MAVLink vehicle) and records what happened.
//!
//! Waits for a heartbeat and for health, uploads the mission with the mission protocol, reads
//! it back and compares, arms, starts it, follows it (current item, items reached, status
//! texts, releases, altitude) and waits until the vehicle has landed and disarmed. Every
//! packet received goes to `flight.tlog` (each prefixed by its 64-bit big-endian wall-clock
//! microsecond timestamp: the telemetry-log format pymavlink, MAVExplorer and QGroundControl
//! read).
//!
//! An edge program: blocking UDP, the wall clock for waits; the flight's own clock (for
//! timeouts and metrics) is the vehicle's `time_boot_ms`.

// MISSION_REQUEST (deprecated) is still what older vehicles ask with: answered on purpose.
#![allow(deprecated)]

use std::io::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::link::frame::{frame, parse_datagram};
use crate::link::hil::{decode_notice, notice_text};
use crate::vehicle::PlantNotice;
use mavlink::dialects::common::*;
use mission::files::{FileItem, MissionFile};
use mission::geo::Geo;
use nalgebra::Vector3;
use serde::Serialize;

/// Longest window after a release over which its metrics are taken (vehicle time, s).
pub const RELEASE_WINDOW_S: f64 = 60.0;

/// Why a flight failed: one line for the user.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct FlyError(pub String);

fn fail<T>(why: impl Into<String>) -> Result<T, FlyError> {
    Err(FlyError(why.into()))
}

/// How to fly.
#[derive(Clone, Debug)]
pub struct FlyOptions {
    /// Where to listen (the vehicle sends first).
    pub listen: SocketAddr,
    /// Wall seconds to wait for the first heartbeat.
    pub wait_s: f64,
    /// Flight (sim) seconds after which the flight is abandoned.
    pub timeout_s: f64,
    /// An item unchanged this long (sim seconds) while armed is a stall.
    pub stall_s: f64,
    /// Position error band for the recovery time, m.
    pub band_m: f64,
    pub out: PathBuf,
    /// Print the live status line and status texts.
    pub verbose: bool,
}

/// One telemetry sample.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Telemetry {
    pub t_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub rel_alt_m: f64,
    pub ned_m: [f64; 3],
    pub vel_ned_mps: [f64; 3],
    pub item: u16,
    /// Distance to the mission's path for the current item.
    pub path_error_m: f64,
    /// Altitude error against the current item's altitude.
    pub alt_error_m: f64,
}

/// One release, from the status texts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReleaseEvent {
    /// Flight time (from arming, or from the trajectory's start) of the release, s: not the
    /// vehicle's time since boot, which also counts however long upload and read-back took.
    pub time_s: f64,
    pub stations: Vec<String>,
    pub max_altitude_excursion_m: f64,
    pub max_position_error_m: f64,
    pub recovery_time_s: Option<f64>,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightSummary {
    pub mission: String,
    pub result: String,
    pub events: Vec<ReleaseEvent>,
    /// From arming to disarming, vehicle time.
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub items_reached: Vec<u16>,
    pub status_texts: Vec<(f64, String)>,
    pub band_m: f64,
}

struct Link {
    sock: UdpSocket,
    vehicle: Option<SocketAddr>,
    seq: u8,
    tlog: std::io::BufWriter<std::fs::File>,
    sysid: u8,
    /// Vehicle time, s.
    t_s: f64,
    texts: Vec<(f64, String)>,
    /// The plant's news as the vehicle passed it on (releases, crash), at vehicle time.
    notices: Vec<(f64, PlantNotice)>,
    verbose: bool,
}

impl Link {
    fn send(&mut self, msg: &MavMessage) -> Result<(), FlyError> {
        let Some(to) = self.vehicle else {
            return fail("no vehicle address yet");
        };
        let f = frame(255, 190, self.seq, msg);
        self.seq = self.seq.wrapping_add(1);
        self.sock
            .send_to(&f, to)
            .map_err(|e| FlyError(format!("sending to {to}: {e}")))?;
        Ok(())
    }

    /// Receives for up to `secs` wall seconds; `pick` sees every message from the vehicle.
    fn wait<T>(
        &mut self,
        secs: f64,
        mut pick: impl FnMut(&mut Link, &MavMessage) -> Option<T>,
    ) -> Option<T> {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            let Ok((n, from)) = self.sock.recv_from(&mut buf) else {
                continue;
            };
            let us = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_micros() as u64);
            let _ = self.tlog.write_all(&us.to_be_bytes());
            let _ = self.tlog.write_all(&buf[..n]);
            for (h, m) in parse_datagram(&buf[..n]) {
                if let MavMessage::HEARTBEAT(hb) = &m
                    && self.vehicle.is_none()
                    && hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
                {
                    self.vehicle = Some(from);
                    self.sysid = (h.system_id & 0xFF) as u8;
                }
                if self.vehicle != Some(from) {
                    continue;
                }
                match &m {
                    MavMessage::GLOBAL_POSITION_INT(p) => {
                        self.t_s = f64::from(p.time_boot_ms) * 1e-3
                    }
                    MavMessage::STATUSTEXT(t) => {
                        let text = crate::link::frame::text_of(&t.text);
                        if self.verbose {
                            eprintln!("\r[{:8.1} s] {text}{:20}", self.t_s, "");
                        }
                        if let Some(n) = decode_notice(&text) {
                            self.notices.push((self.t_s, n));
                        }
                        self.texts.push((self.t_s, text));
                    }
                    _ => {}
                }
                if let Some(v) = pick(self, &m) {
                    return Some(v);
                }
            }
        }
        None
    }

    fn command(&mut self, command: MavCmd, p: [f32; 7]) -> Result<MavResult, FlyError> {
        let id = command as u16;
        for _ in 0..3 {
            self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                param5: p[4],
                param6: p[5],
                param7: p[6],
                command,
                target_system: self.sysid,
                target_component: 1,
                confirmation: 0,
            }))?;
            if let Some(r) = self.wait(1.0, |_, m| match m {
                MavMessage::COMMAND_ACK(a) if a.command as u16 == id => Some(a.result),
                _ => None,
            }) {
                return Ok(r);
            }
        }
        fail(format!("no answer to {command:?}"))
    }

    /// The stations released, in order, with their vehicle times.
    fn releases(&self) -> impl Iterator<Item = (f64, &str)> {
        self.notices.iter().filter_map(|(t, n)| match n {
            PlantNotice::Released { station, .. } => Some((*t, station.as_str())),
            PlantNotice::Crashed { .. } => None,
        })
    }

    /// The crash among the notices from index `from` on, in the vehicle's words.
    fn crash_since(&self, from: usize) -> Option<String> {
        self.notices
            .get(from..)?
            .iter()
            .find_map(|(_, n)| matches!(n, PlantNotice::Crashed { .. }).then(|| notice_text(n)))
    }

    fn last_text_like(&self, words: &[&str]) -> Option<String> {
        self.texts
            .iter()
            .rev()
            .find(|(_, t)| words.iter().any(|w| t.contains(w)))
            .map(|(_, t)| t.clone())
    }
}

impl Link {
    /// Listens on `opts.listen`, opens `flight.tlog`, waits for a vehicle's heartbeat and for
    /// it to report healthy.
    fn open(opts: &FlyOptions) -> Result<Link, FlyError> {
        std::fs::create_dir_all(&opts.out)
            .map_err(|e| FlyError(format!("{}: {e}", opts.out.display())))?;
        let sock = UdpSocket::bind(opts.listen)
            .map_err(|e| FlyError(format!("cannot listen on {}: {e}", opts.listen)))?;
        sock.set_read_timeout(Some(Duration::from_millis(50)))
            .map_err(|e| FlyError(e.to_string()))?;
        let tlog = std::fs::File::create(opts.out.join("flight.tlog"))
            .map_err(|e| FlyError(format!("flight.tlog: {e}")))?;
        let mut link = Link {
            sock,
            vehicle: None,
            seq: 0,
            tlog: std::io::BufWriter::new(tlog),
            sysid: 1,
            t_s: 0.0,
            texts: Vec::new(),
            notices: Vec::new(),
            verbose: opts.verbose,
        };
        if link
            .wait(opts.wait_s, |l, m| {
                (matches!(m, MavMessage::HEARTBEAT(_)) && l.vehicle.is_some()).then_some(())
            })
            .is_none()
        {
            return fail(format!(
                "no heartbeat from a vehicle on {} within {} s",
                opts.listen, opts.wait_s
            ));
        }
        let healthy = link.wait(20.0, |_, m| match m {
            MavMessage::SYS_STATUS(s)
                if s.onboard_control_sensors_health.bits() & 0x1000_0000 != 0 =>
            {
                Some(())
            }
            _ => None,
        });
        if healthy.is_none() {
            return fail("the vehicle did not report healthy (pre-arm checks) within 20 s");
        }
        Ok(link)
    }

    /// Arms, or fails with the vehicle's reason.
    fn arm(&mut self) -> Result<(), FlyError> {
        match self.command(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )? {
            MavResult::MAV_RESULT_ACCEPTED => Ok(()),
            r => {
                let why = self
                    .last_text_like(&["denied", "Arming"])
                    .unwrap_or_else(|| format!("{r:?}"));
                fail(format!("arming refused: {why}"))
            }
        }
    }
}

fn upload(link: &mut Link, mission: &MissionFile) -> Result<(), FlyError> {
    let n = mission.items.len() as u16;
    let sysid = link.sysid;
    link.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: n,
        target_system: sysid,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }))?;
    let mut last = None;
    loop {
        let r = link.wait(3.0, |_, m| match m {
            MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
            MavMessage::MISSION_REQUEST(r) => Some(Ok(r.seq)),
            MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
            _ => None,
        });
        match r {
            None => {
                return fail(format!(
                    "upload refused: the vehicle stopped asking for items (last asked: {last:?})"
                ));
            }
            Some(Ok(seq)) => {
                let Some(it) = mission.items.get(usize::from(seq)) else {
                    return fail(format!(
                        "upload refused: the vehicle asked for item {seq} of {n}"
                    ));
                };
                last = Some(seq);
                link.send(&crate::link::protocol::mission::mission_item_int(
                    &it.to_raw(seq),
                    MavMissionType::MAV_MISSION_TYPE_MISSION,
                    (sysid, 1),
                    false,
                ))?;
            }
            Some(Err(MavMissionResult::MAV_MISSION_ACCEPTED)) => return Ok(()),
            Some(Err(e)) => {
                let why = link
                    .last_text_like(&["Mission rejected", "rejected"])
                    .unwrap_or_default();
                return fail(
                    format!("upload refused: {e:?} {why}")
                        .trim_end()
                        .to_string(),
                );
            }
        }
    }
}

fn read_back(link: &mut Link, mission: &MissionFile) -> Result<(), FlyError> {
    let sysid = link.sysid;
    link.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: sysid,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ))?;
    let Some(n) = link.wait(3.0, |_, m| {
        if let MavMessage::MISSION_COUNT(c) = m {
            Some(c.count)
        } else {
            None
        }
    }) else {
        return fail("read-back: no MISSION_COUNT");
    };
    if usize::from(n) != mission.items.len() {
        return fail(format!(
            "read-back: the vehicle has {n} items, the file {}",
            mission.items.len()
        ));
    }
    for seq in 0..n {
        let mut got = None;
        for _ in 0..3 {
            link.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: sysid,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            }))?;
            got = link.wait(1.0, |_, m| match m {
                MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
                _ => None,
            });
            if got.is_some() {
                break;
            }
        }
        let Some(i) = got else {
            return fail(format!("read-back: item {seq} not sent"));
        };
        let want = mission.items[usize::from(seq)].to_raw(seq);
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        let ok = i.command as u16 == want.command
            && i.frame as u8 == want.frame
            && i.x == want.x
            && i.y == want.y
            && same(i.z, want.z)
            && [i.param1, i.param2, i.param3, i.param4]
                .iter()
                .zip(want.params)
                .all(|(a, b)| same(*a, b));
        if !ok {
            return fail(format!("read-back: item {seq} differs from the file"));
        }
    }
    let _ = link.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: sysid,
        target_component: 1,
        mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    Ok(())
}

/// The path each item asks the vehicle to be on (local NED from home).
#[derive(Clone, Debug, PartialEq)]
enum Leg {
    Point(Vector3<f64>),
    Segment(Vector3<f64>, Vector3<f64>),
    Circle {
        centre: Vector3<f64>,
        radius: f64,
    },
    Vertical {
        x: f64,
        y: f64,
    },
    /// Climb to the return altitude, fly home, descend.
    Rtl {
        from: Vector3<f64>,
        return_z: f64,
    },
    /// Fly over (x, y) at the current altitude, descend.
    Land {
        from: Vector3<f64>,
        x: f64,
        y: f64,
    },
}

fn legs(mission: &MissionFile, home: &Geo) -> Vec<Leg> {
    let mut here = Vector3::zeros();
    let target = |it: &FileItem, here: &Vector3<f64>| {
        let alt = it.params[6].unwrap_or(0.0);
        let z = if matches!(it.frame, 0 | 5) {
            home.alt_m - alt
        } else {
            -alt
        };
        match (it.params[4], it.params[5]) {
            (Some(lat), Some(lon)) if lat != 0.0 || lon != 0.0 => {
                let v = home.ned_to(&Geo {
                    lat_deg: lat,
                    lon_deg: lon,
                    alt_m: home.alt_m,
                });
                Vector3::new(v.x, v.y, z)
            }
            _ => Vector3::new(here.x, here.y, z),
        }
    };
    let mut legs: Vec<Leg> = Vec::with_capacity(mission.items.len());
    for it in &mission.items {
        let leg = match it.command {
            22 => {
                let t = target(it, &here);
                here = t;
                Leg::Vertical { x: t.x, y: t.y }
            }
            16 => {
                let t = target(it, &here);
                let leg = Leg::Segment(here, t);
                here = t;
                leg
            }
            17 | 19 => {
                let t = target(it, &here);
                here = t;
                Leg::Point(t)
            }
            18 => {
                // As the navigator flies it: entered at the bearing from the centre to where
                // the vehicle is, `turns` round (clockwise, bearing increasing, for a positive
                // radius), left where the turns end.
                let c = target(it, &here);
                let r_signed = it.params[2].unwrap_or(10.0);
                let r = r_signed.abs();
                let from = here - c;
                let entry = if from.xy().norm() > 1e-3 {
                    from.y.atan2(from.x)
                } else {
                    std::f64::consts::PI
                };
                let turns = it.params[0].unwrap_or(1.0);
                let end = entry + r_signed.signum() * turns * std::f64::consts::TAU;
                here = Vector3::new(c.x + r * end.cos(), c.y + r * end.sin(), c.z);
                Leg::Circle {
                    centre: c,
                    radius: r,
                }
            }
            21 => {
                // Over the landing point at the current altitude, then straight down.
                let t = target(it, &here);
                let leg = Leg::Land {
                    from: here,
                    x: t.x,
                    y: t.y,
                };
                here = Vector3::new(t.x, t.y, 0.0);
                leg
            }
            20 => {
                // PX4 / our default RTL_RETURN_ALT is 30 m; never lower than where it is.
                let leg = Leg::Rtl {
                    from: here,
                    return_z: here.z.min(-30.0),
                };
                here = Vector3::zeros();
                leg
            }
            // A delay holds where it is.
            93 => Leg::Point(here),
            // DO_ and CONDITION_ items act at once: the path is still the leg they sit in.
            _ => legs.last().cloned().unwrap_or(Leg::Point(here)),
        };
        legs.push(leg);
    }
    legs
}

/// (distance to the leg's path, altitude error against it).
fn path_error(leg: &Leg, p: &Vector3<f64>) -> (f64, f64) {
    match leg {
        Leg::Point(q) => ((p - q).norm(), (p.z - q.z).abs()),
        Leg::Segment(a, b) => {
            let ab = b - a;
            let t = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = a + ab * t;
            ((p - q).norm(), (p.z - q.z).abs())
        }
        Leg::Circle { centre, radius } => {
            let d = Vector3::new(p.x - centre.x, p.y - centre.y, 0.0).norm() - radius;
            let dz = p.z - centre.z;
            ((d * d + dz * dz).sqrt(), dz.abs())
        }
        Leg::Vertical { x, y } => (((p.x - x).powi(2) + (p.y - y).powi(2)).sqrt(), 0.0),
        Leg::Rtl { from, return_z } => {
            let up = Vector3::new(from.x, from.y, *return_z);
            let over_home = Vector3::new(0.0, 0.0, *return_z);
            [
                Leg::Segment(*from, up),
                Leg::Segment(up, over_home),
                Leg::Vertical { x: 0.0, y: 0.0 },
            ]
            .iter()
            .map(|l| path_error(l, p))
            .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                if b.0 < a.0 { b } else { a }
            })
        }
        Leg::Land { from, x, y } => {
            let over = Vector3::new(*x, *y, from.z);
            [Leg::Segment(*from, over), Leg::Vertical { x: *x, y: *y }]
                .iter()
                .map(|l| path_error(l, p))
                .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                    if b.0 < a.0 { b } else { a }
                })
        }
    }
}

/// Flies `mission` (from `mission_path`) against the vehicle on `opts.listen`.
pub fn fly(
    mission_path: &Path,
    mission: &MissionFile,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    let wall_start = Instant::now();
    let mut link = Link::open(opts)?;
    let mut home: Option<Geo> = None;
    // Home, for the path geometry.
    let _ = link.command(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    if let Some(h) = link.wait(3.0, |_, m| {
        if let MavMessage::HOME_POSITION(h) = m {
            Some(Geo::from_int(h.latitude, h.longitude, h.altitude))
        } else {
            None
        }
    }) {
        home = Some(h);
    }
    let home = home.unwrap_or(mission::geo::DEFAULT_HOME);

    upload(&mut link, mission)?;
    read_back(&mut link, mission)?;
    let legs = legs(mission, &home);

    link.arm()?;
    let armed_at = link.t_s;
    match link.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7])? {
        MavResult::MAV_RESULT_ACCEPTED => {}
        r => return fail(format!("mission start refused: {r:?}")),
    }

    // Follow.
    let n = mission.items.len() as u16;
    let mut samples: Vec<Telemetry> = Vec::new();
    let mut reached: Vec<u16> = Vec::new();
    let mut current: u16 = 0;
    let mut current_since = link.t_s;
    let mut complete = false;
    let mut took_off = false;
    let mut armed = true;
    let mut outcome: Option<Result<(), String>> = None;
    let mut last_msg = Instant::now();
    let mut last_status = Instant::now();
    let mut notices_seen = link.notices.len();
    while outcome.is_none() {
        let got = link.wait(0.2, |l, m| {
            match m {
                MavMessage::HEARTBEAT(h) => {
                    armed = h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
                }
                MavMessage::MISSION_CURRENT(c) => {
                    if c.seq != current {
                        current = c.seq;
                        current_since = l.t_s;
                    }
                    if c.mission_state == MissionState::MISSION_STATE_COMPLETE
                        || (c.total > 0 && c.seq >= c.total)
                    {
                        complete = true;
                    }
                }
                MavMessage::MISSION_ITEM_REACHED(r) => {
                    if !reached.contains(&r.seq) {
                        reached.push(r.seq);
                    }
                    if r.seq + 1 >= n {
                        complete = true;
                    }
                }
                MavMessage::GLOBAL_POSITION_INT(p) => {
                    let g = Geo::from_int(p.lat, p.lon, p.alt);
                    let ned = home.ned_to(&g);
                    if f64::from(p.relative_alt) > 1000.0 {
                        took_off = true;
                    }
                    let leg = legs.get(usize::from(current).min(legs.len().saturating_sub(1)));
                    let (pe, ae) = leg.map_or((0.0, 0.0), |lg| path_error(lg, &ned));
                    samples.push(Telemetry {
                        t_s: l.t_s,
                        lat_deg: g.lat_deg,
                        lon_deg: g.lon_deg,
                        alt_m: g.alt_m,
                        rel_alt_m: f64::from(p.relative_alt) * 1e-3,
                        ned_m: [ned.x, ned.y, ned.z],
                        vel_ned_mps: [
                            f64::from(p.vx) * 0.01,
                            f64::from(p.vy) * 0.01,
                            f64::from(p.vz) * 0.01,
                        ],
                        item: current,
                        path_error_m: pe,
                        alt_error_m: ae,
                    });
                }
                _ => {}
            }
            Some(())
        });
        if got.is_some() {
            last_msg = Instant::now();
        } else if last_msg.elapsed() > Duration::from_secs(10) {
            outcome = Some(Err("lost the vehicle: no telemetry for 10 s".into()));
        }
        if let Some(c) = link.crash_since(notices_seen) {
            outcome = Some(Err(c));
        }
        notices_seen = link.notices.len();
        let flight_s = link.t_s - armed_at;
        if !armed {
            outcome = Some(if complete {
                Ok(())
            } else if took_off {
                Err(format!(
                    "disarmed before the mission completed (item {current} of {n})"
                ))
            } else {
                let why = link
                    .last_text_like(&["Disarmed", "denied"])
                    .unwrap_or_default();
                Err(format!("disarmed on the ground before taking off {why}")
                    .trim_end()
                    .to_string())
            });
        } else if flight_s > opts.timeout_s {
            outcome = Some(Err(format!(
                "timeout: {:.0} s of flight (limit {} s), at item {current} of {n}",
                flight_s, opts.timeout_s
            )));
        } else if link.t_s - current_since > opts.stall_s && !complete {
            outcome = Some(Err(format!(
                "mission stalled: item {current} for {:.0} s",
                link.t_s - current_since
            )));
        }
        if opts.verbose && last_status.elapsed() > Duration::from_millis(200) {
            last_status = Instant::now();
            let alt = samples.last().map_or(0.0, |s| s.rel_alt_m);
            let rel: Vec<_> = link.releases().map(|(_, name)| name.to_string()).collect();
            eprint!(
                "\r[{:8.1} s] item {current}/{n} alt {alt:6.2} m released: {}   ",
                link.t_s,
                if rel.is_empty() {
                    "-".into()
                } else {
                    rel.join(", ")
                }
            );
        }
    }
    if opts.verbose {
        eprintln!();
    }
    let _ = link.tlog.flush();

    // Releases: each status text "payload X released" at its vehicle time; texts within 0.5 s
    // are one event.
    let mut events: Vec<ReleaseEvent> = Vec::new();
    for (t, name) in link.releases() {
        match events.last_mut() {
            Some(e) if (t - e.time_s).abs() < 0.5 => e.stations.push(name.to_string()),
            _ => events.push(ReleaseEvent {
                time_s: t,
                stations: vec![name.to_string()],
                max_altitude_excursion_m: 0.0,
                max_position_error_m: 0.0,
                recovery_time_s: None,
            }),
        }
    }
    // Each release's window: until the next release, RELEASE_WINDOW_S after it, or the start
    // of a landing leg (LAND, RTL), whichever comes first: the response to the release, not
    // the way home.
    let ends: Vec<f64> = events
        .iter()
        .skip(1)
        .map(|e| e.time_s)
        .chain(std::iter::once(f64::INFINITY))
        .collect();
    let landing = |s: &Telemetry| {
        mission
            .items
            .get(usize::from(s.item))
            .is_some_and(|it| matches!(it.command, 20 | 21))
    };
    for (e, end) in events.iter_mut().zip(ends) {
        let end = end.min(e.time_s + RELEASE_WINDOW_S);
        let end = samples
            .iter()
            .find(|s| s.t_s > e.time_s && landing(s))
            .map_or(end, |s| end.min(s.t_s));
        let w: Vec<&Telemetry> = samples
            .iter()
            .filter(|s| s.t_s >= e.time_s && s.t_s < end && s.rel_alt_m > 1.0)
            .collect();
        *e = release_event(e.time_s, std::mem::take(&mut e.stations), &w, opts.band_m);
    }
    // Windows were taken in vehicle time; report releases as flight time.
    for e in &mut events {
        e.time_s -= armed_at;
    }
    let summary = FlightSummary {
        mission: mission_path.display().to_string(),
        result: String::new(),
        events,
        sim_time_s: link.t_s - armed_at,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        items_reached: reached,
        status_texts: link.texts.clone(),
        band_m: opts.band_m,
    };
    conclude(outcome, summary, &samples, opts)
}

/// A release's figures over its window `w`: largest altitude and path errors, and the time
/// from the release until the path error is back within `band` for good (`None` if the
/// window ends outside it).
fn release_event(time_s: f64, stations: Vec<String>, w: &[&Telemetry], band: f64) -> ReleaseEvent {
    ReleaseEvent {
        time_s,
        stations,
        max_altitude_excursion_m: w.iter().map(|s| s.alt_error_m).fold(0.0, f64::max),
        max_position_error_m: w.iter().map(|s| s.path_error_m).fold(0.0, f64::max),
        recovery_time_s: match w.last() {
            Some(last) if last.path_error_m <= band => Some(
                w.iter()
                    .rev()
                    .find(|s| s.path_error_m > band)
                    .map_or(0.0, |s| s.t_s - time_s),
            ),
            _ => None,
        },
    }
}

/// Ends a flight: the outcome in the summary, the records written, the outcome returned.
fn conclude(
    outcome: Option<Result<(), String>>,
    mut summary: FlightSummary,
    samples: &[Telemetry],
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    summary.result = match &outcome {
        Some(Ok(())) => "completed".to_string(),
        Some(Err(e)) => e.clone(),
        None => "unknown".into(),
    };
    write_records(&opts.out, &summary, samples)?;
    match outcome {
        Some(Err(e)) => fail(e),
        _ => Ok(summary),
    }
}

fn write_records(
    dir: &Path,
    summary: &FlightSummary,
    samples: &[Telemetry],
) -> Result<(), FlyError> {
    let io = |e: std::io::Error| FlyError(format!("writing records in {}: {e}", dir.display()));
    let mut csv = String::from(
        "t_s,lat_deg,lon_deg,alt_m,rel_alt_m,north_m,east_m,down_m,vn_mps,ve_mps,vd_mps,item,path_error_m,alt_error_m\n",
    );
    for s in samples {
        csv += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            s.t_s,
            s.lat_deg,
            s.lon_deg,
            s.alt_m,
            s.rel_alt_m,
            s.ned_m[0],
            s.ned_m[1],
            s.ned_m[2],
            s.vel_ned_mps[0],
            s.vel_ned_mps[1],
            s.vel_ned_mps[2],
            s.item,
            s.path_error_m,
            s.alt_error_m
        );
    }
    std::fs::write(dir.join("telemetry.csv"), csv).map_err(io)?;
    let json = serde_json::to_string_pretty(summary).map_err(|e| FlyError(e.to_string()))?;
    std::fs::write(dir.join("summary.json"), json + "\n").map_err(io)?;
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let pos: Vec<[f64; 3]> = samples.iter().map(|s| s.ned_m).collect();
    let marks: Vec<(f64, String)> = summary
        .events
        .iter()
        .map(|e| (e.time_s, e.stations.join(" + ")))
        .collect();
    crate::plot::altitude_with_marks(
        &dir.join("altitude.png"),
        &format!("{}: altitude", summary.mission),
        &t,
        &pos,
        &marks,
    )
    .map_err(|e| FlyError(e.to_string()))?;
    crate::plot::path_only(
        &dir.join("path3d.png"),
        &format!("{}: path", summary.mission),
        &pos,
    )
    .map_err(|e| FlyError(e.to_string()))?;
    Ok(())
}

/// A free instance number: every port of it can be bound now.
#[must_use]
pub fn free_instance() -> Option<u16> {
    (0..100u16).find(|n| {
        [
            14550,
            14540,
            18570,
            14580,
            crate::plant_link::PLANT_PORT_BASE,
            crate::link::hil::AUTOPILOT_HIL_PORT_BASE,
        ]
        .iter()
        .all(|base| {
            UdpSocket::bind(("127.0.0.1", base + n)).is_ok()
                && UdpSocket::bind(("0.0.0.0", base + n)).is_ok()
        })
    })
}

fn read_int_param(link: &mut Link, name: &str) -> Option<i32> {
    let sysid = link.sysid;
    let _ = link.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: sysid,
        target_component: 1,
        param_id: name.into(),
    }));
    let want = name.to_string();
    link.wait(2.0, move |_, m| match m {
        MavMessage::PARAM_VALUE(v) if crate::link::frame::text_of(&v.param_id) == want => {
            Some(v.param_value.to_bits() as i32)
        }
        _ => None,
    })
}

/// `fly --trajectory`: streams a scenario's time-parameterised trajectory as offboard
/// setpoints (position, velocity, acceleration; one per telemetry sample, so they follow the
/// vehicle's clock whatever the speed-up) and sends its releases as DO_SET_SERVO at their
/// times, then lands. The paper's flights through the real link.
pub fn fly_trajectory(
    scenario_path: &Path,
    scenario: &mission::Scenario,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    let wall_start = Instant::now();
    let mut link = Link::open(opts)?;
    // Which output releases which station (the vehicle's parameters; 9 and 10 if it has none).
    let outputs: Vec<(String, u8)> = [
        ("right", "PLD_RIGHT_OUT", 9u8),
        ("left", "PLD_LEFT_OUT", 10u8),
    ]
    .iter()
    .map(|(n, p, d)| {
        (
            n.to_string(),
            read_int_param(&mut link, p)
                .and_then(|v| u8::try_from(v).ok())
                .unwrap_or(*d),
        )
    })
    .collect();
    for r in &scenario.releases {
        for s in &r.stations {
            if !outputs.iter().any(|(n, _)| n == s) {
                return fail(format!(
                    "{}: no servo output known for station {s:?}",
                    scenario.source
                ));
            }
        }
    }
    // Position at 50 Hz: the setpoint clock.
    let _ = link.command(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [33.0, 20_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let traj = scenario.trajectory();
    let setpoint = |t: f64| {
        let p = traj.sample(t);
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: 0,
            x: p.pos_ned_m.x as f32,
            y: p.pos_ned_m.y as f32,
            z: p.pos_ned_m.z as f32,
            vx: p.vel_ned_mps.x as f32,
            vy: p.vel_ned_mps.y as f32,
            vz: p.vel_ned_mps.z as f32,
            afx: p.acc_ned_mps2.x as f32,
            afy: p.acc_ned_mps2.y as f32,
            afz: p.acc_ned_mps2.z as f32,
            yaw: p.yaw_rad as f32,
            yaw_rate: 0.0,
            type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        })
    };
    link.arm()?;
    // Setpoints first, then OFFBOARD (as MAVSDK does).
    for _ in 0..5 {
        link.send(&setpoint(0.0))?;
    }
    match link.command(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )? {
        MavResult::MAV_RESULT_ACCEPTED => {}
        r => return fail(format!("offboard refused: {r:?}")),
    }
    let t0 = link.t_s;
    let mut sent = vec![false; scenario.releases.len()];
    let mut samples: Vec<Telemetry> = Vec::new();
    let mut armed = true;
    let mut landing = false;
    let mut outcome: Option<Result<(), String>> = None;
    let mut last_msg = Instant::now();
    let duration = scenario.duration_s;
    while outcome.is_none() {
        let got = link.wait(0.2, |_, m| {
            match m {
                MavMessage::HEARTBEAT(h) => {
                    armed = h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
                }
                MavMessage::LOCAL_POSITION_NED(p) => {
                    let t = f64::from(p.time_boot_ms) * 1e-3 - t0;
                    let want = traj.sample(t.min(duration)).pos_ned_m;
                    let at = Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
                    samples.push(Telemetry {
                        t_s: t,
                        lat_deg: 0.0,
                        lon_deg: 0.0,
                        alt_m: -at.z,
                        rel_alt_m: -at.z,
                        ned_m: [at.x, at.y, at.z],
                        vel_ned_mps: [f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)],
                        item: 0,
                        path_error_m: (at - want).norm(),
                        alt_error_m: (at.z - want.z).abs(),
                    });
                }
                _ => {}
            }
            Some(())
        });
        if got.is_some() {
            last_msg = Instant::now();
        } else if last_msg.elapsed() > Duration::from_secs(10) {
            outcome = Some(Err("lost the vehicle: no telemetry for 10 s".into()));
        }
        let t = link.t_s - t0;
        if !landing {
            // Setpoint for now (the vehicle holds it until the next one).
            link.send(&setpoint(t))?;
            for (i, r) in scenario.releases.iter().enumerate() {
                if !sent[i] && t >= r.time_s {
                    sent[i] = true;
                    for s in &r.stations {
                        let out = outputs.iter().find(|(n, _)| n == s).map_or(9, |(_, o)| *o);
                        let _ = link.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                            param1: f32::from(out),
                            param2: 1900.0,
                            param3: 0.0,
                            param4: 0.0,
                            param5: 0.0,
                            param6: 0.0,
                            param7: 0.0,
                            command: MavCmd::MAV_CMD_DO_SET_SERVO,
                            target_system: 1,
                            target_component: 1,
                            confirmation: 0,
                        }));
                    }
                }
            }
            if t >= duration {
                landing = true;
                let _ = link.command(MavCmd::MAV_CMD_NAV_LAND, [f32::NAN; 7]);
            }
        }
        if let Some(c) = link.crash_since(0) {
            outcome = Some(Err(c));
        } else if !armed {
            outcome = Some(if landing {
                Ok(())
            } else {
                Err("disarmed before the trajectory ended".into())
            });
        } else if t > opts.timeout_s {
            outcome = Some(Err(format!(
                "timeout: {t:.0} s of flight (limit {} s)",
                opts.timeout_s
            )));
        }
    }
    let _ = link.tlog.flush();
    // Per release: errors against the trajectory until the next release or the end.
    let times: Vec<f64> = scenario
        .releases
        .iter()
        .map(|r| r.time_s)
        .chain(std::iter::once(duration))
        .collect();
    let events = scenario
        .releases
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let w: Vec<&Telemetry> = samples
                .iter()
                .filter(|s| s.t_s >= r.time_s && s.t_s < times[i + 1])
                .collect();
            release_event(r.time_s, r.stations.clone(), &w, opts.band_m)
        })
        .collect();
    let summary = FlightSummary {
        mission: scenario_path.display().to_string(),
        result: String::new(),
        events,
        sim_time_s: link.t_s - t0,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        items_reached: Vec::new(),
        status_texts: link.texts.clone(),
        band_m: opts.band_m,
    };
    conclude(outcome, summary, &samples, opts)
}
