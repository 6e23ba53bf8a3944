//! Every SET_MESSAGE_INTERVAL the vehicle ACCEPTS yields that message at that rate; every
//! other id is refused (UNSUPPORTED), over the real link. Instance 67 (see tests/link.rs for
//! the instance rule).

mod common;

use std::collections::BTreeMap;

use common::*;
use mavlink::dialects::common::*;
use mavlink::{Message as _, MessageData as _};

#[test]
fn every_accepted_message_interval_gives_its_stream_at_that_rate() {
    start(67, 5.0, 600.0);
    let mut g = Gcs::connect(67);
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
