//! Parameters, MAVFTP, offboard setpoints.

use super::*;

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
    // A setpoint in a frame PX4 does not take here (body FRD) is ignored: OFFBOARD stays
    // refused.
    run(&mut p, &mut v, &set(0, MavFrame::MAV_FRAME_BODY_FRD));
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

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Any offboard setpoint (any mask, frame, values, NaN or huge), flown in OFFBOARD in the
    /// air, gives rotor speeds within the mixer's range and never a panic.
    #[test]
    fn any_offboard_setpoint_flies_within_the_rotors_range(
        attitude in any::<bool>(),
        mask in any::<u16>(),
        frame in prop::sample::select(vec![
            MavFrame::MAV_FRAME_LOCAL_NED, MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            MavFrame::MAV_FRAME_BODY_NED, MavFrame::MAV_FRAME_BODY_OFFSET_NED,
        ]),
        f in prop::array::uniform12(prop_oneof![any::<f32>(), Just(f32::NAN), -20.0f32..20.0]),
    ) {
        let mut v = vehicle();
        let mut p = Protocols::default();
        let here = Vector3::new(0.0, 0.0, -10.0);
        v.step(state_at(0, here), SimTime::from_us(0));
        v.apply(crate::vehicle::VehicleCommand::Arm { force: true }).expect("arms");
        let m = if attitude {
            MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
                time_boot_ms: 0,
                q: [f[0], f[1], f[2], f[3]],
                body_roll_rate: f[4],
                body_pitch_rate: f[5],
                body_yaw_rate: f[6],
                thrust: f[7],
                target_system: 1,
                target_component: 1,
                type_mask: AttitudeTargetTypemask::from_bits_truncate(mask as u8),
                ..Default::default()
            })
        } else {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: 0,
                x: f[0], y: f[1], z: f[2], vx: f[3], vy: f[4], vz: f[5],
                afx: f[6], afy: f[7], afz: f[8], yaw: f[9], yaw_rate: f[10],
                type_mask: PositionTargetTypemask::from_bits_truncate(mask),
                target_system: 1,
                target_component: 1,
                coordinate_frame: frame,
            })
        };
        run(&mut p, &mut v, &m);
        let _ = v.apply(crate::vehicle::VehicleCommand::SetMode(Mode::Offboard));
        let w_max = v.params().get("ROT_W_MAX").expect("param");
        for k in 1..50u64 {
            let out = v.step(state_at(k * 4000, here), SimTime::from_us(k * 4000));
            for w in out.rotor_speed_radps {
                prop_assert!(w.is_finite() && (0.0..=w_max + 1e-9).contains(&w), "{w}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Any FOLLOW_TARGET (any position, altitude, velocity, capability bits, NaN or huge),
    /// followed in FOLLOW_TARGET mode in the air: rotor speeds within the mixer's range, finite,
    /// never a panic.
    #[test]
    fn any_follow_target_report_is_followed_within_the_rotors_range(
        lat in prop_oneof![any::<i32>(), 473_970_000i32..473_990_000],
        lon in prop_oneof![any::<i32>(), 85_450_000i32..85_470_000],
        alt in prop_oneof![any::<f32>(), Just(f32::NAN), 400.0f32..600.0],
        vel in prop::array::uniform3(prop_oneof![any::<f32>(), Just(f32::NAN), -5.0f32..5.0]),
        caps in any::<u8>(),
    ) {
        let mut v = vehicle();
        let mut p = Protocols::default();
        let here = Vector3::new(0.0, 0.0, -10.0);
        v.step(state_at(0, here), SimTime::from_us(0));
        v.apply(crate::vehicle::VehicleCommand::Arm { force: true }).expect("arms");
        v.step(state_at(4000, here), SimTime::from_us(4000));
        v.apply(crate::vehicle::VehicleCommand::SetMode(Mode::Follow)).expect("flying");
        let m = MavMessage::FOLLOW_TARGET(mavlink::dialects::common::FOLLOW_TARGET_DATA {
            lat,
            lon,
            alt,
            vel,
            est_capabilities: caps,
            ..Default::default()
        });
        let w_max = v.params().get("ROT_W_MAX").expect("param");
        for k in 2..100u64 {
            if k % 25 == 0 {
                run(&mut p, &mut v, &m);
            }
            let out = v.step(state_at(k * 4000, here), SimTime::from_us(k * 4000));
            for w in out.rotor_speed_radps {
                prop_assert!(w.is_finite() && (0.0..=w_max + 1e-9).contains(&w), "{w}");
            }
        }
    }
}
