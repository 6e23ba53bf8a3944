//! # mission
//!
//! Mission items, mission files (`.plan`, WPL 110) and time-parameterised scenarios for
//! vtol-sitl, shared by the autopilot's mission store and the ground tool.
//!
//! Not built yet: the crate exists so the workspace has its final shape. Issue 3 adds the
//! scenario files (`mission/scenarios/`), issue 5 the mission file readers and writers.
