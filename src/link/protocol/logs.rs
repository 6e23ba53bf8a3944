//! The log protocol (LOG_REQUEST_LIST): the vehicle keeps no onboard logs (the ground tool
//! records the flight), so the list is empty, said at once with PX4's answer for no logs (one
//! LOG_ENTRY with `num_logs` 0) rather than left to a client's time-out.

use mavlink::dialects::common::{LOG_ENTRY_DATA, MavMessage};

use super::Out;

/// The answer to LOG_REQUEST_LIST.
#[must_use]
pub fn list() -> Vec<Out> {
    vec![Out::Reply(MavMessage::LOG_ENTRY(LOG_ENTRY_DATA {
        time_utc: 0,
        size: 0,
        id: 0,
        num_logs: 0,
        last_log_num: 0,
    }))]
}
