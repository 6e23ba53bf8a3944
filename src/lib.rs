//! # vtol-sitl
//!
//! A MAVLink software-in-the-loop autopilot for a VTOL UAV that releases payloads in flight.
//!
//! Data flow (see `../shared/DESIGN.md`): ground stations talk MAVLink over UDP to the
//! autopilot; the autopilot drives the plant ([`sitl`]) over MAVLink HIL messages in lockstep.
//! So far the project has the plant; the autopilot modules (commander, navigator, control,
//! link) come with the following issues.

pub use sitl;
