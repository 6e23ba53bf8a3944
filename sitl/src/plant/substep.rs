//! One integration step of each rotational formulation (RK4 over the typed states of
//! [`crate::rigid`]).

use nalgebra::{Vector3, Vector4};

use super::{Fault, Plant, Rot};
use crate::integrator::rk4;
use crate::rigid::{
    EulerState, QuatState, air_wrench_at, euler_derivative, quat_derivative, quat_derivative_in_air,
};

impl Plant {
    pub(super) fn substep_newton_euler(
        &mut self,
        q: Vector4<f64>,
        rate: Vector3<f64>,
        target: &Vector4<f64>,
        wind: &Vector3<f64>,
        h: f64,
    ) {
        self.start_rotors(target);
        let x = QuatState {
            pos_cg_ned_m: self.pos_cg_ned_m,
            vel_cg_ned_mps: self.vel_cg_ned_mps,
            q_wxyz: q,
            rate_frd_rps: rate,
            rotor_speed_radps: self.rotor_speed_radps,
        };
        let p = &self.body;
        let x = if self.air_per_stage {
            rk4(&x, h, |x| quat_derivative(x, p, target, wind))
        } else {
            // The air's wrench once per step, at its start (it was 45 % of a flight evaluated
            // at each RK4 stage); the rotor forces and everything else still at every stage.
            // The difference, bounded by the test
            // `the_air_held_over_a_step_flies_as_the_air_at_every_stage`: 0.07 mm and 1e-4 deg
            // after 5 s of a disturbed cruise (held constant instead: 19 mm).
            let air = air_wrench_at(&x, p, wind);
            // Extrapolated through the step from the last one (second order): the RK4
            // stages are at 0, h/2, h/2 and h.
            let slope = self.air_before.map_or(
                (Vector3::zeros(), Vector3::zeros()),
                |((f, m), h_before)| {
                    let k = h / h_before;
                    ((air.0 - f) * k, (air.1 - m) * k)
                },
            );
            self.air_before = Some((air, h));
            let mut stage = 0;
            rk4(&x, h, |x| {
                let c = [0.0, 0.5, 0.5, 1.0][stage];
                stage += 1;
                let at = (air.0 + slope.0 * c, air.1 + slope.1 * c);
                quat_derivative_in_air(x, p, target, wind, &at)
            })
        };
        self.pos_cg_ned_m = x.pos_cg_ned_m;
        self.vel_cg_ned_mps = x.vel_cg_ned_mps;
        self.rot = Rot::Quat {
            q: x.q_wxyz / x.q_wxyz.norm(),
            rate: x.rate_frd_rps,
        };
        self.rotor_speed_radps = x.rotor_speed_radps;
    }

    pub(super) fn substep_lagrange(
        &mut self,
        eta: Vector3<f64>,
        eta_dot: Vector3<f64>,
        target: &Vector4<f64>,
        wind: &Vector3<f64>,
        h: f64,
    ) {
        self.start_rotors(target);
        let x = EulerState {
            pos_cg_ned_m: self.pos_cg_ned_m,
            vel_cg_ned_mps: self.vel_cg_ned_mps,
            eta_rad: eta,
            eta_dot_radps: eta_dot,
            rotor_speed_radps: self.rotor_speed_radps,
        };
        let p = &self.body;
        let mut singular = false;
        let x = rk4(&x, h, |x| {
            let (d, s) = euler_derivative(x, p, target, wind);
            singular |= s;
            d
        });
        if singular || !x.is_finite() {
            self.fault = Some(Fault::GimbalLock {
                time_us: self.time_us,
            });
            return;
        }
        self.pos_cg_ned_m = x.pos_cg_ned_m;
        self.vel_cg_ned_mps = x.vel_cg_ned_mps;
        self.rot = Rot::Euler {
            eta: x.eta_rad,
            eta_dot: x.eta_dot_radps,
        };
        self.rotor_speed_radps = x.rotor_speed_radps;
    }
}
