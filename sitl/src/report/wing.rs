//! The vehicle report's forward-flight part: the derived wing, its stall speed, glide ratio and
//! the trims of level flight at the design cruise and of a glide.

use serde::Serialize;

use crate::aero::peak_lift;
use crate::aero::trim::{TrimKind, trim};
use crate::airframe::Vehicle;

/// `[aero]` in the report.
#[derive(Debug, Clone, Serialize)]
pub struct WingReport {
    pub area_m2: f64,
    pub span_m: f64,
    pub chord_m: f64,
    pub lift_slope_per_rad: f64,
    pub cl_max: f64,
    /// The model's stall speed with every payload on.
    pub stall_speed_mps: f64,
    pub best_glide_ratio: f64,
    pub cruise_speed_mps: f64,
    /// Level trim at the cruise speed: angle of attack, elevator (deg), pusher throttle, thrust.
    pub cruise_alpha_deg: Option<f64>,
    pub cruise_elevator_deg: Option<f64>,
    pub cruise_throttle: Option<f64>,
    pub cruise_thrust_n: Option<f64>,
    /// Sink rate of an unpowered glide at the cruise speed, m/s.
    pub glide_sink_mps: Option<f64>,
}

impl WingReport {
    #[must_use]
    pub fn new(v: &Vehicle) -> Option<WingReport> {
        let a = v.aero?;
        let all = v.all_stations();
        let props = v.mass_properties(all);
        let body = v.aero_body(all)?;
        let w = &a.wing;
        let best = (0..2000)
            .map(|i| f64::from(i) * 1e-4)
            .map(|al| w.lift_coefficient(al, 0.0) / w.drag_coefficient(al, 0.0))
            .fold(0.0, f64::max);
        let vc = a.cruise_speed_mps;
        let level = trim(&body, props.mass_kg, v.gravity_mps2, vc, TrimKind::Level);
        let glide = trim(&body, props.mass_kg, v.gravity_mps2, vc, TrimKind::Glide);
        Some(WingReport {
            area_m2: w.area_m2,
            span_m: w.span_m,
            chord_m: w.chord_m,
            lift_slope_per_rad: w.c_lift_alpha_per_rad,
            cl_max: peak_lift(w).1,
            stall_speed_mps: a.stall_speed_at(props.mass_kg, v.gravity_mps2),
            best_glide_ratio: best,
            cruise_speed_mps: vc,
            cruise_alpha_deg: level.map(|t| t.alpha_rad.to_degrees()),
            cruise_elevator_deg: level.map(|t| t.elevator_rad.to_degrees()),
            cruise_throttle: level.map(|t| t.throttle),
            cruise_thrust_n: level.map(|t| t.thrust_n),
            glide_sink_mps: glide.map(|t| -vc * t.gamma_rad.sin()),
        })
    }
}

impl std::fmt::Display for WingReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "\nwing (derived from [aero]): area {:.3} m^2, span {:.2} m, chord {:.3} m, lift slope {:.3} /rad, C_L,max {:.2}",
            self.area_m2, self.span_m, self.chord_m, self.lift_slope_per_rad, self.cl_max
        )?;
        writeln!(
            f,
            "  stall {:.2} m/s (all payloads on), best glide ratio {:.1}",
            self.stall_speed_mps, self.best_glide_ratio
        )?;
        match (
            self.cruise_alpha_deg,
            self.cruise_elevator_deg,
            self.cruise_throttle,
            self.cruise_thrust_n,
        ) {
            (Some(a), Some(e), Some(t), Some(n)) => writeln!(
                f,
                "  level trim at {:.1} m/s: alpha {a:.2} deg, elevator {e:+.2} deg, pusher throttle {t:.3} ({n:.1} N)",
                self.cruise_speed_mps
            )?,
            _ => writeln!(f, "  no level trim at {:.1} m/s", self.cruise_speed_mps)?,
        }
        if let Some(s) = self.glide_sink_mps {
            writeln!(
                f,
                "  glide at {:.1} m/s, pusher off: sink {s:.2} m/s",
                self.cruise_speed_mps
            )?;
        }
        Ok(())
    }
}
