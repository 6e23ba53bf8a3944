//! `vtol-sitl run` over real UDP sockets, driven by a minimal MAVLink ground client: identity
//! and streams, commands and their ACKs, the mission protocol, parameters, a mission with two
//! releases flown to landing, bad input, and lockstep determinism. Each test's vehicle is on
//! free ports (every integration test shares one process); the few that must know their
//! ports use a fixed instance from the list in `common::start_instance`.

#![allow(deprecated)]

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use crate::common::*;
use mavlink::dialects::common::*;
use vtol_sitl::control::ControllerKind;
use vtol_sitl::link::frame::frame;
use vtol_sitl::run::{RunOptions, run};

#[test]
fn identity_and_streams() {
    let mut g = start_paper(5.0, 120.0);
    let hb = g
        .wait(5.0, |m| {
            if let MavMessage::HEARTBEAT(h) = m {
                Some(h.clone())
            } else {
                None
            }
        })
        .expect("heartbeat");
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    // The default vehicle has a wing and a pusher (VT_TYPE 2): a VTOL's heartbeat.
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_VTOL_FIXEDROTOR);
    assert!(
        hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    );
    assert!(
        !hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    );
    for want in [33u32, 30, 245, 36, 42] {
        let got = g.wait(5.0, |m| {
            use mavlink::Message as _;
            (m.message_id() == want).then_some(())
        });
        assert!(got.is_some(), "stream {want}");
    }
    // SET_MESSAGE_INTERVAL off, REQUEST_MESSAGE for AUTOPILOT_VERSION.
    assert_eq!(
        g.command(511, [33.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(512, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let caps = g
        .wait(5.0, |m| {
            if let MavMessage::AUTOPILOT_VERSION(v) = m {
                Some(v.capabilities)
            } else {
                None
            }
        })
        .expect("version");
    assert!(caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT));
    assert!(caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE));
    let home = g
        .wait(5.0, |m| {
            if let MavMessage::HOME_POSITION(h) = m {
                Some(h.clone())
            } else {
                None
            }
        })
        .expect("home");
    assert!((f64::from(home.latitude) * 1e-7 - 47.397742).abs() < 1e-6);
}

#[test]
fn commands_ack_once_and_duplicates_are_not_run_twice() {
    let mut g = start_paper(5.0, 120.0);
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // A resend (same sender, command, parameters) within a second: the same ACK, done once.
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.wait(0.5, |_| None::<()>);
    assert_eq!(
        g.texts.iter().filter(|t| *t == "Armed").count(),
        1,
        "{:?}",
        g.texts
    );
    // Disarm on the ground.
    assert_eq!(
        g.command(400, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Takeoff while disarmed: denied with a reason.
    assert_eq!(g.command(22, NAN7), MavResult::MAV_RESULT_DENIED);
    // A command we do not support, one the dialect does not know, nonsense parameters.
    assert_eq!(g.command(206, [0.0; 7]), MavResult::MAV_RESULT_UNSUPPORTED);
    let mut raw = frame(
        255,
        190,
        0,
        &MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 0.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        }),
    );
    // Rewrite the command id to 31999 (not in the dialect) and fix the CRC.
    let len = usize::from(raw[1]);
    let mut payload = raw[10..10 + len].to_vec();
    payload.resize(33, 0);
    payload[28..30].copy_from_slice(&31999u16.to_le_bytes());
    // target_system: this instance's MAV_SYS_ID (learnt from its heartbeats), as `send` does.
    payload[30] = g.sysid.unwrap_or(1);
    payload[31] = 1;
    let mut f = raw[..10].to_vec();
    f[1] = payload.len() as u8;
    f.extend_from_slice(&payload);
    let crc = mavlink::calculate_crc(&f[1..], 152);
    f.extend_from_slice(&crc.to_le_bytes());
    raw = f;
    g.send_raw(&raw);
    // The ACK names command 31999, which the dialect cannot decode: look at the raw frame
    // (message 77, payload command = 31999, result = UNSUPPORTED (3)).
    assert!(
        g.wait_raw(5.0, |f| f.len() > 12
            && f[0] == 0xFD
            && f[7] == 77
            && f[10..12] == 31999u16.to_le_bytes()
            && f[12] == 3),
        "unknown command gets UNSUPPORTED"
    );
    assert_eq!(
        g.command(183, [f32::NAN, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        g.command(176, [1.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        g.command(3000, [4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_DENIED
    );
}

#[test]
fn mission_upload_download_set_current_clear() {
    let mut g = start_paper(5.0, 120.0);
    let m = release_mission();
    assert_eq!(g.upload(&m), MavMissionResult::MAV_MISSION_ACCEPTED);
    // Download.
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ));
    let n = g
        .wait(5.0, |m| {
            if let MavMessage::MISSION_COUNT(c) = m {
                Some(c.count)
            } else {
                None
            }
        })
        .expect("count");
    assert_eq!(n, 6);
    for seq in 0..n {
        g.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }));
        let it = g
            .wait(5.0, |m| match m {
                MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
                _ => None,
            })
            .expect("item");
        let want = m[usize::from(seq)].clone();
        assert_eq!(
            (it.command, it.x, it.y, it.z, it.param1, it.param2),
            (
                want.command,
                want.x,
                want.y,
                want.z,
                want.param1,
                want.param2
            )
        );
    }
    // Set current.
    g.send(&MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
        seq: 2,
        target_system: 1,
        target_component: 1,
    }));
    let cur = g.wait(5.0, |m| match m {
        MavMessage::MISSION_CURRENT(c) if c.seq == 2 => Some(c.total),
        _ => None,
    });
    assert_eq!(cur, Some(6));
    // And with the newer command: item 4, then an item that does not exist.
    assert_eq!(
        g.command(224, [4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.wait(5.0, |m| match m {
            MavMessage::MISSION_CURRENT(c) if c.seq == 4 => Some(()),
            _ => None,
        }),
        Some(())
    );
    assert_eq!(
        g.command(224, [40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_DENIED
    );
    // Refused uploads leave the mission as it was.
    let mut bad = release_mission();
    bad[3].command = MavCmd::MAV_CMD_DO_SET_HOME;
    assert_eq!(g.upload(&bad), MavMissionResult::MAV_MISSION_UNSUPPORTED);
    let mut bad = release_mission();
    bad[1].frame = MavFrame::MAV_FRAME_LOCAL_NED;
    assert_eq!(
        g.upload(&bad),
        MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME
    );
    let mut bad = release_mission();
    bad[2].param1 = 40.0;
    assert_eq!(g.upload(&bad), MavMissionResult::MAV_MISSION_INVALID_PARAM1);
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ));
    assert_eq!(
        g.wait(5.0, |m| if let MavMessage::MISSION_COUNT(c) = m {
            Some(c.count)
        } else {
            None
        }),
        Some(6)
    );
    // Clear.
    g.send(&MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }));
    assert_eq!(
        g.wait(5.0, |m| if let MavMessage::MISSION_ACK(a) = m {
            Some(a.mavtype)
        } else {
            None
        }),
        Some(MavMissionResult::MAV_MISSION_ACCEPTED)
    );
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ));
    assert_eq!(
        g.wait(5.0, |m| if let MavMessage::MISSION_COUNT(c) = m {
            Some(c.count)
        } else {
            None
        }),
        Some(0)
    );
}

#[test]
fn parameters_bytewise() {
    let mut g = start_paper(5.0, 120.0);
    let read = |g: &mut Gcs, name: &str| g.param_value(name);
    let v = read(&mut g, "PLD_RIGHT_OUT");
    assert_eq!(v.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
    assert_eq!(v.param_value.to_bits(), 9, "integers travel byte-wise");
    assert!(usize::from(v.param_count) == vtol_sitl::params::PARAMS.len());
    let set = |g: &mut Gcs, name: &str, value: f32, ty: MavParamType| {
        g.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: ty,
        }));
        let want = name.to_string();
        g.wait(5.0, move |m| match m {
            MavMessage::PARAM_VALUE(v) if vtol_sitl::link::frame::text_of(&v.param_id) == want => {
                Some(v.clone())
            }
            _ => None,
        })
        .expect("echo")
    };
    let e = set(
        &mut g,
        "MIS_TAKEOFF_ALT",
        12.5,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    assert_eq!(e.param_value, 12.5);
    // Out of range: the old value comes back, with a reason.
    let e = set(
        &mut g,
        "MIS_TAKEOFF_ALT",
        -4.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    assert_eq!(e.param_value, 12.5);
    // Wrong type for an integer parameter: unchanged.
    let e = set(
        &mut g,
        "PLD_LEFT_OUT",
        11.0,
        MavParamType::MAV_PARAM_TYPE_REAL32,
    );
    assert_eq!(e.param_value.to_bits(), 10);
    let e = set(
        &mut g,
        "PLD_LEFT_OUT",
        f32::from_bits(11),
        MavParamType::MAV_PARAM_TYPE_INT32,
    );
    assert_eq!(e.param_value.to_bits(), 11);
    g.wait(0.3, |_| None::<()>);
    assert!(
        g.texts.iter().any(|t| t.contains("MIS_TAKEOFF_ALT")),
        "{:?}",
        g.texts
    );
    assert!(
        g.texts.iter().any(|t| t.contains("wrong type")),
        "{:?}",
        g.texts
    );
    // The list.
    g.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    let mut seen = std::collections::BTreeSet::new();
    g.wait(5.0, |m| {
        if let MavMessage::PARAM_VALUE(v) = m {
            seen.insert(v.param_index);
        }
        (seen.len() == vtol_sitl::params::PARAMS.len()).then_some(())
    })
    .expect("all parameters");
}

#[test]
fn mission_with_two_releases_is_flown_to_landing() {
    let mut g = start_paper(50.0, 600.0);
    assert_eq!(
        g.upload(&release_mission()),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    // Arm, then MISSION_START (as pymavlink users and MAVSDK do).
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(g.command(300, [0.0; 7]), MavResult::MAV_RESULT_ACCEPTED);
    let mut reached = Vec::new();
    let mut servo9 = 0;
    let done = g.wait(60.0, |m| {
        match m {
            MavMessage::MISSION_ITEM_REACHED(r) => reached.push(r.seq),
            MavMessage::SERVO_OUTPUT_RAW(s) => servo9 = servo9.max(s.servo9_raw),
            MavMessage::HEARTBEAT(h)
                if !reached.is_empty()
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
    assert!(
        done.is_some(),
        "landed and disarmed; reached {reached:?}, texts {:?}",
        g.texts
    );
    assert_eq!(reached, vec![0, 1, 2, 3, 4, 5]);
    assert_eq!(servo9, 1900);
    assert!(
        g.texts.iter().any(|t| t == "payload right released"),
        "{:?}",
        g.texts
    );
    assert!(
        g.texts.iter().any(|t| t == "payload left released"),
        "{:?}",
        g.texts
    );
    // Releasing again: accepted, reported, nothing changes.
    assert_eq!(
        g.command(183, [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.wait(0.5, |_| None::<()>);
    assert!(
        g.texts
            .iter()
            .any(|t| t == "payload right already released"),
        "{:?}",
        g.texts
    );
}

#[test]
fn bad_input_never_takes_the_vehicle_down() {
    let mut g = start_paper(10.0, 600.0);
    g.take_off(8.0, 7500);
    // Garbage, truncated frames, random bytes, a frame with a bad CRC.
    g.send_raw(b"");
    g.send_raw(&[0xFD; 280]);
    g.send_raw(b"GET / HTTP/1.1\r\n\r\n");
    let good = frame(
        255,
        190,
        0,
        &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        }),
    );
    g.send_raw(&good[..good.len() - 4]);
    let mut bad_crc = good.clone();
    let n = bad_crc.len();
    bad_crc[n - 1] ^= 0xFF;
    g.send_raw(&bad_crc);
    // Nonsense commands and parameters.
    for c in [
        (183u16, [99.0f32, 1.0e9, 0.0, 0.0, 0.0, 0.0, 0.0]),
        (176, [f32::NAN; 7]),
        (192, [f32::INFINITY; 7]),
        (178, [0.0, -5.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        (400, [0.0; 7]),
    ] {
        let r = g.command(c.0, c.1);
        assert_ne!(
            r,
            MavResult::MAV_RESULT_ACCEPTED,
            "command {} {:?}",
            c.0,
            c.1
        );
    }
    // A mission with a bad sequence number, one with an unsupported frame.
    let mut bad = release_mission();
    bad[2].seq = 7;
    g.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 6,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    let _ = g.wait(2.0, |m| {
        matches!(m, MavMessage::MISSION_REQUEST_INT(_)).then_some(())
    });
    g.send(&MavMessage::MISSION_ITEM_INT(bad[2].clone()));
    let r = g.wait(5.0, |m| {
        if let MavMessage::MISSION_ACK(a) = m {
            Some(a.mavtype)
        } else {
            None
        }
    });
    assert_eq!(r, Some(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE));
    // Wrong-type parameter.
    g.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 1.5,
        target_system: 1,
        target_component: 1,
        param_id: "CTL_TYPE".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    // Still flying, at the take-off altitude, still talking.
    g.wait(1.0, |_| None::<()>);
    let a = g.relative_alt_mm();
    assert!((a - 8000).abs() < 500, "relative altitude {a} mm");
    let hb = g
        .wait(5.0, |m| {
            if let MavMessage::HEARTBEAT(h) = m {
                Some(h.clone())
            } else {
                None
            }
        })
        .expect("heartbeat");
    assert!(
        hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    );
}

#[test]
fn lockstep_gives_the_same_flight_twice() {
    let dirs: Vec<_> = (0..2)
        .map(|i| {
            std::env::temp_dir().join(format!("vtol-sitl-lockstep-{}-{i}", std::process::id()))
        })
        .collect();
    for d in &dirs {
        let opts = RunOptions {
            vehicle: sitl::Vehicle::paper(),
            controller: ControllerKind::Cascade,
            speedup: vtol_sitl::plant_link::Speedup::Max,
            ports: vtol_sitl::run::Ports::Auto {
                gcs_peer: None,
                api_peer: None,
            },
            home: mission::geo::DEFAULT_HOME,
            hil_rate_hz: 250,
            duration_s: Some(120.0),
            log: Some(d.clone()),
            vtol_type: false,
            bench: true,
            signing_key: None,
            hold_on_ground: false,
            on_bound: None,
        };
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let s = rt.block_on(run(opts)).expect("run");
        assert!(
            s.final_state.attached.is_empty() && s.final_state.on_ground,
            "bench mission flown"
        );
    }
    let a = std::fs::read(dirs[0].join("plant.csv")).expect("log");
    let b = std::fs::read(dirs[1].join("plant.csv")).expect("log");
    assert!(a.len() > 100_000);
    assert!(a == b, "the two runs differ");
    for d in dirs {
        std::fs::remove_dir_all(d).ok();
    }
}

/// Flies the bench mission both ways (UDP lockstep and direct calls) and checks they are the
/// same flight to the bit: every plant state, and the vehicle's own state at the end.
fn both_paths(
    controller: ControllerKind,
    tag: &str,
    vehicle: sitl::Vehicle,
) -> vtol_sitl::run::DirectFlight {
    let dir = std::env::temp_dir().join(format!("vtol-sitl-paths-{tag}-{}", std::process::id()));
    let opts = RunOptions {
        vehicle,
        controller,
        speedup: vtol_sitl::plant_link::Speedup::Max,
        ports: vtol_sitl::run::Ports::Auto {
            gcs_peer: None,
            api_peer: None,
        },
        home: mission::geo::DEFAULT_HOME,
        hil_rate_hz: 250,
        duration_s: Some(120.0),
        log: Some(dir.clone()),
        vtol_type: false,
        bench: true,
        signing_key: None,
        hold_on_ground: false,
        on_bound: None,
    };
    let direct = vtol_sitl::run::fly_direct(&opts).expect("direct");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let udp = rt.block_on(run(opts)).expect("run");
    let logged = std::fs::read_to_string(dir.join("plant.csv")).expect("log");
    std::fs::remove_dir_all(dir).ok();
    let rows: Vec<&str> = logged.lines().skip(1).collect();
    assert!(
        direct.states.len() > 10_000,
        "flew {} steps",
        direct.states.len()
    );
    assert_eq!(rows.len(), direct.states.len(), "same number of steps");
    for (i, (row, s)) in rows.iter().zip(&direct.states).enumerate() {
        assert_eq!(
            *row,
            vtol_sitl::run::log_row(s).trim_end(),
            "step {i} differs"
        );
    }
    assert_eq!(
        udp.vehicle, direct.vehicle,
        "the vehicle ends the same way on both paths"
    );
    direct
}

#[test]
fn udp_lockstep_and_direct_calls_fly_the_same_flight() {
    // DESIGN.md: the two paths give the same flight for the same inputs. The direct path runs
    // the same core through the same HIL codec; over UDP it must match to the bit.
    let direct = both_paths(ControllerKind::Cascade, "nominal", sitl::Vehicle::paper());
    let last = direct.states.last().expect("states");
    assert!(last.on_ground && last.attached.is_empty());
    // The bench ends at touchdown (before the auto-disarm): both released, no crash.
    let v = direct.vehicle;
    assert!(!v.crashed && v.released_mask == 0b11, "{v:?}");
}

#[test]
fn both_paths_tell_the_vehicle_of_a_crash() {
    // The paper's controller cannot hold the physical vehicle's CG shift after a release: it
    // crashes, the rigid body alone (with the wing of issue 14 it no longer crashes within the
    // bench's 120 s). The crash reaches the vehicle as a notice on both paths (it used to
    // reach only the UDP one): crashed, disarmed, and the same to the bit.
    let mut rigid = sitl::Vehicle::paper();
    rigid.aero = None;
    let direct = both_paths(ControllerKind::Paper, "crash", rigid);
    assert!(
        direct.states.iter().any(|s| s.crash.is_some()),
        "the flight crashes"
    );
    assert!(
        direct.vehicle.crashed && !direct.vehicle.armed,
        "{:?}",
        direct.vehicle
    );
}

#[test]
fn plant_and_autopilot_as_separate_processes() {
    let bin = env!("CARGO_BIN_EXE_vtol-sitl");
    let spawn = |args: &[&str]| {
        std::process::Command::new(bin)
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn")
    };
    // Stopped when dropped, however the test ends (a panic left an autopilot holding ports).
    let autopilot = crate::common::Proc(spawn(&["autopilot", "--instance", "20"]));
    std::thread::sleep(Duration::from_millis(200));
    let plant = crate::common::Proc(spawn(&[
        "plant",
        "--instance",
        "20",
        "--speedup",
        "5",
        "--duration",
        "300",
    ]));
    let mut g = Gcs::to_instance(20);
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(g.command(22, NAN7), MavResult::MAV_RESULT_ACCEPTED);
    let up = g.wait(20.0, |m| match m {
        MavMessage::GLOBAL_POSITION_INT(p) if p.relative_alt > 2000 => Some(()),
        _ => None,
    });
    drop(plant);
    drop(autopilot);
    assert!(
        up.is_some(),
        "took off to MIS_TAKEOFF_ALT across two processes"
    );
}

#[test]
fn serve_runs_on_sockets_bound_to_port_zero() {
    // As mini-redis's server::run(listener, shutdown): the caller binds (port 0 here, so this
    // test runs beside anything), the link serves what it is given until told to stop.
    use vtol_sitl::link::task::{LinkConfig, LinkSockets, serve};
    use vtol_sitl::plant_link::{self, HilConfig, Speedup};
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let any = std::net::SocketAddr::from(([127, 0, 0, 1], 0));
    let (sockets, plant_socket) = rt.block_on(async {
        let bind = || tokio::net::UdpSocket::bind(any);
        let s = LinkSockets {
            hil: bind().await.expect("bind"),
            gcs: bind().await.expect("bind"),
            api: bind().await.expect("bind"),
        };
        (s, bind().await.expect("bind"))
    });
    let hil_addr = sockets.hil.local_addr().expect("addr");
    let plant_addr = plant_socket.local_addr().expect("addr");
    let gcs_addr = sockets.gcs.local_addr().expect("addr");
    let client = UdpSocket::bind(any).expect("bind the ground client");
    client
        .set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let cfg = LinkConfig {
        hil_bind: hil_addr,
        gcs_bind: gcs_addr,
        gcs_peer: Some(client.local_addr().expect("addr")),
        api_bind: any,
        api_peer: Some(any),
        vtol_type: false,
        plant: Some(plant_addr),
        signing_key: None,
        hold_on_ground: false,
    };
    let params =
        vtol_sitl::sim::params_for_vehicle(&sitl::Vehicle::paper(), ControllerKind::Cascade)
            .expect("params");
    let vehicle = vtol_sitl::vehicle::Vehicle::new(params).expect("vehicle");
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let hil = HilConfig {
        autopilot: hil_addr,
        rate_hz: 250,
        speedup: Speedup::Factor(20.0),
        home: mission::geo::DEFAULT_HOME,
        duration_s: Some(600.0),
        lockstep_from_start: true,
    };
    let server = std::thread::spawn(move || {
        rt.block_on(async {
            let plant = plant_link::serve(
                sitl::Plant::new(sitl::Vehicle::paper()),
                plant_socket,
                hil,
                stop_rx.clone(),
                |_| {},
            );
            let link = serve(vehicle, sockets, cfg, stop_rx);
            let (p, l) = tokio::join!(plant, link);
            (p.expect("plant"), l.expect("link"))
        })
    });
    // The vehicle streams to the peer it was given, and answers a command.
    let mut g = Gcs::on(client, Some(gcs_addr));
    g.wait(5.0, |m| matches!(m, MavMessage::HEARTBEAT(_)).then_some(()))
        .expect("heartbeat on the port-0 socket");
    assert_eq!(
        g.command(512, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.wait(5.0, |m| {
        matches!(m, MavMessage::AUTOPILOT_VERSION(_)).then_some(())
    })
    .expect("AUTOPILOT_VERSION");
    stop_tx.send(true).expect("stop");
    let (plant, link) = server.join().expect("server thread");
    assert!(
        plant.steps > 0 && link.hil_steps > 0,
        "lockstep ran on port-0 sockets"
    );
}

#[test]
fn defects_of_issue_8_over_the_real_link() {
    // (1) The mission that killed the vehicle process: DO_SET_SERVO 9 1900, then DO_JUMP to
    // item 0 repeat 1; arm; AUTO.MISSION. It must fly (the release twice) and stay up.
    // (2) SET_MODE addressed to another system must not change this vehicle's mode.
    // Instance 50: its API endpoint sends to 14540 + 50, which is no other test's ground port
    // (instance N's API peer is instance N - 10's ground peer).
    let mut g = start_paper(10.0, 60.0);
    let mis = MavFrame::MAV_FRAME_MISSION;
    let items = vec![
        item(
            0,
            MavCmd::MAV_CMD_DO_SET_SERVO,
            mis,
            [9.0, 1900.0, 0.0, 0.0],
            0,
            0,
            0.0,
        ),
        item(
            1,
            MavCmd::MAV_CMD_DO_JUMP,
            mis,
            [0.0, 1.0, 0.0, 0.0],
            0,
            0,
            0.0,
        ),
    ];
    assert_eq!(g.upload(&items), MavMissionResult::MAV_MISSION_ACCEPTED);
    let mode = |g: &mut Gcs| {
        g.wait(5.0, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.custom_mode),
            _ => None,
        })
        .expect("heartbeat")
    };
    let hold = (4u32 << 16) | (3 << 24);
    let position = 3u32 << 16;
    assert_eq!(mode(&mut g), hold);
    g.send(&MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: position,
        target_system: 42,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
    // Two heartbeats later (2 s of sim time), still HOLD.
    mode(&mut g);
    assert_eq!(
        mode(&mut g),
        hold,
        "a SET_MODE for system 42 changed this vehicle's mode"
    );
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(176, [1.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // The mission runs to its end: MISSION_CURRENT says complete (seq == total).
    let done = g.wait(10.0, |m| match m {
        MavMessage::MISSION_CURRENT(c) if c.total == 2 && c.seq == 2 => Some(()),
        _ => None,
    });
    assert!(done.is_some(), "the mission did not complete");
    let servo9 = g.wait(5.0, |m| match m {
        MavMessage::SERVO_OUTPUT_RAW(s) => Some(s.servo9_raw),
        _ => None,
    });
    assert_eq!(servo9, Some(1900));
    // And the vehicle is still there, answering.
    assert_eq!(
        g.command(512, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
}

#[test]
fn a_stranger_on_the_hil_sockets_changes_nothing() {
    // Issue 9: one datagram to the autopilot's HIL socket used to take the vehicle over (a
    // spoofed crash disarmed it in the air; a state far ahead ended the flight). Now the
    // autopilot hears only its plant and the plant only its autopilot.
    let mut g = start_instance(54, 10.0, 300.0);
    g.take_off(10.0, 8000);
    let stranger = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let autopilot_hil = SocketAddr::from(([127, 0, 0, 1], 4580 + 54));
    let plant_hil = SocketAddr::from(([127, 0, 0, 1], 4560 + 54));
    let crash = vtol_sitl::link::frame::statustext(
        MavSeverity::MAV_SEVERITY_CRITICAL,
        "crash: touchdown at 31.3 m/s, tilt 5 deg",
    );
    let release = vtol_sitl::link::frame::statustext(
        MavSeverity::MAV_SEVERITY_INFO,
        "payload right released (output 9)",
    );
    let state = MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
        time_usec: 1_000_000_000_000,
        attitude_quaternion: [1.0, 0.0, 0.0, 0.0],
        alt: 488_000,
        lat: 473_977_420,
        lon: 85_455_940,
        ..Default::default()
    });
    let mut controls = [f32::NAN; 16];
    controls[8] = 1.0;
    controls[9] = 1.0;
    let drop_both = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: 0,
        flags: HilActuatorControlsFlags::empty(),
        controls,
        mode: MavModeFlag::empty(),
    });
    for _ in 0..20 {
        for m in [&crash, &release, &state] {
            stranger
                .send_to(&frame(1, 200, 0, m), autopilot_hil)
                .expect("send");
        }
        stranger
            .send_to(&frame(1, 1, 0, &drop_both), plant_hil)
            .expect("send");
    }
    // Two seconds of sim later: still flying, armed, not in an emergency, nothing released.
    let until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < until {
        g.wait(0.2, |_| None::<()>);
    }
    let hb = g
        .wait(5.0, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .expect("heartbeat");
    assert!(
        hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "disarmed by a stranger"
    );
    assert_ne!(hb.system_status, MavState::MAV_STATE_EMERGENCY);
    assert!(g.relative_alt_mm() > 8000, "left its altitude");
    assert!(
        !g.texts
            .iter()
            .any(|t| t.contains("released") || t.contains("crash")),
        "{:?}",
        g.texts
    );
}

#[test]
fn the_mission_s_plan_id_is_in_its_ack_its_count_and_mission_current() {
    // PX4 puts a CRC of the plan there; clients (and fly) tell a replaced mission by it.
    let mut g = start_paper(5.0, 120.0);
    let items = release_mission();
    let raw: Vec<mission::items::RawItem> = items
        .iter()
        .map(|i| mission::items::RawItem {
            seq: i.seq,
            frame: i.frame as u8,
            command: i.command as u16,
            current: i.current,
            autocontinue: i.autocontinue,
            params: [i.param1, i.param2, i.param3, i.param4],
            x: i.x,
            y: i.y,
            z: i.z,
        })
        .collect();
    let want = mission::items::plan_id(&raw);
    assert_ne!(want, 0);
    g.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: items.len() as u16,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    let ack = loop {
        let r = g.wait(5.0, |m| match m {
            MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
            MavMessage::MISSION_ACK(a) => Some(Err(a.clone())),
            _ => None,
        });
        match r.expect("request or ack") {
            Ok(seq) => g.send(&MavMessage::MISSION_ITEM_INT(
                items[usize::from(seq)].clone(),
            )),
            Err(a) => break a,
        }
    };
    assert_eq!(ack.mavtype, MavMissionResult::MAV_MISSION_ACCEPTED);
    assert_eq!(ack.opaque_id, want);
    let current = g
        .wait(5.0, |m| match m {
            MavMessage::MISSION_CURRENT(c) => Some(c.mission_id),
            _ => None,
        })
        .expect("MISSION_CURRENT");
    assert_eq!(current, want);
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ));
    let count = g
        .wait(5.0, |m| match m {
            MavMessage::MISSION_COUNT(c) => Some(c.opaque_id),
            _ => None,
        })
        .expect("MISSION_COUNT");
    assert_eq!(count, want);
}

#[test]
fn every_instance_sends_its_ground_link_to_14550_and_its_api_link_to_14540_plus_n() {
    // PX4's multi-vehicle SITL: one QGC on 14550 sees the fleet (told apart by MAV_SYS_ID);
    // MAVSDK connects to each on 14540 + N. The vehicle's own sockets are shifted by N.
    use vtol_sitl::link::task::LinkConfig;
    for n in [0u16, 1, 7] {
        let c = LinkConfig::for_instance(n);
        assert_eq!(c.gcs_peer, Some(SocketAddr::from(([127, 0, 0, 1], 14550))));
        assert_eq!(
            c.api_peer,
            Some(SocketAddr::from(([127, 0, 0, 1], 14540 + n)))
        );
        assert_eq!(c.gcs_bind.port(), 18570 + n);
        assert_eq!(c.api_bind.port(), 14580 + n);
    }
}
