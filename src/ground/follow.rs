//! The one follow loop, for mission and trajectory flights alike: receive, keep the arming
//! state, let the flight see each message and do what is due, and end on the first of: the
//! vehicle disarmed (a success or not, the flight says), a crash, lost telemetry, the flight
//! timeout, or the flight's own failure (a stalled mission).

use std::time::{Duration, Instant};

use mavlink::dialects::common::{MavMessage, MavModeFlag};

use super::link::Link;
use super::{FlyError, FlyOptions, Progress};

/// No message from the vehicle for this long (wall time): it is gone.
const LOST_AFTER: Duration = Duration::from_secs(10);
/// The live status line at most this often.
const STATUS_EVERY: Duration = Duration::from_millis(200);

/// A kind of flight the loop follows.
pub(super) trait Flight {
    /// A message from the vehicle (vehicle time `t_s`).
    fn on_message(&mut self, t_s: f64, m: &MavMessage);
    /// After each receive: send what is due (setpoints, releases, the landing).
    fn tick(&mut self, link: &mut Link) -> Result<(), FlyError>;
    /// The vehicle disarmed: the flight's end, or why it is a failure.
    fn on_disarmed(&self, link: &Link) -> Result<(), String>;
    /// A failure of this kind of flight (a stalled mission), at vehicle time `t_s`.
    fn failed(&self, t_s: f64) -> Option<String>;
    /// Where it is, for the timeout message and the status line.
    fn status(&self) -> String;
}

/// Follows `flight` from vehicle time `start_t_s` until it ends; the outcome.
pub(super) fn follow(
    link: &mut Link,
    opts: &FlyOptions,
    flight: &mut impl Flight,
    start_t_s: f64,
) -> Result<Result<(), String>, FlyError> {
    let mut armed = true;
    let mut last_msg = Instant::now();
    let mut last_status = Instant::now();
    let mut notices_seen = link.notices.len();
    let outcome = loop {
        let got = link.wait(0.2, |l, m| {
            if let MavMessage::HEARTBEAT(h) = m {
                armed = h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            }
            flight.on_message(l.t_s, m);
            Some(())
        });
        if got.is_some() {
            last_msg = Instant::now();
        } else if last_msg.elapsed() > LOST_AFTER {
            break Err(format!(
                "lost the vehicle: no telemetry for {} s",
                LOST_AFTER.as_secs()
            ));
        }
        flight.tick(link)?;
        if let Some(c) = link.crash_since(notices_seen) {
            break Err(c);
        }
        notices_seen = link.notices.len();
        let flight_s = link.t_s - start_t_s;
        if !armed {
            break flight.on_disarmed(link);
        }
        if flight_s > opts.timeout_s {
            break Err(format!(
                "timeout: {flight_s:.0} s of flight (limit {} s), {}",
                opts.timeout_s,
                flight.status()
            ));
        }
        if let Some(why) = flight.failed(link.t_s) {
            break Err(why);
        }
        if let Some(p) = opts.progress
            && last_status.elapsed() > STATUS_EVERY
        {
            last_status = Instant::now();
            let rel: Vec<_> = link.releases().into_iter().map(|(_, name)| name).collect();
            let rel = if rel.is_empty() {
                "-".into()
            } else {
                rel.join(", ")
            };
            // Time since arming, as in the records.
            let t = link.t_s - start_t_s;
            let line = format!("[{t:8.1} s] {} released: {rel}", flight.status());
            p(Progress::Status(&line));
        }
    };
    if let Some(p) = opts.progress {
        p(Progress::Done);
    }
    link.flush();
    Ok(outcome)
}
