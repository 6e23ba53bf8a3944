//! # vtol-sitl
//!
//! A MAVLink software-in-the-loop autopilot for a VTOL UAV that releases payloads in flight.
//!
//! Data flow (see `../shared/DESIGN.md`): ground stations talk MAVLink over UDP to the
//! autopilot; the autopilot drives the plant ([`sitl`]) over MAVLink HIL messages in lockstep.
//! The same pure core also runs without sockets ([`sim`]): autopilot step ↔ plant step.
//!
//! - [`vehicle`]: the autopilot core (commander, navigator, payload, parameters);
//! - [`types`]: the state, setpoint and notice types the controllers and the core share;
//! - [`params`]: the parameter table (below both the controllers and the vehicle core);
//! - [`control`]: PID, mixer, the paper's controller and the production cascade;
//! - [`estimator`]: the onboard error-state Kalman filter (IMU, GNSS, baro, magnetometer);
//! - [`link`]: the async MAVLink edge (ground endpoints, protocols, the HIL codec);
//! - [`plant_link`]: the plant's HIL endpoint, where IO meets the plant;
//! - [`run`]: `run`, `plant` and `autopilot`, and the direct path that must match them;
//! - [`sim`]: the in-process flight of a scenario, its metrics, the release-interval sweep;
//! - [`ground`]: the ground tool `fly`;
//! - [`records`]: what a flight leaves on disk (csv, summary, plots).

pub mod control;
pub mod estimator;
pub mod flighttest;
pub mod ground;
pub mod link;
pub mod params;
pub mod plant_link;
pub mod records;
pub mod run;
pub mod sim;
pub mod time;
pub mod types;
pub mod vehicle;
