//! The async edge: MAVLink on UDP.
//!
//! - [`frame`]: datagrams ↔ messages;
//! - [`hil`]: the HIL codec, both directions, and the plant's notices;
//! - [`telemetry`]: the messages a ground station streams, built from a
//!   [`Snapshot`](crate::vehicle::Snapshot);
//! - [`endpoint`]: a ground endpoint (14550 and 14540, plus the instance): peers, streams at
//!   sim-time rates, sending;
//! - [`protocol`]: commands, the mission protocol, parameters, offboard, FTP: each turns
//!   messages into [`VehicleCommand`](crate::vehicle::VehicleCommand)s and replies;
//! - [`signing`]: MAVLink 2 message signing on the ground links;
//! - [`task`]: the autopilot task that owns the vehicle and serves the HIL and ground sockets.

pub mod endpoint;
pub mod frame;
pub mod hil;
pub mod hold;
pub mod protocol;
pub mod signing;
pub mod task;
pub mod telemetry;

/// The autopilot's MAVLink identity.
pub const SYSID: u8 = 1;
pub const COMPID: u8 = 1;
