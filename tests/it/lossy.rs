//! The mission and parameter protocols, and a flight, through a lossy link: a loopback proxy
//! between a ground station and the vehicle's ground endpoint drops datagrams (20 %, then 40 %,
//! each way), duplicates 5 % and reorders 5 %. A 100-item mission uploads and reads back
//! identical, parameters set and read back, and a mission with two releases flies to landing.
//! The client retries as MAVSDK does (a request unanswered in 0.2 s is sent again); the
//! vehicle re-requests upload items every 250 ms for 5 s and re-sends a lost final ACK.

#![allow(deprecated)]

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::common::*;
use mavlink::dialects::common::*;

/// Loss, duplication and reordering, deterministic from a seed.
struct Faults {
    rng: Rng,
    loss: f64,
    held: Option<Vec<u8>>,
}

impl Faults {
    /// What to send, in order, for one datagram.
    fn pass(&mut self, d: &[u8]) -> Vec<Vec<u8>> {
        if self.rng.uniform() < self.loss {
            return Vec::new();
        }
        let mut out = Vec::new();
        if self.rng.uniform() < 0.05 && self.held.is_none() {
            // Held back: it goes after the next one.
            self.held = Some(d.to_vec());
            return out;
        }
        out.push(d.to_vec());
        if self.rng.uniform() < 0.05 {
            out.push(d.to_vec());
        }
        if let Some(h) = self.held.take() {
            out.push(h);
        }
        out
    }
}

/// A proxy: the vehicle sends to `vehicle_side` (here, a free port); the ground station talks to
/// `ground_side`, which this forwards to the vehicle. Stops when `stop` is set.
struct Proxy {
    vehicle_side: SocketAddr,
    ground_side: SocketAddr,
    stop: Arc<AtomicBool>,
}

impl Proxy {
    fn start(gcs: SocketAddr, loss: f64, seed: u64) -> Proxy {
        let vehicle_side = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let vehicle_side_addr = vehicle_side.local_addr().expect("addr");
        let ground_side_sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let ground_side = ground_side_sock.local_addr().expect("addr");
        let stop = Arc::new(AtomicBool::new(false));
        let vehicle: Arc<Mutex<Option<SocketAddr>>> = Arc::new(Mutex::new(None));
        for (from_vehicle, sock_in, sock_out) in [
            (true, vehicle_side.try_clone(), ground_side_sock.try_clone()),
            (
                false,
                ground_side_sock.try_clone(),
                vehicle_side.try_clone(),
            ),
        ] {
            let (sock_in, sock_out) = (sock_in.expect("clone"), sock_out.expect("clone"));
            sock_in
                .set_read_timeout(Some(Duration::from_millis(50)))
                .expect("timeout");
            let (stop, vehicle) = (stop.clone(), vehicle.clone());
            let mut faults = Faults {
                rng: Rng(seed * 2 + u64::from(from_vehicle) + 1),
                loss,
                held: None,
            };
            std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) {
                    let Ok((n, from)) = sock_in.recv_from(&mut buf) else {
                        continue;
                    };
                    let to = if from_vehicle {
                        *vehicle.lock().expect("lock") = Some(from);
                        gcs
                    } else {
                        match *vehicle.lock().expect("lock") {
                            Some(v) => v,
                            None => continue,
                        }
                    };
                    for d in faults.pass(&buf[..n]) {
                        let _ = sock_out.send_to(&d, to);
                    }
                }
            });
        }
        Proxy {
            vehicle_side: vehicle_side_addr,
            ground_side,
            stop,
        }
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// A ground station on an ephemeral port talking through `proxy`.
/// The vehicle (free ports, at `speedup`) sends to the proxy's vehicle side.
fn client(speedup: f64, loss: f64, seed: u64) -> (Gcs, Proxy) {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let proxy = Proxy::start(sock.local_addr().expect("addr"), loss, seed);
    start_to(proxy.vehicle_side, speedup, 600.0);
    let mut g = Gcs::on(sock, None);
    g.wait(20.0, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .expect("a heartbeat through the proxy");
    g.vehicle = Some(proxy.ground_side);
    (g, proxy)
}

/// Sends `msg` until `pick` accepts an answer (0.2 s each, `tries` times).
fn ask<T>(
    g: &mut Gcs,
    msg: &MavMessage,
    tries: u32,
    mut pick: impl FnMut(&MavMessage) -> Option<T>,
) -> Option<T> {
    for _ in 0..tries {
        g.send(msg);
        if let Some(v) = g.wait(0.2, &mut pick) {
            return Some(v);
        }
    }
    None
}

fn hundred_items() -> Vec<MISSION_ITEM_INT_DATA> {
    let rel = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
    (0..100u16)
        .map(|seq| match seq {
            0 => item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, rel, [0.0; 4], 0, 0, 10.0),
            99 => item(99, MavCmd::MAV_CMD_NAV_LAND, rel, [0.0; 4], 0, 0, 0.0),
            s => {
                let (n, e) = (f64::from(s % 10), f64::from(s / 10));
                let p = [0.5, f32::from(s) * 0.01, 0.0, f32::NAN];
                let lat = 473_977_420 + (n * 90.0) as i32;
                let lon = 85_455_940 + (e * 133.0) as i32;
                item(
                    s,
                    MavCmd::MAV_CMD_NAV_WAYPOINT,
                    rel,
                    p,
                    lat,
                    lon,
                    10.0 + f32::from(s % 7),
                )
            }
        })
        .collect()
}

/// Uploads through loss, answering every request (the vehicle retries its requests; the
/// client retries MISSION_COUNT until the first comes). The final MISSION_ACK's result.
fn upload_lossy(g: &mut Gcs, items: &[MISSION_ITEM_INT_DATA]) -> Option<MavMissionResult> {
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: items.len() as u16,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    });
    let answer = |m: &MavMessage| match m {
        MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
        MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
        _ => None,
    };
    let mut next = ask(g, &count, 40, answer)?;
    loop {
        let sent = match next {
            Ok(seq) => items[usize::from(seq)].clone(),
            Err(r) => return Some(r),
        };
        // Unanswered in 0.2 s: the item (or the vehicle's next request, or its final ACK)
        // was lost; send it again, as MAVSDK does. The vehicle re-requests what it lacks
        // every 250 ms and answers a re-sent last item with its ACK again.
        next = ask(g, &MavMessage::MISSION_ITEM_INT(sent), 40, answer)?;
    }
}

/// Reads the mission back through loss (each request retried).
fn download_lossy(g: &mut Gcs) -> Option<Vec<MISSION_ITEM_INT_DATA>> {
    let list = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    });
    let n = ask(g, &list, 40, |m| match m {
        MavMessage::MISSION_COUNT(c) => Some(c.count),
        _ => None,
    })?;
    let mut out = Vec::new();
    for seq in 0..n {
        let req = MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        });
        out.push(ask(g, &req, 40, |m| match m {
            MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
            _ => None,
        })?);
    }
    g.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: 1,
        target_component: 1,
        mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    Some(out)
}

fn same_item(a: &MISSION_ITEM_INT_DATA, b: &MISSION_ITEM_INT_DATA) -> bool {
    let same = |x: f32, y: f32| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
    a.seq == b.seq
        && a.command == b.command
        && a.frame == b.frame
        && (a.x, a.y) == (b.x, b.y)
        && same(a.z, b.z)
        && [a.param1, a.param2, a.param3, a.param4]
            .iter()
            .zip([b.param1, b.param2, b.param3, b.param4])
            .all(|(x, y)| same(*x, y))
}

fn param_lossy(g: &mut Gcs, name: &str, value: Option<f32>) -> Option<f32> {
    let want = name.to_string();
    let pick = move |m: &MavMessage| match m {
        MavMessage::PARAM_VALUE(v) if vtol_sitl::link::frame::text_of(&v.param_id) == want => {
            Some(v.param_value)
        }
        _ => None,
    };
    let msg = match value {
        Some(v) => param_set(name, f64::from(v), false),
        None => MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        }),
    };
    ask(g, &msg, 40, pick)
}

fn command_lossy(g: &mut Gcs, command: MavCmd, p: [f32; 7]) -> Option<MavResult> {
    let msg = command_long(command, p);
    ask(g, &msg, 40, |m| match m {
        MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
        _ => None,
    })
}

/// Uploads and reads back the 100 items, sets and reads back parameters; the wall seconds the
/// upload took. `tries`: whole uploads allowed (a client gives up and starts again).
fn transfers(g: &mut Gcs, tries: u32) -> f64 {
    let items = hundred_items();
    let t0 = Instant::now();
    let mut result = None;
    for _ in 0..tries {
        result = upload_lossy(g, &items);
        if result == Some(MavMissionResult::MAV_MISSION_ACCEPTED) {
            break;
        }
    }
    let took = t0.elapsed().as_secs_f64();
    assert_eq!(result, Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    let back = download_lossy(g).expect("read back");
    assert_eq!(back.len(), items.len());
    for (a, b) in items.iter().zip(&back) {
        assert!(same_item(a, b), "item {} differs: {a:?} vs {b:?}", a.seq);
    }
    for (name, v) in [
        ("MPC_XY_CRUISE", 4.5f32),
        ("NAV_ACC_RAD", 1.5),
        ("RTL_RETURN_ALT", 25.0),
    ] {
        assert_eq!(param_lossy(g, name, Some(v)), Some(v), "{name} set");
        assert_eq!(param_lossy(g, name, None), Some(v), "{name} read back");
    }
    took
}

#[test]
fn a_100_item_mission_and_parameters_survive_20_percent_loss() {
    let (mut g, _proxy) = client(5.0, 0.2, 1);
    let took = transfers(&mut g, 1);
    eprintln!("20 % loss: 100 items uploaded in {took:.1} s");
}

#[test]
fn a_100_item_mission_and_parameters_survive_40_percent_loss_with_retries() {
    let (mut g, _proxy) = client(5.0, 0.4, 2);
    let took = transfers(&mut g, 5);
    eprintln!("40 % loss: 100 items uploaded in {took:.1} s");
}

#[test]
fn a_release_mission_flies_to_landing_through_20_percent_loss() {
    let (mut g, _proxy) = client(10.0, 0.2, 3);
    let mut result = None;
    for _ in 0..3 {
        result = upload_lossy(&mut g, &release_mission());
        if result == Some(MavMissionResult::MAV_MISSION_ACCEPTED) {
            break;
        }
    }
    assert_eq!(result, Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        command_lossy(&mut g, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(
        command_lossy(&mut g, MavCmd::MAV_CMD_MISSION_START, [0.0; 7]),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    // Flies, releases both (SERVO_OUTPUT_RAW shows outputs 9 and 10 at 1900), lands, disarms.
    let mut released = [false; 2];
    let mut flew = false;
    let landed = g.wait(120.0, |m| {
        match m {
            MavMessage::SERVO_OUTPUT_RAW(s) => {
                released[0] |= s.servo9_raw == 1900;
                released[1] |= s.servo10_raw == 1900;
            }
            MavMessage::GLOBAL_POSITION_INT(p) => flew |= p.relative_alt > 10_000,
            MavMessage::HEARTBEAT(h)
                if flew
                    && !h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
            {
                return Some(());
            }
            _ => {}
        }
        None
    });
    assert!(landed.is_some(), "flew and disarmed");
    assert_eq!(released, [true, true]);
}
