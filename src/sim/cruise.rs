//! A release in forward flight, in-process (`[cruise]` scenarios): the vehicle core against the
//! plant by direct calls (`plant_link::step_direct`, on the true state), a VTOL take-off, the
//! front transition and straight level flight north at the trim airspeed; after `settle_s` the
//! scenario's clock starts, and its releases are DO_GRIPPER commands at their times (or
//! DO_SET_SERVO at the release's `pwm_us`). The figures are taken against the line flown
//! (north, at the cruise height) with the same metrics as a trajectory's, so `sim`, the
//! release-interval sweep and Monte Carlo studies take cruise scenarios as they take the
//! others.

use mission::geo::DEFAULT_HOME;
use mission::items::{AltRef, DoCommand};
use mission::{Cruise, Scenario, TrajectoryPoint};
use nalgebra::Vector3;
use sitl::{Plant, Vehicle};

use super::metrics::Metrics;
use super::{Flight, SimError, SimOptions, Summary, params_for, sample};
use crate::control::ControllerKind;
use crate::plant_link::step_direct;
use crate::vehicle::{Mode, Vehicle as Core, VehicleCommand as C};

/// The HIL rate of the direct flight, Hz (the SITL's).
const RATE_HZ: u64 = 250;
/// Longest lead-in phase (the climb, the transition), s of sim time.
const PHASE_LIMIT_S: f64 = 120.0;

/// Steps `core` and `plant` until `done` or [`PHASE_LIMIT_S`]; whether it got there.
fn until(core: &mut Core, plant: &mut Plant, done: impl Fn(&Core, &Plant) -> bool) -> bool {
    let dt_us = 1_000_000 / RATE_HZ;
    for _ in 0..(PHASE_LIMIT_S * RATE_HZ as f64) as u64 {
        if done(core, plant) {
            return true;
        }
        step_direct(core, plant, dt_us);
        let _ = core.take_events();
    }
    false
}

fn lead_in_failed(scenario: &Scenario, what: &str) -> SimError {
    SimError::Cruise {
        file: scenario.source.clone(),
        what: what.to_string(),
    }
}

/// Flies a `[cruise]` scenario.
pub(super) fn fly(
    scenario: &Scenario,
    cruise: &Cruise,
    vehicle: &Vehicle,
    opts: &SimOptions,
) -> Result<Flight, SimError> {
    let err = |source| SimError::Param {
        file: scenario.source.clone(),
        source,
    };
    let mut params = params_for(scenario, vehicle, opts)?;
    // The direct calls carry the true state (no sensors): the core flies on it, and says so
    // rather than ignore an estimator asked for.
    if params.get("EST_MODE").map_err(err)? == 1.0 {
        return Err(lead_in_failed(
            scenario,
            "a cruise scenario flies on the true state (EST_MODE 0); --estimator is for trajectories, `fly` flies cruise on the estimator",
        ));
    }
    params.set("EST_MODE", 0.0).map_err(err)?;
    params
        .set("MIS_TAKEOFF_ALT", cruise.height_m)
        .map_err(err)?;
    let controller = if params.get("CTL_TYPE").map_err(err)? == 1.0 {
        ControllerKind::Paper
    } else {
        ControllerKind::Cascade
    };
    let mut core = Core::new(params).map_err(err)?;
    let mut plant = Plant::new(vehicle.clone());
    until(&mut core, &mut plant, |_, p| p.state().time_us > 500_000);
    let _ = core.apply(C::Arm { force: false });
    let _ = core.apply(C::SetMode(Mode::Takeoff));
    let h = cruise.height_m;
    let climbed = until(&mut core, &mut plant, |c, p| {
        c.snapshot().mode == Mode::Hold && (-p.state().pos_ned_m.z - h).abs() < 0.5
    });
    if !climbed {
        return Err(lead_in_failed(
            scenario,
            "the take-off did not reach the cruise height",
        ));
    }
    core.apply(C::Do(DoCommand::VtolTransition {
        to_fixed_wing: true,
    }))
    .map_err(|e| lead_in_failed(scenario, &format!("the front transition: {e}")))?;
    if !until(&mut core, &mut plant, |c, _| c.snapshot().vtol_state == 4) {
        return Err(lead_in_failed(
            scenario,
            "the front transition did not complete",
        ));
    }
    // Straight north from here, far away.
    let start = plant.state().pos_ned_m;
    let far = DEFAULT_HOME.offset(&Vector3::new(start.x + 100_000.0, start.y, 0.0));
    let _ = core.apply(C::Reposition {
        lat_lon_deg: Some((far.lat_deg, far.lon_deg)),
        alt: Some((h, AltRef::Home)),
        speed_mps: None,
        yaw_rad: None,
    });
    let settle_us = plant.state().time_us + (cruise.settle_s * 1e6) as u64;
    until(&mut core, &mut plant, |_, p| p.state().time_us >= settle_us);
    fly_cruise(
        scenario, vehicle, opts, controller, &mut core, &mut plant, start.y, h,
    )
}

/// The scenario's own clock: releases at their times, the figures against the line
/// `east = line_east_m` at height `h`.
#[allow(clippy::too_many_arguments)]
fn fly_cruise(
    scenario: &Scenario,
    vehicle: &Vehicle,
    opts: &SimOptions,
    controller: ControllerKind,
    core: &mut Core,
    plant: &mut Plant,
    line_east_m: f64,
    h: f64,
) -> Result<Flight, SimError> {
    let dt_us = 1_000_000 / RATE_HZ;
    let dt_s = dt_us as f64 * 1e-6;
    let releases = opts
        .releases
        .clone()
        .unwrap_or_else(|| scenario.releases.clone());
    // Each release's commands: DO_GRIPPER on its stations, or DO_SET_SERVO at its PWM.
    let commands: Vec<Vec<DoCommand>> = releases
        .iter()
        .map(|r| {
            r.stations
                .iter()
                .filter_map(|s| vehicle.station_index(s))
                .map(|i| match r.pwm_us {
                    None => DoCommand::Gripper {
                        instance: i as u8 + 1,
                        release: true,
                    },
                    Some(pwm_us) => DoCommand::SetServo {
                        output: vehicle.stations[i].servo_output,
                        pwm_us,
                    },
                })
                .collect()
        })
        .collect();
    let steps = (scenario.duration_s / dt_s).round() as u64;
    let record_every = if opts.record_rate_hz == 0 {
        u64::MAX
    } else {
        (RATE_HZ / u64::from(opts.record_rate_hz)).max(1)
    };
    let mut metrics = Metrics::new(opts.band_m, dt_s);
    let mut samples = Vec::new();
    let mut next = 0;
    for k in 0..steps {
        let t_s = k as f64 * dt_s;
        while next < releases.len() && releases[next].time_s <= t_s {
            metrics.start_event(t_s);
            for &d in &commands[next] {
                let _ = core.apply(C::Do(d));
            }
            next += 1;
        }
        let s = plant.state();
        let sp = TrajectoryPoint {
            pos_ned_m: Vector3::new(s.pos_ned_m.x, line_east_m, -h),
            vel_ned_mps: Vector3::new(s.vel_ned_mps.x, 0.0, 0.0),
            acc_ned_mps2: Vector3::zeros(),
            yaw_rad: 0.0,
        };
        metrics.add_state(t_s, &sp.pos_ned_m, &s);
        if k % record_every == 0 {
            samples.push(sample(t_s, &sp, &s));
        }
        step_direct(core, plant, dt_us);
        let _ = core.take_events();
    }
    let end = plant.state();
    let (events, rms, before, checks) = metrics.finish(&releases);
    Ok(Flight {
        summary: Summary {
            scenario: scenario.name.clone(),
            vehicle: vehicle.name.clone(),
            controller,
            estimator: false,
            band_m: opts.band_m,
            events,
            rms_position_error_m: rms,
            max_error_before_first_release_m: before,
            saturated_fraction: 0.0,
            crashed: end.crash.is_some(),
            release_checks: checks,
            sim_time_s: scenario.duration_s,
            wall_time_s: 0.0,
        },
        samples,
    })
}
