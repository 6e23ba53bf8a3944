//! `vtol-sitl sim`: a scenario flown in-process, no sockets. The autopilot core and the plant
//! are stepped together by direct calls, deterministically: same scenario, same flight, to the
//! bit. Sim time is the only clock; wall time is measured by the caller and only reported.
//!
//! Each control period (`control_rate_hz`, 250 Hz by default) the autopilot reads the plant's
//! state (the reference point's, as a perfect estimator would), the trajectory's setpoint for
//! that time, and commands the rotors and the release servos; the plant then integrates the
//! period in its own 1 kHz steps. A release is commanded at the first control step at or after
//! its time (the release's `pwm_us` on the station's servo output, held; the gripper's
//! 1900 µs by default), so it lands on a step boundary. The autopilot believes it asks for a
//! release when the PWM reaches `PLD_REL_PWM` (the vehicle file's threshold, as the plant's).

mod cruise;
mod metrics;
pub mod montecarlo;
mod onboard;
mod params;
pub mod sweep;

use metrics::Metrics;
pub use metrics::ReleaseCheck;
pub use params::params_for_vehicle;

use std::collections::BTreeMap;

use mission::{Release, Scenario};
use nalgebra::Vector3;
use serde::Serialize;
use sitl::{Plant, StationSet, Vehicle};

use crate::control::ControllerKind;
use crate::params::{ParamError, Params};
use crate::vehicle::payload::GRIPPER_RELEASE_PWM_US;

/// How to fly a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    pub controller: ControllerKind,
    pub control_rate_hz: u32,
    /// Position error band for the recovery time.
    pub band_m: f64,
    /// Samples kept for the time series per second (0 = none).
    pub record_rate_hz: u32,
    /// Fly this long instead of the scenario's duration.
    pub duration_s: Option<f64>,
    /// These releases instead of the scenario's.
    pub releases: Option<Vec<Release>>,
    /// Parameter overrides on top of the scenario's (`EST_MODE` 1: fly on the onboard
    /// estimator, the plant's sensors through the HIL codec, not on the true state).
    pub params: BTreeMap<String, f64>,
    /// The vehicle the autopilot's parameters describe, when it is not the one flown (a Monte
    /// Carlo run flies a drawn vehicle on the nominal one's parameters).
    pub autopilot_vehicle: Option<Vehicle>,
}

impl SimOptions {
    /// The defaults for a scenario: its controller, 250 Hz control, a 5 cm band, 50 Hz records.
    #[must_use]
    pub fn for_scenario(scenario: &Scenario) -> SimOptions {
        SimOptions {
            controller: scenario
                .controller
                .parse()
                .unwrap_or(ControllerKind::Cascade),
            control_rate_hz: 250,
            band_m: 0.05,
            record_rate_hz: 50,
            duration_s: None,
            releases: None,
            params: BTreeMap::new(),
            autopilot_vehicle: None,
        }
    }
}

/// Why a flight could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(
        "{file}: release[{index}].stations: no station {station:?} on vehicle {vehicle} (it has {have})"
    )]
    UnknownStation {
        file: String,
        index: usize,
        station: String,
        vehicle: String,
        have: String,
    },
    #[error("{file}: params: {source}")]
    Param {
        file: String,
        #[source]
        source: ParamError,
    },
    #[error("control rate {0} Hz: must divide 1000000 and be between 10 and 10000")]
    Rate(u32),
    #[error("band {0} m: must be > 0")]
    Band(f64),
    #[error("duration {0} s: must be > 0 and at most 1e6")]
    Duration(f64),
    #[error("{file}: cruise: {what}")]
    Cruise { file: String, what: String },
}

/// One recorded instant.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Sample {
    pub t_s: f64,
    pub pos_des_ned_m: [f64; 3],
    pub vel_des_ned_mps: [f64; 3],
    pub pos_ned_m: [f64; 3],
    pub vel_ned_mps: [f64; 3],
    /// Roll, pitch, yaw (Z-Y-X).
    pub attitude_rad: [f64; 3],
    pub rate_frd_rps: [f64; 3],
    pub rotor_speed_radps: [f64; 4],
    pub thrust_n: f64,
    pub torque_frd_nm: [f64; 3],
    pub mass_kg: f64,
    pub cg_m: [f64; 3],
    /// Bit mask of the stations still attached.
    pub attached: u16,
    pub position_error_m: f64,
    pub altitude_error_m: f64,
    /// True airspeed.
    pub airspeed_mps: f64,
}

/// What one release event did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EventSummary {
    pub time_s: f64,
    pub stations: Vec<String>,
    /// Largest |altitude error| from this release to the next one (or the end).
    pub max_altitude_error_m: f64,
    /// Largest position error over the same window.
    pub max_position_error_m: f64,
    /// From the release until the position error is back within the band for good (within the
    /// window); `null` if it is not.
    pub recovery_time_s: Option<f64>,
    /// Largest |roll| over the window.
    pub max_roll_deg: f64,
    /// Largest change of the true airspeed from the release's (what a release in forward
    /// flight does to the wing; a hover's is its drift).
    pub max_airspeed_change_mps: f64,
    /// Largest tilt (body z from the vertical) over the window.
    pub max_tilt_deg: f64,
    /// Position error at the last step of the window (just before the next release).
    pub error_at_end_m: f64,
}

/// The flight's headline figures (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub vehicle: String,
    pub controller: ControllerKind,
    /// The controller flew on the onboard estimator (`--estimator`), not the true state; the
    /// figures are the true state's either way.
    pub estimator: bool,
    pub band_m: f64,
    pub events: Vec<EventSummary>,
    pub rms_position_error_m: f64,
    pub max_error_before_first_release_m: f64,
    /// Fraction of control steps in which the mixer could not produce the demand.
    pub saturated_fraction: f64,
    pub crashed: bool,
    /// The autopilot's checks of the releases it fed forward (the mass estimate after
    /// `PLD_FF_CHK_T`): one per fed-forward station with a mass-measuring controller.
    pub release_checks: Vec<ReleaseCheck>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

/// A flown scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    pub summary: Summary,
    pub samples: Vec<Sample>,
}

/// A vehicle file, with its wind replaced by `wind` (velocity NED m/s, gust intensity m/s,
/// seed) if given.
pub fn load_vehicle(
    path: &std::path::Path,
    wind: Option<([f64; 3], f64, u64)>,
) -> Result<Vehicle, String> {
    let mut v = Vehicle::load(path).map_err(|e| e.to_string())?;
    if let Some((velocity, gust, seed)) = wind {
        v.wind = sitl::wind::WindParams {
            velocity_ned_mps: nalgebra::Vector3::from(velocity),
            gust_intensity_mps: gust,
            seed,
            ..sitl::wind::WindParams::default()
        };
    }
    Ok(v)
}

/// [`params_for_vehicle`] on the true state (EST_MODE 0), then the scenario's and the
/// options' overrides.
pub fn params_for(
    scenario: &Scenario,
    vehicle: &Vehicle,
    opts: &SimOptions,
) -> Result<Params, SimError> {
    let file = scenario.source.clone();
    let err = |source| SimError::Param {
        file: file.clone(),
        source,
    };
    let told = opts.autopilot_vehicle.as_ref().unwrap_or(vehicle);
    let mut p = params_for_vehicle(told, opts.controller).map_err(err)?;
    // `sim` reproduces the paper's flights: on the true state unless asked (`--estimator`,
    // or EST_MODE in the scenario or the options).
    p.set("EST_MODE", 0.0).map_err(err)?;
    for (name, v) in scenario.params.iter().chain(opts.params.iter()) {
        p.set(name, *v).map_err(err)?;
    }
    Ok(p)
}

/// A release as the flight commands it: (time, servo outputs, stations, PWM on the outputs).
type Scheduled = (f64, Vec<u8>, StationSet, u16);

/// The flight's duration, once the options are checked.
fn checked_duration(scenario: &Scenario, opts: &SimOptions) -> Result<f64, SimError> {
    let rate = opts.control_rate_hz;
    if !(10..=10_000).contains(&rate) || 1_000_000 % rate != 0 {
        return Err(SimError::Rate(rate));
    }
    if !(opts.band_m.is_finite() && opts.band_m > 0.0) {
        return Err(SimError::Band(opts.band_m));
    }
    let duration_s = opts.duration_s.unwrap_or(scenario.duration_s);
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 1e6) {
        return Err(SimError::Duration(duration_s));
    }
    Ok(duration_s)
}

/// Each release's servo outputs and stations on `vehicle`, or which station it lacks.
fn schedule(
    scenario: &Scenario,
    vehicle: &Vehicle,
    releases: &[Release],
) -> Result<Vec<Scheduled>, SimError> {
    let mut schedule = Vec::new();
    for (index, r) in releases.iter().enumerate() {
        let mut outputs = Vec::new();
        let mut set = StationSet::EMPTY;
        for s in &r.stations {
            let Some(i) = vehicle.station_index(s) else {
                return Err(SimError::UnknownStation {
                    file: scenario.source.clone(),
                    index,
                    station: s.clone(),
                    vehicle: vehicle.name.clone(),
                    have: vehicle
                        .stations
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            };
            outputs.push(vehicle.stations[i].servo_output);
            set = set.with(i);
        }
        let pwm = r.pwm_us.unwrap_or(GRIPPER_RELEASE_PWM_US);
        schedule.push((r.time_s, outputs, set, pwm));
    }
    Ok(schedule)
}

/// One recorded instant: the plant's state `s` against the trajectory's `sp`.
fn sample(t_s: f64, sp: &mission::TrajectoryPoint, s: &sitl::State) -> Sample {
    let err = sp.pos_ned_m - s.pos_ned_m;
    let (roll, pitch, yaw) = s.attitude.euler_angles();
    Sample {
        t_s,
        pos_des_ned_m: arr(&sp.pos_ned_m),
        vel_des_ned_mps: arr(&sp.vel_ned_mps),
        pos_ned_m: arr(&s.pos_ned_m),
        vel_ned_mps: arr(&s.vel_ned_mps),
        attitude_rad: [roll, pitch, yaw],
        rate_frd_rps: arr(&s.rate_frd_rps),
        rotor_speed_radps: s.rotor_speed_radps,
        thrust_n: s.thrust_n,
        torque_frd_nm: arr(&s.torque_frd_nm),
        mass_kg: s.mass_kg,
        cg_m: arr(&s.cg_m),
        attached: s.attached.bits(),
        position_error_m: err.norm(),
        altitude_error_m: -err.z,
        airspeed_mps: s.air_frd_mps.norm(),
    }
}

/// Flies `scenario` with `vehicle`. Pure: no clock, no IO.
pub fn fly(scenario: &Scenario, vehicle: &Vehicle, opts: &SimOptions) -> Result<Flight, SimError> {
    if let Some(c) = &scenario.cruise {
        return cruise::fly(scenario, c, vehicle, opts);
    }
    let duration_s = checked_duration(scenario, opts)?;
    let rate = opts.control_rate_hz;
    let releases = opts
        .releases
        .clone()
        .unwrap_or_else(|| scenario.releases.clone());
    let schedule = schedule(scenario, vehicle, &releases)?;
    let params = params_for(scenario, vehicle, opts)?;
    let err = |source| SimError::Param {
        file: scenario.source.clone(),
        source,
    };
    let controller = if params.get("CTL_TYPE").map_err(err)? == 1.0 {
        ControllerKind::Paper
    } else {
        ControllerKind::Cascade
    };
    let on_estimator = params.get("EST_MODE").map_err(err)? == 1.0;
    let trajectory = scenario.trajectory();
    let mut plant = Plant::new(vehicle.clone());
    let mut core = onboard::Core::new(params, vehicle, rate).map_err(err)?;

    let dt_us = u64::from(1_000_000 / rate);
    let dt_s = dt_us as f64 * 1e-6;
    let steps = (duration_s / dt_s).round() as u64;
    let record_every = if opts.record_rate_hz == 0 {
        u64::MAX
    } else {
        (u64::from(rate) / u64::from(opts.record_rate_hz)).max(1)
    };
    let mut samples = Vec::new();
    let mut metrics = Metrics::new(opts.band_m, dt_s);
    let mut saturated = 0u64;
    let mut next = 0;
    let mut s = plant.state();
    for k in 0..steps {
        let t_us = k * dt_us;
        let t_s = t_us as f64 * 1e-6;
        let sp = trajectory.sample(t_s);
        // The trajectory reaches the vehicle as offboard setpoints, its releases as the
        // DO_SET_SERVO commands a ground station sends.
        core.setpoint(&sp);
        while next < schedule.len() && schedule[next].0 <= t_s + 1e-9 {
            metrics.start_event(t_s);
            for &o in &schedule[next].1 {
                core.servo(o, schedule[next].3);
            }
            next += 1;
        }
        let (cmd, verdicts) = core.step(&s);
        metrics.release_checks(t_s, verdicts);
        if core.saturated() && !s.on_ground {
            saturated += 1;
        }
        metrics.add_state(t_s, &sp.pos_ned_m, &s);
        if k % record_every == 0 {
            samples.push(sample(t_s, &sp, &s));
        }
        let after = plant.step(&cmd, dt_us);
        core.notices(&s, &after, plant.vehicle());
        s = after;
    }
    let end = s;
    let (events, rms, before, checks) = metrics.finish(&releases);
    Ok(Flight {
        summary: Summary {
            scenario: scenario.name.clone(),
            vehicle: vehicle.name.clone(),
            controller,
            estimator: on_estimator && core.estimated(),
            band_m: opts.band_m,
            events,
            rms_position_error_m: rms,
            max_error_before_first_release_m: before,
            saturated_fraction: saturated as f64 / steps.max(1) as f64,
            crashed: end.crash.is_some(),
            release_checks: checks,
            sim_time_s: steps as f64 * dt_s,
            wall_time_s: 0.0,
        },
        samples,
    })
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// What `sim --bench` measured: the best of several flights, one core.
#[derive(Clone, Debug, PartialEq)]
pub struct SimBench {
    pub scenario: String,
    pub flight_s: f64,
    pub best_wall_s: f64,
    pub runs: usize,
}

impl std::fmt::Display for SimBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: {:.0} s of flight in {:.4} s (best of {}): {:.0} simulated seconds per wall second",
            self.scenario,
            self.flight_s,
            self.best_wall_s,
            self.runs,
            self.flight_s / self.best_wall_s
        )
    }
}

/// Flies the scenario `runs` times without records and keeps the fastest.
pub fn bench(
    scenario: &Scenario,
    vehicle: &Vehicle,
    opts: &SimOptions,
    runs: usize,
) -> Result<SimBench, SimError> {
    let opts = SimOptions {
        record_rate_hz: 0,
        ..opts.clone()
    };
    let mut best = f64::INFINITY;
    let mut flight_s = 0.0;
    for _ in 0..runs.max(1) {
        let start = std::time::Instant::now();
        let flight = fly(scenario, vehicle, &opts)?;
        best = best.min(start.elapsed().as_secs_f64());
        flight_s = flight.summary.sim_time_s;
    }
    Ok(SimBench {
        scenario: scenario.name.clone(),
        flight_s,
        best_wall_s: best,
        runs: runs.max(1),
    })
}
