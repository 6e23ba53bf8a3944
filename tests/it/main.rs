//! The integration tests, one test binary (one link of the library instead of one per file):
//! each module is one subject, run as `cargo test --release --test it <module>::`.

mod cli_vehicle;
mod common;
mod control_vs_plant;
mod estimator;
mod failsafes;
mod flight;
mod flight_tests;
mod fly;
mod fuzz;
mod fuzz_targets;
mod layout;
mod link;
mod lossy;
mod montecarlo;
mod px4;
mod release_ff;
mod release_threshold;
mod streams;
mod transition;
mod vehicle_core;
