//! The paper's controller: a translational PID per axis (eq. 21: Kp 25, Ki 8, Kd 110) and an
//! attitude PID per axis (eq. 22: Kp 2, Ki 0.1, Kd 5), the desired roll and pitch coming
//! from the translational loop and the thrust from its vertical channel (section 5, Fig. 4).
//!
//! The paper does not say what the PIDs output. The choices here, each a parameter:
//! - **translational output is a force** (N), added to gravity compensation for the
//!   *nominal* (take-off) mass `VEH_MASS`: `F = u − m_nom g e_z` (NED). The controller is
//!   never told the mass changed, so a release leaves `Δm g` of excess thrust that only the
//!   PID removes: this is what makes the paper's 0.83 m / 0.42 m excursions (a 1-D model of
//!   the vertical loop gives 0.828 m and 0.416 m with these gains). Derivative on the exact
//!   error rate `v_sp − v`. Integral term limited to `PAP_POS_I_LIM`;
//! - **desired attitude** from the force direction at the setpoint heading, the tilt limited
//!   to `PAP_TILT_MAX` (vertical force has priority); **thrust tilt-compensated**:
//!   `T = F_up / cos(tilt)` with the current tilt;
//! - **attitude output is an angular acceleration** of the Z-Y-X Euler angles, turned into a
//!   torque by the nominal inertia, `τ = I_nom u` (`PAP_TAU_SCALE = 1`; 0 uses u as N m,
//!   which on axes of 1.4-11.8 kg m² is a different controller);
//! - **attitude derivative on the error** (`PAP_D_ON_MEAS = 0`), differenced and filtered with
//!   N = `PAP_D_FILT` (100 rad/s, Simulink's default). This matters: on the measurement
//!   alone, the attitude loop lags the translational one and the horizontal loop is unstable
//!   (a slowly growing oscillation, poles at +0.034 ± 1.10j for the take-off vehicle);
//!   on the error it is stable;
//! - anti-windup: integrals stop growing into a saturation the mixer reports (thrust for the
//!   vertical channel, each torque axis for attitude) or into the tilt limit (horizontal).

use nalgebra::{UnitQuaternion, Vector3};

use super::pid::{Pid, PidGains};
use super::release::{MassBelief, MassModel, cg_torque_frd_nm};
use super::{Demand, NominalVehicle, Setpoint, VehicleState, mixer::MixerSaturation};
use super::{roll_pitch_for_axis, thrust_axis, translational_saturation, wrap_pi as wrap};
use crate::params::{ParamError, Params};

/// The paper controller's parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PaperParams {
    pub position: PidGains,
    pub attitude: PidGains,
    pub derivative_on_measurement: bool,
    pub torque_from_inertia: bool,
    pub tilt_max_rad: f64,
}

impl PaperParams {
    pub fn from_params(p: &Params) -> Result<PaperParams, ParamError> {
        Ok(PaperParams {
            position: PidGains {
                kp: p.get("PAP_POS_P")?,
                ki: p.get("PAP_POS_I")?,
                kd: p.get("PAP_POS_D")?,
                i_limit: p.get("PAP_POS_I_LIM")?,
                d_filter_radps: 0.0,
            },
            attitude: PidGains {
                kp: p.get("PAP_ATT_P")?,
                ki: p.get("PAP_ATT_I")?,
                kd: p.get("PAP_ATT_D")?,
                i_limit: p.get("PAP_ATT_I_LIM")?,
                d_filter_radps: p.get("PAP_D_FILT")?,
            },
            derivative_on_measurement: p.get("PAP_D_ON_MEAS")? == 1.0,
            torque_from_inertia: p.get("PAP_TAU_SCALE")? == 1.0,
            tilt_max_rad: p.get("PAP_TILT_MAX")?.to_radians(),
        })
    }
}

/// The paper's cascaded PID.
#[derive(Clone, Debug)]
pub struct PaperController {
    params: PaperParams,
    nominal: NominalVehicle,
    max_thrust_n: f64,
    position: [Pid; 3],
    attitude: [Pid; 3],
    tilt_limited: bool,
    /// The CG offset the feed-forward believes in (`PAP_REL_FF`; else it stays at the
    /// reference point, as the paper's controller knows nothing of a release).
    cg_frd_m: Vector3<f64>,
}

impl PaperController {
    #[must_use]
    pub fn new(params: PaperParams, nominal: NominalVehicle, max_thrust_n: f64) -> Self {
        PaperController {
            params,
            nominal,
            max_thrust_n,
            position: [0, 1, 2].map(|_| Pid::new(params.position)),
            attitude: [0, 1, 2].map(|_| Pid::new(params.attitude)),
            tilt_limited: false,
            cg_frd_m: Vector3::zeros(),
        }
    }

    /// One update on a trajectory setpoint. Axes whose position is NaN are not held (no
    /// position error), those whose velocity is also NaN are not damped either (PX4's
    /// convention for offboard and manual setpoints).
    pub fn update(
        &mut self,
        state: &VehicleState,
        sp: &Setpoint,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        let m = self.nominal.mass_kg;
        let g = self.nominal.gravity_mps2;
        // Translational PID: force correction, NED.
        let mut u = Vector3::zeros();
        for i in 0..3 {
            let (pos_set, vel_set) = (sp.pos_ned_m[i].is_finite(), sp.vel_ned_mps[i].is_finite());
            let e = if pos_set {
                sp.pos_ned_m[i] - state.pos_ned_m[i]
            } else {
                0.0
            };
            let vel_sp = if vel_set { sp.vel_ned_mps[i] } else { 0.0 };
            let e_dot = if pos_set || vel_set {
                vel_sp - state.vel_ned_mps[i]
            } else {
                0.0
            };
            let s = translational_saturation(i, sat, self.tilt_limited);
            u[i] = self.position[i].update(e, Some(e_dot), dt_s, s);
            // The paper's loop has no acceleration feed-forward; an axis given only an
            // acceleration (offboard) flies it open loop.
            if !pos_set && !vel_set && sp.acc_ned_mps2[i].is_finite() {
                u[i] += m * sp.acc_ned_mps2[i];
            }
        }
        let force = u + Vector3::new(0.0, 0.0, -m * g);
        let (axis, limited) = thrust_axis(&force, self.params.tilt_max_rad);
        self.tilt_limited = limited;
        let yaw_sp = if sp.yaw_rad.is_finite() {
            sp.yaw_rad
        } else {
            state.attitude.euler_angles().2
        };
        let (roll_sp, pitch_sp) = roll_pitch_for_axis(&axis, yaw_sp);

        // Thrust: the vertical force, tilt-compensated with the current tilt.
        let r = state.attitude.to_rotation_matrix();
        let cos_tilt = r[(2, 2)].max(0.2);
        let thrust_n = ((-force.z) / cos_tilt).clamp(0.0, self.max_thrust_n);
        self.euler_update(state, [roll_sp, pitch_sp, yaw_sp], thrust_n, dt_s, sat)
    }

    /// The attitude loop alone: hold `attitude_sp` with collective `thrust_n` (offboard
    /// attitude, STABILIZED).
    pub fn attitude_update(
        &mut self,
        state: &VehicleState,
        attitude_sp: &UnitQuaternion<f64>,
        thrust_n: f64,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        let (roll_sp, pitch_sp, yaw_sp) = attitude_sp.euler_angles();
        self.euler_update(state, [roll_sp, pitch_sp, yaw_sp], thrust_n, dt_s, sat)
    }

    /// Attitude PID on the Z-Y-X Euler angles `[roll, pitch, yaw]_sp`.
    fn euler_update(
        &mut self,
        state: &VehicleState,
        [roll_sp, pitch_sp, yaw_sp]: [f64; 3],
        thrust_n: f64,
        dt_s: f64,
        sat: &MixerSaturation,
    ) -> Demand {
        let (roll, pitch, yaw) = state.attitude.euler_angles();
        let eta_err = Vector3::new(roll_sp - roll, pitch_sp - pitch, wrap(yaw_sp - yaw));
        let eta_dot = euler_rates(roll, pitch, &state.rate_frd_rps);
        let mut acc = Vector3::zeros();
        for i in 0..3 {
            let rate = self.params.derivative_on_measurement.then_some(-eta_dot[i]);
            acc[i] = self.attitude[i].update(eta_err[i], rate, dt_s, sat.torque_axis(i));
        }
        let torque_frd_nm = if self.params.torque_from_inertia {
            self.nominal.inertia_kgm2 * acc
        } else {
            acc
        };
        let thrust_n = thrust_n.clamp(0.0, self.max_thrust_n);
        Demand {
            thrust_n,
            torque_frd_nm: torque_frd_nm + cg_torque_frd_nm(&self.cg_frd_m, thrust_n),
            attitude_sp: UnitQuaternion::from_euler_angles(roll_sp, pitch_sp, yaw_sp),
            forward_thrust: 0.0,
        }
    }
}

/// With `PAP_REL_FF` the release feed-forward sets what the paper's controller compensates:
/// the gravity of the post-release mass, the CG-shift moment and the inertia. It measures
/// nothing, so a release is not checked.
impl MassBelief for PaperController {
    fn mass_model(&self) -> MassModel {
        MassModel {
            mass_kg: self.nominal.mass_kg,
            cg_frd_m: self.cg_frd_m,
            inertia_kgm2: self.nominal.inertia_kgm2,
        }
    }

    fn set_mass_model(&mut self, m: &MassModel) {
        self.nominal.mass_kg = m.mass_kg;
        self.nominal.inertia_kgm2 = m.inertia_kgm2;
        self.cg_frd_m = m.cg_frd_m;
    }

    fn measures_mass(&self) -> bool {
        false
    }
}

/// Z-Y-X Euler-angle rates from body rates, `η̇ = W⁻¹ ω` (tests/it/control_vs_plant.rs holds it
/// against the plant's `W`).
#[must_use]
pub fn euler_rates(roll: f64, pitch: f64, rate: &Vector3<f64>) -> Vector3<f64> {
    let (sf, cf) = roll.sin_cos();
    let (st, ct) = pitch.sin_cos();
    let ct = if ct.abs() < 1e-6 { 1e-6 } else { ct };
    Vector3::new(
        rate.x + (sf * rate.y + cf * rate.z) * st / ct,
        cf * rate.y - sf * rate.z,
        (sf * rate.y + cf * rate.z) / ct,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ControllerKind, FlightControl};

    fn state_at(pos: Vector3<f64>) -> VehicleState {
        VehicleState::still(0, pos)
    }

    fn paper_control() -> FlightControl {
        let mut p = Params::default();
        p.set("CTL_TYPE", ControllerKind::Paper.param_value())
            .expect("param");
        FlightControl::from_params(&p).expect("params")
    }

    #[test]
    fn on_the_setpoint_it_holds_the_nominal_weight() {
        let mut c = paper_control();
        let pos = Vector3::new(0.0, 0.0, -50.0);
        let out = c.update(&state_at(pos), &Setpoint::hold(pos, 0.0), 0.004);
        assert!((out.demand.thrust_n - 36.47 * 9.81).abs() < 1e-9);
        assert!(out.demand.torque_frd_nm.norm() < 1e-12);
    }

    #[test]
    fn responds_in_the_right_directions() {
        let mut c = paper_control();
        // Vehicle 1 m below and 1 m south of the setpoint: more thrust, pitch nose down
        // (negative FRD pitch) to go north.
        let sp = Setpoint::hold(Vector3::new(1.0, 0.0, -50.0), 0.0);
        let out = c.update(&state_at(Vector3::new(0.0, 0.0, -49.0)), &sp, 0.004);
        assert!(out.demand.thrust_n > 36.47 * 9.81 + 20.0);
        let (_, pitch_sp, _) = out.demand.attitude_sp.euler_angles();
        assert!(pitch_sp < 0.0, "pitch sp {pitch_sp}");
        // The force is 25 N per metre (Kp,t) plus the integral of one step.
        let extra = out.demand.thrust_n - 36.47 * 9.81;
        assert!(
            (extra - (25.0 + 8.0 * 0.004)).abs() < 0.1,
            "extra thrust {extra}"
        );
    }

    #[test]
    fn wrap_keeps_angles_in_range() {
        assert!((wrap(3.5) - (3.5 - std::f64::consts::TAU)).abs() < 1e-12);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-12);
    }
}
