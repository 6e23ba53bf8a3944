//! # vtol-sitl
//!
//! A MAVLink software-in-the-loop autopilot for a VTOL UAV that releases payloads in flight.
//!
//! Data flow (see `../shared/DESIGN.md`): ground stations talk MAVLink over UDP to the
//! autopilot; the autopilot drives the plant ([`sitl`]) over MAVLink HIL messages in lockstep.
//! The same pure core also runs without sockets ([`sim`]): autopilot step ↔ plant step.
//!
//! - [`vehicle`]: the autopilot core (commander, navigator, payload, parameters);
//! - [`control`]: PID, mixer, the paper's controller and the production cascade;
//! - [`sim`]: the in-process flight of a scenario and its metrics;
//! - [`records`], [`plot`]: what a flight leaves on disk;
//! - [`sweep`]: the release-interval question, many flights in parallel.

pub mod control;
pub mod ground;
pub mod link;
pub mod plant_link;
pub mod plot;
pub mod records;
pub mod run;
pub mod sim;
pub mod sweep;
pub mod vehicle;
