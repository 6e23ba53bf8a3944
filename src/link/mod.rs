//! The async edge: MAVLink on UDP.
//!
//! - [`convert`]: HIL messages ↔ the core's types, and the telemetry messages built from the
//!   core's state (the only place f64 becomes MAVLink's f32 and integer units);
//! - [`gcs`]: the ground endpoints (14550 and 14540, plus the instance): peers, streams at
//!   sim-time rates, sending;
//! - [`protocol`]: commands, the mission protocol (mission, fence and rally stores) and
//!   parameters, each turning incoming messages into calls on the core and replies;
//! - [`task`]: the autopilot task that owns the core and serves the HIL and ground sockets.

pub mod convert;
pub mod gcs;
pub mod protocol;
pub mod task;

/// The autopilot's MAVLink identity.
pub const SYSID: u8 = 1;
pub const COMPID: u8 = 1;
