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

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::pid::{Pid, PidGains};
use super::{Demand, NominalVehicle, Setpoint, VehicleState, mixer::MixerSaturation};
use super::{limit_horizontal, thrust_axis, translational_saturation};
use crate::vehicle::params::{ParamError, Params};

/// The cascade's parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct CascadeParams {
    pub pos_p: Vector3<f64>,
    pub vel_p: Vector3<f64>,
    pub vel_i: Vector3<f64>,
    pub vel_d: Vector3<f64>,
    pub vel_i_limit_mps2: f64,
    pub vel_max_xy_mps: f64,
    pub vel_max_up_mps: f64,
    pub vel_max_down_mps: f64,
    pub acc_max_xy_mps2: f64,
    pub acc_max_up_mps2: f64,
    pub acc_max_down_mps2: f64,
    pub tilt_max_rad: f64,
    pub use_hover_estimator: bool,
    pub hover_estimator_tau_s: f64,
    pub att_p: Vector3<f64>,
    pub rate: [PidGains; 3],
    pub rate_max_rps: Vector3<f64>,
}

impl CascadeParams {
    pub fn from_params(p: &Params) -> Result<CascadeParams, ParamError> {
        let rate = |axis: &str| -> Result<PidGains, ParamError> {
            Ok(PidGains {
                kp: p.get(&format!("MC_{axis}RATE_P"))?,
                ki: p.get(&format!("MC_{axis}RATE_I"))?,
                kd: p.get(&format!("MC_{axis}RATE_D"))?,
                i_limit: p.get("MC_RATE_I_LIM")?,
                d_filter_radps: p.get("MC_RATE_D_FILT")?,
            })
        };
        let rp_max = p.get("MC_RP_RATE_MAX")?.to_radians();
        Ok(CascadeParams {
            pos_p: Vector3::new(p.get("MPC_XY_P")?, p.get("MPC_XY_P")?, p.get("MPC_Z_P")?),
            vel_p: Vector3::new(
                p.get("MPC_XY_VEL_P")?,
                p.get("MPC_XY_VEL_P")?,
                p.get("MPC_Z_VEL_P")?,
            ),
            vel_i: Vector3::new(
                p.get("MPC_XY_VEL_I")?,
                p.get("MPC_XY_VEL_I")?,
                p.get("MPC_Z_VEL_I")?,
            ),
            vel_d: Vector3::new(
                p.get("MPC_XY_VEL_D")?,
                p.get("MPC_XY_VEL_D")?,
                p.get("MPC_Z_VEL_D")?,
            ),
            vel_i_limit_mps2: p.get("MPC_VEL_I_LIM")?,
            vel_max_xy_mps: p.get("MPC_XY_VEL_MAX")?,
            vel_max_up_mps: p.get("MPC_Z_VEL_MAX_UP")?,
            vel_max_down_mps: p.get("MPC_Z_VEL_MAX_DN")?,
            acc_max_xy_mps2: p.get("MPC_ACC_HOR_MAX")?,
            acc_max_up_mps2: p.get("MPC_ACC_UP_MAX")?,
            acc_max_down_mps2: p.get("MPC_ACC_DOWN_MAX")?,
            tilt_max_rad: p.get("MPC_TILTMAX_AIR")?.to_radians(),
            use_hover_estimator: p.get("MPC_USE_HTE")? == 1.0,
            hover_estimator_tau_s: p.get("MPC_HTE_TAU")?,
            att_p: Vector3::new(
                p.get("MC_ROLL_P")?,
                p.get("MC_PITCH_P")?,
                p.get("MC_YAW_P")?,
            ),
            rate: [rate("ROLL")?, rate("PITCH")?, rate("YAW")?],
            rate_max_rps: Vector3::new(rp_max, rp_max, p.get("MC_Y_RATE_MAX")?.to_radians()),
        })
    }
}

/// The PX4-shaped cascade.
#[derive(Clone, Debug)]
pub struct CascadeController {
    params: CascadeParams,
    nominal: NominalVehicle,
    max_thrust_n: f64,
    vel_pid: [Pid; 3],
    rate_pid: [Pid; 3],
    /// Hover thrust estimate, as a mass.
    mass_estimate_kg: f64,
    last_thrust_n: f64,
    tilt_limited: bool,
}

impl CascadeController {
    #[must_use]
    pub fn new(params: CascadeParams, nominal: NominalVehicle, max_thrust_n: f64) -> Self {
        let vel = |i: usize| {
            Pid::new(PidGains {
                kp: params.vel_p[i],
                ki: params.vel_i[i],
                kd: params.vel_d[i],
                i_limit: params.vel_i_limit_mps2,
                d_filter_radps: 0.0,
            })
        };
        CascadeController {
            params,
            nominal,
            max_thrust_n,
            vel_pid: [vel(0), vel(1), vel(2)],
            rate_pid: params.rate.map(Pid::new),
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

    pub fn update(
        &mut self,
        state: &VehicleState,
        sp: &Setpoint,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        let p = self.params;
        let g = self.nominal.gravity_mps2;
        self.update_hover_estimate(state, dt_s);

        // Position P → velocity setpoint.
        let mut vel_sp = limit_horizontal(
            sp.vel_ned_mps + p.pos_p.component_mul(&(sp.pos_ned_m - state.pos_ned_m)),
            p.vel_max_xy_mps,
        );
        vel_sp.z = vel_sp.z.clamp(-p.vel_max_up_mps, p.vel_max_down_mps);

        // Velocity PID → acceleration setpoint; derivative on the measured acceleration
        // (accelerometer + gravity), so no differencing noise.
        let ve = vel_sp - state.vel_ned_mps;
        let accel_ned = state.attitude * state.specific_force_frd_mps2 + Vector3::new(0.0, 0.0, g);
        let mut acc_sp = sp.acc_ned_mps2;
        for i in 0..3 {
            let s = translational_saturation(i, sat, self.tilt_limited);
            acc_sp[i] += self.vel_pid[i].update(ve[i], Some(-accel_ned[i]), dt_s, s);
        }
        let mut acc_sp = limit_horizontal(acc_sp, p.acc_max_xy_mps2);
        acc_sp.z = acc_sp.z.clamp(-p.acc_max_up_mps2, p.acc_max_down_mps2);

        // Thrust vector and attitude setpoint.
        let force = (acc_sp - Vector3::new(0.0, 0.0, g)) * self.mass_estimate_kg;
        let (body_z, limited) = thrust_axis(&force, p.tilt_max_rad);
        self.tilt_limited = limited;
        let attitude_sp = attitude_from_body_z(&body_z, sp.yaw_rad);
        let r = state.attitude.to_rotation_matrix();
        let current_z = r * Vector3::z();
        let thrust_n = force.dot(&(-current_z)).clamp(0.0, self.max_thrust_n);
        self.last_thrust_n = thrust_n;

        // Attitude P on the quaternion error → rate setpoint.
        let q_err = state.attitude.inverse() * attitude_sp;
        let sign = if q_err.w < 0.0 { -1.0 } else { 1.0 };
        let e = Vector3::new(q_err.i, q_err.j, q_err.k) * (2.0 * sign);
        let rate_sp = p.att_p.component_mul(&e);
        let rate_sp =
            Vector3::from_fn(|i, _| rate_sp[i].clamp(-p.rate_max_rps[i], p.rate_max_rps[i]));

        // Rate PID → angular acceleration → torque.
        let w = state.rate_frd_rps;
        let mut alpha = Vector3::zeros();
        for i in 0..3 {
            alpha[i] = self.rate_pid[i].update(rate_sp[i] - w[i], None, dt_s, sat.torque_axis(i));
        }
        let inertia: Matrix3<f64> = self.nominal.inertia_kgm2;
        let torque_frd_nm = inertia * alpha + w.cross(&(inertia * w));
        Demand {
            thrust_n,
            torque_frd_nm,
            attitude_sp,
        }
    }
}

/// The attitude whose body z is `body_z_ned` and whose heading is `yaw_rad` (PX4's
/// bodyzToAttitude).
#[must_use]
pub fn attitude_from_body_z(body_z_ned: &Vector3<f64>, yaw_rad: f64) -> UnitQuaternion<f64> {
    let z = body_z_ned.normalize();
    let y_c = Vector3::new(-yaw_rad.sin(), yaw_rad.cos(), 0.0);
    let mut x = y_c.cross(&z);
    if x.norm() < 1e-9 {
        x = Vector3::x();
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let m = Matrix3::from_columns(&[x, y, z]);
    // Orthonormal by construction: the closed-form conversion is exact.
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::FlightControl;

    fn hover_state(pos: Vector3<f64>, f_up: f64) -> VehicleState {
        VehicleState {
            time_us: 0,
            pos_ned_m: pos,
            vel_ned_mps: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_frd_rps: Vector3::zeros(),
            specific_force_frd_mps2: Vector3::new(0.0, 0.0, -f_up),
            landed: false,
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
        let mut c = CascadeController::new(p, nominal, 1e4);
        let pos = Vector3::new(0.0, 0.0, -50.0);
        // Thrust for 36.47 kg on a 32.47 kg vehicle reads 36.47/32.47 g.
        for _ in 0..2000 {
            let f_up = if c.last_thrust_n > 0.0 {
                c.last_thrust_n / 32.47
            } else {
                9.81
            };
            c.update(
                &hover_state(pos, f_up),
                &Setpoint::hold(pos, 0.0),
                0.004,
                &MixerSaturation::default(),
            );
        }
        assert!(
            (c.mass_estimate_kg() - 32.47).abs() < 0.05,
            "{}",
            c.mass_estimate_kg()
        );
    }

    #[test]
    fn attitude_from_body_z_keeps_heading() {
        let q = attitude_from_body_z(&Vector3::new(0.1, -0.2, 1.0), 0.8);
        let (_, _, yaw) = q.euler_angles();
        assert!((yaw - 0.8).abs() < 0.05);
        assert!((q * Vector3::z() - Vector3::new(0.1, -0.2, 1.0).normalize()).norm() < 1e-12);
    }
}
