//! When PX4's pusher assist flies (`VT_FWD_THRUST_EN`, its `VtolType::pusher_assist`): only
//! as a multicopter (not in a transition), under position or altitude control, with the
//! scale above zero, and as the mode says:
//!
//! | `VT_FWD_THRUST_EN` | on |
//! |---|---|
//! | 0 | never (PX4's default) |
//! | 1 | always but landing |
//! | 2 | above `MPC_LAND_ALT1` |
//! | 3 | above `MPC_LAND_ALT2` |
//! | 4 | always |
//! | 5 | above `MPC_LAND_ALT1`, and not landing |
//! | 6 | above `MPC_LAND_ALT2`, and not landing |
//!
//! "Landing": a land setpoint flown (LAND, a mission's landing, the return's descent). The
//! height is above the origin (no rangefinder here).

use crate::control::pusher_assist::PusherAssist;
use crate::params::{ParamError, Params};

/// The assist's parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AssistParams {
    /// `VT_FWD_THRUST_EN`, 0-6.
    pub mode: u8,
    /// `VT_FWD_THRUST_SC`.
    pub scale: f64,
    /// `VT_PITCH_MIN`, rad.
    pub pitch_min_rad: f64,
    /// `MPC_LAND_ALT1`, `MPC_LAND_ALT2`, m.
    pub land_alt1_m: f64,
    pub land_alt2_m: f64,
}

impl AssistParams {
    pub fn from_params(p: &Params) -> Result<AssistParams, ParamError> {
        Ok(AssistParams {
            mode: p.get("VT_FWD_THRUST_EN")?.round().clamp(0.0, 6.0) as u8,
            scale: p.get("VT_FWD_THRUST_SC")?,
            pitch_min_rad: p.get("VT_PITCH_MIN")?.to_radians(),
            land_alt1_m: p.get("MPC_LAND_ALT1")?,
            land_alt2_m: p.get("MPC_LAND_ALT2")?,
        })
    }

    /// The assist at `height_m`, `landing` or not (`None`: off).
    #[must_use]
    pub fn at(&self, height_m: f64, landing: bool) -> Option<PusherAssist> {
        let above = |alt: f64| height_m.is_finite() && height_m >= alt;
        let on = match self.mode {
            1 => !landing,
            2 => above(self.land_alt1_m),
            3 => above(self.land_alt2_m),
            4 => true,
            5 => above(self.land_alt1_m) && !landing,
            6 => above(self.land_alt2_m) && !landing,
            _ => false,
        };
        (on && self.scale > 0.0).then_some(PusherAssist {
            pitch_min_rad: self.pitch_min_rad,
            scale: self.scale,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn params(mode: u8) -> AssistParams {
        AssistParams {
            mode,
            scale: 2.0,
            pitch_min_rad: -0.1,
            land_alt1_m: 10.0,
            land_alt2_m: 5.0,
        }
    }

    #[test]
    fn each_mode_is_on_where_px4_says() {
        // (height, landing) -> on, for modes 0..=6.
        let cases = [
            ((20.0, false), [false, true, true, true, true, true, true]),
            ((20.0, true), [false, false, true, true, true, false, false]),
            ((7.0, false), [false, true, false, true, true, false, true]),
            ((7.0, true), [false, false, false, true, true, false, false]),
            (
                (2.0, false),
                [false, true, false, false, true, false, false],
            ),
        ];
        for ((h, landing), want) in cases {
            for (mode, on) in want.iter().enumerate() {
                let got = params(mode as u8).at(h, landing).is_some();
                assert_eq!(got, *on, "mode {mode} at {h} m, landing {landing}");
            }
        }
        let off = AssistParams {
            scale: 0.0,
            ..params(4)
        };
        assert_eq!(off.at(20.0, false), None, "a zero scale is off");
    }

    proptest! {
        #[test]
        fn mode_0_is_never_on_and_4_always(h in -100.0f64..1000.0, landing: bool) {
            prop_assert!(params(0).at(h, landing).is_none());
            prop_assert!(params(4).at(h, landing).is_some());
            prop_assert!(params(2).at(f64::NAN, landing).is_none());
        }
    }
}
