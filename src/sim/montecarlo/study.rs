//! A Monte Carlo study's description: the `[montecarlo]` section of a scenario or flight-test
//! file (every key optional; the defaults are [`Uncertainty::default`]'s), checked on load.
//!
//! ```toml
//! [montecarlo]
//! runs = 1000                 # --runs
//! seed = 1                    # --seed
//! interval = { from = 10.0, to = 40.0, step = 5.0 }   # sweep the second release (optional)
//! [montecarlo.limits]         # exceedance probabilities of these (any release)
//! altitude_excursion_m = 0.05
//! [montecarlo.uncertainty]    # a key given replaces its default; dist = "none" turns it off
//! payload_mass_kg = { dist = "normal", sd = 0.05 }
//! wind_speed_mps = { dist = "uniform", min = 0.0, max = 2.0 }
//! [montecarlo.uncertainty.params]
//! MPC_Z_VEL_P = { dist = "truncated-normal", sd = 0.5, min = -1.0, max = 1.0 }
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// A distribution of an offset from the nominal value (or of an absolute value where the
/// nominal is zero: wind, gust, turbulence, jitter).
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Dist {
    /// Always zero (the uncertainty is off).
    None,
    Fixed {
        value: f64,
    },
    Normal {
        #[serde(default)]
        mean: f64,
        sd: f64,
    },
    Uniform {
        min: f64,
        max: f64,
    },
    /// A normal cut to `[min, max]` (drawn again until inside).
    TruncatedNormal {
        #[serde(default)]
        mean: f64,
        sd: f64,
        min: f64,
        max: f64,
    },
}

impl Dist {
    /// Why the distribution cannot be drawn from, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        match *self {
            Dist::None => Ok(()),
            Dist::Fixed { value } if finite(&[value]) => Ok(()),
            Dist::Normal { mean, sd } if finite(&[mean, sd]) && sd >= 0.0 => Ok(()),
            Dist::Uniform { min, max } if finite(&[min, max]) && min <= max => Ok(()),
            Dist::TruncatedNormal { mean, sd, min, max }
                if finite(&[mean, sd, min, max]) && sd > 0.0 && min < max
                    // Rejection must find the window: it may not lie far out in a tail.
                    && max > mean - 4.0 * sd && min < mean + 4.0 * sd =>
            {
                Ok(())
            }
            _ => Err(format!(
                "{self:?}: needs finite numbers, sd >= 0 (> 0 truncated), min <= max, and a truncation window within 4 sd of the mean"
            )),
        }
    }

    /// A draw from it with `g`.
    pub fn draw(&self, g: &mut sitl::noise::Gaussian) -> f64 {
        match *self {
            Dist::None => 0.0,
            Dist::Fixed { value } => value,
            Dist::Normal { mean, sd } => mean + sd * g.normal(),
            Dist::Uniform { min, max } => min + (max - min) * g.unit(),
            Dist::TruncatedNormal { mean, sd, min, max } => {
                // The window overlaps mean ± 4 sd (checked), so tries nearly always land
                // soon; bounded all the same, then clamped.
                for _ in 0..100_000 {
                    let x = mean + sd * g.normal();
                    if (min..=max).contains(&x) {
                        return x;
                    }
                }
                mean.clamp(min, max)
            }
        }
    }
}

/// What varies from run to run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Uncertainty {
    /// Each payload's mass, kg, added to its nominal (each station its own draw).
    pub payload_mass_kg: Dist,
    /// Each payload's CG, m, added to each axis of its nominal position.
    pub payload_position_m: Dist,
    /// The airframe's mass, kg, added.
    pub airframe_mass_kg: Dist,
    /// The airframe's CG, m, added to each axis (the airframe moves with it: its inertia about
    /// its own CG is kept).
    pub airframe_cg_m: Dist,
    /// The airframe's mass spread along each body axis (its second moment ∫x² dm, …), as a
    /// fraction: each scaled by 1 + draw, the inertia rebuilt from them (always physical).
    pub inertia_fraction: Dist,
    /// The mean wind's horizontal speed, m/s, from a direction drawn uniformly.
    pub wind_speed_mps: Dist,
    /// Gauss-Markov gust intensity, m/s.
    pub gust_intensity_mps: Dist,
    /// Dryden turbulence's wind at 20 ft, m/s (MIL-F-8785C; 0 = none).
    pub turbulence_w20_mps: Dist,
    /// Each release's time, s, added (late or early).
    pub release_jitter_s: Dist,
    /// Each run draws its own sensor and wind noise seeds (else the vehicle file's).
    pub sensor_seed: bool,
    /// Autopilot parameters, each an offset added to its value.
    pub params: BTreeMap<String, Dist>,
}

impl Default for Uncertainty {
    /// The defaults: what a payload team knows to a few percent, a light breeze, a servo's
    /// timing; no controller parameter varies.
    fn default() -> Uncertainty {
        Uncertainty {
            payload_mass_kg: Dist::Normal {
                mean: 0.0,
                sd: 0.05,
            },
            payload_position_m: Dist::Normal {
                mean: 0.0,
                sd: 0.01,
            },
            airframe_mass_kg: Dist::Normal { mean: 0.0, sd: 0.3 },
            airframe_cg_m: Dist::Normal {
                mean: 0.0,
                sd: 0.005,
            },
            inertia_fraction: Dist::Uniform {
                min: -0.05,
                max: 0.05,
            },
            wind_speed_mps: Dist::Uniform { min: 0.0, max: 2.0 },
            gust_intensity_mps: Dist::Uniform { min: 0.0, max: 0.3 },
            turbulence_w20_mps: Dist::None,
            release_jitter_s: Dist::Normal {
                mean: 0.0,
                sd: 0.02,
            },
            sensor_seed: true,
            params: BTreeMap::new(),
        }
    }
}

/// Limits whose exceedance is estimated: a run exceeds one if any release does.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    pub altitude_excursion_m: Option<f64>,
    pub position_error_m: Option<f64>,
    pub recovery_s: Option<f64>,
    pub tilt_deg: Option<f64>,
}

impl Limits {
    /// The limits set, by metric name.
    #[must_use]
    pub fn set(&self) -> Vec<(&'static str, f64)> {
        [
            ("altitude_excursion_m", self.altitude_excursion_m),
            ("position_error_m", self.position_error_m),
            ("recovery_s", self.recovery_s),
            ("tilt_deg", self.tilt_deg),
        ]
        .into_iter()
        .filter_map(|(n, v)| v.map(|v| (n, v)))
        .collect()
    }

    /// `NAME=VALUE` (`--limit`).
    pub fn set_from(&mut self, kv: &str) -> Result<(), String> {
        let (name, value) = kv
            .split_once('=')
            .ok_or_else(|| format!("--limit {kv:?}: expected NAME=VALUE"))?;
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| format!("--limit {kv:?}: the value must be a number >= 0"))?;
        let slot = match name.trim() {
            "altitude_excursion_m" => &mut self.altitude_excursion_m,
            "position_error_m" => &mut self.position_error_m,
            "recovery_s" => &mut self.recovery_s,
            "tilt_deg" => &mut self.tilt_deg,
            other => {
                return Err(format!(
                    "--limit {other:?}: one of altitude_excursion_m, position_error_m, recovery_s, tilt_deg"
                ));
            }
        };
        *slot = Some(v);
        Ok(())
    }
}

/// The second release's interval swept: `from, from + step, … <= to`.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntervalSweep {
    pub from: f64,
    pub to: f64,
    pub step: f64,
}

/// The `[montecarlo]` section.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudyFile {
    pub runs: Option<usize>,
    pub seed: Option<u64>,
    pub interval: Option<IntervalSweep>,
    pub limits: Limits,
    pub uncertainty: Uncertainty,
}

impl StudyFile {
    /// The `[montecarlo]` section of the TOML file `text` (`file` names it in errors), or
    /// the defaults if it has none.
    pub fn from_toml(text: &str, file: &str) -> Result<StudyFile, String> {
        #[derive(Deserialize)]
        struct Outer {
            montecarlo: Option<toml::Value>,
        }
        let outer: Outer = toml::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        let study: StudyFile = match outer.montecarlo {
            None => StudyFile::default(),
            Some(v) => v
                .try_into()
                .map_err(|e| format!("{file}: [montecarlo]: {e}"))?,
        };
        study
            .check()
            .map_err(|e| format!("{file}: [montecarlo]: {e}"))?;
        Ok(study)
    }

    fn check(&self) -> Result<(), String> {
        let u = &self.uncertainty;
        for (name, d) in [
            ("payload_mass_kg", &u.payload_mass_kg),
            ("payload_position_m", &u.payload_position_m),
            ("airframe_mass_kg", &u.airframe_mass_kg),
            ("airframe_cg_m", &u.airframe_cg_m),
            ("inertia_fraction", &u.inertia_fraction),
            ("wind_speed_mps", &u.wind_speed_mps),
            ("gust_intensity_mps", &u.gust_intensity_mps),
            ("turbulence_w20_mps", &u.turbulence_w20_mps),
            ("release_jitter_s", &u.release_jitter_s),
        ] {
            d.check().map_err(|e| format!("uncertainty.{name}: {e}"))?;
        }
        for (name, d) in &u.params {
            crate::params::Params::index(name)
                .ok_or_else(|| format!("uncertainty.params: no parameter named {name:?}"))?;
            d.check()
                .map_err(|e| format!("uncertainty.params.{name}: {e}"))?;
        }
        if let Some(r) = self.runs
            && r == 0
        {
            return Err("runs: must be at least 1".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_section_replaces_the_defaults_it_names() {
        let s = StudyFile::from_toml(
            r#"
name = "x"
[montecarlo]
runs = 20
interval = { from = 10.0, to = 30.0, step = 10.0 }
[montecarlo.limits]
altitude_excursion_m = 0.05
[montecarlo.uncertainty]
wind_speed_mps = { dist = "none" }
[montecarlo.uncertainty.params]
MPC_Z_VEL_P = { dist = "truncated-normal", sd = 0.5, min = -1.0, max = 1.0 }
"#,
            "f.toml",
        )
        .expect("valid");
        assert_eq!(s.runs, Some(20));
        assert_eq!(s.uncertainty.wind_speed_mps, Dist::None);
        assert_eq!(
            s.uncertainty.payload_mass_kg,
            Uncertainty::default().payload_mass_kg
        );
        assert_eq!(s.limits.set(), vec![("altitude_excursion_m", 0.05)]);
        assert_eq!(
            StudyFile::from_toml("a = 1", "f").expect("none"),
            StudyFile::default()
        );
    }

    #[test]
    fn bad_sections_are_named() {
        for (text, want) in [
            ("[montecarlo]\nrun = 3", "unknown field"),
            ("[montecarlo]\nruns = 0", "runs"),
            (
                "[montecarlo.uncertainty]\nwind_speed_mps = { dist = \"uniform\", min = 2.0, max = 1.0 }",
                "wind_speed_mps",
            ),
            (
                "[montecarlo.uncertainty.params]\nNOPE = { dist = \"none\" }",
                "NOPE",
            ),
            (
                "[montecarlo.uncertainty]\nwind_speed_mps = { dist = \"cauchy\" }",
                "cauchy",
            ),
        ] {
            let e = StudyFile::from_toml(text, "f.toml").expect_err(text);
            assert!(e.contains("f.toml") && e.contains(want), "{text}: {e}");
        }
    }

    proptest! {
        #[test]
        fn draws_stay_in_their_support(seed in any::<u64>(), mean in -5.0f64..5.0, sd in 0.01f64..3.0, lo in -3.0f64..0.0, w in 0.1f64..4.0) {
            let mut g = sitl::noise::Gaussian::new(seed);
            let t = Dist::TruncatedNormal { mean, sd, min: mean + lo * sd, max: mean + (lo + w) * sd };
            prop_assume!(t.check().is_ok());
            let Dist::TruncatedNormal { min, max, .. } = t else { unreachable!() };
            let u = Dist::Uniform { min, max };
            for _ in 0..20 {
                let x = t.draw(&mut g);
                prop_assert!(x >= min && x <= max);
                let y = u.draw(&mut g);
                prop_assert!(y >= min && y <= max);
            }
        }
    }
}
