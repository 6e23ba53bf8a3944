//! What `sim`'s controller flies on: the true state (the paper's comparisons), or the onboard
//! estimator fed by the plant's sensors through the HIL codec, as `run` feeds it (`sim
//! --estimator`). The flight's figures (excursions, errors, tilt) are always the true state's:
//! what the vehicle physically did.

use mavlink::dialects::common::MavMessage;
use mission::geo::{DEFAULT_HOME, Geo};
use sitl::Vehicle;

use crate::control::VehicleState;
use crate::estimator::{Estimator, EstimatorParams, Feed};
use crate::link::hil_sensor::{decode_gps, decode_sensors};
use crate::plant_link::SensorLink;
use crate::vehicle::params::{ParamError, Params};

/// The controller's view of the plant.
pub(super) enum OnBoard {
    Truth,
    Estimator {
        sensors: Box<SensorLink>,
        est: Box<Estimator>,
        feed: Feed,
    },
}

/// The sim's geodetic origin (it has no home; the sensors need one).
const HOME: Geo = DEFAULT_HOME;

impl OnBoard {
    /// The truth, or an estimator with `params`' EKF2 figures on `vehicle`'s sensors, told
    /// the height the flight starts at.
    pub(super) fn new(
        estimator: bool,
        vehicle: &Vehicle,
        params: &Params,
        rate_hz: u32,
        start_height_m: f64,
    ) -> Result<OnBoard, ParamError> {
        if !estimator {
            return Ok(OnBoard::Truth);
        }
        let mut est = Estimator::new(EstimatorParams::from_params(params)?.at_origin(&HOME));
        est.start_at_height(start_height_m);
        Ok(OnBoard::Estimator {
            sensors: Box::new(SensorLink::new(vehicle, &HOME, rate_hz)),
            est: Box::new(est),
            feed: Feed::default(),
        })
    }

    /// The state to fly on at the plant state `s` (sim time `time_us`): the truth, or the
    /// estimate after the sensors of `s` (the truth until the estimator has aligned).
    pub(super) fn state(&mut self, s: &sitl::State, time_us: u64) -> VehicleState {
        let truth = VehicleState {
            time_us,
            ..crate::plant_link::true_vehicle_state(s)
        };
        let OnBoard::Estimator { sensors, est, feed } = self else {
            return truth;
        };
        for m in sensors.messages(s) {
            match m {
                MavMessage::HIL_SENSOR(m) => {
                    feed.sensors(est, &decode_sensors(&m));
                }
                MavMessage::HIL_GPS(g) => est.gnss(decode_gps(&g, &HOME)),
                _ => {}
            }
        }
        est.estimate().map_or(truth, |e| VehicleState {
            time_us,
            landed: s.on_ground,
            ..e
        })
    }

    /// Whether the estimator flew (aligned at the end).
    pub(super) fn estimated(&self) -> bool {
        matches!(self, OnBoard::Estimator { est, .. } if est.estimate().is_some())
    }
}
