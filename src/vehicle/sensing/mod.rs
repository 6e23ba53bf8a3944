//! The vehicle's sensing: what it knows of itself at a step. The estimator's feed (HIL_SENSOR,
//! HIL_GPS) and the state it flies on, the plant's true state beside it, the geodetic origin
//! of local NED, the land detector, the simulated battery, and the sim time of the last
//! sample. Its state is its own: the vehicle passes a sample in ([`Sensing::step`]) with what
//! the land detector needs of the rest of the vehicle ([`LandContext`]), and reads the result
//! through the accessors.

pub mod airspeed;
pub mod battery;
mod estimation;
pub mod land_detector;

use mission::geo::Geo;
use nalgebra::Vector3;

pub use estimation::NO_SENSORS_AFTER_US;

use crate::estimator::{GnssSample, SensorInput, Status};
use crate::params::{ParamError, Params};
use crate::time::SimTime;
use crate::types::VehicleState;
use airspeed::{AirspeedChecks, AirspeedSample, AirspeedValidator};
use battery::{Battery, BatteryLevel, BatteryParams};
use estimation::Estimation;
use land_detector::{LandInput, landed};

/// The step length assumed for the first sample (the HIL rate's period, 250 Hz).
const FIRST_DT_S: f64 = 0.004;
/// Longest step the controllers integrate over (a gap in the samples is not flown through).
const MAX_DT_S: f64 = 0.1;

/// What the land detector needs of the rest of the vehicle at a step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LandContext {
    pub armed: bool,
    pub took_off: bool,
    /// The mixer's collective thrust at the last step, N.
    pub thrust_n: f64,
    pub hover_thrust_n: f64,
    /// In forward flight (the airspeed validator's innovation check runs then).
    pub fixed_wing: bool,
}

/// One step's sensing.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Sensed {
    /// The state flown on (the estimate or the truth), with the land detector's verdict.
    pub state: VehicleState,
    /// Since the last sample, s (capped: a gap is not flown through).
    pub dt_s: f64,
    /// This was the first sample.
    pub first: bool,
    /// The airspeed validator dropped the pitot at this step.
    pub airspeed_failed: bool,
}

/// The sensing subsystem.
#[derive(Clone, Debug)]
pub struct Sensing {
    estimation: Estimation,
    battery: Battery,
    /// The state flown on at the last step.
    state: Option<VehicleState>,
    /// The plant's state at the last step.
    truth: Option<VehicleState>,
    origin: Option<Geo>,
    landed: bool,
    now: SimTime,
    airspeed_checks: AirspeedChecks,
    airspeed: AirspeedValidator,
}

impl Sensing {
    /// From the EKF2_* / EST_MODE parameters and the pack's, charged to `charge` (0-1).
    pub fn new(params: &Params, pack: &BatteryParams, charge: f64) -> Result<Sensing, ParamError> {
        Ok(Sensing {
            estimation: Estimation::new(params)?,
            battery: Battery::new(pack, charge),
            state: None,
            truth: None,
            origin: None,
            landed: true,
            now: SimTime::ZERO,
            airspeed_checks: AirspeedChecks::from_params(params)?,
            airspeed: AirspeedValidator::default(),
        })
    }

    /// A state sample of the plant at `now`: the state to fly on, landed or not.
    pub fn step(&mut self, truth: VehicleState, now: SimTime, ctx: &LandContext) -> Sensed {
        self.truth = Some(truth);
        let mut state = self.estimation.flown_state(truth);
        let time_us = now.as_us();
        let dt_s = match self.state {
            Some(prev) if time_us > prev.time_us => {
                ((time_us - prev.time_us) as f64 * 1e-6).min(MAX_DT_S)
            }
            _ => FIRST_DT_S,
        };
        let first = self.state.is_none();
        let (airspeed_mps, airspeed_failed) = self.airspeed.update(
            &self.airspeed_checks,
            &AirspeedSample {
                tas_mps: state.airspeed_mps,
                vel_ned_mps: state.vel_ned_mps,
                // Only forward flight is checked: the heading is not worked out otherwise.
                yaw_rad: if ctx.fixed_wing {
                    state.attitude.euler_angles().2
                } else {
                    0.0
                },
                fixed_wing: ctx.fixed_wing,
                now,
                dt_s,
            },
        );
        state.airspeed_mps = airspeed_mps;
        self.now = now;
        self.landed = self.detect_landing(&state, ctx);
        state.landed = self.landed;
        self.state = Some(state);
        Sensed {
            state,
            dt_s,
            first,
            airspeed_failed,
        }
    }

    fn detect_landing(&self, state: &VehicleState, ctx: &LandContext) -> bool {
        // Without an aided horizontal velocity (the estimator dead-reckoning after the GNSS
        // went) only the vertical speed says whether the vehicle is still, as PX4's land
        // detector ignores an invalid v_xy: an unaided one drifts and would never read zero.
        let xy_known = self.status().is_none_or(|s| s.velocity_horiz_valid);
        let speed_mps = if xy_known {
            state.vel_ned_mps.norm()
        } else {
            state.vel_ned_mps.z.abs()
        };
        landed(&LandInput {
            alt_m: -state.pos_ned_m.z,
            speed_mps,
            armed: ctx.armed,
            took_off: ctx.took_off,
            thrust_n: ctx.thrust_n,
            hover_thrust_n: ctx.hover_thrust_n,
        })
    }

    /// The state flown on at the last step.
    #[must_use]
    pub fn state(&self) -> Option<VehicleState> {
        self.state
    }

    /// The plant's state at the last step.
    #[must_use]
    pub fn truth(&self) -> Option<VehicleState> {
        self.truth
    }

    /// Where the vehicle is (local NED; the origin before the first sample).
    #[must_use]
    pub fn here(&self) -> Vector3<f64> {
        self.state.map_or(Vector3::zeros(), |s| s.pos_ned_m)
    }

    /// The land detector's verdict at the last step (landed before the first).
    #[must_use]
    pub fn landed(&self) -> bool {
        self.landed
    }

    /// The sim time of the last sample.
    #[must_use]
    pub fn now(&self) -> SimTime {
        self.now
    }

    /// The geodetic origin of local NED, once set.
    #[must_use]
    pub fn origin(&self) -> Option<Geo> {
        self.origin
    }

    /// Sets the origin unless it is set: whether it was new.
    pub fn set_origin(&mut self, origin: Geo) -> bool {
        let new = self.origin.is_none();
        if new {
            self.origin = Some(origin);
        }
        new
    }

    /// The pack now.
    #[must_use]
    pub fn battery(&self) -> Battery {
        self.battery
    }

    /// `dt_s` of flight drawing `power_w`: the level the pack is at.
    pub fn drain(&mut self, pack: &BatteryParams, power_w: f64, dt_s: f64) -> BatteryLevel {
        self.battery.drain(pack, power_w, dt_s);
        self.battery.level
    }

    /// New pack parameters; charged to `charge` if given (SIM_BAT_CHARGE set), else as it is.
    pub fn recharge(&mut self, pack: &BatteryParams, charge: Option<f64>) {
        let remaining = charge.unwrap_or(self.battery.remaining);
        self.battery.recharge(pack, remaining);
    }

    /// One `HIL_SENSOR`'s readings.
    pub fn on_sensors(&mut self, s: &SensorInput) {
        self.estimation.sensors(s);
    }

    /// One `HIL_GPS` solution, unless the GPS has failed (`gps_ok` false).
    pub fn on_gnss(&mut self, g: GnssSample, gps_ok: bool) {
        self.estimation.gnss(g, gps_ok);
    }

    /// Whether the controllers fly on the estimator (EST_MODE 1, and sensors arrive).
    #[must_use]
    pub fn on_estimator(&self) -> bool {
        self.estimation.flying_on()
    }

    /// The estimator's health, when the vehicle flies on it.
    #[must_use]
    pub fn status(&self) -> Option<Status> {
        self.estimation.status()
    }

    /// Whether the estimate is good enough to arm on: a valid one; or the truth (EST_MODE 0,
    /// or no HIL_SENSOR within the first [`NO_SENSORS_AFTER_US`] of sim time: a plant that
    /// sends only the state).
    #[must_use]
    pub fn estimate_ready(&self) -> bool {
        self.estimation.ready(self.now.as_us())
    }

    /// The EKF2_* and EST_MODE parameters changed: the estimator takes the new figures (its
    /// state kept), the field at the origin once it is known.
    pub fn params_changed(&mut self, params: &Params) -> Result<(), ParamError> {
        self.airspeed_checks = AirspeedChecks::from_params(params)?;
        self.estimation.set_params(params, self.origin)
    }

    /// The wind the airspeed validator learnt (north, east, m/s; zero before forward flight).
    #[must_use]
    pub fn wind_ne_mps(&self) -> nalgebra::Vector2<f64> {
        self.airspeed.wind_ne_mps()
    }

    /// The airspeed validator has dropped the pitot (VFR_HUD reports no airspeed).
    #[must_use]
    pub fn airspeed_failed(&self) -> bool {
        self.airspeed.failed()
    }

    /// What a reboot keeps of `old`: the last sample and its time (the plant goes on; the
    /// origin is set again through the vehicle, which places the fence about it). The
    /// estimator and the pack start afresh.
    pub fn rebooted_from(&mut self, old: &Sensing) {
        self.state = old.state;
        self.now = old.now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensing() -> Sensing {
        let p = Params::default();
        let cfg = crate::vehicle::config::VehicleParams::from_params(&p).expect("defaults");
        Sensing::new(&p, &cfg.battery, 1.0).expect("defaults")
    }

    const REST: LandContext = LandContext {
        armed: false,
        took_off: false,
        thrust_n: 0.0,
        hover_thrust_n: 357.8,
        fixed_wing: false,
    };

    #[test]
    fn the_first_sample_takes_the_hil_period_and_a_gap_is_capped() {
        let mut s = sensing();
        assert!(s.landed() && s.state().is_none());
        let first = s.step(
            VehicleState::still(1_000, Vector3::zeros()),
            SimTime::from_us(1_000),
            &REST,
        );
        assert!(first.first && first.state.landed);
        assert_eq!(first.dt_s, FIRST_DT_S);
        let next = s.step(
            VehicleState::still(5_000, Vector3::zeros()),
            SimTime::from_us(5_000),
            &REST,
        );
        assert!(!next.first);
        assert!((next.dt_s - 0.004).abs() < 1e-12);
        let late = s.step(
            VehicleState::still(2_000_000, Vector3::zeros()),
            SimTime::from_us(2_000_000),
            &REST,
        );
        assert_eq!(late.dt_s, MAX_DT_S);
        assert_eq!(s.now(), SimTime::from_us(2_000_000));
    }

    #[test]
    fn up_in_the_air_is_not_landed_and_the_truth_is_kept() {
        let mut s = sensing();
        let air = VehicleState::still(4_000, Vector3::new(1.0, 2.0, -10.0));
        let out = s.step(air, SimTime::from_us(4_000), &REST);
        assert!(!out.state.landed && !s.landed());
        assert_eq!(s.truth(), Some(air));
        assert_eq!(s.here(), Vector3::new(1.0, 2.0, -10.0));
    }

    #[test]
    fn the_origin_is_set_once() {
        let mut s = sensing();
        let a = Geo {
            lat_deg: 47.0,
            lon_deg: 8.0,
            alt_m: 400.0,
        };
        assert!(s.set_origin(a));
        assert!(!s.set_origin(Geo { alt_m: 0.0, ..a }));
        assert_eq!(s.origin(), Some(a));
    }

    #[test]
    fn the_pack_drains_and_a_recharge_sets_the_charge() {
        let p = Params::default();
        let cfg = crate::vehicle::config::VehicleParams::from_params(&p).expect("defaults");
        let mut s = sensing();
        let full = s.battery().remaining;
        s.drain(&cfg.battery, 2000.0, 10.0);
        assert!(s.battery().remaining < full);
        let drained = s.battery().remaining;
        s.recharge(&cfg.battery, None);
        assert_eq!(s.battery().remaining, drained, "kept");
        s.recharge(&cfg.battery, Some(0.1));
        assert_eq!(s.battery().remaining, 0.1);
    }
}
