//! The async edge: MAVLink on UDP.
//!
//! - [`frame`]: datagrams ↔ messages;
//! - [`hil`]: the HIL codec, both directions, and the plant's notices;
//! - [`telemetry`]: the messages a ground station streams, built from a
//!   [`Snapshot`](crate::vehicle::Snapshot); [`on_request`] those sent only when asked for;
//! - [`endpoint`]: a ground endpoint (14550 and 14540, plus the instance): peers, streams at
//!   sim-time rates, sending;
//! - [`protocol`]: commands, the mission protocol, parameters, offboard, FTP: each turns
//!   messages into [`VehicleCommand`](crate::vehicle::VehicleCommand)s and replies;
//! - [`signing`]: MAVLink 2 message signing on the ground links;
//! - [`task`]: the autopilot task that owns the vehicle and serves the HIL and ground sockets.

pub mod config;
pub mod endpoint;
pub mod frame;
pub mod hil;
pub mod hil_sensor;
pub mod hold;
pub mod on_request;
pub mod protocol;
pub mod signing;
pub mod task;
pub mod telemetry;
pub mod version;
pub mod wire;

/// The autopilot's MAVLink identity.
pub const SYSID: u8 = 1;
pub const COMPID: u8 = 1;

/// Receives one datagram on `socket`: `UdpSocket::recv_from` through the socket's own read
/// waker (`poll_recv_from`) rather than a readiness future, which a `select!` loop would build,
/// link into the socket's waiter list and drop again on every turn. The HIL lockstep receives
/// hundreds of thousands of datagrams a minute this way.
pub async fn recv_from(
    socket: &tokio::net::UdpSocket,
    buf: &mut [u8],
) -> std::io::Result<(usize, std::net::SocketAddr)> {
    let mut rb = tokio::io::ReadBuf::new(buf);
    let from = std::future::poll_fn(|cx| socket.poll_recv_from(cx, &mut rb)).await?;
    Ok((rb.filled().len(), from))
}
