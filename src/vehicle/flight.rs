//! The vehicle's multicopter flight control: the controller that flies ([`FlightControl`]:
//! the cascade or the paper's, with the release belief they feed forward), the fresh one each
//! flight starts with, what the mixer made of their demand, and the outputs last sent. Its
//! state is its own: the vehicle asks it to fly a target, to idle, to restart, and tells it of
//! the releases commanded and of new parameters.

use super::Outputs;
use crate::control::FlightControl;
use crate::control::pusher_assist::PusherAssist;
use crate::control::release::ReleaseVerdict;
use crate::params::Params;
use crate::types::{Target, VehicleState};

/// What the mixer made of the controllers' demand at the last step.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Mixed {
    pub thrust_n: f64,
    /// The rotors could not give all of the demand.
    pub saturated: bool,
    /// The pusher's share of its largest thrust the pusher assist asked for.
    pub forward_thrust: f64,
}

/// The flight-control subsystem.
#[derive(Clone, Debug)]
pub struct Flight {
    /// The controller flying.
    flying: FlightControl,
    /// A controller fresh from the parameters, told of the releases so far: what the vehicle
    /// starts each flight with.
    fresh: FlightControl,
    mixed: Mixed,
    /// The outputs last sent (after the injected failures).
    sent: Outputs,
}

impl Flight {
    #[must_use]
    pub fn new(control: FlightControl) -> Flight {
        Flight {
            fresh: control.clone(),
            flying: control,
            mixed: Mixed::default(),
            sent: Outputs {
                rotor_speed_radps: [0.0; 4],
                servo_pwm_us: [None; 16],
            },
        }
    }

    /// The controllers start afresh (armed, or idle on the ground before a lift-off).
    pub fn restart(&mut self) {
        self.flying = self.fresh.clone();
    }

    /// The rotor speeds that fly `target` from `state` over `dt_s`.
    pub fn fly(&mut self, state: &VehicleState, target: &Target, dt_s: f64) -> [f64; 4] {
        let out = self.flying.update_target(state, target, dt_s);
        self.mixed = Mixed {
            thrust_n: out.mixer.thrust_n,
            saturated: out.mixer.saturation.any(),
            forward_thrust: out.demand.forward_thrust,
        };
        out.mixer.rotor_speed_radps
    }

    /// The rotors ask nothing of the mixer (disarmed, or the wing carries the vehicle).
    pub fn unloaded(&mut self) {
        self.mixed = Mixed::default();
    }

    #[must_use]
    pub fn mixed(&self) -> Mixed {
        self.mixed
    }

    /// How much of the attitude torque the rotors give (1 as a multicopter; less in a
    /// transition, where the surfaces take over).
    pub fn set_torque_weight(&mut self, w: f64) {
        self.flying.set_torque_weight(w);
    }

    /// The pusher assist (`VT_FWD_THRUST_EN`) for the steps that follow (`None`: off).
    pub fn set_pusher_assist(&mut self, assist: Option<PusherAssist>) {
        self.flying.set_pusher_assist(assist);
    }

    /// The rotors' largest collective thrust, N.
    #[must_use]
    pub fn max_thrust_n(&self) -> f64 {
        self.flying.max_thrust_n()
    }

    /// A release was commanded on `output` (`check`: weigh it on the mass estimate): whether
    /// the flying controller took it (a station's output, not yet released). The fresh one is
    /// told too, unchecked: the payload stays gone for the next flight.
    pub fn release_commanded(&mut self, output: u8, check: bool) -> bool {
        let taken = self.flying.release_commanded(output, check);
        if taken {
            self.fresh.release_commanded(output, false);
        }
        taken
    }

    /// The release checks made since the last call. One that finds the payload still on makes
    /// the next flight start from what the flying controller now believes (`params`: the
    /// table the fresh controller is built from).
    pub fn release_verdicts(&mut self, params: &Params) -> Vec<ReleaseVerdict> {
        let verdicts = self.flying.take_release_verdicts();
        let refuted = verdicts
            .iter()
            .any(|v| matches!(v, ReleaseVerdict::NotReleased { .. }));
        if refuted && let Ok(fresh) = FlightControl::from_params(params) {
            self.fresh = told_of(fresh, &self.flying.released_outputs());
        }
        verdicts
    }

    /// New parameters (`control`: a controller built from them): the fresh controller keeps
    /// the releases it was told of; the flying one is swapped only if `swap` (on the ground:
    /// in flight it would drop its integrators).
    pub fn params_changed(&mut self, control: FlightControl, swap: bool) {
        self.fresh = told_of(control, &self.fresh.released_outputs());
        if swap {
            self.restart();
        }
    }

    /// The outputs sent at this step.
    pub fn sent(&mut self, out: Outputs) {
        self.sent = out;
    }

    /// The outputs last sent.
    #[must_use]
    pub fn last_sent(&self) -> Outputs {
        self.sent
    }
}

/// What a release check says: information when the mass estimate agrees the payload went, a
/// warning when it finds it still on.
#[must_use]
pub fn verdict_text(v: &ReleaseVerdict) -> (u8, String) {
    match *v {
        ReleaseVerdict::Released {
            output,
            mass_drop_kg,
        } => (
            super::SEVERITY_INFO,
            format!("Release on output {output} confirmed: mass down {mass_drop_kg:.1} kg"),
        ),
        ReleaseVerdict::NotReleased {
            output,
            mass_drop_kg,
            expected_kg,
        } => (
            super::SEVERITY_WARNING,
            format!(
                "Payload on output {output} not released: mass down {mass_drop_kg:.1} of {expected_kg:.1} kg"
            ),
        ),
    }
}

/// `control` told that the payloads on `outputs` went (fed forward, not checked: a controller
/// that only starts the next flight).
fn told_of(mut control: FlightControl, outputs: &[u8]) -> FlightControl {
    for &o in outputs {
        control.release_commanded(o, false);
    }
    control
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::types::Setpoint;

    fn flight() -> Flight {
        Flight::new(FlightControl::from_params(&Params::default()).expect("defaults"))
    }

    #[test]
    fn flying_a_hover_loads_the_mixer_and_unloading_clears_it() {
        let mut f = flight();
        let here = VehicleState::still(0, Vector3::new(0.0, 0.0, -10.0));
        let sp = Target::Trajectory(Setpoint::hold(here.pos_ned_m, 0.0));
        let w = f.fly(&here, &sp, 0.004);
        assert!(w.iter().all(|w| *w > 0.0), "{w:?}");
        assert!(f.mixed().thrust_n > 0.0);
        f.unloaded();
        assert_eq!(f.mixed(), Mixed::default());
    }

    #[test]
    fn a_release_stays_told_across_a_restart_and_a_parameter_change() {
        let mut f = flight();
        let output = crate::control::release::ReleaseModel::from_params(&Params::default())
            .expect("defaults")
            .outputs()[0];
        assert!(f.release_commanded(output, false));
        assert!(!f.release_commanded(output, false), "already told");
        f.restart();
        assert_eq!(f.flying.released_outputs(), vec![output]);
        let fresh = FlightControl::from_params(&Params::default()).expect("defaults");
        f.params_changed(fresh, true);
        assert_eq!(f.flying.released_outputs(), vec![output]);
        assert!(f.release_verdicts(&Params::default()).is_empty());
    }
}
