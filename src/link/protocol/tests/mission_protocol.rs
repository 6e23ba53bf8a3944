//! The mission protocol: upload, its refusals, loss, any interleaving.

use super::*;

#[test]
fn mission_upload_is_validated_whole_then_reaches_the_vehicle() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let item = |seq, command| mission_item(seq, command, 9.0, 1900.0);
    assert_eq!(asks(&run(&mut p, &mut v, &mission_count(2))), Some(0));
    assert_eq!(
        asks(&run(&mut p, &mut v, &item(0, MavCmd::MAV_CMD_NAV_TAKEOFF))),
        Some(1)
    );
    let done = run(&mut p, &mut v, &item(1, MavCmd::MAV_CMD_DO_SET_SERVO));
    assert_eq!(acked(&done), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    assert_eq!(v.snapshot().mission_total, 2);
    // One the vehicle would not fly is refused whole, and the old mission stays.
    run(&mut p, &mut v, &mission_count(1));
    let bad = run(&mut p, &mut v, &item(0, MavCmd::MAV_CMD_DO_SET_HOME));
    assert_eq!(acked(&bad), Some(MavMissionResult::MAV_MISSION_UNSUPPORTED));
    assert_eq!(v.snapshot().mission_total, 2);
}

#[test]
fn a_lost_final_ack_is_sent_again_and_a_stalled_upload_is_retried_for_five_seconds() {
    let mut v = vehicle();
    let mut p = Protocols::default();
    let t0 = Instant::now();
    let item = |seq| mission_item(seq, MavCmd::MAV_CMD_NAV_WAYPOINT, 0.0, 0.0);
    p.handle(&mut v, from(), &mission_count(2), t0);
    p.handle(&mut v, from(), &item(0), t0);
    let done = p.handle(&mut v, from(), &item(1), t0);
    assert_eq!(acked(&done), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    // The ACK was lost; the client sends its last item again.
    let again = p.handle(&mut v, from(), &item(1), t0 + Duration::from_millis(500));
    assert_eq!(acked(&again), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    // A stalled upload: re-requested every 250 ms, cancelled after 5 s without progress.
    p.handle(
        &mut v,
        from(),
        &mission_count(3),
        t0 + Duration::from_secs(10),
    );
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

/// A rally plan as PX4 reads it: the NAV_LOITER_TO_ALT items after a NAV_RALLY_POINT are its
/// approach loiters (param2 the radius), until another item; a point with no position is
/// none, and closes its approaches.
#[test]
fn rally_points_carry_the_approaches_after_them() {
    let raw = |seq: u16, command: u16, north_m: f64, up: f32, radius: f32| {
        let (lat, lon, _) = ::mission::geo::DEFAULT_HOME
            .offset(&Vector3::new(north_m, 0.0, 0.0))
            .to_int();
        ::mission::items::RawItem {
            seq,
            frame: 0,
            command,
            current: 0,
            autocontinue: 1,
            params: [0.0, radius, 0.0, 0.0],
            x: lat,
            y: lon,
            z: 488.0 + up,
        }
    };
    let mut no_position = raw(4, 5100, 0.0, 0.0, 0.0);
    (no_position.x, no_position.y) = (0, 0);
    let items = [
        raw(0, 5100, 0.0, 0.0, 0.0),
        raw(1, 31, 300.0, 30.0, 120.0),
        raw(2, 31, -300.0, 30.0, f32::NAN),
        raw(3, 5100, 500.0, 0.0, 0.0),
        no_position,
        raw(5, 31, 900.0, 30.0, 80.0),
    ];
    let points = super::mission::rally_points(&items);
    assert_eq!(points.len(), 2);
    assert_eq!(points[0].approaches.len(), 2);
    assert_eq!(points[0].approaches[0].radius_m, Some(120.0));
    assert_eq!(
        points[0].approaches[1].radius_m, None,
        "NaN: NAV_LOITER_RAD"
    );
    assert!((points[0].approaches[0].at.alt_m - 518.0).abs() < 1e-3);
    assert!(
        points[1].approaches.is_empty(),
        "after a point with no position: none"
    );
}
