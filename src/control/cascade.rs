//! The production controller, in PX4's shape (mc_pos_control, mc_att_control,
//! mc_rate_control):
//!
//! P on position → velocity setpoint (+ feed-forward, limited) → PID on velocity (D on the
//! measured acceleration, `MPC_*_VEL_D`, 0 by default as PX4 tunes it) →
//! acceleration setpoint (+ feed-forward, limited) → thrust vector `F = m̂ (a − g)` with the
//! tilt limited → attitude setpoint (body z along the thrust, heading from the setpoint) and
//! collective thrust (projected on the current body z) → P on the attitude quaternion error →
//! body-rate setpoint (limited) → PID on body rates → angular acceleration → torque
//! `τ = I_nom α + ω × I_nom ω`.
//!
//! `m̂` is the **hover thrust estimate** (as a mass): the accelerometer reads `T/m` along body
//! −z in flight, so each update measures `m = T_applied / (−f_z)` and `m̂` follows it with time
//! constant `MPC_HTE_TAU`. A release is absorbed in about that time instead of by the velocity
//! integrator. Off (`MPC_USE_HTE = 0`), `m̂` is the nominal mass.

use nalgebra::{UnitQuaternion, Vector3};

pub use super::attitude::attitude_from_body_z;
pub use super::cascade_params::CascadeParams;

use super::attitude::AttitudeControl;
use super::position::PositionControl;
use super::pusher_assist::PusherAssist;
use super::rate::RateControl;
use super::release::{MassBelief, MassModel, cg_torque_frd_nm};
use super::{Demand, NominalVehicle, Setpoint, VehicleState, mixer::MixerSaturation};

/// The PX4-shaped cascade: [`PositionControl`] → [`AttitudeControl`] → [`RateControl`].
#[derive(Clone, Debug)]
pub struct CascadeController {
    position: PositionControl,
    attitude: AttitudeControl,
    rate: RateControl,
    /// The CG offset estimate, FRD, from the reference point ([`super::release`]): its moment
    /// under the thrust is fed forward to the mixer.
    cg_frd_m: Vector3<f64>,
    /// CG-offset estimator time constant, s (0: off).
    cg_tau_s: f64,
    /// Largest horizontal CG offset the estimator may reach, m.
    cg_max_m: f64,
    gravity_mps2: f64,
    /// The pusher takes the pitch-down beyond its limit (`None`: off).
    pusher_assist: Option<PusherAssist>,
}

impl CascadeController {
    #[must_use]
    /// `max_thrust_n` and `max_torque_frd_nm`: the mixer's authority.
    pub fn new(
        params: CascadeParams,
        nominal: NominalVehicle,
        max_thrust_n: f64,
        max_torque_frd_nm: Vector3<f64>,
    ) -> Self {
        CascadeController {
            position: PositionControl::new(&params, nominal, max_thrust_n),
            attitude: AttitudeControl::new(params.att_p, params.rate_max_rps, params.yaw_weight),
            rate: RateControl::new(params.rate, nominal.inertia_kgm2, max_torque_frd_nm),
            cg_frd_m: Vector3::zeros(),
            cg_tau_s: 0.0,
            cg_max_m: 0.0,
            gravity_mps2: nominal.gravity_mps2,
            pusher_assist: None,
        }
    }

    /// Turns the CG-offset estimator on (`tau_s` > 0), bounded to `max_m` horizontally.
    #[must_use]
    pub fn with_cg_estimator(mut self, tau_s: f64, max_m: f64) -> Self {
        self.cg_tau_s = tau_s;
        self.cg_max_m = max_m;
        self
    }

    /// The hover thrust estimate, as a mass.
    #[must_use]
    pub fn mass_estimate_kg(&self) -> f64 {
        self.position.mass_estimate_kg()
    }

    pub fn update(
        &mut self,
        state: &VehicleState,
        sp: &Setpoint,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        // On the ground the horizontal velocity integrals do not integrate, as PX4's position
        // control resets them until taken off (the rate loop's do not either: see
        // `rates_update`): the body cannot follow, so an integral would only wind up on the
        // estimate's wander and tip the vehicle at lift-off. The vertical one does integrate:
        // it is what lifts the vehicle off.
        if state.landed {
            self.position.clear_horizontal_integrals();
        }
        let (attitude_sp, thrust_n) = self.position.update(state, sp, dt_s, sat);
        let (attitude_sp, forward_thrust) = match &self.pusher_assist {
            Some(a) => a.apply(&attitude_sp, state.attitude.euler_angles().2),
            None => (attitude_sp, 0.0),
        };
        let mut d = self.attitude_update(state, &attitude_sp, thrust_n, dt_s, sat);
        d.forward_thrust = forward_thrust;
        d
    }

    /// The pusher assist (`VT_FWD_THRUST_EN`): on with `Some`, for the updates that follow.
    pub fn set_pusher_assist(&mut self, assist: Option<PusherAssist>) {
        self.pusher_assist = assist;
    }
}

impl CascadeController {
    /// The attitude and rate loops alone: hold `attitude_sp` with collective `thrust_n`.
    pub fn attitude_update(
        &mut self,
        state: &VehicleState,
        attitude_sp: &UnitQuaternion<f64>,
        thrust_n: f64,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        let rate_sp = self.attitude.update(&state.attitude, attitude_sp);
        let mut d = self.rates_update(state, &rate_sp, thrust_n, dt_s, sat);
        d.attitude_sp = *attitude_sp;
        d
    }

    /// The rate loop alone: body rates `rate_sp_frd_rps` with collective `thrust_n`.
    pub fn rates_update(
        &mut self,
        state: &VehicleState,
        rate_sp_frd_rps: &Vector3<f64>,
        thrust_n: f64,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        // Landed, the rate integrals do not integrate (PX4's rate control: the body cannot
        // turn, so they would only wind up).
        if state.landed {
            self.rate.clear_integrals();
        }
        let torque = self
            .rate
            .update(&state.rate_frd_rps, rate_sp_frd_rps, dt_s, sat);
        if !state.landed {
            self.learn_cg(thrust_n, dt_s);
        }
        Demand {
            thrust_n,
            torque_frd_nm: torque + cg_torque_frd_nm(&self.cg_frd_m, thrust_n),
            attitude_sp: state.attitude,
            forward_thrust: 0.0,
        }
    }

    /// The CG-offset estimator: a steady roll or pitch torque the rate integrals hold under
    /// thrust is a CG offset; a fraction `dt / PLD_FF_CG_TAU` of it moves from the integrals
    /// into the offset each update (the sum, so the torque now, is unchanged), so the offset
    /// scales with the thrust from then on and a wrong release parameter is corrected.
    fn learn_cg(&mut self, thrust_n: f64, dt_s: f64) {
        let hover_n = self.position.mass_estimate_kg() * self.gravity_mps2;
        if self.cg_tau_s <= 0.0 || thrust_n < 0.3 * hover_n {
            return;
        }
        let k = (dt_s / self.cg_tau_s).min(1.0);
        let moved = self.rate.take_roll_pitch_integral_torque(k);
        let cg = self.cg_frd_m + Vector3::new(moved.y, -moved.x, 0.0) / thrust_n;
        let h = cg.xy().norm();
        let s = if h > self.cg_max_m {
            self.cg_max_m / h
        } else {
            1.0
        };
        self.cg_frd_m = Vector3::new(cg.x * s, cg.y * s, cg.z);
    }
}

impl MassBelief for CascadeController {
    fn mass_model(&self) -> MassModel {
        MassModel {
            mass_kg: self.position.mass_estimate_kg(),
            cg_frd_m: self.cg_frd_m,
            inertia_kgm2: self.rate.inertia_kgm2(),
        }
    }

    fn set_mass_model(&mut self, m: &MassModel) {
        self.position.set_mass_estimate_kg(m.mass_kg);
        self.cg_frd_m = m.cg_frd_m;
        self.rate.set_inertia_kgm2(m.inertia_kgm2);
    }

    fn measures_mass(&self) -> bool {
        self.position.estimates_mass()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::FlightControl;
    use crate::params::Params;

    fn hover_state(pos: Vector3<f64>, f_up: f64) -> VehicleState {
        VehicleState {
            time_us: 0,
            pos_ned_m: pos,
            vel_ned_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_frd_rps: Vector3::zeros(),
            specific_force_frd_mps2: Vector3::new(0.0, 0.0, -f_up),
            landed: false,
            airspeed_mps: None,
        }
    }

    #[test]
    fn holds_the_nominal_weight_on_the_setpoint() {
        let mut c = FlightControl::from_params(&Params::default()).expect("params");
        let pos = Vector3::new(0.0, 0.0, -50.0);
        let out = c.update(&hover_state(pos, 9.81), &Setpoint::hold(pos, 0.0), 0.004);
        assert!((out.demand.thrust_n - 36.47 * 9.81).abs() < 1e-9);
        assert!(out.demand.torque_frd_nm.norm() < 1e-12);
    }

    #[test]
    fn hover_estimator_learns_a_lighter_vehicle() {
        let p = CascadeParams::from_params(&Params::default()).expect("params");
        let nominal = NominalVehicle::from_params(&Params::default()).expect("params");
        let mut c = CascadeController::new(p, nominal, 1e4, Vector3::repeat(1e3));
        let pos = Vector3::new(0.0, 0.0, -50.0);
        // Thrust for 36.47 kg on a 32.47 kg vehicle reads 36.47/32.47 g.
        let mut thrust_n: f64 = 0.0;
        for _ in 0..2000 {
            let f_up = if thrust_n > 0.0 {
                thrust_n / 32.47
            } else {
                9.81
            };
            thrust_n = c
                .update(
                    &hover_state(pos, f_up),
                    &Setpoint::hold(pos, 0.0),
                    0.004,
                    &MixerSaturation::default(),
                )
                .thrust_n;
        }
        assert!(
            (c.mass_estimate_kg() - 32.47).abs() < 0.05,
            "{}",
            c.mass_estimate_kg()
        );
    }

    #[test]
    fn on_the_ground_the_horizontal_and_rate_integrals_do_not_wind_up() {
        let p = CascadeParams::from_params(&Params::default()).expect("params");
        let nominal = NominalVehicle::from_params(&Params::default()).expect("params");
        let run = |landed: bool| {
            let mut c = CascadeController::new(p, nominal, 1e4, Vector3::repeat(1e3));
            let mut s = hover_state(Vector3::zeros(), 9.81);
            s.landed = landed;
            // 0.5 m off the setpoint (a wandering estimate), the body unable to tilt or turn.
            let sp = Setpoint::hold(Vector3::new(0.5, -0.3, 0.0), 0.0);
            let mut d = None;
            for _ in 0..2500 {
                d = Some(c.update(&s, &sp, 0.004, &MixerSaturation::default()));
            }
            d.expect("updated")
        };
        let (ground, air) = (run(true), run(false));
        // Landed: only the proportional terms act, so the demand stays what it was at the
        // first step; in the air the integrals grow it.
        let first = {
            let mut c = CascadeController::new(p, nominal, 1e4, Vector3::repeat(1e3));
            let mut s = hover_state(Vector3::zeros(), 9.81);
            s.landed = true;
            c.update(
                &s,
                &Setpoint::hold(Vector3::new(0.5, -0.3, 0.0), 0.0),
                0.004,
                &MixerSaturation::default(),
            )
        };
        let tilt = |d: &Demand| d.attitude_sp.angle();
        assert!(
            (tilt(&ground) - tilt(&first)).abs() < 0.2 * tilt(&first),
            "landed: {} vs {}",
            tilt(&ground),
            tilt(&first)
        );
        assert!(
            tilt(&air) > 1.5 * tilt(&ground),
            "in the air the integrals act"
        );
        assert!(ground.torque_frd_nm.norm() <= air.torque_frd_nm.norm() + 1e-9);
    }

    #[test]
    fn attitude_from_body_z_keeps_heading() {
        let q = attitude_from_body_z(&Vector3::new(0.1, -0.2, 1.0), 0.8);
        let (_, _, yaw) = q.euler_angles();
        assert!((yaw - 0.8).abs() < 0.05);
        assert!((q * Vector3::z() - Vector3::new(0.1, -0.2, 1.0).normalize()).norm() < 1e-12);
    }
}
