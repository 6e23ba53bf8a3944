//! The integration tests, one test binary (one link of the library instead of one per file):
//! each module is one subject, run as `cargo test --release --test it <module>::`.

mod common;
mod forward_flight;
mod ground;
mod paper_vehicle;
mod physics;
mod propulsion;
mod sensors;
mod vehicle_files;
