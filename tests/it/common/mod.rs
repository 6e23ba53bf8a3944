//! The test suites' minimal MAVLink ground client and the SITL they fly it against: a
//! `vtol-sitl run` on its own instance (ports + N) in this process, a ground station listening
//! where the vehicle sends (udpin), mission items; a child process stopped on drop and a
//! seeded random stream for the fuzz, lossy and soak runs.

#![allow(deprecated, dead_code)]

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::common::*;
use num_traits::FromPrimitive;
use vtol_sitl::control::ControllerKind;
use vtol_sitl::link::frame::{frame, parse_datagram};
use vtol_sitl::run::{RunOptions, run};

/// A child process (a `vtol-sitl run` or `fly`) stopped when dropped, however the test ends.
pub struct Proc(pub std::process::Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// xorshift64*: a deterministic stream, so a failure can be replayed from its seed.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    pub fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `vtol-sitl run` of the paper's vehicle on free ports (every socket bound to port 0), its
/// ground endpoint sending first to a ground station of the test's own; that station, once
/// the vehicle is healthy. The tests share one process: no fixed port may be bound twice.
pub fn start_paper(speedup: f64, duration_s: f64) -> Gcs {
    start_vehicle(sitl::Vehicle::paper(), speedup, duration_s)
}

/// `vtol-sitl run` of the paper's vehicle on the fixed ports of `instance` (for a test that
/// must know its HIL ports), its ground endpoint sending first to a ground station of the
/// test's own on a free port; that station, once the vehicle is healthy. Instances in use
/// (their ports 4560/4580/14580/18570 + N must not meet): 20, 54, 73, 75, 77.
pub fn start_instance(instance: u16, speedup: f64, duration_s: f64) -> Gcs {
    start_with_gcs(sitl::Vehicle::paper(), speedup, duration_s, false, |gcs| {
        vtol_sitl::run::Ports::InstancePeers {
            instance,
            gcs_peer: Some(gcs),
            api_peer: None,
        }
    })
}

/// `vtol-sitl run` of the paper's vehicle on free ports, its ground endpoint sending first to
/// `gcs_peer` (a proxy's, say); nothing waited for.
pub fn start_to(gcs_peer: SocketAddr, speedup: f64, duration_s: f64) {
    let ports = vtol_sitl::run::Ports::Auto {
        gcs_peer: Some(gcs_peer),
        api_peer: None,
    };
    start_with(sitl::Vehicle::paper(), ports, speedup, duration_s, false);
}

fn free_ground_socket() -> UdpSocket {
    let sock = UdpSocket::bind(("127.0.0.1", 0)).expect("bind a free ground port");
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    sock
}

/// `vtol-sitl run` of `vehicle` on free ports (every socket bound to port 0), its ground
/// endpoint sending first to a ground station of the test's own; that station, once the
/// vehicle is healthy.
pub fn start_vehicle(vehicle: sitl::Vehicle, speedup: f64, duration_s: f64) -> Gcs {
    start_vehicle_held(vehicle, speedup, duration_s, false)
}

/// [`start_vehicle`], with sim time held while the vehicle is disarmed on the ground (`hold`:
/// `run`'s ground hold).
pub fn start_vehicle_held(
    vehicle: sitl::Vehicle,
    speedup: f64,
    duration_s: f64,
    hold: bool,
) -> Gcs {
    start_with_gcs(vehicle, speedup, duration_s, hold, |gcs| {
        vtol_sitl::run::Ports::Auto {
            gcs_peer: Some(gcs),
            api_peer: None,
        }
    })
}

/// A ground station on a free port, the vehicle started on `ports(that port)`; the station,
/// once the vehicle is healthy.
fn start_with_gcs(
    vehicle: sitl::Vehicle,
    speedup: f64,
    duration_s: f64,
    hold: bool,
    ports: impl FnOnce(SocketAddr) -> vtol_sitl::run::Ports,
) -> Gcs {
    let sock = free_ground_socket();
    let ports = ports(sock.local_addr().expect("bound"));
    start_with(vehicle, ports, speedup, duration_s, hold);
    let mut g = Gcs::on(sock, None);
    g.ready();
    g
}

fn start_with(
    vehicle: sitl::Vehicle,
    ports: vtol_sitl::run::Ports,
    speedup: f64,
    duration_s: f64,
    hold_on_ground: bool,
) {
    let name = format!("{ports:?}");
    let opts = RunOptions {
        vehicle,
        controller: ControllerKind::Cascade,
        speedup: vtol_sitl::plant_link::Speedup::Factor(speedup),
        ports,
        home: mission::geo::DEFAULT_HOME,
        hil_rate_hz: 250,
        duration_s: Some(duration_s),
        log: None,
        vtol_type: false,
        bench: false,
        signing_key: None,
        hold_on_ground,
        on_bound: None,
    };
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        if let Err(e) = rt.block_on(run(opts)) {
            // Most likely another process holds this instance's ports.
            eprintln!("vtol-sitl run ({name}) stopped: {e:#}");
        }
    });
}

/// A ground station listening where the vehicle sends (udpin), as pymavlink and MAVProxy do.
pub struct Gcs {
    pub sock: UdpSocket,
    pub vehicle: Option<SocketAddr>,
    pub seq: u8,
    pub texts: Vec<String>,
    /// Messages received and not yet looked at.
    pub pending: std::collections::VecDeque<MavMessage>,
    /// The vehicle's system id, as its frames say (MAV_SYS_ID: instance N is N + 1).
    pub sysid: Option<u8>,
}

impl Gcs {
    /// A ground station on a socket of the test's own, talking to `vehicle` (or whoever
    /// writes first).
    pub fn on(sock: UdpSocket, vehicle: Option<SocketAddr>) -> Gcs {
        Gcs {
            sock,
            vehicle,
            seq: 0,
            texts: Vec::new(),
            pending: std::collections::VecDeque::new(),
            sysid: None,
        }
    }

    /// Sends `msg`; one addressed to system 1 goes to the system heard (as a ground station
    /// addresses the vehicle it sees), others as they are.
    pub fn send(&mut self, msg: &MavMessage) {
        let mut msg = msg.clone();
        if let (Some(id), Some(t)) = (self.sysid, mavlink::Message::target_system_id_mut(&mut msg))
            && *t == 1
        {
            *t = id;
        }
        let f = frame(255, 190, self.seq, &msg);
        self.seq = self.seq.wrapping_add(1);
        self.sock
            .send_to(&f, self.vehicle.expect("heard the vehicle"))
            .expect("send");
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        self.sock
            .send_to(bytes, self.vehicle.expect("vehicle"))
            .expect("send");
    }

    /// Waits (wall clock) for a message `pick` accepts.
    pub fn wait<T>(
        &mut self,
        secs: f64,
        mut pick: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<T> {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            // The rest of a datagram (the vehicle batches its streams) first.
            let Some(m) = self.pending.pop_front() else {
                if let Ok((n, from)) = self.sock.recv_from(&mut buf) {
                    self.vehicle.get_or_insert(from);
                    for (h, m) in parse_datagram(&buf[..n]) {
                        if matches!(m, MavMessage::HEARTBEAT(_)) && h.component_id == 1 {
                            self.sysid.get_or_insert((h.system_id & 0xFF) as u8);
                        }
                        self.pending.push_back(m);
                    }
                }
                continue;
            };
            if let MavMessage::STATUSTEXT(t) = &m {
                self.texts.push(vtol_sitl::link::frame::text_of(&t.text));
            }
            if let Some(v) = pick(&m) {
                return Some(v);
            }
        }
        None
    }

    /// Waits for a raw datagram `pick` accepts.
    pub fn wait_raw(&mut self, secs: f64, mut pick: impl FnMut(&[u8]) -> bool) -> bool {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            let Ok((n, _)) = self.sock.recv_from(&mut buf) else {
                continue;
            };
            if pick(&buf[..n]) {
                return true;
            }
        }
        false
    }

    /// A ground station that writes first to instance `instance`'s ground endpoint
    /// (18570 + N, as `udpout:`), from a free port: the vehicle answers whoever writes to it.
    pub fn to_instance(instance: u16) -> Gcs {
        let sock = UdpSocket::bind(("127.0.0.1", 0)).expect("bind");
        sock.set_read_timeout(Some(Duration::from_millis(100)))
            .expect("timeout");
        let vehicle = SocketAddr::from(([127, 0, 0, 1], 18570 + instance));
        let mut g = Gcs::on(sock, Some(vehicle));
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            ..HEARTBEAT_DATA::default()
        });
        // Until the vehicle is up and has heard us.
        for _ in 0..100 {
            g.send(&hb);
            if g.wait(0.2, |m| matches!(m, MavMessage::HEARTBEAT(_)).then_some(()))
                .is_some()
            {
                break;
            }
        }
        g.ready();
        g
    }

    /// Waits for the vehicle's heartbeat and its estimate (the first HIL state), as a client
    /// would for health.
    pub fn ready(&mut self) {
        self.wait(10.0, |m| {
            matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
        })
        .expect("heartbeat");
        self.wait(10.0, |m| match m {
            MavMessage::SYS_STATUS(s)
                if s.onboard_control_sensors_health.bits() & 0x1000_0000 != 0 =>
            {
                Some(())
            }
            _ => None,
        })
        .expect("healthy");
    }

    pub fn command(&mut self, command: u16, params: [f32; 7]) -> MavResult {
        let cmd = MavCmd::from_u16(command).expect("known command");
        self.send(&command_long(cmd, params));
        self.wait(5.0, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command as u16 == command => Some(a.result),
            _ => None,
        })
        .expect("ack")
    }

    /// COMMAND_INT in MAV_FRAME_GLOBAL_INT (`x`, `y` degE7, `z` AMSL m), as MAVSDK and PX4's
    /// own tests send DO_REPOSITION; the ACK's result.
    pub fn command_int(&mut self, command: u16, p: [f32; 4], x: i32, y: i32, z: f32) -> MavResult {
        let cmd = MavCmd::from_u16(command).expect("known command");
        self.send(&MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            x,
            y,
            z,
            command: cmd,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_INT,
            ..Default::default()
        }));
        self.wait(5.0, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command as u16 == command => Some(a.result),
            _ => None,
        })
        .expect("ack")
    }

    /// The vehicle's next SYS_STATUS.
    pub fn sys_status(&mut self) -> SYS_STATUS_DATA {
        self.wait(5.0, |m| match m {
            MavMessage::SYS_STATUS(s) => Some(s.clone()),
            _ => None,
        })
        .expect("SYS_STATUS")
    }

    /// The vehicle's altitude above home, mm (the next GLOBAL_POSITION_INT).
    pub fn relative_alt_mm(&mut self) -> i32 {
        self.wait(5.0, |m| match m {
            MavMessage::GLOBAL_POSITION_INT(p) => Some(p.relative_alt),
            _ => None,
        })
        .expect("position")
    }

    /// Arms, takes off to `alt_m` above home, waits (20 s wall at most) until above `until_mm`.
    pub fn take_off(&mut self, alt_m: f32, until_mm: i32) {
        assert_eq!(
            self.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            self.command(22, [0.0, 0.0, 0.0, 0.0, f32::NAN, f32::NAN, 488.0 + alt_m]),
            MavResult::MAV_RESULT_ACCEPTED
        );
        let t0 = Instant::now();
        while self.relative_alt_mm() < until_mm && t0.elapsed() < Duration::from_secs(20) {}
    }

    /// PARAM_SET (an integer parameter bytewise, as MAVSDK sends it); the echoed value.
    pub fn set_param(&mut self, name: &str, value: f64, int: bool) -> f64 {
        self.send(&param_set(name, value, int));
        let want = name.to_string();
        self.wait(5.0, move |m| match m {
            MavMessage::PARAM_VALUE(v) if vtol_sitl::link::frame::text_of(&v.param_id) == want => {
                Some(if int {
                    f64::from(v.param_value.to_bits() as i32)
                } else {
                    f64::from(v.param_value)
                })
            }
            _ => None,
        })
        .expect("PARAM_VALUE")
    }

    /// PARAM_REQUEST_READ by name: the vehicle's PARAM_VALUE.
    pub fn param_value(&mut self, name: &str) -> PARAM_VALUE_DATA {
        self.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        }));
        let want = name.to_string();
        self.wait(5.0, move |m| match m {
            MavMessage::PARAM_VALUE(v) if vtol_sitl::link::frame::text_of(&v.param_id) == want => {
                Some(v.clone())
            }
            _ => None,
        })
        .expect("PARAM_VALUE")
    }

    /// A ground station's HEARTBEAT (the data link, to the vehicle).
    pub fn heartbeat(&mut self) {
        self.send(&gcs_heartbeat());
    }

    /// The vehicle's next GLOBAL_POSITION_INT.
    pub fn position(&mut self) -> GLOBAL_POSITION_INT_DATA {
        self.wait(5.0, |m| match m {
            MavMessage::GLOBAL_POSITION_INT(p) => Some(p.clone()),
            _ => None,
        })
        .expect("position")
    }

    /// The vehicle's next HEARTBEAT.
    pub fn vehicle_heartbeat(&mut self) -> HEARTBEAT_DATA {
        self.wait(5.0, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .expect("heartbeat")
    }

    /// Waits (wall clock) for the STATUSTEXT `text` itself (or heard already).
    pub fn text_exactly(&mut self, secs: f64, text: &str) -> bool {
        if self.texts.iter().any(|t| t == text) {
            return true;
        }
        self.wait(secs, |m| match m {
            MavMessage::STATUSTEXT(t) => {
                (vtol_sitl::link::frame::text_of(&t.text) == text).then_some(())
            }
            _ => None,
        })
        .is_some()
    }

    /// Waits (wall clock) for a STATUSTEXT containing `part` (or one heard already).
    pub fn text_containing(&mut self, secs: f64, part: &str) -> Option<String> {
        if let Some(t) = self.texts.iter().find(|t| t.contains(part)) {
            return Some(t.clone());
        }
        self.wait(secs, |m| match m {
            MavMessage::STATUSTEXT(t) => {
                let t = vtol_sitl::link::frame::text_of(&t.text);
                t.contains(part).then_some(t)
            }
            _ => None,
        })
    }

    pub fn upload(&mut self, items: &[MISSION_ITEM_INT_DATA]) -> MavMissionResult {
        self.upload_of(items, MavMissionType::MAV_MISSION_TYPE_MISSION)
    }

    /// Uploads `items` (whose mission_type should be `t`) to the store of type `t`.
    pub fn upload_of(
        &mut self,
        items: &[MISSION_ITEM_INT_DATA],
        t: MavMissionType,
    ) -> MavMissionResult {
        self.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: 1,
            target_component: 1,
            mission_type: t,
            opaque_id: 0,
        }));
        loop {
            let r = self.wait(5.0, |m| match m {
                MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
                MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
                _ => None,
            });
            match r.expect("request or ack") {
                Ok(seq) => {
                    let it = items[usize::from(seq)].clone();
                    self.send(&MavMessage::MISSION_ITEM_INT(it));
                }
                Err(result) => return result,
            }
        }
    }
}

/// COMMAND_LONG to this vehicle.
/// A ground station's HEARTBEAT.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

pub fn command_long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// PARAM_SET to this vehicle (an integer parameter bytewise, as MAVSDK sends it).
pub fn param_set(name: &str, value: f64, int: bool) -> MavMessage {
    let (param_value, param_type) = if int {
        (
            f32::from_bits(value as i32 as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        )
    } else {
        (value as f32, MavParamType::MAV_PARAM_TYPE_REAL32)
    };
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value,
        target_system: 1,
        target_component: 1,
        param_id: name.into(),
        param_type,
    })
}

pub fn item(
    seq: u16,
    command: MavCmd,
    frame: MavFrame,
    p: [f32; 4],
    x: i32,
    y: i32,
    z: f32,
) -> MISSION_ITEM_INT_DATA {
    MISSION_ITEM_INT_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        x,
        y,
        z,
        seq,
        command,
        target_system: 1,
        target_component: 1,
        frame,
        current: 0,
        autocontinue: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

pub fn release_mission() -> Vec<MISSION_ITEM_INT_DATA> {
    let rel = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
    let mis = MavFrame::MAV_FRAME_MISSION;
    vec![
        item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, rel, [0.0; 4], 0, 0, 15.0),
        item(
            1,
            MavCmd::MAV_CMD_NAV_WAYPOINT,
            rel,
            [1.0, 0.0, 0.0, 0.0],
            473_979_220,
            85_455_940,
            15.0,
        ),
        item(
            2,
            MavCmd::MAV_CMD_DO_SET_SERVO,
            mis,
            [9.0, 1900.0, 0.0, 0.0],
            0,
            0,
            0.0,
        ),
        item(
            3,
            MavCmd::MAV_CMD_NAV_DELAY,
            mis,
            [5.0, 0.0, 0.0, 0.0],
            0,
            0,
            0.0,
        ),
        item(
            4,
            MavCmd::MAV_CMD_DO_SET_SERVO,
            mis,
            [10.0, 1900.0, 0.0, 0.0],
            0,
            0,
            0.0,
        ),
        item(5, MavCmd::MAV_CMD_NAV_LAND, rel, [0.0; 4], 0, 0, 0.0),
    ]
}

pub const NAN7: [f32; 7] = [f32::NAN; 7];
