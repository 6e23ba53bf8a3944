//! The vehicle file's `[wind]`: a constant wind, Gauss-Markov gusts, Dryden turbulence
//! (`turbulence = "light" | "moderate" | "severe"`, or `turbulence_w20_mps`) and a discrete
//! gust (`[wind.gust]`); see [`crate::wind`].

use serde::Deserialize;

use super::VehicleError;
use super::validate::Checker;
use crate::wind::{DiscreteGust, W20_LIGHT_MPS, W20_MODERATE_MPS, W20_SEVERE_MPS, WindParams};

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
pub(super) enum Turbulence {
    None,
    Light,
    Moderate,
    Severe,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct WindFile {
    #[serde(default)]
    pub(super) velocity_ned_mps: [f64; 3],
    #[serde(default)]
    pub(super) gust_intensity_mps: f64,
    pub(super) gust_time_constant_s: Option<f64>,
    #[serde(default)]
    pub(super) seed: u64,
    pub(super) turbulence: Option<Turbulence>,
    pub(super) turbulence_w20_mps: Option<f64>,
    pub(super) gust: Option<GustFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct GustFile {
    pub(super) start_s: f64,
    pub(super) amplitude_ned_mps: [f64; 3],
    pub(super) length_m: f64,
}

impl Checker<'_> {
    /// The wind, every figure in range.
    pub(super) fn wind(&self, w: &WindFile) -> Result<WindParams, VehicleError> {
        let named = match w.turbulence {
            None | Some(Turbulence::None) => 0.0,
            Some(Turbulence::Light) => W20_LIGHT_MPS,
            Some(Turbulence::Moderate) => W20_MODERATE_MPS,
            Some(Turbulence::Severe) => W20_SEVERE_MPS,
        };
        let w20 = match w.turbulence_w20_mps {
            Some(v) => self.range("wind.turbulence_w20_mps", v, 0.0, false, 50.0)?,
            None => named,
        };
        let discrete_gust = match &w.gust {
            None => None,
            Some(g) => Some(DiscreteGust {
                start_s: self.range("wind.gust.start_s", g.start_s, 0.0, false, 1e6)?,
                amplitude_ned_mps: self.vector(
                    "wind.gust.amplitude_ned_mps",
                    g.amplitude_ned_mps,
                    50.0,
                )?,
                length_m: self.range("wind.gust.length_m", g.length_m, 0.0, true, 1e4)?,
            }),
        };
        Ok(WindParams {
            velocity_ned_mps: self.vector("wind.velocity_ned_mps", w.velocity_ned_mps, 100.0)?,
            gust_intensity_mps: self.range(
                "wind.gust_intensity_mps",
                w.gust_intensity_mps,
                0.0,
                false,
                50.0,
            )?,
            gust_time_constant_s: self.range(
                "wind.gust_time_constant_s",
                w.gust_time_constant_s.unwrap_or(2.0),
                0.0,
                true,
                1000.0,
            )?,
            turbulence_w20_mps: w20,
            discrete_gust,
            seed: w.seed,
        })
    }
}
