//! `fly --trajectory`: streams a scenario's time-parameterised trajectory as offboard
//! setpoints (position, velocity, acceleration; one per received message, so they follow the
//! vehicle's clock whatever the speed-up) and sends its releases as DO_SET_SERVO at their
//! times, then lands. The paper's flights through the real link.

use std::path::Path;
use std::time::Instant;

use mavlink::MessageData;
use mavlink::dialects::common::*;
use mission::{Scenario, Trajectory};
use nalgebra::Vector3;

use super::follow::{Flight, follow};
use super::link::Link;
use super::metrics::{conclude, release_event};
use super::{FlightSummary, FlyError, FlyOptions, Telemetry, fail};
use crate::vehicle::payload::GRIPPER_RELEASE_PWM_US;

/// Position telemetry at 50 Hz: the setpoint clock.
const POSITION_INTERVAL_US: f32 = 20_000.0;
/// The offboard-loss timeout the tool asks for: it streams from an ordinary process, and a
/// scheduler hiccup at a high speed-up is many sim seconds.
const OFFBOARD_LOSS_S: f32 = 10.0;

fn setpoint(traj: &Trajectory, t: f64) -> MavMessage {
    let p = traj.sample(t);
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 0,
        x: p.pos_ned_m.x as f32,
        y: p.pos_ned_m.y as f32,
        z: p.pos_ned_m.z as f32,
        vx: p.vel_ned_mps.x as f32,
        vy: p.vel_ned_mps.y as f32,
        vz: p.vel_ned_mps.z as f32,
        afx: p.acc_ned_mps2.x as f32,
        afy: p.acc_ned_mps2.y as f32,
        afz: p.acc_ned_mps2.z as f32,
        yaw: p.yaw_rad as f32,
        yaw_rate: 0.0,
        type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// A trajectory being flown.
struct TrajectoryFlight<'a> {
    scenario: &'a Scenario,
    traj: Trajectory,
    outputs: Vec<(String, u8)>,
    t0: f64,
    sent: Vec<bool>,
    samples: Vec<Telemetry>,
    landing: bool,
    /// The last bank (deg) and airspeed heard.
    air: (f64, f64),
}

impl Flight for TrajectoryFlight<'_> {
    fn on_message(&mut self, _t_s: f64, m: &MavMessage) {
        match m {
            MavMessage::ATTITUDE(a) => self.air.0 = f64::from(a.roll).to_degrees(),
            MavMessage::VFR_HUD(h) => self.air.1 = f64::from(h.airspeed),
            _ => {}
        }
        let MavMessage::LOCAL_POSITION_NED(p) = m else {
            return;
        };
        let t = f64::from(p.time_boot_ms) * 1e-3 - self.t0;
        let want = self.traj.sample(t.min(self.scenario.duration_s)).pos_ned_m;
        let at = Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
        self.samples.push(Telemetry {
            t_s: t,
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: -at.z,
            rel_alt_m: -at.z,
            ned_m: [at.x, at.y, at.z],
            vel_ned_mps: [f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)],
            item: 0,
            path_error_m: (at - want).norm(),
            alt_error_m: (at.z - want.z).abs(),
            sp_ned_m: [want.x, want.y, want.z],
            truth: None,
            roll_deg: self.air.0,
            airspeed_mps: self.air.1,
        });
    }

    fn tick(&mut self, link: &mut Link) -> Result<(), FlyError> {
        if self.landing {
            return Ok(());
        }
        let t = link.t_s - self.t0;
        // Setpoint for now (the vehicle holds it until the next one).
        link.send(&setpoint(&self.traj, t))?;
        for (i, r) in self.scenario.releases.iter().enumerate() {
            if self.sent[i] || t < r.time_s {
                continue;
            }
            self.sent[i] = true;
            for s in &r.stations {
                let out = self
                    .outputs
                    .iter()
                    .find(|(n, _)| n == s)
                    .map_or(9, |(_, o)| *o);
                link.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                    param1: f32::from(out),
                    param2: f32::from(r.pwm_us.unwrap_or(GRIPPER_RELEASE_PWM_US)),
                    param3: 0.0,
                    param4: 0.0,
                    param5: 0.0,
                    param6: 0.0,
                    param7: 0.0,
                    command: MavCmd::MAV_CMD_DO_SET_SERVO,
                    target_system: 1,
                    target_component: 1,
                    confirmation: 0,
                }))?;
            }
        }
        if t >= self.scenario.duration_s {
            self.landing = true;
            // Unanswered, the flight ends at its timeout, saying so.
            if let Err(e) = link.command(MavCmd::MAV_CMD_NAV_LAND, [f32::NAN; 7]) {
                tracing::warn!(error = %e, "trajectory end: LAND not acknowledged");
            }
        }
        Ok(())
    }

    fn on_disarmed(&self, link: &Link) -> Result<(), String> {
        if self.landing {
            Ok(())
        } else {
            let why = link
                .disarm_reason()
                .map(|w| format!(": {w}"))
                .unwrap_or_default();
            Err(format!("disarmed before the trajectory ended{why}"))
        }
    }

    fn failed(&self, _t_s: f64) -> Option<String> {
        None
    }

    fn status(&self) -> String {
        let t = self.samples.last().map_or(0.0, |s| s.t_s);
        let alt = self.samples.last().map_or(0.0, |s| s.rel_alt_m);
        format!("trajectory at {t:.1} s, alt {alt:.2} m")
    }
}

/// Asks for what a trajectory flight needs: position at 50 Hz, a long offboard-loss timeout.
fn prepare(link: &mut Link) -> Result<(), FlyError> {
    match link.set_message_interval(LOCAL_POSITION_NED_DATA::ID, POSITION_INTERVAL_US)? {
        MavResult::MAV_RESULT_ACCEPTED => {}
        r => tracing::warn!(
            ?r,
            "position at 50 Hz refused: setpoints follow the default rate"
        ),
    }
    let sysid = link.sysid;
    link.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: OFFBOARD_LOSS_S,
        target_system: sysid,
        target_component: 1,
        param_id: "COM_OF_LOSS_T".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    }))
}

/// Flies `scenario` (from `scenario_path`) as offboard setpoints.
pub fn fly_trajectory(
    scenario_path: &Path,
    scenario: &Scenario,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    super::metrics::outcome(
        fly_scenario(scenario_path, scenario, opts)
            .inspect_err(|e| super::metrics::record_failure(&opts.out, scenario_path, e)),
    )
}

fn fly_scenario(
    scenario_path: &Path,
    scenario: &Scenario,
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    let wall_start = Instant::now();
    let mut link = Link::open(opts)?;
    let outputs = link.watch_releases();
    for s in scenario.releases.iter().flat_map(|r| &r.stations) {
        if !outputs.iter().any(|(n, _)| n == s) {
            return fail(format!(
                "{}: no servo output known for station {s:?}",
                scenario.source
            ));
        }
    }
    prepare(&mut link)?;
    let traj = scenario.trajectory();
    let flight_wall = Instant::now();
    link.arm()?;
    // Setpoints first, then OFFBOARD (as MAVSDK does).
    for _ in 0..5 {
        link.send(&setpoint(&traj, 0.0))?;
    }
    match link.command(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )? {
        MavResult::MAV_RESULT_ACCEPTED => {}
        r => return fail(format!("offboard refused: {r:?}")),
    }
    let t0 = link.t_s;
    let mut flight = TrajectoryFlight {
        scenario,
        traj,
        outputs,
        t0,
        sent: vec![false; scenario.releases.len()],
        samples: Vec::new(),
        air: (0.0, 0.0),
        landing: false,
    };
    let outcome = follow(&mut link, opts, &mut flight, t0)?;
    // Per release: errors against the trajectory until the next release or the end.
    let ends: Vec<f64> = scenario
        .releases
        .iter()
        .skip(1)
        .map(|r| r.time_s)
        .chain(std::iter::once(scenario.duration_s))
        .collect();
    let events = scenario
        .releases
        .iter()
        .zip(ends)
        .map(|(r, end)| {
            let w: Vec<&Telemetry> = flight
                .samples
                .iter()
                .filter(|s| s.t_s >= r.time_s && s.t_s < end)
                .collect();
            release_event(r.time_s, r.stations.clone(), &w, opts.band_m)
        })
        .collect();
    let summary = FlightSummary {
        mission: scenario_path.display().to_string(),
        result: super::FlightOutcome::Unknown,
        events,
        sim_time_s: link.t_s - t0,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        flight_wall_s: flight_wall.elapsed().as_secs_f64(),
        items_reached: Vec::new(),
        status_texts: super::metrics::since(&link.texts, t0),
        band_m: opts.band_m,
        crashed: link.crashed(),
        max_tilt_deg: link.max_tilt_deg,
        landing_ned_m: None,
    };
    conclude(Some(outcome), summary, &flight.samples, opts)
}
