//! Mission upload (MISSION_COUNT, then the items the vehicle asks for) and read-back (the
//! vehicle's copy compared item by item with the file).

// MISSION_REQUEST (deprecated) is still what older vehicles ask with: answered on purpose.
#![allow(deprecated)]

use mavlink::dialects::common::*;
use mission::files::MissionFile;

use super::link::Link;
use super::{FlyError, fail};

/// MISSION_COUNT, MISSION_REQUEST_LIST and each read-back MISSION_REQUEST_INT are sent this
/// many times before giving up.
const COUNT_TRIES: usize = 5;

pub(super) fn upload(link: &mut Link, mission: &MissionFile) -> Result<(), FlyError> {
    let n = mission.items.len() as u16;
    let sysid = link.sysid;
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: n,
        target_system: sysid,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    });
    let answer = |m: &MavMessage| match m {
        MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
        MavMessage::MISSION_REQUEST(r) => Some(Ok(r.seq)),
        MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
        _ => None,
    };
    // A lost MISSION_COUNT (or first request) is sent again, as MAVSDK does (1 s apart, the
    // last given 6 s); after that the vehicle re-requests what it lacks.
    let mut waits = [1.0; COUNT_TRIES];
    waits[COUNT_TRIES - 1] = 6.0;
    let mut r = link.ask(&count, &waits, answer)?;
    let mut last = None;
    loop {
        match r {
            None => {
                return fail(format!(
                    "upload refused: the vehicle stopped asking for items (last asked: {last:?})"
                ));
            }
            Some(Ok(seq)) => {
                let Some(it) = mission.items.get(usize::from(seq)) else {
                    return fail(format!(
                        "upload refused: the vehicle asked for item {seq} of {n}"
                    ));
                };
                last = Some(seq);
                link.send(&crate::link::protocol::mission::mission_item_int(
                    &it.to_raw(seq),
                    MavMissionType::MAV_MISSION_TYPE_MISSION,
                    (sysid, 1),
                    false,
                ))?;
            }
            Some(Err(MavMissionResult::MAV_MISSION_ACCEPTED)) => return Ok(()),
            Some(Err(e)) => {
                let why = link
                    .last_text_like(&["Mission rejected", "rejected"])
                    .unwrap_or_default();
                return fail(
                    format!("upload refused: {e:?} {why}")
                        .trim_end()
                        .to_string(),
                );
            }
        }
        r = link.wait(6.0, |_, m| answer(m));
    }
}

pub(super) fn read_back(link: &mut Link, mission: &MissionFile) -> Result<(), FlyError> {
    let sysid = link.sysid;
    let list = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: sysid,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    });
    let count = link.ask(&list, &[1.0; COUNT_TRIES], |m| match m {
        MavMessage::MISSION_COUNT(c) => Some(c.count),
        _ => None,
    })?;
    let Some(n) = count else {
        return fail("read-back: no MISSION_COUNT");
    };
    if usize::from(n) != mission.items.len() {
        return fail(format!(
            "read-back: the vehicle has {n} items, the file {}",
            mission.items.len()
        ));
    }
    for seq in 0..n {
        let req = MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: sysid,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        });
        let got = link.ask(&req, &[1.0; COUNT_TRIES], |m| match m {
            MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
            _ => None,
        })?;
        let Some(i) = got else {
            return fail(format!("read-back: item {seq} not sent"));
        };
        let want = mission.items[usize::from(seq)].to_raw(seq);
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        let ok = i.command as u16 == want.command
            && i.frame as u8 == want.frame
            && i.x == want.x
            && i.y == want.y
            && same(i.z, want.z)
            && [i.param1, i.param2, i.param3, i.param4]
                .iter()
                .zip(want.params)
                .all(|(a, b)| same(*a, b));
        if !ok {
            return fail(format!("read-back: item {seq} differs from the file"));
        }
    }
    // The read-back is over either way; a lost ACK only makes the vehicle time out.
    if let Err(e) = link.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: sysid,
        target_component: 1,
        mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    })) {
        tracing::warn!(error = %e, "read-back: MISSION_ACK not sent");
    }
    Ok(())
}
