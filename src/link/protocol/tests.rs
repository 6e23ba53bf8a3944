//! The protocol handlers against a real [`Vehicle`], no sockets: each command's MAV_RESULT,
//! one target check (SET_MODE included), duplicates, the mission upload, parameters, and any
//! command at all answered without a panic.

use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

use super::*;
use crate::control::VehicleState;
use crate::vehicle::params::{PARAMS, Params};
use crate::vehicle::{Mode, Vehicle};

fn from() -> Sender {
    Sender {
        endpoint: 0,
        addr: "127.0.0.1:14550".parse().expect("addr"),
        sysid: 255,
        compid: 190,
    }
}

/// A vehicle with a state on the ground.
fn vehicle() -> Vehicle {
    let mut v = Vehicle::new(Params::default()).expect("defaults");
    v.set_origin(::mission::geo::DEFAULT_HOME);
    for i in 1..=25u64 {
        let s = VehicleState {
            time_us: i * 4000,
            pos_ned_m: Vector3::zeros(),
            vel_ned_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_frd_rps: Vector3::zeros(),
            specific_force_frd_mps2: Vector3::new(0.0, 0.0, -9.81),
            landed: false,
        };
        v.step(s, crate::time::SimTime::from_us(s.time_us));
    }
    v
}

fn long(command: MavCmd, p: [f32; 7], target_system: u8) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system,
        target_component: 1,
        confirmation: 0,
    })
}

fn result(outs: &[Out]) -> Option<MavResult> {
    outs.iter().find_map(|o| match o {
        Out::Reply(MavMessage::COMMAND_ACK(a)) => Some(a.result),
        _ => None,
    })
}

fn run(p: &mut Protocols, v: &mut Vehicle, m: &MavMessage) -> Vec<Out> {
    p.handle(v, from(), m, Instant::now())
}

#[test]
fn each_command_gets_its_result() {
    use MavCmd as C;
    use MavResult as R;
    let nan = f32::NAN;
    let cases: Vec<(MavCmd, [f32; 7], MavResult)> = vec![
        (
            C::MAV_CMD_COMPONENT_ARM_DISARM,
            [7.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (C::MAV_CMD_NAV_TAKEOFF, [nan; 7], R::MAV_RESULT_DENIED), // not armed
        (
            C::MAV_CMD_DO_SET_MODE,
            [0.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ), // no custom flag
        (
            C::MAV_CMD_DO_SET_MODE,
            [1.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ), // no such mode
        (
            C::MAV_CMD_DO_SET_MODE,
            [1.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ), // no mission
        (
            C::MAV_CMD_DO_SET_MODE,
            [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_TEMPORARILY_REJECTED,
        ),
        (
            C::MAV_CMD_DO_SET_MODE,
            [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_DO_SET_SERVO,
            [9.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_DO_SET_SERVO,
            [17.0, 1900.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_DO_SET_ACTUATOR,
            [nan, 0.9, nan, nan, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_DO_SET_ACTUATOR,
            [2.0, nan, nan, nan, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_DO_GRIPPER,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_DO_GRIPPER,
            [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_DO_CHANGE_SPEED,
            [1.0, 4.0, -1.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_DO_CHANGE_SPEED,
            [1.0, -5.0, -1.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_DO_REPOSITION,
            [f32::INFINITY; 7],
            R::MAV_RESULT_DENIED,
        ),
        (C::MAV_CMD_DO_REPOSITION, [nan; 7], R::MAV_RESULT_DENIED), // not flying
        (
            C::MAV_CMD_DO_SET_MISSION_CURRENT,
            [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (C::MAV_CMD_MISSION_START, [0.0; 7], R::MAV_RESULT_DENIED),
        (
            C::MAV_CMD_DO_VTOL_TRANSITION,
            [4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_SET_MESSAGE_INTERVAL,
            [33.0, 20_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_SET_MESSAGE_INTERVAL,
            [33.0, -7.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_REQUEST_MESSAGE,
            [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_REQUEST_MESSAGE,
            [22.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_REQUEST_MESSAGE,
            [22.0, 9999.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_DENIED,
        ),
        (
            C::MAV_CMD_REQUEST_MESSAGE,
            [9999.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_UNSUPPORTED,
        ),
        (
            C::MAV_CMD_GET_HOME_POSITION,
            [0.0; 7],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_DO_FLIGHTTERMINATION,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_UNSUPPORTED,
        ),
        (
            C::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            R::MAV_RESULT_ACCEPTED,
        ),
        (
            C::MAV_CMD_NAV_TAKEOFF,
            [nan, nan, nan, nan, nan, nan, 400.0],
            R::MAV_RESULT_DENIED,
        ), // below home
        (C::MAV_CMD_NAV_TAKEOFF, [nan; 7], R::MAV_RESULT_ACCEPTED),
        (
            C::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            [0.0; 7],
            R::MAV_RESULT_ACCEPTED,
        ),
        (C::MAV_CMD_NAV_LAND, [0.0; 7], R::MAV_RESULT_ACCEPTED),
    ];
    let mut v = vehicle();
    let mut p = Protocols::default();
    let t0 = Instant::now();
    for (i, (cmd, params, want)) in cases.into_iter().enumerate() {
        // More than a second apart: none is taken for a resend of an earlier one.
        let now = t0 + Duration::from_millis(1100 * i as u64);
        let outs = p.handle(&mut v, from(), &long(cmd, params, 1), now);
        assert_eq!(result(&outs), Some(want), "{cmd:?} {params:?} {outs:?}");
    }
}

#[test]
fn messages_for_another_system_are_ignored_set_mode_included() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let arm = long(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        2,
    );
    assert!(run(&mut p, &mut v, &arm).is_empty());
    assert!(!v.snapshot().armed);
    let to = |target_system| {
        MavMessage::SET_MODE(SET_MODE_DATA {
            custom_mode: Mode::Position.custom_mode(),
            target_system,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        })
    };
    assert!(run(&mut p, &mut v, &to(7)).is_empty());
    assert_eq!(
        v.snapshot().mode,
        Mode::Hold,
        "SET_MODE to system 7 changed nothing"
    );
    // For this vehicle: done, and acknowledged as DO_SET_MODE (as PX4 does).
    assert_eq!(
        result(&run(&mut p, &mut v, &to(1))),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(v.snapshot().mode, Mode::Position);
    let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 99,
    });
    assert!(run(&mut p, &mut v, &list).is_empty(), "another component");
}

#[test]
fn a_resent_command_is_answered_again_not_done_again() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let arm = long(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        1,
    );
    let t0 = Instant::now();
    assert_eq!(
        result(&p.handle(&mut v, from(), &arm, t0)),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    v.take_events();
    let again = p.handle(&mut v, from(), &arm, t0 + Duration::from_millis(300));
    assert_eq!(result(&again), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert!(v.take_events().is_empty(), "not armed twice");
}

#[test]
fn back_to_back_commands_are_commands_not_resends() {
    // ARM, DISARM, ARM within a second: three commands, the vehicle ends armed; HOLD, POSCTL,
    // HOLD ends in HOLD. (The filter used to answer the third as a resend of the first.)
    let mut v = vehicle();
    let mut p = Protocols::default();
    let t0 = Instant::now();
    let arm = |a: f32| {
        long(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [a, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            1,
        )
    };
    for (i, a) in [1.0, 0.0, 1.0].into_iter().enumerate() {
        let now = t0 + Duration::from_millis(10 * i as u64);
        assert_eq!(
            result(&p.handle(&mut v, from(), &arm(a), now)),
            Some(MavResult::MAV_RESULT_ACCEPTED)
        );
    }
    assert!(v.snapshot().armed);
    let mode = |sub: f32, main: f32| {
        long(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, main, sub, 0.0, 0.0, 0.0, 0.0],
            1,
        )
    };
    for (i, (main, sub)) in [(4.0, 3.0), (3.0, 0.0), (4.0, 3.0)].into_iter().enumerate() {
        let now = t0 + Duration::from_millis(100 + 10 * i as u64);
        p.handle(&mut v, from(), &mode(sub, main), now);
    }
    assert_eq!(v.snapshot().mode, Mode::Hold);
    // The same command from another sender is that sender's own.
    let other = Sender {
        sysid: 254,
        ..from()
    };
    let disarm = arm(0.0);
    p.handle(&mut v, from(), &disarm, t0 + Duration::from_millis(200));
    v.apply(crate::vehicle::VehicleCommand::Arm { force: false })
        .expect("arms");
    v.take_events();
    p.handle(&mut v, other, &disarm, t0 + Duration::from_millis(210));
    assert!(
        !v.snapshot().armed,
        "another sender's identical command is done"
    );
}

#[test]
fn only_a_ground_station_heartbeat_is_the_data_link() {
    let hb = |mavtype| {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    };
    let set = |v: &mut Vehicle| {
        v.apply(crate::vehicle::VehicleCommand::SetParam {
            name: "NAV_DLL_ACT".into(),
            value: 2.0,
        })
        .expect("param");
    };
    // Another vehicle's heartbeat is not a ground station: no link, so no loss later.
    for (mavtype, lost) in [
        (MavType::MAV_TYPE_QUADROTOR, false),
        (MavType::MAV_TYPE_GCS, true),
    ] {
        let mut v = vehicle();
        set(&mut v);
        let mut p = Protocols::default();
        run(&mut p, &mut v, &hb(mavtype));
        for i in 26..=3000u64 {
            let s = VehicleState {
                time_us: i * 4000,
                pos_ned_m: Vector3::new(0.0, 0.0, -20.0),
                vel_ned_mps: Vector3::zeros(),
                attitude: UnitQuaternion::identity(),
                rate_frd_rps: Vector3::zeros(),
                specific_force_frd_mps2: Vector3::new(0.0, 0.0, -9.81),
                landed: false,
            };
            v.step(s, crate::time::SimTime::from_us(s.time_us));
        }
        let said = v.take_events().iter().any(
            |e| matches!(e, crate::vehicle::Event::Text(_, t) if t.starts_with("Data link lost")),
        );
        assert_eq!(said, lost, "{mavtype:?}");
    }
}

#[test]
fn an_unknown_command_gets_unsupported_with_its_own_number() {
    let f = command::unsupported_ack_frame(45_678, &from());
    let mut reader = mavlink::MavlinkReader::new(&f[..]);
    let raw = reader
        .read_any_raw_message::<MavMessage>()
        .expect("a valid frame (CRC fixed)");
    assert_eq!(raw.message_id(), COMMAND_ACK_DATA::ID);
    // rust-mavlink cannot name command 45678: read the id from the payload.
    assert_eq!(u16::from_le_bytes([f[10], f[11]]), 45_678);
}

#[test]
fn mission_upload_is_validated_whole_then_reaches_the_vehicle() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let count = |count| {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        })
    };
    let item = |seq: u16, command| {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param1: 9.0,
            param2: 1900.0,
            param3: 0.0,
            param4: 0.0,
            x: 0,
            y: 0,
            z: 10.0,
            seq,
            command,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            current: 0,
            autocontinue: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        })
    };
    let asks = |o: &[Out]| {
        o.iter().find_map(|o| match o {
            Out::Reply(MavMessage::MISSION_REQUEST_INT(r)) => Some(r.seq),
            _ => None,
        })
    };
    let acked = |o: &[Out]| {
        o.iter().find_map(|o| match o {
            Out::Reply(MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
            _ => None,
        })
    };
    assert_eq!(asks(&run(&mut p, &mut v, &count(2))), Some(0));
    assert_eq!(
        asks(&run(&mut p, &mut v, &item(0, MavCmd::MAV_CMD_NAV_TAKEOFF))),
        Some(1)
    );
    let done = run(&mut p, &mut v, &item(1, MavCmd::MAV_CMD_DO_SET_SERVO));
    assert_eq!(acked(&done), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    assert_eq!(v.snapshot().mission_total, 2);
    // One the vehicle would not fly is refused whole, and the old mission stays.
    run(&mut p, &mut v, &count(1));
    let bad = run(&mut p, &mut v, &item(0, MavCmd::MAV_CMD_NAV_VTOL_TAKEOFF));
    assert_eq!(acked(&bad), Some(MavMissionResult::MAV_MISSION_UNSUPPORTED));
    assert_eq!(v.snapshot().mission_total, 2);
}

#[test]
fn a_lost_final_ack_is_sent_again_and_a_stalled_upload_is_retried_for_five_seconds() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let t0 = Instant::now();
    let count = |count| {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        })
    };
    let item = |seq| {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param1: 0.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            x: 0,
            y: 0,
            z: 10.0,
            seq,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            current: 0,
            autocontinue: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        })
    };
    let acked = |o: &[Out]| {
        o.iter().find_map(|o| match o {
            Out::Reply(MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
            _ => None,
        })
    };
    p.handle(&mut v, from(), &count(2), t0);
    p.handle(&mut v, from(), &item(0), t0);
    let done = p.handle(&mut v, from(), &item(1), t0);
    assert_eq!(acked(&done), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    // The ACK was lost; the client sends its last item again.
    let again = p.handle(&mut v, from(), &item(1), t0 + Duration::from_millis(500));
    assert_eq!(acked(&again), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    // A stalled upload: re-requested every 250 ms, cancelled after 5 s without progress.
    p.handle(&mut v, from(), &count(3), t0 + Duration::from_secs(10));
    let mut requests = 0;
    let mut cancelled_at = None;
    for k in 1..=300u64 {
        let now = t0 + Duration::from_secs(10) + Duration::from_millis(50 * k);
        for (_, o) in p.tick(now) {
            match o {
                Out::Reply(MavMessage::MISSION_REQUEST_INT(_)) => requests += 1,
                Out::Reply(MavMessage::MISSION_ACK(a)) => {
                    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
                    cancelled_at.get_or_insert(50 * k);
                }
                _ => {}
            }
        }
    }
    let ms = cancelled_at.expect("cancelled");
    assert!((5000..=5600).contains(&ms), "cancelled after {ms} ms");
    assert!(requests >= 18, "{requests} re-requests");
}

#[test]
fn parameters_by_name_and_index_and_refused_values() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let list = MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    });
    assert_eq!(run(&mut p, &mut v, &list).len(), PARAMS.len());
    let set = |name: &str, value: f32, t| {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: t,
        })
    };
    let echoed = |o: &[Out]| {
        o.iter().find_map(|o| match o {
            Out::Broadcast(MavMessage::PARAM_VALUE(v)) => Some(v.param_value),
            _ => None,
        })
    };
    let ok = run(
        &mut p,
        &mut v,
        &set("MPC_XY_CRUISE", 4.0, MavParamType::MAV_PARAM_TYPE_REAL32),
    );
    assert_eq!(echoed(&ok), Some(4.0));
    let out_of_range = run(
        &mut p,
        &mut v,
        &set("MPC_XY_CRUISE", 400.0, MavParamType::MAV_PARAM_TYPE_REAL32),
    );
    assert_eq!(echoed(&out_of_range), Some(4.0), "unchanged, echoed");
    let int = f32::from_bits(11);
    let ok = run(
        &mut p,
        &mut v,
        &set("PLD_LEFT_OUT", int, MavParamType::MAV_PARAM_TYPE_INT32),
    );
    assert_eq!(echoed(&ok).map(f32::to_bits), Some(11));
    let wrong = run(
        &mut p,
        &mut v,
        &set("PLD_LEFT_OUT", 3.0, MavParamType::MAV_PARAM_TYPE_REAL32),
    );
    assert_eq!(
        echoed(&wrong).map(f32::to_bits),
        Some(11),
        "wrong type refused"
    );
}

proptest! {
    /// Any COMMAND_LONG with any parameters gets exactly one ACK and never a panic.
    #[test]
    fn any_command_long_gets_one_ack(
        cmd in prop::sample::select(vec![
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavCmd::MAV_CMD_NAV_TAKEOFF, MavCmd::MAV_CMD_NAV_LAND,
            MavCmd::MAV_CMD_DO_SET_MODE, MavCmd::MAV_CMD_DO_SET_SERVO, MavCmd::MAV_CMD_DO_SET_ACTUATOR,
            MavCmd::MAV_CMD_DO_GRIPPER, MavCmd::MAV_CMD_DO_CHANGE_SPEED, MavCmd::MAV_CMD_DO_REPOSITION,
            MavCmd::MAV_CMD_MISSION_START, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavCmd::MAV_CMD_REQUEST_MESSAGE, MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
        ]),
        params in prop::array::uniform7(prop_oneof![any::<f32>(), Just(f32::NAN), -2.0f32..2000.0]),
    ) {
        let mut v = vehicle();
        let mut p = Protocols::default();
        let outs = run(&mut p, &mut v, &long(cmd, params, 0));
        let acks = outs.iter().filter(|o| matches!(o, Out::Reply(MavMessage::COMMAND_ACK(_)))).count();
        prop_assert_eq!(acks, 1);
    }
}

/// Any mission-protocol message, from one of two senders, with small numbers.
fn mission_message() -> impl Strategy<Value = (bool, MavMessage)> {
    let t = prop::sample::select(vec![
        MavMissionType::MAV_MISSION_TYPE_MISSION,
        MavMissionType::MAV_MISSION_TYPE_FENCE,
        MavMissionType::MAV_MISSION_TYPE_RALLY,
        MavMissionType::MAV_MISSION_TYPE_ALL,
    ]);
    let cmd = prop::sample::select(vec![
        MavCmd::MAV_CMD_NAV_WAYPOINT,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        MavCmd::MAV_CMD_DO_JUMP,
        MavCmd::MAV_CMD_DO_SET_SERVO,
        MavCmd::MAV_CMD_NAV_LAND,
    ]);
    let msg = prop_oneof![
        (0u16..6, t.clone()).prop_map(|(count, mission_type)| {
            MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count,
                target_system: 1,
                target_component: 1,
                mission_type,
                opaque_id: 0,
            })
        }),
        (
            0u16..7,
            cmd,
            t.clone(),
            prop::array::uniform4(-2.0f32..20.0),
            0.0f32..30.0
        )
            .prop_map(|(seq, command, mission_type, p, z)| {
                MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                    param1: p[0],
                    param2: p[1],
                    param3: p[2],
                    param4: p[3],
                    x: 0,
                    y: 0,
                    z,
                    seq,
                    command,
                    target_system: 1,
                    target_component: 1,
                    frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    current: 0,
                    autocontinue: 1,
                    mission_type,
                })
            }),
        (0u16..7, t.clone()).prop_map(|(seq, mission_type)| {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
                mission_type,
            })
        }),
        t.clone().prop_map(|mission_type| {
            MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type,
            })
        }),
        t.prop_map(|mission_type| {
            MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 1,
                mission_type,
            })
        }),
        (0u16..7).prop_map(|seq| {
            MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
            })
        }),
    ];
    (any::<bool>(), msg)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Any interleaving of mission-protocol messages from two ground stations, with retries
    /// on the wall clock in between, never panics; what the vehicle holds is always a mission
    /// it accepted (its current item within it), and a download always says how many items.
    #[test]
    fn any_mission_protocol_exchange_keeps_the_store_consistent(
        msgs in prop::collection::vec((mission_message(), 0u64..800), 1..40)
    ) {
        let mut v = vehicle();
        let mut p = Protocols::default();
        let other = Sender { addr: "127.0.0.1:14551".parse().expect("addr"), sysid: 254, ..from() };
        let mut now = Instant::now();
        for ((second, m), gap_ms) in msgs {
            now += Duration::from_millis(gap_ms);
            let who = if second { other } else { from() };
            let _ = p.tick(now);
            let outs = p.handle(&mut v, who, &m, now);
            if let MavMessage::MISSION_REQUEST_LIST(_) = m {
                let counts = outs.iter().filter(|o| matches!(o, Out::Reply(MavMessage::MISSION_COUNT(_)))).count();
                prop_assert_eq!(counts, 1);
            }
            let s = v.snapshot();
            prop_assert!(s.mission_total <= usize::from(mission::MAX_ITEMS));
            prop_assert!(s.mission_current <= s.mission_total);
        }
    }
}

#[test]
fn mavftp_gets_an_immediate_nak_so_clients_fall_back() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let mut payload = [0u8; 251];
    payload[0..2].copy_from_slice(&41u16.to_le_bytes());
    payload[2] = 7; // session
    payload[3] = 4; // OpenFileRO
    let req = MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system: 1,
        target_component: 1,
        payload,
    });
    let outs = run(&mut p, &mut v, &req);
    let Some(Out::Reply(MavMessage::FILE_TRANSFER_PROTOCOL(f))) = outs.first() else {
        panic!("{outs:?}")
    };
    let r = &f.payload;
    assert_eq!(u16::from_le_bytes([r[0], r[1]]), 42, "sequence + 1");
    assert_eq!(
        (r[2], r[3], r[5], r[12]),
        (7, 129, 4, 10),
        "session, NAK, opcode, FileNotFound"
    );
    assert_eq!((f.target_system, f.target_component), (255, 190));
}

#[test]
fn offboard_setpoints_fill_what_the_mask_leaves_out() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let set = |mask: u16, frame| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: 0,
            x: 1.0,
            y: 2.0,
            z: -5.0,
            vx: 0.5,
            vy: 0.0,
            vz: 0.0,
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: f32::NAN,
            yaw_rate: 0.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
        })
    };
    // A body-frame setpoint is not one this vehicle follows: OFFBOARD stays refused.
    run(&mut p, &mut v, &set(0, MavFrame::MAV_FRAME_BODY_NED));
    let offboard = long(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        1,
    );
    let t0 = Instant::now();
    assert_eq!(
        result(&p.handle(&mut v, from(), &offboard, t0)),
        Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED)
    );
    // A local NED one (position ignored by the mask, NaN yaw): accepted, OFFBOARD allowed.
    run(&mut p, &mut v, &set(0b111, MavFrame::MAV_FRAME_LOCAL_NED));
    let later = t0 + Duration::from_secs(2);
    assert_eq!(
        result(&p.handle(&mut v, from(), &offboard, later)),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!(v.snapshot().mode, Mode::Offboard);
}
