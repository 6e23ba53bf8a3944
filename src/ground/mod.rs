//! `vtol-sitl fly`: the ground tool. Flies a mission file against a vehicle (ours, spawned or
//! already running, or any MAVLink vehicle) and records what happened.
//!
//! Waits for a heartbeat and for health, uploads the mission with the mission protocol, reads
//! it back and compares, arms, starts it, follows it (current item, items reached, status
//! texts, releases, altitude) and waits until the vehicle has landed and disarmed. Every
//! packet received goes to `flight.tlog` (each prefixed by its 64-bit big-endian wall-clock
//! microsecond timestamp: the telemetry-log format pymavlink, MAVExplorer and QGroundControl
//! read).
//!
//! An edge program: blocking UDP, the wall clock for waits; the flight's own clock (for
//! timeouts and metrics) is the vehicle's `time_boot_ms`.
//!
//! - `link`: the client side of the link (heartbeat, commands, texts, the tlog);
//! - `upload`: mission upload and read-back;
//! - `follow`: the one follow loop, shared by mission and trajectory flights;
//! - `mission_flight`, `trajectory`: the two kinds of flight;
//! - `path`, `metrics`: the mission's path geometry, each release's figures, records.

// MISSION_REQUEST (deprecated) is still what older vehicles ask with: answered on purpose.
#![allow(deprecated)]

mod follow;
mod link;
mod metrics;
mod mission_flight;
mod outcome;
mod path;
mod releases;
pub mod spawn;
mod trajectory;
mod upload;

pub use link::{TLOG_EPOCH_US, listen};
pub use metrics::{record_failure, tilt_deg};

use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;

use serde::Serialize;

pub use mission_flight::{fly, fly_summary};
pub use outcome::FlightOutcome;
pub use trajectory::fly_trajectory;

/// Longest window after a release over which its metrics are taken (vehicle time, s).
pub const RELEASE_WINDOW_S: f64 = 60.0;

/// Why a flight failed: one line for the user.
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// A file, socket or process could not be used (`what` was being done).
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    /// A record could not be written (a plot, the summary).
    #[error("{what}: {why}")]
    Record { what: String, why: String },
    /// The vehicle or the flight: no vehicle, a refusal, a crash, a stall, a timeout.
    #[error("{0}")]
    Flight(String),
}

impl FlyError {
    pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> FlyError {
        let what = what.into();
        move |source| FlyError::Io { what, source }
    }
}

fn fail<T>(why: impl Into<String>) -> Result<T, FlyError> {
    Err(FlyError::Flight(why.into()))
}

/// How to fly.
#[derive(Clone, Debug)]
pub struct FlyOptions {
    /// Where to listen (the vehicle sends first).
    pub listen: SocketAddr,
    /// Wall seconds to wait for the first heartbeat.
    pub wait_s: f64,
    /// Flight (sim) seconds after which the flight is abandoned.
    pub timeout_s: f64,
    /// An item unchanged this long (sim seconds) while armed is a stall.
    pub stall_s: f64,
    /// Position error band for the recovery time, m.
    pub band_m: f64,
    pub out: PathBuf,
    /// Where the live status line and the status texts go (`None`: nowhere).
    pub progress: Option<fn(Progress<'_>)>,
    /// Sign what the tool sends with this MAVLink 2 key (a vehicle with signing on).
    pub signing_key: Option<[u8; 32]>,
    /// Listen on this socket (already bound: `fly --spawn`) instead of binding `listen`.
    pub socket: Option<std::sync::Arc<UdpSocket>>,
    /// Stamp the tlogs with the wall clock instead of the vehicle's.
    pub tlog_wall_clock: bool,
}

/// What the tool says while it flies.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Progress<'a> {
    /// The live status line (replaces the last one).
    Status(&'a str),
    /// A status text from the vehicle, at `t_s` since arming (vehicle time since boot before).
    Text { t_s: f64, text: &'a str },
    /// The flight is over: end the status line.
    Done,
}

/// One telemetry sample.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Telemetry {
    pub t_s: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub rel_alt_m: f64,
    pub ned_m: [f64; 3],
    pub vel_ned_mps: [f64; 3],
    pub item: u16,
    /// Distance to the mission's path for the current item.
    pub path_error_m: f64,
    /// Altitude error against the current item's altitude.
    pub alt_error_m: f64,
    /// Where the vehicle should be (local NED about home): the nearest point of the mission's
    /// path, or the trajectory's setpoint.
    pub sp_ned_m: [f64; 3],
    /// The plant's true position (local NED about home) and its errors, when the vehicle
    /// streams its ground truth (HIL_STATE_QUATERNION; ours does on request): the figures
    /// above are of the telemetry, which on an estimator is the estimate.
    pub truth: Option<TruthSample>,
    /// Bank (ATTITUDE roll) and airspeed (VFR_HUD) last heard before the sample.
    pub roll_deg: f64,
    pub airspeed_mps: f64,
}

/// The ground truth at a telemetry sample.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct TruthSample {
    pub ned_m: [f64; 3],
    pub path_error_m: f64,
    pub alt_error_m: f64,
}

/// One release, from the status texts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReleaseEvent {
    /// Flight time (from arming, or from the trajectory's start) of the release, s: not the
    /// vehicle's time since boot, which also counts however long upload and read-back took.
    pub time_s: f64,
    pub stations: Vec<String>,
    pub max_altitude_excursion_m: f64,
    pub max_position_error_m: f64,
    pub recovery_time_s: Option<f64>,
    /// The same two figures of the ground truth, when the vehicle streams it.
    pub true_altitude_excursion_m: Option<f64>,
    pub true_position_error_m: Option<f64>,
    /// Largest change of the airspeed and of the bank from the release's first sample: what a
    /// release in forward flight does to the wing.
    pub max_airspeed_change_mps: f64,
    pub max_bank_change_deg: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightSummary {
    pub mission: String,
    pub result: FlightOutcome,
    pub events: Vec<ReleaseEvent>,
    /// From arming to disarming, vehicle time.
    pub sim_time_s: f64,
    /// Wall time of the whole run (printed, not in summary.json: the records of the same
    /// flight are the same every run).
    #[serde(skip)]
    pub wall_time_s: f64,
    /// Wall time from the arm to the end of the flight (printed, not recorded).
    #[serde(skip)]
    pub flight_wall_s: f64,
    pub items_reached: Vec<u16>,
    pub status_texts: Vec<(f64, String)>,
    pub band_m: f64,
    /// The plant reported a crash.
    pub crashed: bool,
    /// Largest tilt (from ATTITUDE roll and pitch) from arming on, degrees.
    pub max_tilt_deg: f64,
    /// Where the flight ended, north and east of home, m.
    pub landing_ned_m: Option<[f64; 2]>,
}

impl FlightSummary {
    /// What `fly` prints when the flight is over: the result line, each release, the records.
    #[must_use]
    pub fn report(&self, out: &std::path::Path) -> String {
        let mut text = format!(
            "vtol-sitl fly: {} completed: {:.1} s of flight in {:.1} s wall ({:.0} simulated s per wall s from arming to disarm)\n",
            self.mission,
            self.sim_time_s,
            self.wall_time_s,
            self.sim_time_s / self.flight_wall_s.max(1e-9)
        );
        for e in &self.events {
            let recovery = e
                .recovery_time_s
                .map_or_else(|| "never".to_string(), |r| format!("{r:.1} s"));
            text += &format!(
                "  release at {:.1} s: {} (altitude excursion {:.3} m, position error {:.3} m, recovery {recovery})\n",
                e.time_s,
                e.stations.join(", "),
                e.max_altitude_excursion_m,
                e.max_position_error_m,
            );
            if let (Some(a), Some(p)) = (e.true_altitude_excursion_m, e.true_position_error_m) {
                text += &format!(
                    "    the truth (the plant's HIL_STATE_QUATERNION): altitude excursion {a:.3} m, position error {p:.3} m\n"
                );
            }
            text += &format!(
                "    airspeed change {:.2} m/s, bank change {:.2} deg\n",
                e.max_airspeed_change_mps, e.max_bank_change_deg
            );
        }
        text + &format!("  records: {}\n", out.display())
    }
}
