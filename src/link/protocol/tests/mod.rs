//! The protocol handlers against a real [`Vehicle`], no sockets: each command's MAV_RESULT,
//! one target check (SET_MODE included), duplicates, the mission upload, parameters, and any
//! command at all answered without a panic. `commands.rs`, `mission_protocol.rs` and `param_etc.rs`
//! hold the tests; this file the fixtures they share.

mod commands;
mod mission_protocol;
mod param_etc;

use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use proptest::prelude::*;

use super::*;
use crate::control::VehicleState;
use crate::params::{PARAMS, Params};
use crate::time::SimTime;
use crate::vehicle::{Mode, Vehicle};

fn from() -> Sender {
    Sender {
        endpoint: 0,
        addr: "127.0.0.1:14550".parse().expect("addr"),
        sysid: 255,
        compid: 190,
    }
}

/// A perfect state sample at `pos_ned_m`, level and still.
fn state_at(time_us: u64, pos_ned_m: Vector3<f64>) -> VehicleState {
    VehicleState::still(time_us, pos_ned_m)
}

/// A vehicle with a state on the ground.
fn vehicle() -> Vehicle {
    let mut v = Vehicle::new(Params::default()).expect("defaults");
    v.set_origin(::mission::geo::DEFAULT_HOME);
    for i in 1..=25u64 {
        v.step(
            state_at(i * 4000, Vector3::zeros()),
            SimTime::from_us(i * 4000),
        );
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

/// MISSION_COUNT of a mission upload.
fn mission_count(count: u16) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    })
}

/// Mission item `seq`: `command` with params 1 and 2, 10 m above home, here.
fn mission_item(seq: u16, command: MavCmd, p1: f32, p2: f32) -> MavMessage {
    MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        param1: p1,
        param2: p2,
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
}

/// The MISSION_ACK among `outs`, if any.
fn acked(outs: &[Out]) -> Option<MavMissionResult> {
    outs.iter().find_map(|o| match o {
        Out::Reply(MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
        _ => None,
    })
}

/// The item a MISSION_REQUEST_INT among `outs` asks for, if any.
fn asks(outs: &[Out]) -> Option<u16> {
    outs.iter().find_map(|o| match o {
        Out::Reply(MavMessage::MISSION_REQUEST_INT(r)) => Some(r.seq),
        _ => None,
    })
}
