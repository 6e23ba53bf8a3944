//! The cascade's parameters ([`super::cascade`]), read once from the table: the position,
//! velocity, attitude and rate loops' gains and limits. Below the loops that read them.

use nalgebra::Vector3;

use super::pid::PidGains;
use crate::params::{ParamError, Params};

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
    /// MC_YAW_WEIGHT: how much of the heading error the attitude loop takes (the tilt first).
    pub yaw_weight: f64,
    /// The rate loops' gains; each `i_limit` is a fraction of the axis' torque authority.
    pub rate: [PidGains; 3],
    pub rate_max_rps: Vector3<f64>,
}

impl CascadeParams {
    pub fn from_params(p: &Params) -> Result<CascadeParams, ParamError> {
        // The integrators' limits are PX4's: fractions of the axis' torque authority
        // (MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM); `RateControl` turns them into angular
        // accelerations with the mixer's largest torques.
        let rate = |axis: &str, lim: &str| -> Result<PidGains, ParamError> {
            Ok(PidGains {
                kp: p.get(&format!("MC_{axis}RATE_P"))?,
                ki: p.get(&format!("MC_{axis}RATE_I"))?,
                kd: p.get(&format!("MC_{axis}RATE_D"))?,
                i_limit: p.get(lim)?,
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
            yaw_weight: p.get("MC_YAW_WEIGHT")?,
            rate: [
                rate("ROLL", "MC_RR_INT_LIM")?,
                rate("PITCH", "MC_PR_INT_LIM")?,
                rate("YAW", "MC_YR_INT_LIM")?,
            ],
            rate_max_rps: Vector3::new(rp_max, rp_max, p.get("MC_Y_RATE_MAX")?.to_radians()),
        })
    }
}
