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

use super::Vehicle;
use crate::control::VehicleState;
use crate::estimator::{EstimatorParams, GnssSample, SensorInput, Status};

/// With EST_MODE 1, how long the vehicle waits for a first HIL_SENSOR before it calls the true
/// state good enough (a plant with sensors sends them with its first state), µs of sim time.
pub const NO_SENSORS_AFTER_US: u64 = 1_000_000;

impl Vehicle {
    /// One `HIL_SENSOR`'s readings. A sample not later than the last is a resend: ignored.
    pub fn on_sensors(&mut self, s: &SensorInput) {
        // On the truth (EST_MODE 0) the estimator does not run (it aligns when switched on).
        if self.est_mode == 1 && self.feed.sensors(&mut self.estimator, s) {
            self.sensors_seen = true;
        }
    }

    /// One `HIL_GPS` solution (not heard while a GPS failure is injected).
    pub fn on_gnss(&mut self, g: GnssSample) {
        if self.est_mode == 1
            && self.failures.gps_ok()
            && self.last_gnss_us.is_none_or(|t| g.time_us > t)
        {
            self.last_gnss_us = Some(g.time_us);
            self.estimator.gnss(g);
        }
    }

    /// Whether the controllers fly on the estimator (EST_MODE 1, and sensors arrive).
    #[must_use]
    pub fn on_estimator(&self) -> bool {
        self.est_mode == 1 && self.sensors_seen
    }

    /// The estimator's health, when the vehicle flies on it.
    #[must_use]
    pub fn estimator_status(&self) -> Option<Status> {
        self.on_estimator().then(|| self.estimator.status())
    }

    /// The state to fly on at the true state `truth`'s time: the estimate, or the truth (not
    /// on the estimator, or before it has aligned; arming waits for it).
    pub(super) fn flown_state(&self, truth: VehicleState) -> VehicleState {
        match self.estimator.estimate() {
            Some(e) if self.on_estimator() => VehicleState {
                time_us: truth.time_us,
                ..e
            },
            _ => truth,
        }
    }

    /// Whether the state is good enough to arm on: a valid estimate; or the truth (EST_MODE
    /// 0, or no HIL_SENSOR within the first [`NO_SENSORS_AFTER_US`] of sim time: a plant that
    /// sends only the state).
    pub(super) fn estimate_ready(&self) -> bool {
        match self.estimator_status() {
            Some(s) => s.ready(),
            None => self.est_mode != 1 || self.now.as_us() >= NO_SENSORS_AFTER_US,
        }
    }

    /// The EKF2_* and EST_MODE parameters changed: the estimator takes the new figures (its
    /// state kept).
    pub(super) fn estimator_params_changed(&mut self) -> Result<(), super::ParamError> {
        self.est_mode = self.params.get("EST_MODE")? as u8;
        let mut p = EstimatorParams::from_params(&self.params)?;
        // EKF2_DECL_TYPE 1: the field at the origin, once the origin is known.
        if let Some(o) = self.origin {
            p = p.at_origin(&o);
        }
        self.estimator.set_params(p);
        Ok(())
    }
}
