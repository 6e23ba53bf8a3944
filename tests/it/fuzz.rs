//! The bounded fuzz test over real UDP: a mission flight with two releases (`vtol-sitl run`
//! plus `vtol-sitl fly`, two processes as a user runs them) while four threads throw three
//! kinds of datagrams at every socket the vehicle has (ground, API, the autopilot's HIL socket
//! and the plant's): random bytes, valid MAVLink 2 frames of random messages with random
//! payloads, and real frames with a few bits flipped (half of them with the CRC made good
//! again, so they decode). The flight must complete with the releases a clean flight has.
//!
//! At least `VTOL_FUZZ_DATAGRAMS` (default 100,000) datagrams of each kind are sent during the
//! flight. The longer run (README, "Reliability"):
//! `VTOL_FUZZ_DATAGRAMS=2000000 VTOL_FUZZ_SPEEDUP=1 cargo test --release --test it fuzz:: -- --nocapture`
//! (about 10 minutes: the flight at real time).
//!
//! On an unsigned link one thing is left out on purpose: a valid frame that *commands this
//! vehicle* (addressed to system 1 or to everyone). A real autopilot obeys a well-formed DISARM
//! from a ground station on its link; refusing strangers' valid commands is what MAVLink signing
//! is for. Such frames are re-addressed to another system (which the vehicle must then ignore).
//! A second fuzzed flight runs with signing on (vehicle and ground tool keyed) and sends them as
//! they are: unsigned, every one must be refused.

#![allow(deprecated)]

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::common::{Proc, Rng};
use mavlink::dialects::common::*;
use mavlink::{MavlinkVersion, Message};
use vtol_sitl::link::frame::{Incoming, frame, parse_datagram_detailed};
use vtol_sitl::link::protocol::{is_for_us, target_of};

/// This test's instance (ports + N): no other test uses it.
const INSTANCE: u16 = 77;
/// The vehicle's system id (MAV_SYS_ID): instance N is system N + 1.
const SYSID: u8 = INSTANCE as u8 + 1;
/// The flight's speed-up (`VTOL_FUZZ_SPEEDUP`, default 10): slower for the longer runs, so
/// that the datagrams fit in the flight.
fn speedup() -> String {
    std::env::var("VTOL_FUZZ_SPEEDUP").unwrap_or_else(|_| "10".into())
}
const PLAN: &str = "mission/plans/paper-staggered.plan";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The signing key of the signed flight (a passphrase, as MAVProxy's `signing setup`).
const KEY: &str = "fuzz test key";

fn sitl(signed: bool) -> Proc {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vtol-sitl"));
    let ground = format!("127.0.0.1:{}", 14550 + INSTANCE);
    cmd.args([
        "run",
        "--instance",
        &INSTANCE.to_string(),
        "--ground-peer",
        &ground,
    ])
    .args(["--speedup", &speedup(), "--duration", "1200"]);
    if signed {
        cmd.args(["--signing-key", KEY]);
    }
    let child = cmd
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts vtol-sitl run");
    Proc(child)
}

fn ground_tool(out: &Path, signed: bool) -> Proc {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vtol-sitl"));
    cmd.args(["fly", PLAN, "--quiet", "--wait", "60"]);
    if signed {
        cmd.args(["--signing-key", KEY]);
    }
    let child = cmd
        .arg("--connect")
        .arg(format!("udpin:127.0.0.1:{}", 14550 + INSTANCE))
        .arg("--out")
        .arg(out)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts vtol-sitl fly");
    Proc(child)
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("vtol-sitl-fuzz-{}-{name}", std::process::id()))
}

/// One release as the ground tool recorded it.
#[derive(Debug)]
struct Release {
    stations: Vec<String>,
    time_s: f64,
    dip_m: f64,
}

/// Flies the plan (signed: vehicle and ground tool with MAVLink 2 signing); `during` runs
/// until the ground tool exits. Returns the releases and the flight's wall time.
fn flight(
    name: &str,
    signed: bool,
    during: impl FnOnce(&AtomicBool) + Send,
) -> (Vec<Release>, Duration) {
    let _sitl = sitl(signed);
    let out = tmp(name);
    let t0 = Instant::now();
    let mut fly = ground_tool(&out, signed);
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        s.spawn(|| during(&done));
        let status = fly.0.wait().expect("fly exits");
        done.store(true, Ordering::Relaxed);
        let mut err = String::new();
        if let Some(mut e) = fly.0.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        assert!(status.success(), "{name} flight failed: {err}");
    });
    let wall = t0.elapsed();
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    let s: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert_eq!(s["result"], "completed", "{name}: {text}");
    let releases = s["events"]
        .as_array()
        .expect("events")
        .iter()
        .map(|e| Release {
            stations: e["stations"]
                .as_array()
                .expect("stations")
                .iter()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect(),
            time_s: e["time_s"].as_f64().expect("time"),
            dip_m: e["max_altitude_excursion_m"].as_f64().expect("dip"),
        })
        .collect();
    std::fs::remove_dir_all(&out).ok();
    (releases, wall)
}

#[derive(Copy, Clone, Debug)]
enum Kind {
    Random,
    ValidFrame,
    BitFlip,
}
const KINDS: [Kind; 3] = [Kind::Random, Kind::ValidFrame, Kind::BitFlip];

/// Every message id of the dialect.
fn message_ids() -> Vec<u32> {
    (0..20_000u32)
        .filter(|id| MavMessage::default_message_from_id(*id).is_some())
        .collect()
}

/// Whether a datagram, if the vehicle decodes it, commands this vehicle (see the module doc).
fn commands_us(datagram: &[u8]) -> bool {
    parse_datagram_detailed(datagram).iter().any(|i| match i {
        Incoming::Msg(_, m) => target_of(m).is_some_and(|(s, c)| is_for_us(SYSID, s, c)),
        Incoming::UnknownCommand { .. } => false,
    })
}

/// A valid frame of a random message with a random payload, not commanding this vehicle.
fn valid_frame(rng: &mut Rng, ids: &[u32]) -> Vec<u8> {
    loop {
        let id = ids[rng.below(ids.len() as u64) as usize];
        let len = rng.below(256) as usize;
        let Ok(mut msg) = MavMessage::parse(MavlinkVersion::V2, id, &rng.bytes(len)) else {
            continue;
        };
        if let Some(t) = msg.target_system_id_mut()
            && (*t == 0 || *t == SYSID)
        {
            *t = 2 + rng.below(254) as u8;
        }
        let f = frame(rng.next() as u8, rng.next() as u8, rng.next() as u8, &msg);
        if !commands_us(&f) {
            return f;
        }
    }
}

/// A well-formed, unsigned command to this vehicle that would end or change the flight if it
/// were obeyed: force-disarm, LAND, RTL, release a payload, clear the mission.
fn hostile_command(rng: &mut Rng) -> Vec<u8> {
    let long = |command, p1: f32, p2: f32| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command,
            param1: p1,
            param2: p2,
            target_system: SYSID,
            target_component: 1,
            ..Default::default()
        })
    };
    let msg = match rng.below(5) {
        0 => long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0),
        1 => long(MavCmd::MAV_CMD_NAV_LAND, 0.0, 0.0),
        2 => long(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0, 0.0),
        3 => long(MavCmd::MAV_CMD_DO_SET_SERVO, 9.0, 1900.0),
        _ => MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
            target_system: SYSID,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
    };
    frame(255, 190, rng.next() as u8, &msg)
}

/// HIL frames as the plant and the autopilot send them, stamped near the vehicle's sim time
/// `now_us` (a lockstep step is 4 ms: from a second behind to a second ahead), so that without
/// the HIL link's sender checks they would be taken: a state claiming the vehicle 50 m higher
/// and tumbling, rotor commands of random thrust.
fn hil_frame(rng: &mut Rng, now_us: u64) -> Vec<u8> {
    let step = (now_us / 4000).saturating_sub(250) + rng.below(500);
    let time_usec = step * 4000;
    let r = |rng: &mut Rng| (rng.below(2001) as f32 - 1000.0) / 1000.0;
    if rng.below(2) == 0 {
        let state = HIL_STATE_QUATERNION_DATA {
            time_usec,
            attitude_quaternion: [r(rng), r(rng), r(rng), r(rng)],
            rollspeed: r(rng) * 5.0,
            lat: 473_977_420,
            lon: 85_455_940,
            alt: 538_000 + rng.below(50_000) as i32,
            zacc: -1000,
            ..Default::default()
        };
        frame(
            1,
            200,
            rng.next() as u8,
            &MavMessage::HIL_STATE_QUATERNION(state),
        )
    } else {
        let mut controls = [0.0f32; 16];
        for c in &mut controls[..4] {
            *c = r(rng).abs();
        }
        let act = HIL_ACTUATOR_CONTROLS_DATA {
            time_usec,
            controls,
            flags: HilActuatorControlsFlags::empty(),
            mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        };
        frame(
            1,
            1,
            rng.next() as u8,
            &MavMessage::HIL_ACTUATOR_CONTROLS(act),
        )
    }
}

/// The sim time a telemetry datagram from the vehicle tells (its `time_boot_ms`), µs.
fn sim_time_us(datagram: &[u8]) -> Option<u64> {
    parse_datagram_detailed(datagram)
        .iter()
        .find_map(|i| match i {
            Incoming::Msg(_, MavMessage::ATTITUDE(a)) => Some(u64::from(a.time_boot_ms) * 1000),
            Incoming::Msg(_, MavMessage::GLOBAL_POSITION_INT(p)) => {
                Some(u64::from(p.time_boot_ms) * 1000)
            }
            _ => None,
        })
}

/// `f` with one to four bits flipped; in one of two, the CRC made good again.
fn bit_flipped(rng: &mut Rng, f: &[u8]) -> Vec<u8> {
    let mut b = f.to_vec();
    for _ in 0..=rng.below(4) {
        let i = rng.below(b.len() as u64) as usize;
        b[i] ^= 1 << rng.below(8);
    }
    if rng.below(2) == 0 && b.first() == Some(&0xFD) && b.len() >= 12 {
        let len = usize::from(b[1]);
        let id = u32::from_le_bytes([b[7], b[8], b[9], 0]);
        if 12 + len <= b.len() {
            let crc = mavlink::calculate_crc(&b[1..10 + len], MavMessage::extra_crc(id));
            b[10 + len..12 + len].copy_from_slice(&crc.to_le_bytes());
        }
    }
    b
}

/// One fuzzing thread's job: `per_kind` datagrams of each kind to `to` (in turn), paced to
/// take `pace`, then on at that rate until the flight is done. Real frames to flip come from
/// what the vehicle sends this thread's socket, and the HIL frames.
struct Job<'a> {
    to: SocketAddr,
    bind_port: u16,
    per_kind: u64,
    pace: Duration,
    seed: u64,
    /// A HIL socket (else a ground one).
    hil: bool,
    /// The vehicle signs: frames that command it are sent as they are, and real unsigned
    /// commands that would end the flight are mixed in (else such frames are left out).
    signed: bool,
    sent: &'a [AtomicU64; 3],
    /// The vehicle's sim time as last heard, µs (shared by the threads).
    sim_us: &'a AtomicU64,
}

impl Job<'_> {
    fn run(&self, done: &AtomicBool) {
        let sock = UdpSocket::bind(("127.0.0.1", self.bind_port)).expect("bind");
        sock.set_nonblocking(true).expect("nonblocking");
        let mut rng = Rng(self.seed);
        let ids = message_ids();
        let mut real: Vec<Vec<u8>> = Vec::new();
        let mut buf = [0u8; 2048];
        let t0 = Instant::now();
        let mut n = 0u64;
        while !done.load(Ordering::Relaxed) {
            if let Ok((len, _)) = sock.recv_from(&mut buf) {
                let d = &buf[..len];
                if let Some(t) = sim_time_us(d) {
                    self.sim_us.fetch_max(t, Ordering::Relaxed);
                }
                if real.len() < 64 {
                    real.push(d.to_vec());
                } else {
                    let i = rng.below(64) as usize;
                    real[i] = d.to_vec();
                }
            }
            let now_us = self.sim_us.load(Ordering::Relaxed);
            for kind in KINDS {
                let d = match kind {
                    Kind::Random => {
                        let len = 1 + rng.below(300) as usize;
                        rng.bytes(len)
                    }
                    // On the HIL sockets, one in four is a well-formed HIL frame of now.
                    Kind::ValidFrame if self.hil && rng.below(4) == 0 => {
                        hil_frame(&mut rng, now_us)
                    }
                    // Signed, on the ground sockets, one in four a command that would end
                    // the flight if obeyed.
                    Kind::ValidFrame if self.signed && !self.hil && rng.below(4) == 0 => {
                        hostile_command(&mut rng)
                    }
                    Kind::ValidFrame => valid_frame(&mut rng, &ids),
                    Kind::BitFlip => {
                        // Half telemetry the vehicle sent, half HIL frames of now.
                        let f = match rng.below(2) {
                            0 if !real.is_empty() => {
                                real[rng.below(real.len() as u64) as usize].clone()
                            }
                            _ => hil_frame(&mut rng, now_us),
                        };
                        bit_flipped(&mut rng, &f)
                    }
                };
                if !self.hil && !self.signed && commands_us(&d) {
                    continue;
                }
                // A full socket buffer drops the datagram, as a busy link would; it counts.
                let _ = sock.send_to(&d, self.to);
                self.sent[kind as usize].fetch_add(1, Ordering::Relaxed);
            }
            n += 1;
            let due = self.pace.mul_f64(n as f64 / self.per_kind as f64);
            if let Some(wait) = due.checked_sub(t0.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    }
}

/// A flight under fuzz, checked against the clean one: at least `per_kind_total` datagrams of
/// each kind, paced to be sent by `pace`. Signed, the frames that command the vehicle are sent
/// as they are (the vehicle must refuse them: they are not signed); unsigned, they are
/// re-addressed (see the module doc).
fn fuzzed_flight(name: &str, signed: bool, clean: &[Release], pace: Duration, per_kind_total: u64) {
    let sent: [AtomicU64; 3] = Default::default();
    let sim_us = AtomicU64::new(0);
    let targets = [
        (18570 + INSTANCE, None, false),
        (14580 + INSTANCE, Some(14540 + INSTANCE), false),
        (4580 + INSTANCE, None, true),
        (4560 + INSTANCE, None, true),
    ];
    let per_socket = per_kind_total.div_ceil(targets.len() as u64);
    let (fuzzed, _) = flight(name, signed, |done| {
        std::thread::scope(|s| {
            for (i, (port, bind, hil)) in targets.into_iter().enumerate() {
                let job = Job {
                    to: SocketAddr::from(([127, 0, 0, 1], port)),
                    bind_port: bind.unwrap_or(0),
                    per_kind: per_socket,
                    pace,
                    seed: 0x9E37 + i as u64 + if signed { 100 } else { 0 },
                    hil,
                    signed,
                    sent: &sent,
                    sim_us: &sim_us,
                };
                s.spawn(move || job.run(done));
            }
        });
    });
    let counts: Vec<u64> = sent.iter().map(|c| c.load(Ordering::Relaxed)).collect();
    eprintln!("{name}: {counts:?} datagrams (random, valid frames, bit-flipped) during the flight");
    for (kind, n) in KINDS.iter().zip(&counts) {
        assert!(
            *n >= per_kind_total,
            "{name}: only {n} {kind:?} datagrams sent during the flight"
        );
    }
    assert_eq!(
        fuzzed.len(),
        clean.len(),
        "clean {clean:?}, {name} {fuzzed:?}"
    );
    for (c, f) in clean.iter().zip(&fuzzed) {
        assert_eq!(c.stations, f.stations);
        assert!(
            (c.time_s - f.time_s).abs() < 2.0,
            "clean {c:?}, {name} {f:?}"
        );
        assert!(
            (c.dip_m - f.dip_m).abs() < 0.05,
            "clean {c:?}, {name} {f:?}"
        );
    }
}

#[test]
fn a_mission_flight_under_fuzz_on_every_socket_flies_as_a_clean_one() {
    let per_kind_total: u64 = std::env::var("VTOL_FUZZ_DATAGRAMS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    let (clean, clean_wall) = flight("clean", false, |_| {});
    assert_eq!(clean.len(), 2, "{clean:?}");
    // Aim to have sent everything by half the clean flight's wall time.
    let pace = clean_wall / 2;
    fuzzed_flight("fuzzed", false, &clean, pace, per_kind_total);
    // With signing on, valid unsigned commands to the vehicle go in too: all refused.
    fuzzed_flight("fuzzed, signed", true, &clean, pace, per_kind_total);
}
