//! The vehicle's side of the onboard estimator ([`crate::estimator`]): raw sensor samples in,
//! the state the controllers fly on out.
//!
//! With `EST_MODE = 1` (what `run` sets for a vehicle file with `[sensors] estimator = true`,
//! the default there) and `HIL_SENSOR` arriving, the vehicle flies on the
//! estimator's output: navigation, control, the land detector and telemetry all see the
//! estimate, and arming waits for it to be valid (aligned, with position and velocity). With
//! `EST_MODE = 0`, or a plant that sends only `HIL_STATE_QUATERNION` (an external simulator,
//! the scripted plants of the link tests), it flies on the true state as before. An injected
//! GPS failure keeps the GNSS from the estimator.

use mission::geo::Geo;

use crate::control::VehicleState;
use crate::estimator::{Estimator, EstimatorParams, Feed, GnssSample, SensorInput, Status};
use crate::params::{ParamError, Params};

/// With EST_MODE 1, how long the vehicle waits for a first HIL_SENSOR before it calls the true
/// state good enough (a plant with sensors sends them with its first state), µs of sim time.
pub const NO_SENSORS_AFTER_US: u64 = 1_000_000;

/// The onboard estimator and what feeds it: the vehicle's sensing subsystem. Its state is its
/// own; the vehicle passes the samples, the time and the GPS failure in.
#[derive(Clone, Debug)]
pub struct Estimation {
    estimator: Estimator,
    /// EST_MODE.
    est_mode: u8,
    /// A HIL_SENSOR has come: the vehicle can fly on its estimator.
    sensors_seen: bool,
    feed: Feed,
    last_gnss_us: Option<u64>,
}

impl Estimation {
    /// From the EKF2_* and EST_MODE parameters.
    pub fn new(params: &Params) -> Result<Estimation, ParamError> {
        Ok(Estimation {
            estimator: Estimator::new(EstimatorParams::from_params(params)?),
            est_mode: params.get("EST_MODE")? as u8,
            sensors_seen: false,
            feed: Feed::default(),
            last_gnss_us: None,
        })
    }

    /// One `HIL_SENSOR`'s readings (on the truth, EST_MODE 0, the estimator does not run: it
    /// aligns when switched on). A sample not later than the last is a resend: ignored.
    pub fn sensors(&mut self, s: &SensorInput) {
        if self.est_mode == 1 && self.feed.sensors(&mut self.estimator, s) {
            self.sensors_seen = true;
        }
    }

    /// One `HIL_GPS` solution, unless the GPS has failed (`gps_ok` false).
    pub fn gnss(&mut self, g: GnssSample, gps_ok: bool) {
        if self.est_mode == 1 && gps_ok && self.last_gnss_us.is_none_or(|t| g.time_us > t) {
            self.last_gnss_us = Some(g.time_us);
            self.estimator.gnss(g);
        }
    }

    /// Whether the controllers fly on the estimator (EST_MODE 1, and sensors arrive).
    #[must_use]
    pub fn flying_on(&self) -> bool {
        self.est_mode == 1 && self.sensors_seen
    }

    /// The estimator's health, when the vehicle flies on it.
    #[must_use]
    pub fn status(&self) -> Option<Status> {
        self.flying_on().then(|| self.estimator.status())
    }

    /// The state to fly on at the true state `truth`'s time.
    #[must_use]
    pub fn flown_state(&self, truth: VehicleState) -> VehicleState {
        match self.estimator.estimate() {
            Some(e) if self.flying_on() => VehicleState {
                time_us: truth.time_us,
                ..e
            },
            _ => truth,
        }
    }

    /// Whether the state is good enough to arm on at `now_us`.
    #[must_use]
    pub fn ready(&self, now_us: u64) -> bool {
        match self.status() {
            Some(s) => s.ready(),
            None => self.est_mode != 1 || now_us >= NO_SENSORS_AFTER_US,
        }
    }

    /// New EKF2_* and EST_MODE figures (the estimator's state kept), the field at `origin`
    /// once it is known (EKF2_DECL_TYPE 1).
    pub fn set_params(&mut self, params: &Params, origin: Option<Geo>) -> Result<(), ParamError> {
        self.est_mode = params.get("EST_MODE")? as u8;
        let mut p = EstimatorParams::from_params(params)?;
        if let Some(o) = origin {
            p = p.at_origin(&o);
        }
        self.estimator.set_params(p);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn with_mode(est_mode: f64) -> Estimation {
        let mut p = Params::default();
        p.set("EST_MODE", est_mode).expect("in range");
        Estimation::new(&p).expect("defaults")
    }

    #[test]
    fn on_the_truth_it_flies_the_truth_and_is_ready_at_once() {
        let e = with_mode(0.0);
        let truth = VehicleState::still(4000, Vector3::new(1.0, 2.0, -3.0));
        assert!(!e.flying_on());
        assert_eq!(e.flown_state(truth), truth);
        assert!(e.ready(0));
        assert!(e.status().is_none());
    }

    #[test]
    fn on_the_estimator_without_sensors_it_waits_then_takes_the_truth() {
        let e = with_mode(1.0);
        let truth = VehicleState::still(4000, Vector3::zeros());
        assert!(!e.flying_on(), "no HIL_SENSOR yet");
        assert_eq!(e.flown_state(truth), truth);
        assert!(!e.ready(NO_SENSORS_AFTER_US - 1));
        assert!(
            e.ready(NO_SENSORS_AFTER_US),
            "a plant that sends only the state"
        );
    }
}
