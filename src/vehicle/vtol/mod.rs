//! The VTOL state machine (PX4's standard VTOL): multicopter, front transition, fixed-wing,
//! back transition, and the quad-chute. Pure: the vehicle passes the state and sim time in;
//! this module says which controllers fly and how much each one's outputs count.
//!
//! - **Front transition**: the pusher ramps to `VT_F_TRANS_THR` over `VT_PSHER_RMP_DT`; the
//!   multicopter holds the height and lets the vehicle run; between `VT_ARSP_BLEND` and
//!   `VT_ARSP_TRANS` its torque hands over to the surfaces linearly; done at `VT_ARSP_TRANS`
//!   after `VT_TRANS_MIN_TM`. Both airspeeds scale with √(weight / take-off weight), as a wing's
//!   speeds do. Past `VT_TRANS_TIMEOUT`: quad-chute.
//! - **Back transition**: the pusher stops, the lift rotors ramp in over `VT_B_TRANS_RAMP`, the
//!   multicopter brakes at `VT_B_DEC_MSS` along the course; done below [`MC_SPEED_MPS`] or after
//!   `VT_B_TRANS_DUR`.
//! - **Quad-chute**: in a front transition or forward flight, a height `VT_QC_ALT_LOSS` below the
//!   setpoint (or below `VT_FW_MIN_ALT`), or the front transition's time-out: straight back to
//!   the multicopter at full authority, and the vehicle holds.

mod assist;
pub(super) mod forward;

pub use assist::AssistParams;

use crate::params::{ParamError, Params};
use crate::time::SimTime;

/// Ground speed below which a back transition is done, m/s.
pub const MC_SPEED_MPS: f64 = 2.0;

/// `VT_*` parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct VtolParams {
    /// The vehicle has a wing and a pusher (`VT_TYPE` 2).
    pub capable: bool,
    pub blend_mps: f64,
    pub trans_mps: f64,
    pub min_time_s: f64,
    pub timeout_s: f64,
    pub front_throttle: f64,
    pub pusher_ramp_s: f64,
    pub back_decel_mps2: f64,
    pub back_duration_s: f64,
    pub back_ramp_s: f64,
    pub qc_alt_loss_m: f64,
    pub qc_transition_alt_loss_m: f64,
    pub fw_min_alt_m: f64,
    /// The pusher assist as a multicopter (`VT_FWD_THRUST_EN`).
    pub assist: AssistParams,
}

impl VtolParams {
    pub fn from_params(p: &Params) -> Result<VtolParams, ParamError> {
        Ok(VtolParams {
            capable: p.get("VT_TYPE")? == 2.0,
            blend_mps: p.get("VT_ARSP_BLEND")?,
            trans_mps: p.get("VT_ARSP_TRANS")?,
            min_time_s: p.get("VT_TRANS_MIN_TM")?,
            timeout_s: p.get("VT_TRANS_TIMEOUT")?,
            front_throttle: p.get("VT_F_TRANS_THR")?,
            pusher_ramp_s: p.get("VT_PSHER_RMP_DT")?,
            back_decel_mps2: p.get("VT_B_DEC_MSS")?,
            back_duration_s: p.get("VT_B_TRANS_DUR")?,
            back_ramp_s: p.get("VT_B_TRANS_RAMP")?,
            qc_alt_loss_m: p.get("VT_QC_ALT_LOSS")?,
            qc_transition_alt_loss_m: p.get("VT_QC_T_ALT_LOSS")?,
            fw_min_alt_m: p.get("VT_FW_MIN_ALT")?,
            assist: AssistParams::from_params(p)?,
        })
    }
}

/// Where the VTOL is (MAVLink's MAV_VTOL_STATE).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum VtolState {
    Mc,
    /// Front transition since `since`, holding height `alt_m` (up), course `course_rad`.
    TransitionToFw {
        since: SimTime,
        alt_m: f64,
        course_rad: f64,
    },
    Fw,
    /// Back transition since `since`, braking from `speed_mps` along `course_rad`.
    TransitionToMc {
        since: SimTime,
        alt_m: f64,
        course_rad: f64,
        speed_mps: f64,
    },
}

impl VtolState {
    /// MAV_VTOL_STATE: 1 to FW, 2 to MC, 3 MC, 4 FW.
    #[must_use]
    pub fn mav_state(self) -> u8 {
        match self {
            VtolState::TransitionToFw { .. } => 1,
            VtolState::TransitionToMc { .. } => 2,
            VtolState::Mc => 3,
            VtolState::Fw => 4,
        }
    }

    /// In forward flight or on the way to it (the wing flies the mission).
    #[must_use]
    pub fn fixed_wing(self) -> bool {
        matches!(self, VtolState::Fw)
    }

    #[must_use]
    pub fn transitioning(self) -> bool {
        matches!(
            self,
            VtolState::TransitionToFw { .. } | VtolState::TransitionToMc { .. }
        )
    }
}

/// Why the quad-chute fired.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum QuadChute {
    TransitionTimeout,
    /// Forward flight: an uncommanded descent of `lost_m`.
    AltitudeLoss {
        lost_m: f64,
    },
    /// A front transition: `lost_m` below where it started.
    TransitionAltitudeLoss {
        lost_m: f64,
    },
    MinimumAltitude {
        alt_m: f64,
    },
}

impl QuadChute {
    #[must_use]
    pub fn text(self) -> String {
        match self {
            QuadChute::TransitionTimeout => "Quad-chute: front transition timed out".into(),
            QuadChute::AltitudeLoss { lost_m } => {
                format!("Quad-chute: uncommanded descent of {lost_m:.1} m")
            }
            QuadChute::TransitionAltitudeLoss { lost_m } => {
                format!("Quad-chute: {lost_m:.1} m lost in the transition")
            }
            QuadChute::MinimumAltitude { alt_m } => {
                format!("Quad-chute: {alt_m:.1} m is below VT_FW_MIN_ALT")
            }
        }
    }
}

/// What a VTOL step decided.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum VtolEvent {
    None,
    FrontDone,
    BackDone,
    QuadChute(QuadChute),
}

/// How the two controllers share the vehicle at a step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Blend {
    /// Weight of the multicopter's torque (1: all), and whether its rotors turn at all.
    pub mc_weight: f64,
    pub rotors_on: bool,
    /// The pusher's throttle when the transition sets it (`None`: TECS's, or off in MC).
    pub pusher: Option<f64>,
    /// The surfaces fly (FW attitude loops).
    pub surfaces_on: bool,
}

/// √(weight / take-off weight): how a wing's speeds scale with its weight.
#[must_use]
pub fn weight_scale(mass_kg: f64, takeoff_mass_kg: f64) -> f64 {
    (mass_kg / takeoff_mass_kg).clamp(0.1, 10.0).sqrt()
}

impl VtolParams {
    /// The blend at a step of `state`, `elapsed_s` into it, at `airspeed_mps`, with the speeds
    /// scaled by `scale` ([`weight_scale`]).
    #[must_use]
    pub fn blend(&self, state: VtolState, elapsed_s: f64, airspeed_mps: f64, scale: f64) -> Blend {
        match state {
            VtolState::Mc => Blend {
                mc_weight: 1.0,
                rotors_on: true,
                pusher: None,
                surfaces_on: false,
            },
            VtolState::Fw => Blend {
                mc_weight: 0.0,
                rotors_on: false,
                pusher: None,
                surfaces_on: true,
            },
            VtolState::TransitionToFw { .. } => {
                let (lo, hi) = (self.blend_mps * scale, self.trans_mps * scale);
                let w = if airspeed_mps <= lo || hi <= lo {
                    1.0
                } else {
                    (1.0 - (airspeed_mps - lo) / (hi - lo)).clamp(0.0, 1.0)
                };
                let ramp = if self.pusher_ramp_s > 0.0 {
                    (elapsed_s / self.pusher_ramp_s).min(1.0)
                } else {
                    1.0
                };
                Blend {
                    mc_weight: w,
                    rotors_on: true,
                    pusher: Some(self.front_throttle * ramp),
                    surfaces_on: true,
                }
            }
            VtolState::TransitionToMc { .. } => Blend {
                mc_weight: if self.back_ramp_s > 0.0 {
                    (elapsed_s / self.back_ramp_s).min(1.0)
                } else {
                    1.0
                },
                rotors_on: true,
                pusher: Some(0.0),
                surfaces_on: true,
            },
        }
    }

    /// Whether the front transition is done, timed out, or goes on.
    #[must_use]
    pub fn front_progress(&self, elapsed_s: f64, airspeed_mps: f64, scale: f64) -> VtolEvent {
        if elapsed_s >= self.min_time_s && airspeed_mps >= self.trans_mps * scale {
            VtolEvent::FrontDone
        } else if elapsed_s > self.timeout_s {
            VtolEvent::QuadChute(QuadChute::TransitionTimeout)
        } else {
            VtolEvent::None
        }
    }

    /// Whether the back transition is done.
    #[must_use]
    pub fn back_done(&self, elapsed_s: f64, ground_speed_mps: f64) -> bool {
        ground_speed_mps < MC_SPEED_MPS || elapsed_s > self.back_duration_s
    }

    /// The quad-chute's height checks in forward flight (PX4's uncommanded descent): only
    /// below the altitude setpoint `alt_sp_m`, the height lost since the highest point reached
    /// under it (`reference`, kept between calls; `None` above the setpoint) beyond
    /// VT_QC_ALT_LOSS. A climb towards a higher setpoint is commanded, not lost: it never
    /// fires. Then VT_FW_MIN_ALT.
    #[must_use]
    pub fn fw_height_check(
        &self,
        alt_m: f64,
        alt_sp_m: f64,
        reference: &mut Option<f64>,
    ) -> Option<QuadChute> {
        if self.qc_alt_loss_m > 0.0 && alt_sp_m.is_finite() && alt_m < alt_sp_m {
            let r = reference.map_or(alt_m, |r| r.max(alt_m)).min(alt_sp_m);
            *reference = Some(r);
            let lost = r - alt_m;
            if lost > self.qc_alt_loss_m {
                return Some(QuadChute::AltitudeLoss { lost_m: lost });
            }
        } else {
            *reference = None;
        }
        self.min_alt_check(alt_m)
    }

    /// The quad-chute's height checks in a front transition (PX4's): the height lost since it
    /// started at `start_alt_m` beyond VT_QC_T_ALT_LOSS, then VT_FW_MIN_ALT.
    #[must_use]
    pub fn transition_height_check(&self, alt_m: f64, start_alt_m: f64) -> Option<QuadChute> {
        let lost = start_alt_m - alt_m;
        if self.qc_transition_alt_loss_m > 0.0 && lost > self.qc_transition_alt_loss_m {
            return Some(QuadChute::TransitionAltitudeLoss { lost_m: lost });
        }
        self.min_alt_check(alt_m)
    }

    fn min_alt_check(&self, alt_m: f64) -> Option<QuadChute> {
        (self.fw_min_alt_m > 0.0 && alt_m < self.fw_min_alt_m)
            .then_some(QuadChute::MinimumAltitude { alt_m })
    }

    /// The speed setpoint of a back transition `elapsed_s` in, braking from `speed_mps`.
    #[must_use]
    pub fn back_speed(&self, speed_mps: f64, elapsed_s: f64) -> f64 {
        (speed_mps - self.back_decel_mps2 * elapsed_s).max(0.0)
    }

    /// Ground distance a back transition from `speed_mps` takes.
    #[must_use]
    pub fn back_distance_m(&self, speed_mps: f64) -> f64 {
        speed_mps * speed_mps / (2.0 * self.back_decel_mps2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p() -> VtolParams {
        VtolParams::from_params(&Params::default()).expect("defaults")
    }

    #[test]
    fn the_front_transition_hands_over_between_the_blend_and_transition_speeds() {
        let p = p();
        let s = VtolState::TransitionToFw {
            since: SimTime::ZERO,
            alt_m: 30.0,
            course_rad: 0.0,
        };
        assert_eq!(p.blend(s, 0.0, 0.0, 1.0).mc_weight, 1.0);
        assert_eq!(p.blend(s, 0.0, 0.0, 1.0).pusher, Some(0.0));
        assert_eq!(p.blend(s, 5.0, 17.0, 1.0).mc_weight, 1.0);
        assert!((p.blend(s, 5.0, 19.0, 1.0).mc_weight - 0.5).abs() < 1e-12);
        assert_eq!(p.blend(s, 5.0, 25.0, 1.0).mc_weight, 0.0);
        // Lighter, it hands over sooner.
        assert!(p.blend(s, 5.0, 18.0, weight_scale(32.47, 36.47)).mc_weight < 1.0);
        assert_eq!(
            p.front_progress(1.0, 25.0, 1.0),
            VtolEvent::None,
            "min time"
        );
        assert_eq!(p.front_progress(3.0, 21.0, 1.0), VtolEvent::FrontDone);
        assert_eq!(
            p.front_progress(16.0, 15.0, 1.0),
            VtolEvent::QuadChute(QuadChute::TransitionTimeout)
        );
    }

    #[test]
    fn the_quad_chute_fires_on_an_uncommanded_descent_only() {
        let p = p(); // VT_QC_ALT_LOSS 10 m
        let mut r = None;
        // A climb towards a setpoint 40 m above: commanded, however far below.
        for alt in [10.0, 20.0, 30.0, 45.0] {
            assert_eq!(p.fw_height_check(alt, 50.0, &mut r), None, "{alt}");
        }
        // From 45 m, sinking: 9 m is not yet a loss, 11 m is.
        assert_eq!(p.fw_height_check(36.0, 50.0, &mut r), None);
        assert!(matches!(
            p.fw_height_check(34.0, 50.0, &mut r),
            Some(QuadChute::AltitudeLoss { lost_m }) if (lost_m - 11.0).abs() < 1e-9
        ));
        // Above the setpoint (descending towards it): nothing, and the reference starts over.
        let mut r = None;
        assert_eq!(p.fw_height_check(80.0, 50.0, &mut r), None);
        assert_eq!(r, None);
        assert_eq!(p.fw_height_check(45.0, 50.0, &mut r), None);
        assert_eq!(r, Some(45.0));
    }

    #[test]
    fn a_front_transition_quad_chutes_on_the_height_lost_since_it_started() {
        let p = p(); // VT_QC_T_ALT_LOSS 20 m
        assert_eq!(p.transition_height_check(15.0, 30.0), None);
        assert!(matches!(
            p.transition_height_check(9.0, 30.0),
            Some(QuadChute::TransitionAltitudeLoss { .. })
        ));
    }

    proptest! {
        #[test]
        fn blends_stay_in_range(e in 0.0f64..100.0, v in -10.0f64..100.0, s in 0.1f64..3.0, k in 0usize..4) {
            let st = [VtolState::Mc, VtolState::Fw, VtolState::TransitionToFw { since: SimTime::ZERO, alt_m: 0.0, course_rad: 0.0 }, VtolState::TransitionToMc { since: SimTime::ZERO, alt_m: 0.0, course_rad: 0.0, speed_mps: 20.0 }][k];
            let b = p().blend(st, e, v, s);
            prop_assert!((0.0..=1.0).contains(&b.mc_weight));
            prop_assert!(b.pusher.is_none_or(|t| (0.0..=1.0).contains(&t)));
        }
    }
}
