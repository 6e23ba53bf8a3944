//! Fixed-wing control (PX4's shape): TECS for height and airspeed with pusher and pitch,
//! L1 lateral guidance, attitude and rate loops with airspeed scaling and turn coordination.
//! Pure: state and `dt` in, pusher throttle and surface commands out.
//!
//! The outputs go to servo outputs 5-8 (pusher, aileron, elevator, rudder), as the default
//! vehicle file wires them: PWM 1000..2000 is throttle 0..1, 1500 ± 500 a surface's −1..1.

pub mod attitude;
pub mod guidance;
pub mod tecs;

use nalgebra::{Vector2, Vector3};

use crate::control::VehicleState;
use crate::params::{ParamError, Params};
use attitude::{AttitudeParams, FwAttitude};
use guidance::{L1Params, Path};
use tecs::{Tecs, TecsInput, TecsParams};

/// Servo outputs of the pusher and the surfaces (1-based).
pub const PUSHER_OUTPUT: u8 = 5;
pub const SURFACE_OUTPUTS: [u8; 3] = [6, 7, 8];

/// Every fixed-wing parameter, read once.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FwParams {
    pub tecs: TecsParams,
    pub l1: L1Params,
    pub att: AttitudeParams,
    pub airspeed_trim_mps: f64,
    pub airspeed_min_mps: f64,
    pub airspeed_max_mps: f64,
    pub roll_limit_rad: f64,
    /// Roll and pitch moment of a full aileron and elevator at the trim airspeed, N m
    /// (`FW_AIL_EFF`, `FW_ELEV_EFF`: what the release feed-forward turns a moment into).
    pub surface_moment_nm: [f64; 2],
}

impl FwParams {
    pub fn from_params(p: &Params) -> Result<FwParams, ParamError> {
        let g = p.get("VEH_GRAVITY")?;
        let trim = p.get("FW_AIRSPD_TRIM")?;
        Ok(FwParams {
            tecs: TecsParams {
                climb_max_mps: p.get("FW_T_CLMB_MAX")?,
                sink_max_mps: p.get("FW_T_SINK_MAX")?,
                sink_min_mps: p.get("FW_T_SINK_MIN")?,
                alt_tc_s: p.get("FW_T_ALT_TC")?,
                tas_tc_s: p.get("FW_T_TAS_TC")?,
                thr_damp: p.get("FW_T_THR_DAMP")?,
                thr_integ: p.get("FW_T_I_GAIN_THR")?,
                pitch_damp: p.get("FW_T_PTCH_DAMP")?,
                pitch_integ: p.get("FW_T_I_GAIN_PIT")?,
                spd_weight: p.get("FW_T_SPDWEIGHT")?,
                thr_trim: p.get("FW_THR_TRIM")?,
                thr_min: p.get("FW_THR_MIN")?,
                thr_max: p.get("FW_THR_MAX")?,
                pitch_min_rad: p.get("FW_P_LIM_MIN")?.to_radians(),
                pitch_max_rad: p.get("FW_P_LIM_MAX")?.to_radians(),
                pitch_offset_rad: p.get("FW_PSP_OFF")?.to_radians(),
                gravity_mps2: g,
            },
            l1: L1Params {
                period_s: p.get("FW_L1_PERIOD")?,
                damping: p.get("FW_L1_DAMPING")?,
            },
            att: AttitudeParams {
                roll_tc_s: p.get("FW_R_TC")?,
                pitch_tc_s: p.get("FW_P_TC")?,
                roll_rate_p: p.get("FW_RR_P")?,
                roll_rate_i: p.get("FW_RR_I")?,
                roll_rate_ff: p.get("FW_RR_FF")?,
                pitch_rate_p: p.get("FW_PR_P")?,
                pitch_rate_i: p.get("FW_PR_I")?,
                pitch_rate_ff: p.get("FW_PR_FF")?,
                yaw_rate_p: p.get("FW_YR_P")?,
                yaw_rate_ff: p.get("FW_YR_FF")?,
                rate_i_max: p.get("FW_RATE_IMAX")?,
                rate_max_rps: p.get("FW_RATE_MAX")?.to_radians(),
                airspeed_trim_mps: trim,
                airspeed_scale_min_mps: p.get("FW_AIRSPD_STALL")?,
                gravity_mps2: g,
            },
            airspeed_trim_mps: trim,
            airspeed_min_mps: p.get("FW_AIRSPD_MIN")?,
            airspeed_max_mps: p.get("FW_AIRSPD_MAX")?,
            roll_limit_rad: p.get("FW_R_LIM")?.to_radians(),
            surface_moment_nm: [p.get("FW_AIL_EFF")?, p.get("FW_ELEV_EFF")?],
        })
    }
}

/// Where the fixed-wing controller flies: a path at a height and an airspeed.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FwGoal {
    pub path: Path,
    /// Height above home (up), m.
    pub alt_sp_m: f64,
    pub airspeed_sp_mps: f64,
}

/// What the fixed-wing controller asks of the pusher and the surfaces.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FwOutput {
    /// Pusher throttle 0..1.
    pub throttle: f64,
    /// Aileron, elevator, rudder, −1..1.
    pub surfaces: Vector3<f64>,
    pub roll_sp_rad: f64,
    pub pitch_sp_rad: f64,
}

impl FwOutput {
    /// The servo PWMs of these outputs (pusher, then aileron, elevator, rudder).
    #[must_use]
    pub fn pwm_us(&self) -> [(u8, u16); 4] {
        let surface = |u: f64| (1500.0 + 500.0 * u.clamp(-1.0, 1.0)).round() as u16;
        [
            (
                PUSHER_OUTPUT,
                (1000.0 + 1000.0 * self.throttle.clamp(0.0, 1.0)).round() as u16,
            ),
            (SURFACE_OUTPUTS[0], surface(self.surfaces.x)),
            (SURFACE_OUTPUTS[1], surface(self.surfaces.y)),
            (SURFACE_OUTPUTS[2], surface(self.surfaces.z)),
        ]
    }
}

/// The airspeed and its rate from a state sample (the ground speed without a pitot).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
struct SpeedFilter {
    rate_mps2: f64,
}

/// The fixed-wing control chain.
#[derive(Clone, Debug)]
pub struct FixedWingControl {
    p: FwParams,
    tecs: Tecs,
    att: FwAttitude,
    speed: SpeedFilter,
}

/// Time constant of the along-path acceleration's low-pass, s.
const ACCEL_TAU_S: f64 = 0.3;

impl FixedWingControl {
    #[must_use]
    pub fn new(p: FwParams) -> FixedWingControl {
        FixedWingControl {
            p,
            tecs: Tecs::default(),
            att: FwAttitude::default(),
            speed: SpeedFilter::default(),
        }
    }

    #[must_use]
    pub fn params(&self) -> &FwParams {
        &self.p
    }

    /// Starts afresh (a new fixed-wing phase).
    pub fn reset(&mut self) {
        self.tecs.reset();
        self.att.reset();
        self.speed = SpeedFilter::default();
    }

    /// The airspeed the controller flies on.
    #[must_use]
    pub fn airspeed_of(state: &VehicleState) -> f64 {
        state
            .airspeed_mps
            .unwrap_or_else(|| state.vel_ned_mps.norm())
    }

    fn track_accel(&mut self, state: &VehicleState, dt_s: f64) -> f64 {
        let g = self.p.tecs.gravity_mps2;
        let a_ned = state.attitude * state.specific_force_frd_mps2 + Vector3::new(0.0, 0.0, g);
        let v = state.vel_ned_mps;
        let along = if v.norm() > 1.0 {
            a_ned.dot(&v) / v.norm()
        } else {
            0.0
        };
        let k = (dt_s / ACCEL_TAU_S).min(1.0);
        self.speed.rate_mps2 += k * (along - self.speed.rate_mps2);
        self.speed.rate_mps2
    }

    /// The release feed-forward of the fixed-wing loops: a roll and pitch moment (FRD, N m) the
    /// airframe will now have at the airspeed of `state` (a payload's weight gone off one side
    /// and its lift acting off the new CG) is trimmed out at once, in the rate integrators:
    /// `Δu = −M / (M_full (V / V_trim)²)`.
    pub fn release_trim(&mut self, state: &VehicleState, moment_frd_nm: &Vector3<f64>) {
        let v = Self::airspeed_of(state).max(self.p.att.airspeed_scale_min_mps);
        let q = (v / self.p.airspeed_trim_mps).powi(2);
        let [ail, elev] = self.p.surface_moment_nm;
        let du = Vector3::new(
            -moment_frd_nm.x / (ail * q).max(1e-6),
            -moment_frd_nm.y / (elev * q).max(1e-6),
            0.0,
        );
        self.att.add_trim(&self.p.att, &du);
    }

    /// Full fixed-wing flight: guidance, TECS, attitude and rates.
    pub fn update(&mut self, state: &VehicleState, goal: &FwGoal, dt_s: f64) -> FwOutput {
        let pos = Vector2::new(state.pos_ned_m.x, state.pos_ned_m.y);
        let vel = Vector2::new(state.vel_ned_mps.x, state.vel_ned_mps.y);
        let accel = guidance::lateral_accel(&self.p.l1, &goal.path, &pos, &vel);
        let roll_sp = guidance::bank_for(accel, self.p.tecs.gravity_mps2, self.p.roll_limit_rad);
        let (throttle, pitch_sp) = self.energy(state, goal.alt_sp_m, goal.airspeed_sp_mps, dt_s);
        let surfaces = self.attitude(state, roll_sp, pitch_sp, dt_s);
        FwOutput {
            throttle,
            surfaces,
            roll_sp_rad: roll_sp,
            pitch_sp_rad: pitch_sp,
        }
    }

    /// TECS alone: (throttle, pitch setpoint) for a height (up) and an airspeed.
    pub fn energy(
        &mut self,
        state: &VehicleState,
        alt_sp_m: f64,
        airspeed_sp_mps: f64,
        dt_s: f64,
    ) -> (f64, f64) {
        let tas_rate = self.track_accel(state, dt_s);
        let sp = airspeed_sp_mps.clamp(self.p.airspeed_min_mps, self.p.airspeed_max_mps);
        let o = self.tecs.update(
            &self.p.tecs,
            &TecsInput {
                alt_m: -state.pos_ned_m.z,
                alt_sp_m,
                climb_mps: -state.vel_ned_mps.z,
                tas_mps: Self::airspeed_of(state),
                tas_sp_mps: sp,
                tas_rate_mps2: tas_rate,
            },
            dt_s,
        );
        (o.throttle, o.pitch_sp_rad)
    }

    /// The attitude and rate loops alone: surfaces for a roll and pitch setpoint.
    pub fn attitude(
        &mut self,
        state: &VehicleState,
        roll_sp_rad: f64,
        pitch_sp_rad: f64,
        dt_s: f64,
    ) -> Vector3<f64> {
        let (r, p, y) = state.attitude.euler_angles();
        self.att.update(
            &self.p.att,
            &Vector3::new(r, p, y),
            &state.rate_frd_rps,
            (roll_sp_rad, pitch_sp_rad),
            Self::airspeed_of(state),
            dt_s,
        )
    }
}
