//! `fly MISSION`: upload, read back, MISSION mode, arm, follow (current item, items reached,
//! releases, position against the mission's path) until landed and disarmed; then each
//! release's figures.

use std::path::Path;
use std::time::Instant;

use mavlink::MessageData;
use mavlink::dialects::common::*;
use mission::files::MissionFile;
use mission::geo::Geo;
use mission::items::{CMD_NAV_LAND, CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_VTOL_LAND};

use super::follow::{Flight, follow};
use super::link::Link;
use super::metrics::{conclude, release_event};
use super::path::{Leg, legs, nearest};
use super::upload::{read_back, upload};
use super::{FlightSummary, FlyError, FlyOptions, RELEASE_WINDOW_S, ReleaseEvent, Telemetry, fail};

/// Texts of one release within this long (vehicle time) are one event.
const SAME_RELEASE_S: f64 = 0.5;

/// A mission being flown.
struct MissionFlight<'a> {
    home: Geo,
    legs: Vec<Leg>,
    n: u16,
    stall_s: f64,
    samples: Vec<Telemetry>,
    reached: Vec<u16>,
    current: u16,
    current_since: f64,
    complete: bool,
    took_off: bool,
    /// The vehicle reported a mission of another size: someone replaced or cleared ours.
    replaced: Option<u16>,
    said_total: bool,
    /// The plan id of what was uploaded ([`mission::items::plan_id`]), and whether the vehicle
    /// reported another (a replacement of the same size).
    plan_id: u32,
    other_plan: bool,
    mission: &'a MissionFile,
    /// The plant's true position (local NED), from the vehicle's ground-truth stream.
    truth_ned_m: Option<nalgebra::Vector3<f64>>,
    /// The last bank (deg) and airspeed heard.
    air: (f64, f64),
}

impl MissionFlight<'_> {
    fn sample(&mut self, t_s: f64, p: &GLOBAL_POSITION_INT_DATA) {
        let g = Geo::from_int(p.lat, p.lon, p.alt);
        let ned = self.home.ned_to(&g);
        if f64::from(p.relative_alt) > 1000.0 {
            self.took_off = true;
        }
        let i = usize::from(self.current).min(self.legs.len().saturating_sub(1));
        // A position's nearest point of the current leg, or of the one before (a wing takes
        // its next waypoint an L1 distance early and turns onto the new leg from the old one),
        // its distance and its height error.
        // (Between two straight legs only: a climb, a circle or a landing is its own path.)
        let straight = |k: usize| matches!(self.legs.get(k), Some(Leg::Segment(..)));
        let previous = i.checked_sub(1).filter(|&k| straight(k) && straight(i));
        let on_path = |p: nalgebra::Vector3<f64>| {
            let sp = [previous, Some(i)]
                .into_iter()
                .flatten()
                .filter_map(|k| self.legs.get(k))
                .map(|lg| nearest(lg, &p))
                .min_by(|a, b| (p - a).norm().total_cmp(&(p - b).norm()))
                .unwrap_or(p);
            (sp, (p - sp).norm(), (p.z - sp.z).abs())
        };
        let (sp, pe, ae) = on_path(ned);
        let truth = self.truth_ned_m.map(|t| {
            let (_, path_error_m, alt_error_m) = on_path(t);
            super::TruthSample {
                ned_m: [t.x, t.y, t.z],
                path_error_m,
                alt_error_m,
            }
        });
        self.samples.push(Telemetry {
            t_s,
            lat_deg: g.lat_deg,
            lon_deg: g.lon_deg,
            alt_m: g.alt_m,
            rel_alt_m: f64::from(p.relative_alt) * 1e-3,
            ned_m: [ned.x, ned.y, ned.z],
            vel_ned_mps: [
                f64::from(p.vx) * 0.01,
                f64::from(p.vy) * 0.01,
                f64::from(p.vz) * 0.01,
            ],
            item: self.current,
            path_error_m: pe,
            alt_error_m: ae,
            sp_ned_m: [sp.x, sp.y, sp.z],
            truth,
            roll_deg: self.air.0,
            airspeed_mps: self.air.1,
        });
    }
}

impl Flight for MissionFlight<'_> {
    fn on_message(&mut self, t_s: f64, m: &MavMessage) {
        match m {
            MavMessage::ATTITUDE(a) => self.air.0 = f64::from(a.roll).to_degrees(),
            MavMessage::VFR_HUD(h) => self.air.1 = f64::from(h.airspeed),
            MavMessage::MISSION_CURRENT(c) => {
                // A vehicle that leaves `total` out (0, an old MAVLink 1 MISSION_CURRENT) is
                // not accused; once it has said our size, any other size is a replacement.
                if c.total == self.n {
                    self.said_total = true;
                } else if (c.total != 0 || self.said_total) && self.replaced.is_none() {
                    self.replaced = Some(c.total);
                }
                // A vehicle without plan ids says 0; one with them must say ours.
                if c.mission_id != 0 && c.mission_id != self.plan_id {
                    self.other_plan = true;
                }
                if c.seq != self.current {
                    self.current = c.seq;
                    self.current_since = t_s;
                }
                if c.mission_state == MissionState::MISSION_STATE_COMPLETE
                    || (c.total > 0 && c.seq >= c.total)
                {
                    self.complete = true;
                }
            }
            MavMessage::MISSION_ITEM_REACHED(r) => {
                if !self.reached.contains(&r.seq) {
                    self.reached.push(r.seq);
                }
                if r.seq + 1 >= self.n {
                    self.complete = true;
                }
            }
            MavMessage::GLOBAL_POSITION_INT(p) => self.sample(t_s, p),
            MavMessage::HIL_STATE_QUATERNION(h) => {
                self.truth_ned_m = Some(crate::link::hil::decode_state(h, &self.home).pos_ned_m);
            }
            _ => {}
        }
    }

    fn tick(&mut self, _link: &mut Link) -> Result<(), FlyError> {
        Ok(())
    }

    fn on_disarmed(&self, link: &Link) -> Result<(), String> {
        let (current, n) = (self.current, self.n);
        if self.complete {
            Ok(())
        } else if self.took_off {
            let why = link
                .disarm_reason()
                .map(|w| format!(": {w}"))
                .unwrap_or_default();
            Err(format!(
                "disarmed before the mission completed (item {current} of {n}){why}"
            ))
        } else {
            let why = link
                .last_text_like(&["Disarmed", "denied"])
                .unwrap_or_default();
            Err(format!("disarmed on the ground before taking off {why}")
                .trim_end()
                .to_string())
        }
    }

    fn failed(&self, t_s: f64) -> Option<String> {
        if let Some(total) = self.replaced {
            return Some(format!(
                "the mission on the vehicle was replaced: {total} items, not the {} uploaded",
                self.n
            ));
        }
        if self.other_plan {
            return Some(format!(
                "the mission on the vehicle was replaced: another plan of {} items (its plan id \
                 is not the uploaded one's)",
                self.n
            ));
        }
        (t_s - self.current_since > self.stall_s && !self.complete).then(|| {
            format!(
                "mission stalled: item {} for {:.0} s",
                self.current,
                t_s - self.current_since
            )
        })
    }

    fn status(&self) -> String {
        let alt = self.samples.last().map_or(0.0, |s| s.rel_alt_m);
        format!("at item {} of {}, alt {alt:.2} m", self.current, self.n)
    }
}

/// Home as the vehicle says (HOME_POSITION), or PX4 SITL's default.
fn home_of(link: &mut Link) -> Geo {
    let asked = link.command(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [HOME_POSITION_DATA::ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    if let Err(e) = asked {
        tracing::warn!(error = %e, "no home position: using the default home");
    }
    link.wait(3.0, |_, m| match m {
        MavMessage::HOME_POSITION(h) => Some(Geo::from_int(h.latitude, h.longitude, h.altitude)),
        _ => None,
    })
    .unwrap_or(mission::geo::DEFAULT_HOME)
}

/// Asks the vehicle for its plant's ground truth (HIL_STATE_QUATERNION) at 50 Hz: ours sends
/// it, so each release is reported on the truth too; another vehicle may refuse or not answer
/// (then only the telemetry's figures: the flight goes on).
fn ask_for_ground_truth(link: &mut Link) {
    match link.set_message_interval(HIL_STATE_QUATERNION_DATA::ID, 20_000.0) {
        Ok(MavResult::MAV_RESULT_ACCEPTED) => {}
        r => tracing::info!(
            ?r,
            "no ground truth from this vehicle: telemetry figures only"
        ),
    }
}

/// Flies `mission` (from `mission_path`) against the vehicle on `opts.listen`. A failure
/// leaves a summary.json that says why.
pub fn fly(
    mission_path: &Path,
    mission: &MissionFile,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    super::metrics::outcome(fly_summary(mission_path, mission, opts))
}

/// As [`fly`], but a flight that went wrong is still a summary (its `result` says why); `Err`
/// only when there was no flight to summarise (no vehicle, upload refused).
pub fn fly_summary(
    mission_path: &Path,
    mission: &MissionFile,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    fly_mission(mission_path, mission, opts)
        .inspect_err(|e| super::metrics::record_failure(&opts.out, mission_path, e))
}

fn fly_mission(
    mission_path: &Path,
    mission: &MissionFile,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    let wall_start = Instant::now();
    let mut link = Link::open(opts)?;
    let home = home_of(&mut link);
    link.watch_releases();
    ask_for_ground_truth(&mut link);
    upload(&mut link, mission)?;
    read_back(&mut link, mission)?;
    // The mode first, then the arm: the flight starts at the arm, and (with the vehicle's
    // ground hold) depends on the mission alone. A vehicle that will not take MISSION while
    // disarmed gets MISSION_START after the arm, as before.
    let mission_mode = link.command(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 4.0, 4.0, 0.0, 0.0, 0.0, 0.0],
    )?;
    let flight_wall = Instant::now();
    link.arm()?;
    let armed_at = link.t_s;
    if mission_mode != MavResult::MAV_RESULT_ACCEPTED {
        match link.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7])? {
            MavResult::MAV_RESULT_ACCEPTED => {}
            r => return fail(format!("mission start refused: {r:?}")),
        }
    }
    let mut flight = MissionFlight {
        home,
        legs: legs(mission, &home),
        n: mission.items.len() as u16,
        stall_s: opts.stall_s,
        samples: Vec::new(),
        reached: Vec::new(),
        current: 0,
        current_since: link.t_s,
        complete: false,
        took_off: false,
        replaced: None,
        said_total: false,
        plan_id: mission::items::plan_id(&mission.to_raw()),
        other_plan: false,
        mission,
        truth_ned_m: None,
        air: (0.0, 0.0),
    };
    let outcome = follow(&mut link, opts, &mut flight, armed_at)?;
    let events = releases(&link, &flight, opts.band_m, armed_at);
    // One clock in the records: time since arming.
    for s in &mut flight.samples {
        s.t_s = super::metrics::mm(s.t_s - armed_at);
    }
    let summary = FlightSummary {
        mission: mission_path.display().to_string(),
        result: super::FlightOutcome::Unknown,
        events,
        sim_time_s: link.t_s - armed_at,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        flight_wall_s: flight_wall.elapsed().as_secs_f64(),
        items_reached: flight.reached.clone(),
        status_texts: super::metrics::since(&link.texts, armed_at),
        band_m: opts.band_m,
        crashed: link.crashed(),
        max_tilt_deg: link.max_tilt_deg,
        landing_ned_m: None,
    };
    conclude(Some(outcome), summary, &flight.samples, opts)
}

/// How long after a release the leg it flies on is read (MISSION_CURRENT's stream catching
/// up with the DO item), s.
const LEG_SETTLE_S: f64 = 1.0;

/// Each release (the plant's news at its vehicle time; news within [`SAME_RELEASE_S`] is one
/// event) with its figures over its window: until the next release, [`RELEASE_WINDOW_S`]
/// after it, the end of the leg it was flying, or the start of a landing leg (LAND, VTOL_LAND,
/// RTL), whichever comes first: the response to the release, not the way home. Times are reported as flight time from `armed_at`.
fn releases(link: &Link, f: &MissionFlight<'_>, band_m: f64, armed_at: f64) -> Vec<ReleaseEvent> {
    let mut events: Vec<ReleaseEvent> = Vec::new();
    for (t, name) in link.releases() {
        let name = name.as_str();
        match events.last_mut() {
            Some(e) if (t - e.time_s).abs() < SAME_RELEASE_S => e.stations.push(name.to_string()),
            _ => events.push(release_event(t, vec![name.to_string()], &[], band_m)),
        }
    }
    let ends: Vec<f64> = events
        .iter()
        .skip(1)
        .map(|e| e.time_s)
        .chain(std::iter::once(f64::INFINITY))
        .collect();
    let landing = |s: &Telemetry| {
        f.mission.items.get(usize::from(s.item)).is_some_and(|it| {
            [CMD_NAV_LAND, CMD_NAV_VTOL_LAND, CMD_NAV_RETURN_TO_LAUNCH].contains(&it.command)
        })
    };
    for (e, end) in events.iter_mut().zip(ends) {
        let end = end.min(e.time_s + RELEASE_WINDOW_S);
        let end = f
            .samples
            .iter()
            .find(|s| s.t_s > e.time_s && landing(s))
            .map_or(end, |s| end.min(s.t_s));
        // Nor the next leg: the window ends when the leg flown at the release is done (a
        // wing's turn onto the next one is guidance, not the release's doing).
        // (The leg: the navigation item current [`LEG_SETTLE_S`] after the release, once
        // MISSION_CURRENT has followed the DO item that released; DO items are not legs.)
        let navigation = |s: &Telemetry| {
            f.mission
                .items
                .get(usize::from(s.item))
                .is_some_and(|it| it.command < 100)
        };
        let leg = f
            .samples
            .iter()
            .find(|s| s.t_s >= e.time_s + LEG_SETTLE_S && navigation(s))
            .map(|s| s.item);
        let end = f
            .samples
            .iter()
            .find(|s| s.t_s > e.time_s && leg.is_some_and(|l| s.item > l))
            .map_or(end, |s| end.min(s.t_s));
        let w: Vec<&Telemetry> = f
            .samples
            .iter()
            .filter(|s| s.t_s >= e.time_s && s.t_s < end && s.rel_alt_m > 1.0)
            .collect();
        *e = release_event(e.time_s, std::mem::take(&mut e.stations), &w, band_m);
        e.time_s = super::metrics::mm(e.time_s - armed_at);
    }
    events
}

#[cfg(test)]
mod tests {
    use super::*;

    fn current(seq: u16, total: u16) -> MavMessage {
        current_of(seq, total, 0)
    }

    fn current_of(seq: u16, total: u16, mission_id: u32) -> MavMessage {
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq,
            total,
            mission_state: MissionState::MISSION_STATE_ACTIVE,
            mission_mode: 1,
            mission_id,
            fence_id: 0,
            rally_points_id: 0,
        })
    }

    #[test]
    fn a_mission_replaced_on_the_vehicle_fails_the_flight() {
        let file = MissionFile {
            items: Vec::new(),
            home: None,
        };
        let mut f = MissionFlight {
            home: mission::geo::DEFAULT_HOME,
            legs: Vec::new(),
            n: 8,
            stall_s: 600.0,
            samples: Vec::new(),
            reached: Vec::new(),
            current: 0,
            current_since: 0.0,
            complete: false,
            took_off: false,
            replaced: None,
            said_total: false,
            plan_id: 77,
            other_plan: false,
            mission: &file,
            truth_ned_m: None,
            air: (0.0, 0.0),
        };
        f.on_message(0.5, &current(0, 0));
        assert_eq!(f.failed(0.5), None, "a vehicle that does not say its total");
        f.on_message(1.0, &current(1, 8));
        assert_eq!(f.failed(1.0), None);
        f.on_message(2.0, &current(0, 3));
        let why = f.failed(2.0).expect("replaced");
        assert!(why.contains("3 items, not the 8 uploaded"), "{why}");
        // Same size, another plan id.
        f.replaced = None;
        f.on_message(3.0, &current_of(1, 8, 77));
        assert_eq!(f.failed(3.0), None, "our plan");
        f.on_message(4.0, &current_of(1, 8, 78));
        let why = f.failed(4.0).expect("replaced by a plan of the same size");
        assert!(why.contains("another plan of 8 items"), "{why}");
    }
}
