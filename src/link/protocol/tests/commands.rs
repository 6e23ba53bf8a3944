//! Commands: results, targets, resends, the data link, unknown commands.

use super::*;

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
            C::MAV_CMD_DO_FIGURE_EIGHT,
            [150.0, 50.0, nan, 0.0, 0.0, 0.0, nan],
            R::MAV_RESULT_TEMPORARILY_REJECTED,
        ), // a VTOL, not in forward flight (PX4's answer)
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
            C::MAV_CMD_DO_SET_ACTUATOR,
            [nan, nan, nan, nan, 0.5, nan, 0.0],
            R::MAV_RESULT_DENIED,
        ), // actuator 5: not driven, said (it used to be ignored silently)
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
        // PX4: without the change-mode flag, UNSUPPORTED; with it, on the ground: DENIED.
        (
            C::MAV_CMD_DO_REPOSITION,
            [nan; 7],
            R::MAV_RESULT_UNSUPPORTED,
        ),
        (
            C::MAV_CMD_DO_REPOSITION,
            [-1.0, 1.0, 0.0, nan, nan, nan, nan],
            R::MAV_RESULT_DENIED,
        ),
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
        // Below home (AMSL 400 m, home at 488 m): PX4's minimum take-off altitude instead.
        (
            C::MAV_CMD_NAV_TAKEOFF,
            [nan, nan, nan, nan, nan, nan, 400.0],
            R::MAV_RESULT_ACCEPTED,
        ),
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
            let s = state_at(i * 4000, Vector3::new(0.0, 0.0, -20.0));
            v.step(s, SimTime::from_us(s.time_us));
        }
        let said = v.take_events().iter().any(
            |e| matches!(e, crate::vehicle::Event::Text(_, t) if t.starts_with("Data link lost")),
        );
        assert_eq!(said, lost, "{mavtype:?}");
    }
}

#[test]
fn an_unknown_command_gets_unsupported_with_its_own_number() {
    let f = command::unsupported_ack_frame(SYSID, 45_678, &from(), None);
    let mut reader = mavlink::MavlinkReader::new(&f[..]);
    let raw = reader
        .read_any_raw_message::<MavMessage>()
        .expect("a valid frame (CRC fixed)");
    assert_eq!(raw.message_id(), COMMAND_ACK_DATA::ID);
    // rust-mavlink cannot name command 45678: read the id from the payload.
    assert_eq!(u16::from_le_bytes([f[10], f[11]]), 45_678);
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
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, MavCmd::MAV_CMD_DO_ORBIT,
            MavCmd::MAV_CMD_INJECT_FAILURE, MavCmd::MAV_CMD_DO_FIGURE_EIGHT,
            MavCmd::MAV_CMD_DO_SET_HOME,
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

#[test]
fn a_refused_command_sent_again_is_tried_again() {
    // ARM refused (a critical battery), the pack changed, the same ARM 10 ms later: it arms.
    // Only an accepted command's resend gets the old answer (it was done once already).
    let mut v = vehicle();
    let mut p = Protocols::default();
    let t0 = Instant::now();
    let arm = long(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        1,
    );
    let charge = |v: &mut Vehicle, c: f64| {
        v.apply(crate::vehicle::VehicleCommand::SetParam {
            name: "SIM_BAT_CHARGE".into(),
            value: c,
        })
        .expect("in range");
    };
    charge(&mut v, 0.06);
    assert_eq!(
        result(&p.handle(&mut v, from(), &arm, t0)),
        Some(MavResult::MAV_RESULT_DENIED)
    );
    charge(&mut v, 1.0);
    let later = t0 + Duration::from_millis(10);
    assert_eq!(
        result(&p.handle(&mut v, from(), &arm, later)),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    assert!(v.snapshot().armed);
}

/// COMMAND_INT's INT32_MAX position is MAVLink's "not set" (PX4's tests send it for a hold
/// here): the reposition keeps the position, and the frame still says how to read z.
#[test]
fn a_command_int_with_no_position_is_a_reposition_here() {
    let v = vehicle();
    let c = command::Command::from_int(&COMMAND_INT_DATA {
        param1: -1.0,
        param2: 1.0,
        param4: f32::NAN,
        x: i32::MAX,
        y: i32::MAX,
        z: 15.0,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..Default::default()
    });
    match command::decode(&c, &v) {
        command::Decoded::Vehicle(VehicleCommand::Reposition {
            lat_lon_deg, alt, ..
        }) => {
            assert_eq!(lat_lon_deg, None);
            assert_eq!(alt, Some((15.0, ::mission::items::AltRef::Home)));
        }
        other => panic!("{other:?}"),
    }
}

proptest! {
    /// Any COMMAND_INT (any position, any frame) gets exactly one ACK and never a panic.
    #[test]
    fn any_command_int_gets_one_ack(
        cmd in prop::sample::select(vec![
            MavCmd::MAV_CMD_DO_REPOSITION, MavCmd::MAV_CMD_DO_ORBIT, MavCmd::MAV_CMD_NAV_TAKEOFF,
            MavCmd::MAV_CMD_DO_SET_MODE, MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            MavCmd::MAV_CMD_DO_FIGURE_EIGHT, MavCmd::MAV_CMD_DO_SET_HOME,
        ]),
        params in prop::array::uniform4(prop_oneof![any::<f32>(), Just(f32::NAN), -2.0f32..2000.0]),
        x in prop_oneof![any::<i32>(), Just(i32::MAX)],
        y in prop_oneof![any::<i32>(), Just(i32::MAX)],
        z in prop_oneof![any::<f32>(), Just(f32::NAN)],
        relative: bool,
    ) {
        let mut v = vehicle();
        let mut p = Protocols::default();
        let frame = if relative {
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        } else {
            MavFrame::MAV_FRAME_GLOBAL_INT
        };
        let msg = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: params[0], param2: params[1], param3: params[2], param4: params[3],
            x, y, z, command: cmd, frame, target_system: 1, target_component: 1,
            ..Default::default()
        });
        let outs = run(&mut p, &mut v, &msg);
        let acks = outs.iter().filter(|o| matches!(o, Out::Reply(MavMessage::COMMAND_ACK(_)))).count();
        prop_assert_eq!(acks, 1);
    }
}
