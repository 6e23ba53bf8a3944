//! Every SET_MESSAGE_INTERVAL the vehicle ACCEPTS yields that message at that rate; every
//! other id is refused (UNSUPPORTED), over the real link. Instance 67 (see tests/it/link.rs for
//! the instance rule).

#![allow(deprecated)]

use std::collections::BTreeMap;

use crate::common::*;
use mavlink::dialects::common::*;
use mavlink::{Message as _, MessageData as _};

#[test]
fn every_accepted_message_interval_gives_its_stream_at_that_rate() {
    let mut g = start_paper(5.0, 600.0);
    let mut accepted = Vec::new();
    for id in 0..=12920u32 {
        // 10 Hz.
        match g.command(511, [id as f32, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0]) {
            MavResult::MAV_RESULT_ACCEPTED => accepted.push(id),
            MavResult::MAV_RESULT_UNSUPPORTED => {}
            other => panic!("message {id}: {other:?}"),
        }
    }
    for want in [
        HEARTBEAT_DATA::ID,
        GLOBAL_POSITION_INT_DATA::ID,
        HIGHRES_IMU_DATA::ID,
        SCALED_IMU_DATA::ID,
        ODOMETRY_DATA::ID,
        SYSTEM_TIME_DATA::ID,
        ESTIMATOR_STATUS_DATA::ID,
        ALTITUDE_DATA::ID,
        BATTERY_STATUS_DATA::ID,
    ] {
        assert!(
            accepted.contains(&want),
            "{want} refused; accepted {accepted:?}"
        );
    }
    // Count each message over 10 s of the vehicle's time (GLOBAL_POSITION_INT's clock).
    let mut counts: BTreeMap<u32, u32> = BTreeMap::new();
    let mut t0_ms = None;
    g.wait(60.0, |m| {
        if let MavMessage::GLOBAL_POSITION_INT(p) = m {
            let t0 = *t0_ms.get_or_insert(p.time_boot_ms);
            if p.time_boot_ms >= t0 + 10_000 {
                return Some(());
            }
        }
        if t0_ms.is_some() {
            *counts.entry(m.message_id()).or_default() += 1;
        }
        None
    })
    .expect("10 s of the vehicle's time");
    for id in &accepted {
        // ORBIT_EXECUTION_STATUS goes out only while the vehicle orbits (as PX4's).
        if *id == ORBIT_EXECUTION_STATUS_DATA::ID {
            continue;
        }
        let n = counts.get(id).copied().unwrap_or(0);
        assert!(
            (98..=102).contains(&n),
            "message {id}: {n} in 10 s at 10 Hz; all: {counts:?}"
        );
    }
    for id in counts.keys() {
        // Nothing streams that was not asked for (STATUSTEXT and ACKs are not streams).
        assert!(
            accepted.contains(id) || *id == STATUSTEXT_DATA::ID || *id == COMMAND_ACK_DATA::ID,
            "message {id} streams unasked"
        );
    }
}

/// GET_MESSAGE_INTERVAL's answer: (the ACK's result, MESSAGE_INTERVAL's interval).
fn interval_reported(g: &mut Gcs, id: u32) -> (MavResult, i32) {
    g.send(&command_long(
        MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL,
        [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let (mut ack, mut us) = (None, None);
    g.wait(5.0, |m| {
        match m {
            MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                ack = Some(a.result);
            }
            MavMessage::MESSAGE_INTERVAL(i) if u32::from(i.message_id) == id => {
                us = Some(i.interval_us);
            }
            _ => {}
        }
        (ack.is_some() && us.is_some()).then_some(())
    })
    .expect("an ACK and a MESSAGE_INTERVAL");
    (ack.expect("ack"), us.expect("interval"))
}

/// ATTITUDE messages in 5 s of the vehicle's time (their own time_boot_ms).
fn attitudes_in_5_s(g: &mut Gcs) -> u32 {
    let (mut t0, mut n) = (None, 0);
    g.wait(60.0, |m| {
        if let MavMessage::ATTITUDE(a) = m {
            let t0 = *t0.get_or_insert(a.time_boot_ms);
            if a.time_boot_ms >= t0 + 5_000 {
                return Some(());
            }
            n += 1;
        }
        None
    })
    .expect("5 s of attitude");
    n
}

#[test]
fn an_accepted_interval_is_the_one_sent_up_to_the_hil_rate_and_reported_as_sent() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 5.0, 600.0);
    let id = ATTITUDE_DATA::ID;
    // 200 Hz, under the 250 Hz HIL exchange: sent at 200 Hz (it was sent at 100 Hz once).
    let set = |g: &mut Gcs, us: f32| g.command(511, [id as f32, us, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(set(&mut g, 5_000.0), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        interval_reported(&mut g, id),
        (MavResult::MAV_RESULT_ACCEPTED, 5_000)
    );
    let n = attitudes_in_5_s(&mut g);
    assert!((995..=1005).contains(&n), "{n} in 5 s at 200 Hz");
    // 1 kHz, faster than the exchange: once per HIL step, and reported so.
    assert_eq!(set(&mut g, 1_000.0), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        interval_reported(&mut g, id),
        (MavResult::MAV_RESULT_ACCEPTED, 4_000)
    );
    let n = attitudes_in_5_s(&mut g);
    assert!((1245..=1255).contains(&n), "{n} in 5 s at 250 Hz");
    // Off: −1; a message never sent: 0 (the spec's "not available").
    assert_eq!(set(&mut g, -1.0), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(interval_reported(&mut g, id).1, -1);
    assert_eq!(interval_reported(&mut g, 9_999).1, 0);
    // The default streams report their own rates (HEARTBEAT 1 Hz).
    assert_eq!(interval_reported(&mut g, HEARTBEAT_DATA::ID).1, 1_000_000);
    // REQUEST_MESSAGE of MESSAGE_INTERVAL (param2 the message) answers the same way.
    g.send(&command_long(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [
            MESSAGE_INTERVAL_DATA::ID as f32,
            HEARTBEAT_DATA::ID as f32,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ],
    ));
    let us = g.wait(5.0, |m| match m {
        MavMessage::MESSAGE_INTERVAL(i) if u32::from(i.message_id) == HEARTBEAT_DATA::ID => {
            Some(i.interval_us)
        }
        _ => None,
    });
    assert_eq!(us, Some(1_000_000));
}
