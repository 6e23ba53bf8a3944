//! The parameter table: every gain, limit and choice of the autopilot, one line each, with its
//! unit, range and meaning. Names are at most 16 characters (MAVLink's PARAM_VALUE limit) and
//! follow PX4's where PX4 has the same parameter.
//!
//! Vocabulary below both the controllers and the vehicle core (each reads its own parameters
//! from it; neither imports the other for it). Vehicle parameters (`VEH_*`, `ROT_*`) are what
//! the autopilot believes about the airframe: `vtol-sitl sim` sets them from the vehicle file's
//! take-off configuration. The autopilot is never told when the mass changes.

use std::fmt;

mod table;
pub use table::{PARAMS, ParamDef, ParamKind};

/// Why a parameter cannot be read or set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("no parameter named {0:?}")]
    Unknown(String),
    #[error("{name} = {value}: must be between {min} and {max}{unit}")]
    OutOfRange {
        name: String,
        value: f64,
        min: f64,
        max: f64,
        unit: String,
    },
    #[error("{name} = {value}: must be a whole number")]
    NotInteger { name: String, value: f64 },
}

/// Current values of every parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    values: Vec<f64>,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            values: PARAMS.iter().map(|p| p.default).collect(),
        }
    }
}

impl Params {
    /// Index of a parameter by name.
    #[must_use]
    pub fn index(name: &str) -> Option<usize> {
        PARAMS.iter().position(|p| p.name == name)
    }

    /// A parameter's value.
    pub fn get(&self, name: &str) -> Result<f64, ParamError> {
        Params::index(name)
            .map(|i| self.values[i])
            .ok_or_else(|| ParamError::Unknown(name.to_string()))
    }

    /// Sets a parameter, checking its range and kind; on error nothing changes.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let i = Params::index(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let def = &PARAMS[i];
        if !(value.is_finite() && value >= def.min && value <= def.max) {
            return Err(ParamError::OutOfRange {
                name: def.name.to_string(),
                value,
                min: def.min,
                max: def.max,
                unit: if def.unit.is_empty() {
                    String::new()
                } else {
                    format!(" {}", def.unit)
                },
            });
        }
        if def.kind == ParamKind::Int && value.fract() != 0.0 {
            return Err(ParamError::NotInteger {
                name: def.name.to_string(),
                value,
            });
        }
        self.values[i] = value;
        Ok(())
    }

    /// (definition, value) of every parameter, in table order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static ParamDef, f64)> + '_ {
        PARAMS.iter().zip(self.values.iter().copied())
    }
}

impl fmt::Display for Params {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (d, v) in self.iter() {
            writeln!(f, "{:<16} {:>12} {:<14} {}", d.name, v, d.unit, d.doc)?;
        }
        Ok(())
    }
}
