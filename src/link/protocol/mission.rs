//! The mission protocol (MAVLink's mission microservice) for the mission, fence and rally
//! stores: upload (MISSION_COUNT, then MISSION_REQUEST_INT for each item, retried on the wall
//! clock, validated whole with [`validate`] before the vehicle sees it), download, clear, and
//! the current item. The fence goes to the vehicle, which enforces it; rally points are stored
//! and served.

use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::*;
use mission::fence::{Fence, FenceError};
use mission::items::{ItemError, RawItem, plan_id, validate};
use num_traits::FromPrimitive;

use super::{Out, Sender, text};
use crate::vehicle::navigator::approach::{Approach, RallyPoint};
use crate::vehicle::{Vehicle, VehicleCommand};

/// Largest mission (and fence, rally) store.
pub const MAX_ITEMS: u16 = 1000;
/// A stalled upload's item is asked for again after this long, for up to 5 s without
/// progress (PX4's mission manager: 250 ms, 5 s).
const RETRY_AFTER: Duration = Duration::from_millis(250);
const GIVE_UP_AFTER: Duration = Duration::from_secs(5);
/// How long a finished upload's ACK is sent again for a re-sent item (the ACK was lost).
const ACK_AGAIN_FOR: Duration = Duration::from_secs(5);
/// Another sender may start an upload over one that has been silent this long.
const STALE_UPLOAD: Duration = Duration::from_secs(5);

pub(crate) struct Upload {
    from: Sender,
    mission_type: MavMissionType,
    items: Vec<Option<RawItem>>,
    next: u16,
    /// When the last request went out (the retry timer).
    last_activity: Instant,
    /// When the last new item came (the give-up timer).
    last_progress: Instant,
}

/// The stores and the upload in progress.
#[derive(Default)]
pub struct MissionProtocol {
    upload: Option<Upload>,
    fence: Vec<RawItem>,
    rally: Vec<RawItem>,
    /// The raw form of the current mission, for download.
    mission_raw: Vec<RawItem>,
    /// The last finished upload: (sender, type, count, result, when), to answer a re-sent
    /// item with the same MISSION_ACK.
    finished: Option<(Sender, MavMissionType, u16, MavMissionResult, Instant)>,
}

fn mission_ack(to: &Sender, t: MavMissionType, r: MavMissionResult) -> Out {
    mission_ack_id(to, t, r, 0)
}

/// A MISSION_ACK carrying the plan id (`opaque_id`) of what was accepted.
fn mission_ack_id(to: &Sender, t: MavMissionType, r: MavMissionResult, plan_id: u32) -> Out {
    Out::Reply(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: to.sysid,
        target_component: to.compid,
        mavtype: r,
        mission_type: t,
        opaque_id: plan_id,
    }))
}

fn item_error(e: ItemError) -> MavMissionResult {
    use MavMissionResult::*;
    match e {
        ItemError::Unsupported(_) => MAV_MISSION_UNSUPPORTED,
        ItemError::UnsupportedFrame(_) => MAV_MISSION_UNSUPPORTED_FRAME,
        ItemError::InvalidSequence(_) => MAV_MISSION_INVALID_SEQUENCE,
        ItemError::InvalidParam(n) => match n {
            1 => MAV_MISSION_INVALID_PARAM1,
            2 => MAV_MISSION_INVALID_PARAM2,
            3 => MAV_MISSION_INVALID_PARAM3,
            4 => MAV_MISSION_INVALID_PARAM4,
            5 => MAV_MISSION_INVALID_PARAM5_X,
            6 => MAV_MISSION_INVALID_PARAM6_Y,
            _ => MAV_MISSION_INVALID_PARAM7,
        },
    }
}

fn fence_error(e: &FenceError) -> MavMissionResult {
    use MavMissionResult::*;
    match e {
        FenceError::NotAFenceItem(..) => MAV_MISSION_UNSUPPORTED,
        FenceError::BadPosition(_) => MAV_MISSION_INVALID_PARAM5_X,
        FenceError::TooFewVertices(..) | FenceError::PolygonCut(..) | FenceError::BadRadius(..) => {
            MAV_MISSION_INVALID_PARAM1
        }
    }
}

fn raw_of_int(m: &MISSION_ITEM_INT_DATA) -> RawItem {
    RawItem {
        seq: m.seq,
        frame: m.frame as u8,
        command: m.command as u16,
        current: m.current,
        autocontinue: m.autocontinue,
        params: [m.param1, m.param2, m.param3, m.param4],
        x: m.x,
        y: m.y,
        z: m.z,
    }
}

fn raw_of_float(m: &MISSION_ITEM_DATA) -> RawItem {
    let global = matches!(m.frame as u8, 0 | 3 | 5 | 6);
    let e7 = |v: f32| {
        if global {
            (f64::from(v) * 1e7).round() as i32
        } else {
            v as i32
        }
    };
    RawItem {
        seq: m.seq,
        frame: m.frame as u8,
        command: m.command as u16,
        current: m.current,
        autocontinue: m.autocontinue,
        params: [m.param1, m.param2, m.param3, m.param4],
        x: e7(m.x),
        y: e7(m.y),
        z: m.z,
    }
}

impl MissionProtocol {
    /// The plan id of the `t` store: the mission's (0 for the fence and rally stores).
    fn plan_id(&self, t: MavMissionType) -> u32 {
        if t == MavMissionType::MAV_MISSION_TYPE_MISSION {
            plan_id(&self.mission_raw)
        } else {
            0
        }
    }

    /// Periodic work (wall clock): re-request a stalled upload item, give up after a few.
    pub fn tick(&mut self, now: Instant) -> Vec<(Sender, Out)> {
        let mut out = Vec::new();
        let mut drop = false;
        if let Some(u) = &mut self.upload
            && now.duration_since(u.last_activity) >= RETRY_AFTER
        {
            if now.duration_since(u.last_progress) >= GIVE_UP_AFTER {
                out.push((
                    u.from,
                    mission_ack(
                        &u.from,
                        u.mission_type,
                        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    ),
                ));
                drop = true;
            } else {
                u.last_activity = now;
                out.push((u.from, Self::request(u)));
            }
        }
        if drop {
            self.upload = None;
        }
        out
    }

    fn request(u: &Upload) -> Out {
        Out::Reply(MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq: u.next,
            target_system: u.from.sysid,
            target_component: u.from.compid,
            mission_type: u.mission_type,
        }))
    }

    fn store(&self, t: MavMissionType) -> &Vec<RawItem> {
        match t {
            MavMissionType::MAV_MISSION_TYPE_FENCE => &self.fence,
            MavMissionType::MAV_MISSION_TYPE_RALLY => &self.rally,
            _ => &self.mission_raw,
        }
    }

    /// Handles a mission-protocol message (others: nothing).
    pub fn handle(
        &mut self,
        v: &mut Vehicle,
        from: Sender,
        msg: &MavMessage,
        now: Instant,
    ) -> Vec<Out> {
        use MavMessage as M;
        match msg {
            M::MISSION_COUNT(m) => self.mission_count(v, from, m.count, m.mission_type, now),
            M::MISSION_ITEM_INT(m) => {
                self.mission_item(v, from, raw_of_int(m), m.mission_type, now)
            }
            M::MISSION_ITEM(m) => self.mission_item(v, from, raw_of_float(m), m.mission_type, now),
            M::MISSION_REQUEST_LIST(m) => {
                let n = self.store(m.mission_type).len() as u16;
                vec![Out::Reply(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: n,
                    target_system: from.sysid,
                    target_component: from.compid,
                    mission_type: m.mission_type,
                    opaque_id: self.plan_id(m.mission_type),
                }))]
            }
            M::MISSION_REQUEST_INT(m) => self.send_item(v, from, m.seq, m.mission_type),
            M::MISSION_REQUEST(m) => self.send_item(v, from, m.seq, m.mission_type),
            M::MISSION_CLEAR_ALL(m) => self.clear(v, from, m.mission_type),
            M::MISSION_SET_CURRENT(m) => {
                match v.apply(VehicleCommand::SetCurrentItem(usize::from(m.seq))) {
                    Ok(()) => vec![],
                    Err(_) => vec![
                        text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Mission item {} does not exist", m.seq),
                        ),
                        Out::Send(MISSION_CURRENT_DATA::ID),
                    ],
                }
            }
            _ => vec![],
        }
    }

    fn clear(&mut self, v: &mut Vehicle, from: Sender, t: MavMissionType) -> Vec<Out> {
        let clear_mission = |s: &mut Self, v: &mut Vehicle| {
            s.mission_raw.clear();
            let _ = v.apply(VehicleCommand::SetMission {
                items: Vec::new(),
                plan_id: 0,
            });
        };
        match t {
            MavMissionType::MAV_MISSION_TYPE_FENCE => {
                self.fence.clear();
                let _ = v.apply(VehicleCommand::SetFence(Fence::default()));
            }
            MavMissionType::MAV_MISSION_TYPE_RALLY => {
                self.rally.clear();
                let _ = v.apply(VehicleCommand::SetRally(Vec::new()));
            }
            MavMissionType::MAV_MISSION_TYPE_ALL => {
                self.fence.clear();
                let _ = v.apply(VehicleCommand::SetFence(Fence::default()));
                self.rally.clear();
                let _ = v.apply(VehicleCommand::SetRally(Vec::new()));
                clear_mission(self, v);
            }
            _ => clear_mission(self, v),
        }
        vec![
            mission_ack(&from, t, MavMissionResult::MAV_MISSION_ACCEPTED),
            Out::Send(MISSION_CURRENT_DATA::ID),
        ]
    }

    fn send_item(&mut self, v: &Vehicle, from: Sender, seq: u16, t: MavMissionType) -> Vec<Out> {
        let current = v.snapshot().mission_current;
        match self.store(t).get(usize::from(seq)) {
            Some(r) => vec![Out::Reply(mission_item_int(
                r,
                t,
                (from.sysid, from.compid),
                t == MavMissionType::MAV_MISSION_TYPE_MISSION && usize::from(seq) == current,
            ))],
            None => vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
            )],
        }
    }

    fn mission_count(
        &mut self,
        v: &mut Vehicle,
        from: Sender,
        count: u16,
        t: MavMissionType,
        now: Instant,
    ) -> Vec<Out> {
        if !matches!(
            t,
            MavMissionType::MAV_MISSION_TYPE_MISSION
                | MavMissionType::MAV_MISSION_TYPE_FENCE
                | MavMissionType::MAV_MISSION_TYPE_RALLY
        ) {
            return vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
            )];
        }
        if let Some(u) = &self.upload {
            let stale = now.duration_since(u.last_activity) > STALE_UPLOAD;
            if u.from.addr != from.addr && !stale {
                return vec![mission_ack(&from, t, MavMissionResult::MAV_MISSION_DENIED)];
            }
        }
        if count > MAX_ITEMS {
            return vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_NO_SPACE,
            )];
        }
        if count == 0 {
            self.upload = None;
            return self.commit(v, &from, t, Vec::new());
        }
        let u = Upload {
            from,
            mission_type: t,
            items: vec![None; usize::from(count)],
            next: 0,
            last_activity: now,
            last_progress: now,
        };
        let req = Self::request(&u);
        self.upload = Some(u);
        vec![req]
    }

    fn mission_item(
        &mut self,
        v: &mut Vehicle,
        from: Sender,
        raw: RawItem,
        t: MavMissionType,
        now: Instant,
    ) -> Vec<Out> {
        let Some(u) = &mut self.upload else {
            // The last item of a finished upload again: its ACK was lost, send it again (as
            // PX4 does). Otherwise nothing asked for this item.
            return match self.finished {
                Some((f, ft, n, r, at))
                    if f.addr == from.addr
                        && ft == t
                        && raw.seq < n
                        && now.duration_since(at) < ACK_AGAIN_FOR =>
                {
                    let id = if r == MavMissionResult::MAV_MISSION_ACCEPTED {
                        self.plan_id(t)
                    } else {
                        0
                    };
                    vec![mission_ack_id(&from, t, r, id)]
                }
                _ => vec![],
            };
        };
        if u.from.addr != from.addr || u.mission_type != t {
            return vec![mission_ack(&from, t, MavMissionResult::MAV_MISSION_DENIED)];
        }
        let seq = usize::from(raw.seq);
        if seq >= u.items.len() {
            return vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
            )];
        }
        // Duplicates are ignored (never re-requested); items ahead are kept (pipelining).
        let before = u.next;
        if u.items[seq].is_none() {
            u.items[seq] = Some(raw);
            u.last_activity = now;
            u.last_progress = now;
        }
        while usize::from(u.next) < u.items.len() && u.items[usize::from(u.next)].is_some() {
            u.next += 1;
        }
        if usize::from(u.next) < u.items.len() {
            // Ask for the first missing item when this one made progress; otherwise the
            // retry timer does.
            return if u.next > before {
                vec![Self::request(u)]
            } else {
                vec![]
            };
        }
        let items: Vec<RawItem> = u.items.iter().flatten().copied().collect();
        let (from, n) = (u.from, items.len() as u16);
        self.upload = None;
        let outs = self.commit(v, &from, t, items);
        self.finished = outs.iter().find_map(|o| match o {
            Out::Reply(MavMessage::MISSION_ACK(a)) => Some((from, t, n, a.mavtype, now)),
            _ => None,
        });
        outs
    }

    fn commit(
        &mut self,
        v: &mut Vehicle,
        from: &Sender,
        t: MavMissionType,
        items: Vec<RawItem>,
    ) -> Vec<Out> {
        match t {
            MavMissionType::MAV_MISSION_TYPE_MISSION => match validate(&items) {
                Ok(typed) => match v.apply(VehicleCommand::SetMission {
                    items: typed,
                    plan_id: plan_id(&items),
                }) {
                    Ok(()) => {
                        self.mission_raw = items;
                        vec![
                            mission_ack_id(
                                from,
                                t,
                                MavMissionResult::MAV_MISSION_ACCEPTED,
                                self.plan_id(t),
                            ),
                            Out::Send(MISSION_CURRENT_DATA::ID),
                        ]
                    }
                    // Valid items the vehicle would not fly here (below home, too far).
                    Err(e) => vec![
                        text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Mission rejected: {e}"),
                        ),
                        mission_ack(from, t, MavMissionResult::MAV_MISSION_DENIED),
                    ],
                },
                Err((seq, e)) => vec![
                    text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("Mission rejected: item {seq}: {e}"),
                    ),
                    mission_ack(from, t, item_error(e)),
                ],
            },
            _ => {
                for (i, r) in items.iter().enumerate() {
                    if usize::from(r.seq) != i {
                        return vec![mission_ack(
                            from,
                            t,
                            MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                        )];
                    }
                }
                if t == MavMissionType::MAV_MISSION_TYPE_FENCE {
                    let fence = match Fence::from_items(&items) {
                        Ok(f) => f,
                        Err(e) => {
                            return vec![
                                text(
                                    MavSeverity::MAV_SEVERITY_WARNING,
                                    &format!("Geofence rejected: {e}"),
                                ),
                                mission_ack(from, t, fence_error(&e)),
                            ];
                        }
                    };
                    let _ = v.apply(VehicleCommand::SetFence(fence));
                    self.fence = items;
                } else {
                    let _ = v.apply(VehicleCommand::SetRally(rally_points(&items)));
                    self.rally = items;
                }
                vec![mission_ack(from, t, MavMissionResult::MAV_MISSION_ACCEPTED)]
            }
        }
    }
}

/// The rally points of a rally upload: its NAV_RALLY_POINT (5100) items with a latitude and a
/// longitude (degE7 in x and y; the altitude is not used: the return lands there), each with
/// the NAV_LOITER_TO_ALT (31) items after it: its approach loiters (x, y, z AMSL; param2 the
/// radius), as PX4 reads a rally plan.
pub(super) fn rally_points(items: &[RawItem]) -> Vec<RallyPoint> {
    let geo = |i: &RawItem| {
        let g = mission::geo::Geo::from_int(i.x, i.y, (f64::from(i.z) * 1000.0) as i32);
        let valid = g.lat_deg.abs() <= 90.0
            && g.lon_deg.abs() <= 180.0
            && (g.lat_deg, g.lon_deg) != (0.0, 0.0)
            && g.alt_m.is_finite();
        valid.then_some(g)
    };
    let mut out: Vec<RallyPoint> = Vec::new();
    let mut open = false;
    for i in items {
        match (i.command, geo(i)) {
            (5100, Some(at)) => {
                out.push(RallyPoint {
                    at,
                    approaches: Vec::new(),
                });
                open = true;
            }
            (31, Some(at)) if open => {
                let radius_m = Some(f64::from(i.params[1]).abs()).filter(|r| r.is_finite());
                if let Some(r) = out.last_mut() {
                    r.approaches.push(Approach { at, radius_m });
                }
            }
            _ => open = false,
        }
    }
    out
}

/// A mission item as MISSION_ITEM_INT, addressed to (`target_system`, `target_component`).
#[must_use]
pub fn mission_item_int(
    r: &mission::items::RawItem,
    mission_type: MavMissionType,
    to: (u8, u8),
    current: bool,
) -> MavMessage {
    MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        param1: r.params[0],
        param2: r.params[1],
        param3: r.params[2],
        param4: r.params[3],
        x: r.x,
        y: r.y,
        z: r.z,
        seq: r.seq,
        command: MavCmd::from_u16(r.command).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
        target_system: to.0,
        target_component: to.1,
        frame: MavFrame::from_u8(r.frame).unwrap_or(MavFrame::MAV_FRAME_MISSION),
        current: u8::from(current),
        autocontinue: r.autocontinue,
        mission_type,
    })
}
