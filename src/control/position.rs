//! Position control (PX4's PositionControl): P on position → velocity setpoint (+ feed-forward,
//! limited) → PID on velocity (D on the measured acceleration) → acceleration setpoint
//! (+ feed-forward, limited) → thrust vector `F = m̂ (a − g)` with the tilt limited → attitude
//! setpoint and collective thrust (projected on the current body z). `m̂` is the hover thrust
//! estimate (see [`super::cascade`]). Pure: `update(state, setpoint, dt)`.

use nalgebra::{UnitQuaternion, Vector3};

use super::attitude::attitude_from_body_z;
use super::cascade_params::CascadeParams;
use super::pid::{Pid, PidGains};
use super::{NominalVehicle, Setpoint, VehicleState, mixer::MixerSaturation};
use super::{limit_horizontal, thrust_axis, translational_saturation};

/// The position and velocity loops with the hover thrust estimator.
#[derive(Clone, Debug)]
pub struct PositionControl {
    params: CascadeParams,
    nominal: NominalVehicle,
    max_thrust_n: f64,
    vel_pid: [Pid; 3],
    /// Hover thrust estimate, as a mass.
    mass_estimate_kg: f64,
    last_thrust_n: f64,
    tilt_limited: bool,
}

impl PositionControl {
    #[must_use]
    pub fn new(params: &CascadeParams, nominal: NominalVehicle, max_thrust_n: f64) -> Self {
        let vel = |i: usize| {
            Pid::new(PidGains {
                kp: params.vel_p[i],
                ki: params.vel_i[i],
                kd: params.vel_d[i],
                i_limit: params.vel_i_limit_mps2,
                d_filter_radps: 0.0,
            })
        };
        PositionControl {
            params: *params,
            nominal,
            max_thrust_n,
            vel_pid: [vel(0), vel(1), vel(2)],
            mass_estimate_kg: nominal.mass_kg,
            last_thrust_n: 0.0,
            tilt_limited: false,
        }
    }

    /// The hover thrust estimate, as a mass.
    #[must_use]
    pub fn mass_estimate_kg(&self) -> f64 {
        self.mass_estimate_kg
    }

    /// Sets the hover thrust estimate (a known release), within the estimator's range.
    pub fn set_mass_estimate_kg(&mut self, mass_kg: f64) {
        let m_nom = self.nominal.mass_kg;
        self.mass_estimate_kg = mass_kg.clamp(0.5 * m_nom, 2.0 * m_nom);
    }

    /// Whether the hover thrust estimator measures the mass (`MPC_USE_HTE`).
    #[must_use]
    pub fn estimates_mass(&self) -> bool {
        self.params.use_hover_estimator
    }

    fn update_hover_estimate(&mut self, state: &VehicleState, dt_s: f64) {
        let g = self.nominal.gravity_mps2;
        let f_up = -state.specific_force_frd_mps2.z;
        if !self.params.use_hover_estimator
            || state.landed
            || f_up < 0.3 * g
            || self.last_thrust_n < 0.3 * self.mass_estimate_kg * g
        {
            return;
        }
        let measured = self.last_thrust_n / f_up;
        let k = (dt_s / self.params.hover_estimator_tau_s).min(1.0);
        let m_nom = self.nominal.mass_kg;
        self.mass_estimate_kg = (self.mass_estimate_kg + k * (measured - self.mass_estimate_kg))
            .clamp(0.5 * m_nom, 2.0 * m_nom);
    }

    /// Clears the horizontal velocity integrals (on the ground, where the vehicle cannot move
    /// sideways: a wandering estimate would wind them up and tip it at lift-off).
    pub fn clear_horizontal_integrals(&mut self) {
        self.vel_pid[..2].iter_mut().for_each(Pid::clear_integral);
    }

    /// One update: the attitude setpoint and the collective thrust, N.
    pub fn update(
        &mut self,
        state: &VehicleState,
        sp: &Setpoint,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> (UnitQuaternion<f64>, f64) {
        let p = self.params;
        let g = self.nominal.gravity_mps2;
        self.update_hover_estimate(state, dt_s);

        // Position P → velocity setpoint. An axis whose position is NaN is not held, one
        // whose velocity is NaN too is not velocity-controlled (PX4's convention: offboard
        // and manual setpoints leave axes unset).
        let mut vel_sp = Vector3::zeros();
        let mut controlled = [false; 3];
        for i in 0..3 {
            let (pos_set, vel_set) = (sp.pos_ned_m[i].is_finite(), sp.vel_ned_mps[i].is_finite());
            if vel_set {
                vel_sp[i] = sp.vel_ned_mps[i];
            }
            if pos_set {
                vel_sp[i] += p.pos_p[i] * (sp.pos_ned_m[i] - state.pos_ned_m[i]);
            }
            controlled[i] = pos_set || vel_set;
        }
        let mut vel_sp = limit_horizontal(vel_sp, p.vel_max_xy_mps);
        vel_sp.z = vel_sp.z.clamp(-p.vel_max_up_mps, p.vel_max_down_mps);

        // Velocity PID → acceleration setpoint; derivative on the measured acceleration
        // (accelerometer + gravity), so no differencing noise.
        let accel_ned = state.attitude * state.specific_force_frd_mps2 + Vector3::new(0.0, 0.0, g);
        let mut acc_sp = sp.acc_ned_mps2.map(|a| if a.is_finite() { a } else { 0.0 });
        for i in 0..3 {
            let ve = if controlled[i] {
                vel_sp[i] - state.vel_ned_mps[i]
            } else {
                0.0
            };
            let s = translational_saturation(i, sat, self.tilt_limited);
            acc_sp[i] += self.vel_pid[i].update(ve, Some(-accel_ned[i]), dt_s, s);
        }
        let mut acc_sp = limit_horizontal(acc_sp, p.acc_max_xy_mps2);
        acc_sp.z = acc_sp.z.clamp(-p.acc_max_up_mps2, p.acc_max_down_mps2);

        // Thrust vector and attitude setpoint.
        let force = (acc_sp - Vector3::new(0.0, 0.0, g)) * self.mass_estimate_kg;
        let (body_z, limited) = thrust_axis(&force, p.tilt_max_rad);
        self.tilt_limited = limited;
        let yaw_sp = if sp.yaw_rad.is_finite() {
            sp.yaw_rad
        } else {
            state.attitude.euler_angles().2
        };
        let attitude_sp = attitude_from_body_z(&body_z, yaw_sp);
        let r = state.attitude.to_rotation_matrix();
        let current_z = r * Vector3::z();
        let thrust_n = force.dot(&(-current_z)).clamp(0.0, self.max_thrust_n);
        self.last_thrust_n = thrust_n;
        (attitude_sp, thrust_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn control() -> PositionControl {
        let p = Params::default();
        let cp = CascadeParams::from_params(&p).expect("params");
        PositionControl::new(&cp, NominalVehicle::from_params(&p).expect("params"), 1e4)
    }

    fn at(pos: Vector3<f64>) -> VehicleState {
        VehicleState::still(0, pos)
    }

    #[test]
    fn on_the_setpoint_it_asks_for_the_weight_level() {
        let mut c = control();
        let pos = Vector3::new(0.0, 0.0, -50.0);
        let (q, t) = c.update(
            &at(pos),
            &Setpoint::hold(pos, 0.0),
            0.004,
            &MixerSaturation::default(),
        );
        assert!((t - 36.47 * 9.81).abs() < 1e-9);
        assert!(q.angle() < 1e-12);
    }

    #[test]
    fn north_of_the_vehicle_it_tilts_north_within_the_tilt_limit() {
        let mut c = control();
        let here = Vector3::new(0.0, 0.0, -50.0);
        let far = Vector3::new(100.0, 0.0, -50.0);
        let (q, _) = c.update(
            &at(here),
            &Setpoint::hold(far, 0.0),
            0.004,
            &MixerSaturation::default(),
        );
        // Nose down (negative pitch, FRD) to accelerate north, no more than MPC_TILTMAX_AIR.
        let (roll, pitch, _) = q.euler_angles();
        assert!(
            pitch < -1e-3 && roll.abs() < 1e-9,
            "roll {roll} pitch {pitch}"
        );
        assert!(q.angle() <= 35f64.to_radians() + 1e-9);
    }

    #[test]
    fn unset_axes_are_not_held() {
        let here = Vector3::new(0.0, 0.0, -50.0);
        // Velocity only, 2 m/s east, far from the (NaN) position: it tilts east and nowhere
        // else, however far "here" is from anything.
        let mut sp = Setpoint::hold(Vector3::repeat(f64::NAN), 0.0);
        sp.vel_ned_mps = Vector3::new(0.0, 2.0, 0.0);
        let (q, t) = control().update(&at(here), &sp, 0.004, &MixerSaturation::default());
        let (roll, pitch, _) = q.euler_angles();
        assert!(
            roll > 1e-3 && pitch.abs() < 1e-9,
            "roll {roll} pitch {pitch}"
        );
        assert!((t - 36.47 * 9.81).abs() / t < 0.05);
        // Nothing set but a 1 m/s^2 north acceleration: the thrust vector for it, no more.
        let mut sp = Setpoint::hold(Vector3::repeat(f64::NAN), f64::NAN);
        sp.vel_ned_mps = Vector3::repeat(f64::NAN);
        sp.acc_ned_mps2 = Vector3::new(1.0, 0.0, 0.0);
        let moving = VehicleState {
            vel_ned_mps: Vector3::new(3.0, -1.0, 0.5),
            ..at(here)
        };
        let (q, _) = control().update(&moving, &sp, 0.004, &MixerSaturation::default());
        let axis = q * Vector3::z();
        assert!((axis.x / axis.z + 1.0 / 9.81).abs() < 1e-9, "{axis}");
        assert!(axis.y.abs() < 1e-12);
    }
}
