//! # mission
//!
//! Mission items, mission files and scenarios for vtol-sitl, shared by the autopilot's mission
//! store and the ground tool.
//!
//! - [`trajectory`]: the time-parameterised trajectory family (hover, vertical climb,
//!   circle and helix), smooth in position, velocity and acceleration;
//! - [`items`]: mission items, raw (as MISSION_ITEM_INT carries them) and typed, with the
//!   validation that refuses at upload what the vehicle would not fly; [`do_command`] the DO_
//!   commands items and commands share; [`plan_id`] a plan's id;
//! - [`scenario`]: scenario files (`mission/scenarios/*.toml`): a trajectory, a release
//!   schedule, the vehicle and the controller that fly it.
//!
//! - [`geo`]: WGS-84 geodetic ↔ local NED (mission files are geodetic);
//! - [`fence`]: the geofence (inclusion and exclusion polygons and circles) and its checks;
//! - [`files`]: `.plan` and WPL 110 mission files, read, validated and written back.

pub mod do_command;
pub mod fence;
pub mod files;
pub mod geo;
pub mod geomag;
pub mod items;
pub mod plan_id;
pub mod scenario;
pub mod trajectory;

pub use scenario::{Cruise, Release, Scenario, ScenarioError};
pub use trajectory::{Segment, Trajectory, TrajectoryPoint};
