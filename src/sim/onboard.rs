//! The autopilot an in-process flight flies: the same [`crate::vehicle::Vehicle`] that `run`
//! and `fly` fly, stepped directly against the plant with no sockets. The scenario's trajectory
//! reaches it as offboard setpoints, its releases as the DO_SET_SERVO commands a ground station
//! sends, so the release's feed-forward, its servo lead and its check are the vehicle's own.
//! It flies on the true state (the paper's comparisons), or on its onboard estimator fed by the
//! plant's sensors through the HIL codec, as `run` feeds it (`sim --estimator`; the truth until
//! the estimator has aligned, as the vehicle does). The flight's figures (excursions, errors,
//! tilt) are always the true state's: what the vehicle physically did.

use mission::TrajectoryPoint;
use mission::geo::{DEFAULT_HOME, Geo};
use mission::items::DoCommand;
use sitl::ActuatorCommand;

use crate::control::Setpoint;
use crate::control::release::ReleaseVerdict;
use crate::params::{ParamError, Params};
use crate::plant_link::{SensorLink, true_vehicle_state};
use crate::time::SimTime;
use crate::vehicle::{Event, Mode, Vehicle, VehicleCommand};

/// The sim's geodetic origin (it has no home; the sensors need one).
const HOME: Geo = DEFAULT_HOME;

/// The vehicle core, and the plant's sensors when it flies on its estimator.
pub(super) struct Core {
    v: Vehicle,
    sensors: Option<Box<SensorLink>>,
    /// Armed and in OFFBOARD (done at the first step: arming needs a state).
    flying: bool,
}

impl Core {
    /// The vehicle with `params`, on `vehicle`'s sensors when `EST_MODE` is 1, for a control
    /// rate of `rate_hz`.
    pub(super) fn new(
        params: Params,
        vehicle: &sitl::Vehicle,
        rate_hz: u32,
    ) -> Result<Core, ParamError> {
        let on_estimator = params.get("EST_MODE")? == 1.0;
        let mut v = Vehicle::new(params)?;
        v.set_origin(HOME);
        Ok(Core {
            v,
            sensors: on_estimator.then(|| Box::new(SensorLink::new(vehicle, &HOME, rate_hz))),
            flying: false,
        })
    }

    /// The trajectory's point now, as an offboard setpoint.
    pub(super) fn setpoint(&mut self, sp: &TrajectoryPoint) {
        let sp = Setpoint {
            pos_ned_m: sp.pos_ned_m,
            vel_ned_mps: sp.vel_ned_mps,
            acc_ned_mps2: sp.acc_ned_mps2,
            yaw_rad: sp.yaw_rad,
        };
        let _ = self.v.apply(VehicleCommand::OffboardSetpoint(sp.into()));
    }

    /// DO_SET_SERVO: `pwm_us` on servo output `output`.
    pub(super) fn servo(&mut self, output: u8, pwm_us: u16) {
        let d = DoCommand::SetServo { output, pwm_us };
        if let Err(e) = self.v.apply(VehicleCommand::Do(d)) {
            tracing::warn!("DO_SET_SERVO {output} {pwm_us}: {e}");
        }
    }

    /// One step on the plant state `s`: the actuator command for the plant, and the release
    /// checks the vehicle made.
    pub(super) fn step(&mut self, s: &sitl::State) -> (ActuatorCommand, Vec<ReleaseVerdict>) {
        if let Some(sensors) = &mut self.sensors {
            for m in sensors.messages(s) {
                crate::link::hil_sensor::feed(&mut self.v, &m);
            }
        }
        let now = SimTime::from_us(s.time_us);
        if !self.flying {
            // A first look at the state (disarmed, nothing flies), then armed (forced: the
            // estimator may not have aligned; it flies on the truth until then, as the
            // trajectory starts at once) and in OFFBOARD; the step is flown again.
            self.v.step(true_vehicle_state(s), now);
            let _ = self.v.apply(VehicleCommand::Arm { force: true });
            if let Err(e) = self.v.apply(VehicleCommand::SetMode(Mode::Offboard)) {
                tracing::warn!("OFFBOARD: {e}");
            }
            self.flying = true;
        }
        let out = self.v.step(true_vehicle_state(s), now);
        let mut cmd = ActuatorCommand::rotors(out.rotor_speed_radps);
        cmd.servo_pwm_us = out.servo_pwm_us;
        let verdicts = self
            .v
            .take_events()
            .into_iter()
            .filter_map(|e| match e {
                Event::ReleaseChecked(v) => Some(v),
                _ => None,
            })
            .collect();
        (cmd, verdicts)
    }

    /// What the plant says happened over the step from `before` to `after`.
    pub(super) fn notices(&mut self, before: &sitl::State, after: &sitl::State, v: &sitl::Vehicle) {
        for n in crate::plant_link::notices(before, after, v) {
            self.v.on_notice(n);
        }
    }

    /// The mixer could not give all of the demand at the last step.
    pub(super) fn saturated(&self) -> bool {
        self.v.mixer_saturated()
    }

    /// Whether the estimator flew (aligned at the end).
    pub(super) fn estimated(&self) -> bool {
        self.v.estimator_status().is_some_and(|s| s.ready())
    }
}
