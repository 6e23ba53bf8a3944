//! # sitl: the plant
//!
//! The paper's fixed-wing VTOL UAV in quadrotor mode as a rigid body with payload stations:
//! releasing a station changes the mass, the centre of gravity and the full inertia tensor
//! (products of inertia included) at once, and after a single release the rotor thrust acts
//! off the new CG.
//!
//! - [`aero`]: forward flight: wing, stall, surfaces, pusher, rotor and payload drag, trim;
//! - [`airframe`]: vehicle files (TOML) and their validation into a [`Vehicle`];
//! - [`mass`]: mass properties (parallel-axis theorem, physical-tensor checks);
//! - [`rotor`]: the X rotor layout of the paper's eq. (20), hover speeds;
//! - [`dynamics`]: Newton-Euler and Euler-Lagrange equations of motion (NED / FRD);
//! - [`rigid`]: the typed integration states and their derivatives;
//! - [`integrator`]: fixed-step RK4;
//! - [`ground`]: ground contact, touchdown and crash;
//! - [`wind`]: constant wind and seeded gusts;
//! - [`noise`]: the seeded normal generator and Gauss-Markov step both use;
//! - [`sensors`]: IMU, barometer, magnetometer and GNSS models of the true state (seeded);
//! - [`plant`]: the pure, deterministic [`Plant::step`];
//! - [`paper`]: the paper's frames and sign conventions, and its misprints;
//! - [`report`]: the vehicle report (`vtol-sitl vehicle`);
//!
//! Frames: NED world (origin at home, ground level), FRD body, positions in the body relative
//! to the airframe reference point (the CG with every payload attached, for the paper's
//! vehicle). Units SI; names carry unit and frame.

pub mod aero;
pub mod airframe;
pub mod dynamics;
pub mod ground;
pub mod integrator;
pub mod mass;
pub mod noise;
pub mod paper;
pub mod plant;
pub mod report;
pub mod rigid;
pub mod rotor;
pub mod sensors;
pub mod wind;

pub use airframe::{Rotation, Vehicle, VehicleError};
pub use mass::{MassProperties, StationSet};
pub use plant::{ActuatorCommand, Fault, InitialState, Plant, State, Touchdown};
