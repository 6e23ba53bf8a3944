//! The integration states of the two rotational formulations, as small `Copy` structs with
//! component-wise arithmetic (all RK4 needs: `x + k·h`), and their derivatives as pure
//! functions. No 17-element vectors with hand-written offsets.

use std::ops::{Add, Mul};

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use crate::aero::{AeroBody, wrench as aero_wrench};
use crate::dynamics::{
    angular_accel_newton_euler, euler_accel_lagrange, euler_matrix, quaternion_matrix,
    quaternion_rate, translational_accel,
};

/// What the derivatives need to know of the body in its configuration.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BodyParams {
    /// Rotor speeds squared → (thrust, torque about the moment centre).
    pub effectiveness: Matrix4<f64>,
    pub inertia_kgm2: Matrix3<f64>,
    pub inertia_inv: Matrix3<f64>,
    pub mass_kg: f64,
    pub gravity_mps2: f64,
    pub drag_kgpm: f64,
    /// Rotor time constant; 0 = ideal rotors (their speed is not integrated).
    pub rotor_tau_s: f64,
    /// Forward flight's aerodynamics (`None`: a multicopter only).
    pub aero: Option<AeroBody>,
}

/// Newton-Euler: CG position and velocity (NED), attitude quaternion (w, x, y, z) and body
/// rates (FRD), rotor speeds.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct QuatState {
    pub pos_cg_ned_m: Vector3<f64>,
    pub vel_cg_ned_mps: Vector3<f64>,
    pub q_wxyz: Vector4<f64>,
    pub rate_frd_rps: Vector3<f64>,
    pub rotor_speed_radps: Vector4<f64>,
}

/// Euler-Lagrange: CG position and velocity (NED), Z-Y-X Euler angles and their rates, rotor
/// speeds.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct EulerState {
    pub pos_cg_ned_m: Vector3<f64>,
    pub vel_cg_ned_mps: Vector3<f64>,
    pub eta_rad: Vector3<f64>,
    pub eta_dot_radps: Vector3<f64>,
    pub rotor_speed_radps: Vector4<f64>,
}

macro_rules! linear {
    ($t:ident { $($f:ident),* }) => {
        impl Add for $t {
            type Output = $t;
            fn add(self, o: $t) -> $t {
                $t { $($f: self.$f + o.$f),* }
            }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            fn mul(self, k: f64) -> $t {
                $t { $($f: self.$f * k),* }
            }
        }
        impl $t {
            /// Every component is finite.
            #[must_use]
            pub fn is_finite(&self) -> bool {
                true $(&& self.$f.iter().all(|v| v.is_finite()))*
            }
        }
    };
}

linear!(QuatState {
    pos_cg_ned_m,
    vel_cg_ned_mps,
    q_wxyz,
    rate_frd_rps,
    rotor_speed_radps
});
linear!(EulerState {
    pos_cg_ned_m,
    vel_cg_ned_mps,
    eta_rad,
    eta_dot_radps,
    rotor_speed_radps
});

/// First-order rotor lag towards `target` (zero for ideal rotors).
#[must_use]
pub fn rotor_rate(speed: &Vector4<f64>, target: &Vector4<f64>, tau_s: f64) -> Vector4<f64> {
    if tau_s > 0.0 {
        (target - speed) / tau_s
    } else {
        Vector4::zeros()
    }
}

/// (thrust, torque) the rotors make at `speed`.
fn wrench(p: &BodyParams, speed: &Vector4<f64>) -> (f64, Vector3<f64>) {
    let w = p.effectiveness * speed.component_mul(speed);
    (w[0], Vector3::new(w[1], w[2], w[3]))
}

/// The air's force and moment (FRD) on a body whose CG moves at `vel_cg_ned_mps`; zero without
/// aerodynamics.
#[must_use]
pub fn aero_force_moment(
    p: &BodyParams,
    body_to_ned: &Matrix3<f64>,
    vel_cg_ned_mps: &Vector3<f64>,
    rate_frd_rps: &Vector3<f64>,
    rotor_speed_radps: &Vector4<f64>,
    wind_ned_mps: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let Some(a) = &p.aero else {
        return (Vector3::zeros(), Vector3::zeros());
    };
    // The reference point's air velocity: v_ref = v_cg + ω × (0 − c).
    let v_cg_air = body_to_ned.transpose() * (vel_cg_ned_mps - wind_ned_mps);
    let v_ref = v_cg_air - rate_frd_rps.cross(&a.centre_m);
    let w = [
        rotor_speed_radps[0],
        rotor_speed_radps[1],
        rotor_speed_radps[2],
        rotor_speed_radps[3],
    ];
    aero_wrench(a, &v_ref, rate_frd_rps, &w)
}

/// The air's force and moment on the body, FRD.
pub type AirWrench = (Vector3<f64>, Vector3<f64>);

/// The air's wrench (FRD force, moment) at the state `x`: [`aero_force_moment`] there.
#[must_use]
pub fn air_wrench_at(x: &QuatState, p: &BodyParams, wind_ned_mps: &Vector3<f64>) -> AirWrench {
    if p.aero.is_none() {
        return (Vector3::zeros(), Vector3::zeros());
    }
    aero_force_moment(
        p,
        &quaternion_matrix(&x.q_wxyz),
        &x.vel_cg_ned_mps,
        &x.rate_frd_rps,
        &x.rotor_speed_radps,
        wind_ned_mps,
    )
}

/// ẋ for Newton-Euler.
#[must_use]
pub fn quat_derivative(
    x: &QuatState,
    p: &BodyParams,
    target: &Vector4<f64>,
    wind_ned_mps: &Vector3<f64>,
) -> QuatState {
    let air = air_wrench_at(x, p, wind_ned_mps);
    quat_derivative_in_air(x, p, target, wind_ned_mps, &air)
}

/// ẋ for Newton-Euler with the air's wrench `air` (FRD force, moment) given: the plant holds
/// it over an integration step (see [`crate::plant`]).
#[must_use]
pub fn quat_derivative_in_air(
    x: &QuatState,
    p: &BodyParams,
    target: &Vector4<f64>,
    wind_ned_mps: &Vector3<f64>,
    air: &AirWrench,
) -> QuatState {
    let (thrust, torque) = wrench(p, &x.rotor_speed_radps);
    let r = quaternion_matrix(&x.q_wxyz);
    let v = x.vel_cg_ned_mps;
    let (f_air, m_air) = *air;
    QuatState {
        pos_cg_ned_m: v,
        vel_cg_ned_mps: translational_accel(
            &r,
            thrust,
            &v,
            wind_ned_mps,
            p.drag_kgpm,
            p.mass_kg,
            p.gravity_mps2,
        ) + r * f_air / p.mass_kg,
        q_wxyz: quaternion_rate(&x.q_wxyz, &x.rate_frd_rps),
        rate_frd_rps: angular_accel_newton_euler(
            &p.inertia_kgm2,
            &p.inertia_inv,
            &x.rate_frd_rps,
            &(torque + m_air),
        ),
        rotor_speed_radps: rotor_rate(&x.rotor_speed_radps, target, p.rotor_tau_s),
    }
}

/// ẋ for Euler-Lagrange, and whether the formulation was singular (pitch ±90°: then the
/// angular acceleration is left at zero and the caller must stop).
#[must_use]
pub fn euler_derivative(
    x: &EulerState,
    p: &BodyParams,
    target: &Vector4<f64>,
    wind_ned_mps: &Vector3<f64>,
) -> (EulerState, bool) {
    let (thrust, torque) = wrench(p, &x.rotor_speed_radps);
    let v = x.vel_cg_ned_mps;
    let r = euler_matrix(&x.eta_rad);
    let rate = crate::dynamics::euler_rate_matrix(&x.eta_rad).0 * x.eta_dot_radps;
    let (f_air, m_air) = aero_force_moment(p, &r, &v, &rate, &x.rotor_speed_radps, wind_ned_mps);
    let accel = euler_accel_lagrange(
        &x.eta_rad,
        &x.eta_dot_radps,
        &p.inertia_kgm2,
        &(torque + m_air),
    );
    let d = EulerState {
        pos_cg_ned_m: v,
        vel_cg_ned_mps: translational_accel(
            &r,
            thrust,
            &v,
            wind_ned_mps,
            p.drag_kgpm,
            p.mass_kg,
            p.gravity_mps2,
        ) + r * f_air / p.mass_kg,
        eta_rad: x.eta_dot_radps,
        eta_dot_radps: accel.unwrap_or_else(Vector3::zeros),
        rotor_speed_radps: rotor_rate(&x.rotor_speed_radps, target, p.rotor_tau_s),
    };
    (d, accel.is_none())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_is_component_wise() {
        let a = QuatState {
            pos_cg_ned_m: Vector3::new(1.0, 2.0, 3.0),
            vel_cg_ned_mps: Vector3::new(4.0, 5.0, 6.0),
            q_wxyz: Vector4::new(1.0, 0.0, 0.0, 0.0),
            rate_frd_rps: Vector3::new(0.1, 0.2, 0.3),
            rotor_speed_radps: Vector4::new(7.0, 8.0, 9.0, 10.0),
        };
        let b = a + a * 2.0;
        assert_eq!(b.pos_cg_ned_m, Vector3::new(3.0, 6.0, 9.0));
        assert_eq!(b.rotor_speed_radps, Vector4::new(21.0, 24.0, 27.0, 30.0));
        assert!(b.is_finite());
        let mut c = b;
        c.q_wxyz.x = f64::NAN;
        assert!(!c.is_finite());
    }
}
