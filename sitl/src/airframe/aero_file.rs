//! The vehicle file's `[aero]`: the wing derived from its design speeds, the surfaces and the
//! pusher, checked and turned into [`crate::aero::AeroParams`].
//!
//! The paper gives mass and inertia, not the wing. The file states a stall speed, a cruise
//! speed, an aspect ratio and an aerofoil; the wing follows (every payload on):
//! - area `S = 2 m g / (ρ V_s² C_L,max)`, span `b = √(A S)`, mean chord `c = S / b`;
//! - lift slope from the aerofoil's by Helmbold's equation, `C_L0 = −C_Lα α_0L`;
//! - the stall sigmoid's centre put where the curve's peak is exactly `C_L,max` (bisection), so
//!   the model stalls at the stated speed;
//! - `C_mα = −C_Lα · static margin`, and `C_m0` such that the wing alone trims at the cruise
//!   speed's lift coefficient with the elevator centred.

use std::collections::BTreeSet;

use serde::Deserialize;

use super::validate::Checker;
use super::{StationInfo, VehicleError};
use crate::aero::{AeroParams, Pusher, Surfaces, Wing, lift_slope_3d, peak_lift};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct AeroFile {
    air_density_kgpm3: f64,
    cruise_speed_mps: f64,
    stall_speed_mps: f64,
    aspect_ratio: f64,
    aerofoil_lift_slope_per_rad: f64,
    alpha_zero_lift_deg: f64,
    cl_max: f64,
    stall_sharpness_per_rad: f64,
    cd0: f64,
    oswald: f64,
    static_margin: f64,
    c_lift_elevator_per_rad: f64,
    c_pitch_q: f64,
    c_side_beta: f64,
    c_roll_beta: f64,
    c_roll_p: f64,
    c_roll_r: f64,
    c_yaw_beta: f64,
    c_yaw_p: f64,
    c_yaw_r: f64,
    rotor_drag_nspm_per_radps: f64,
    surfaces: SurfacesFile,
    pusher: PusherFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SurfacesFile {
    max_deg: f64,
    rate_dps: f64,
    c_roll_aileron_per_rad: f64,
    c_pitch_elevator_per_rad: f64,
    c_yaw_rudder_per_rad: f64,
    c_side_rudder_per_rad: f64,
    aileron_output: i64,
    elevator_output: i64,
    rudder_output: i64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PusherFile {
    output: i64,
    diameter_m: f64,
    c_thrust_0: f64,
    advance_ratio_zero: f64,
    c_torque_0: f64,
    speed_max_radps: f64,
    time_constant_s: f64,
    position_m: [f64; 3],
}

impl Checker<'_> {
    /// `[aero]` for a vehicle of `mass_kg` with every payload on.
    pub(super) fn aero(
        &self,
        a: &AeroFile,
        mass_kg: f64,
        g: f64,
        stations: &[StationInfo],
    ) -> Result<AeroParams, VehicleError> {
        let r =
            |f: &str, v: f64, lo: f64, hi: f64| self.range(&format!("aero.{f}"), v, lo, false, hi);
        let rho = r("air_density_kgpm3", a.air_density_kgpm3, 0.1, 2.0)?;
        let vs = r("stall_speed_mps", a.stall_speed_mps, 1.0, 100.0)?;
        let vc = r("cruise_speed_mps", a.cruise_speed_mps, 1.0, 150.0)?;
        if vc < 1.2 * vs {
            return Err(self.fail(
                "aero.cruise_speed_mps",
                vc,
                "must be at least 1.2 x aero.stall_speed_mps",
            ));
        }
        let ar = r("aspect_ratio", a.aspect_ratio, 1.0, 30.0)?;
        let a0 = r(
            "aerofoil_lift_slope_per_rad",
            a.aerofoil_lift_slope_per_rad,
            1.0,
            7.0,
        )?;
        let a0l = r("alpha_zero_lift_deg", a.alpha_zero_lift_deg, -10.0, 5.0)?.to_radians();
        let cl_max = r("cl_max", a.cl_max, 0.3, 3.0)?;
        let sharp = r(
            "stall_sharpness_per_rad",
            a.stall_sharpness_per_rad,
            5.0,
            100.0,
        )?;
        let area = 2.0 * mass_kg * g / (rho * vs * vs * cl_max);
        let span = (ar * area).sqrt();
        let cla = lift_slope_3d(a0, ar);
        let sm = r("static_margin", a.static_margin, 0.0, 0.5)?;
        let mut wing = Wing {
            area_m2: area,
            span_m: span,
            chord_m: area / span,
            c_lift_0: -cla * a0l,
            c_lift_alpha_per_rad: cla,
            c_lift_elevator_per_rad: r(
                "c_lift_elevator_per_rad",
                a.c_lift_elevator_per_rad,
                -2.0,
                2.0,
            )?,
            stall_centre_rad: 0.0,
            stall_sharpness_per_rad: sharp,
            c_drag_0: r("cd0", a.cd0, 0.0, 1.0)?,
            oswald: r("oswald", a.oswald, 0.3, 1.0)?,
            c_pitch_0: 0.0,
            c_pitch_alpha_per_rad: -cla * sm,
            c_pitch_q: r("c_pitch_q", a.c_pitch_q, -100.0, 0.0)?,
            c_side_beta: r("c_side_beta", a.c_side_beta, -5.0, 0.0)?,
            c_roll_beta: r("c_roll_beta", a.c_roll_beta, -1.0, 0.0)?,
            c_roll_p: r("c_roll_p", a.c_roll_p, -5.0, 0.0)?,
            c_roll_r: r("c_roll_r", a.c_roll_r, -1.0, 1.0)?,
            c_yaw_beta: r("c_yaw_beta", a.c_yaw_beta, 0.0, 1.0)?,
            c_yaw_p: r("c_yaw_p", a.c_yaw_p, -1.0, 1.0)?,
            c_yaw_r: r("c_yaw_r", a.c_yaw_r, -5.0, 0.0)?,
        };
        wing.stall_centre_rad = self.stall_centre(&wing, cl_max)?;
        // C_m0: the wing alone trims at the cruise lift coefficient, elevator centred.
        let cl_cruise = 2.0 * mass_kg * g / (rho * vc * vc * area);
        let alpha_cruise = (cl_cruise - wing.c_lift_0) / cla;
        wing.c_pitch_0 = -wing.c_pitch_alpha_per_rad * alpha_cruise;
        let surfaces = self.surfaces(&a.surfaces)?;
        let pusher = self.pusher(&a.pusher)?;
        self.outputs_free(&surfaces, &pusher, stations)?;
        Ok(AeroParams {
            air_density_kgpm3: rho,
            cruise_speed_mps: vc,
            stall_speed_mps: vs,
            design_mass_kg: mass_kg,
            wing,
            surfaces,
            pusher,
            rotor_drag_nspm_per_radps: r(
                "rotor_drag_nspm_per_radps",
                a.rotor_drag_nspm_per_radps,
                0.0,
                10.0,
            )?,
        })
    }

    /// The sigmoid centre whose curve peaks at `cl_max` (the peak grows with the centre).
    fn stall_centre(&self, wing: &Wing, cl_max: f64) -> Result<f64, VehicleError> {
        let peak_at = |centre: f64| {
            let mut w = *wing;
            w.stall_centre_rad = centre;
            peak_lift(&w).1
        };
        let (mut lo, mut hi) = (0.0_f64.to_radians(), 40.0_f64.to_radians());
        if peak_at(hi) < cl_max || peak_at(lo) > cl_max {
            return Err(self.fail(
                "aero.cl_max",
                cl_max,
                "cannot be reached by this lift curve below 40 deg: lower it or raise the lift slope",
            ));
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if peak_at(mid) < cl_max {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(0.5 * (lo + hi))
    }

    fn output(&self, field: &str, v: i64) -> Result<u8, VehicleError> {
        u8::try_from(v)
            .ok()
            .filter(|o| (5..=16).contains(o))
            .ok_or_else(|| {
                self.fail(
                    field,
                    v,
                    "must be a servo output from 5 to 16 (1-4 are the lift rotors)",
                )
            })
    }

    fn surfaces(&self, s: &SurfacesFile) -> Result<Surfaces, VehicleError> {
        let r = |f: &str, v: f64, lo: f64, hi: f64| {
            self.range(&format!("aero.surfaces.{f}"), v, lo, false, hi)
        };
        Ok(Surfaces {
            max_rad: r("max_deg", s.max_deg, 1.0, 60.0)?.to_radians(),
            rate_radps: r("rate_dps", s.rate_dps, 1.0, 5000.0)?.to_radians(),
            c_roll_aileron_per_rad: r(
                "c_roll_aileron_per_rad",
                s.c_roll_aileron_per_rad,
                0.0,
                2.0,
            )?,
            c_pitch_elevator_per_rad: r(
                "c_pitch_elevator_per_rad",
                s.c_pitch_elevator_per_rad,
                0.0,
                5.0,
            )?,
            c_yaw_rudder_per_rad: r("c_yaw_rudder_per_rad", s.c_yaw_rudder_per_rad, 0.0, 2.0)?,
            c_side_rudder_per_rad: r("c_side_rudder_per_rad", s.c_side_rudder_per_rad, -2.0, 2.0)?,
            outputs: [
                self.output("aero.surfaces.aileron_output", s.aileron_output)?,
                self.output("aero.surfaces.elevator_output", s.elevator_output)?,
                self.output("aero.surfaces.rudder_output", s.rudder_output)?,
            ],
        })
    }

    fn pusher(&self, p: &PusherFile) -> Result<Pusher, VehicleError> {
        let r = |f: &str, v: f64, lo: f64, hi: f64| {
            self.range(&format!("aero.pusher.{f}"), v, lo, false, hi)
        };
        Ok(Pusher {
            output: self.output("aero.pusher.output", p.output)?,
            diameter_m: r("diameter_m", p.diameter_m, 0.01, 5.0)?,
            c_thrust_0: r("c_thrust_0", p.c_thrust_0, 0.0, 1.0)?,
            advance_ratio_zero: self.range(
                "aero.pusher.advance_ratio_zero",
                p.advance_ratio_zero,
                0.0,
                true,
                5.0,
            )?,
            c_torque_0: r("c_torque_0", p.c_torque_0, 0.0, 1.0)?,
            speed_max_radps: self.range(
                "aero.pusher.speed_max_radps",
                p.speed_max_radps,
                0.0,
                true,
                10_000.0,
            )?,
            time_constant_s: r("time_constant_s", p.time_constant_s, 0.0, 5.0)?,
            position_m: self.vector("aero.pusher.position_m", p.position_m, 10.0)?,
        })
    }

    /// The pusher and the three surfaces each on their own output, none a station's.
    fn outputs_free(
        &self,
        s: &Surfaces,
        p: &Pusher,
        stations: &[StationInfo],
    ) -> Result<(), VehicleError> {
        let mut seen: BTreeSet<u8> = stations.iter().map(|st| st.servo_output).collect();
        let named = [
            ("aero.pusher.output", p.output),
            ("aero.surfaces.aileron_output", s.outputs[0]),
            ("aero.surfaces.elevator_output", s.outputs[1]),
            ("aero.surfaces.rudder_output", s.outputs[2]),
        ];
        for (field, o) in named {
            if !seen.insert(o) {
                return Err(self.fail(
                    field,
                    o,
                    "must differ from every station's output and the other aero outputs",
                ));
            }
        }
        Ok(())
    }
}
