//! Forward flight: the wing, the control surfaces, the pusher, the lift rotors' drag in
//! forward flight and the payloads' own drag. Pure functions of the air-relative motion.
//!
//! Frames: FRD body axes; the aerodynamic reference point is the airframe reference point (the
//! CG with every payload on), so a release that moves the CG leaves the wing where it was and
//! the lift then acts off the new CG (the moment `(0 − c) × F` below).
//!
//! The wing (Beard & McLain, *Small Unmanned Aircraft*, ch. 4, the shape PX4's SIH and
//! ArduPilot's SIM_Plane use): with `α = atan2(w, u)`, `β = asin(v / V)`, `q̄ = ½ ρ V²`,
//! - lift `C_L = (1 − σ)(C_L0 + C_Lα α + C_Lδe δe) + σ · 2 sgn(α) sin²α cos α`, the stall a
//!   sigmoid `σ(α)` blending the linear curve into a flat plate;
//! - drag `C_D = C_D0 + (1 − σ) C_L,lin² / (π e A) + σ · 2 sin²α`;
//!   lift, drag and pitch act on the air in the wing's own plane (x-z: `q̄_xz = ½ ρ (u² + w²)`,
//!   drag along its direction), so a multicopter moving sideways does not see a wing's
//!   flat-plate drag;
//! - side force `C_Y = C_Yβ sin β + C_Yδr δr` on the whole `q̄` (`sin β`: at 90° of sideslip it
//!   is the fuselage's broadside drag, not a linear slope taken that far), and the lateral
//!   moments' β terms likewise in `sin β`;
//! - roll `C_l = C_lβ β + C_lp b p / 2V + C_lr b r / 2V + C_lδa δa`, pitch
//!   `C_m = (1 − σ)(C_m0 + C_mα α) − σ · 0.5 sgn(α) sin²α + C_mq c q / 2V + C_mδe δe`, yaw
//!   `C_n = C_nβ β + C_np b p / 2V + C_nr b r / 2V + C_nδr δr`; the rate terms written as
//!   `½ ρ V S b² C_lp p / 2` so that they vanish, not blow up, as V → 0.
//!
//! Sign conventions of the surfaces (normalised −1..1 on their servo outputs, PWM 1500 ± 500):
//! a positive aileron rolls right (+p), a positive elevator pitches the nose up (+q), a
//! positive rudder yaws the nose right (+r); every `C_·δ·` of the file is positive.
//!
//! The pusher: thrust `T = ρ n² D⁴ C_T(J)` along +x, `C_T = C_T0 (1 − J / J_0)` (zero beyond
//! `J_0`), `J = V_x / (n D)`, `n` in rev/s; its reaction torque `Q = ρ n² D⁵ C_Q0` about −x.
//! Lift rotors in forward flight: each rotor's in-plane drag `F = −k_rd ω v_plane` at its hub
//! (the H-force, linear in rotor speed as in PX4's Gazebo rotor model).

use nalgebra::{Matrix3, Vector3};

/// The wing's coefficients (derived at load from the file's design speeds; see
/// `sitl/vehicles/paper.toml`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Wing {
    pub area_m2: f64,
    pub span_m: f64,
    pub chord_m: f64,
    pub c_lift_0: f64,
    pub c_lift_alpha_per_rad: f64,
    /// Lift per radian of elevator (negative: a nose-up tail force pushes down).
    pub c_lift_elevator_per_rad: f64,
    /// The stall sigmoid's centre and sharpness.
    pub stall_centre_rad: f64,
    pub stall_sharpness_per_rad: f64,
    pub c_drag_0: f64,
    pub oswald: f64,
    pub c_pitch_0: f64,
    pub c_pitch_alpha_per_rad: f64,
    pub c_pitch_q: f64,
    pub c_side_beta: f64,
    pub c_roll_beta: f64,
    pub c_roll_p: f64,
    pub c_roll_r: f64,
    pub c_yaw_beta: f64,
    pub c_yaw_p: f64,
    pub c_yaw_r: f64,
}

impl Wing {
    #[must_use]
    pub fn aspect_ratio(&self) -> f64 {
        self.span_m * self.span_m / self.area_m2
    }

    /// The stall blend `σ(α)`: 0 on the linear curve, 1 a flat plate.
    #[must_use]
    pub fn stall_blend(&self, alpha_rad: f64) -> f64 {
        let (m, a0) = (self.stall_sharpness_per_rad, self.stall_centre_rad);
        let a = alpha_rad.clamp(-std::f64::consts::PI, std::f64::consts::PI);
        let e1 = (-m * (a - a0)).exp();
        let e2 = (m * (a + a0)).exp();
        ((1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))).clamp(0.0, 1.0)
    }

    /// The linear lift coefficient (before the stall blend).
    #[must_use]
    pub fn lift_linear(&self, alpha_rad: f64, elevator_rad: f64) -> f64 {
        self.c_lift_0
            + self.c_lift_alpha_per_rad * alpha_rad
            + self.c_lift_elevator_per_rad * elevator_rad
    }

    #[must_use]
    pub fn lift_coefficient(&self, alpha_rad: f64, elevator_rad: f64) -> f64 {
        let s = self.stall_blend(alpha_rad);
        let (sa, ca) = alpha_rad.sin_cos();
        (1.0 - s) * self.lift_linear(alpha_rad, elevator_rad) + s * 2.0 * sa.signum() * sa * sa * ca
    }

    #[must_use]
    pub fn drag_coefficient(&self, alpha_rad: f64, elevator_rad: f64) -> f64 {
        let s = self.stall_blend(alpha_rad);
        let cl = self.lift_linear(alpha_rad, elevator_rad);
        let sa = alpha_rad.sin();
        let induced = cl * cl / (std::f64::consts::PI * self.oswald * self.aspect_ratio());
        self.c_drag_0 + (1.0 - s) * induced + s * 2.0 * sa * sa
    }

    /// Lift, drag and static pitch coefficients at once (one stall blend, one sin/cos: the
    /// plant's hot path); the same values as the three functions.
    #[must_use]
    pub fn coefficients(&self, alpha_rad: f64, elevator_rad: f64) -> (f64, f64, f64) {
        let (sa, ca) = alpha_rad.sin_cos();
        self.coefficients_at(alpha_rad, sa, ca, elevator_rad)
    }

    /// [`Wing::coefficients`] with α's sine and cosine known (from the air velocity's
    /// components: no trigonometry).
    #[must_use]
    pub fn coefficients_at(
        &self,
        alpha_rad: f64,
        sa: f64,
        ca: f64,
        elevator_rad: f64,
    ) -> (f64, f64, f64) {
        let s = self.stall_blend(alpha_rad);
        let cl_lin = self.lift_linear(alpha_rad, elevator_rad);
        let sa2 = sa * sa;
        let cl = (1.0 - s) * cl_lin + s * 2.0 * sa.signum() * sa2 * ca;
        let induced = cl_lin * cl_lin / (std::f64::consts::PI * self.oswald * self.aspect_ratio());
        let cd = self.c_drag_0 + (1.0 - s) * induced + s * 2.0 * sa2;
        let cm = (1.0 - s) * (self.c_pitch_0 + self.c_pitch_alpha_per_rad * alpha_rad)
            - s * 0.5 * sa.signum() * sa2;
        (cl, cd, cm)
    }

    /// The static pitch coefficient (no rate, no elevator).
    #[must_use]
    pub fn pitch_static(&self, alpha_rad: f64) -> f64 {
        let s = self.stall_blend(alpha_rad);
        let sa = alpha_rad.sin();
        (1.0 - s) * (self.c_pitch_0 + self.c_pitch_alpha_per_rad * alpha_rad)
            - s * 0.5 * sa.signum() * sa * sa
    }
}

/// Ailerons, elevator and rudder: limits, rates, effectiveness and their servo outputs.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Surfaces {
    pub max_rad: f64,
    pub rate_radps: f64,
    pub c_roll_aileron_per_rad: f64,
    pub c_pitch_elevator_per_rad: f64,
    pub c_yaw_rudder_per_rad: f64,
    pub c_side_rudder_per_rad: f64,
    /// Servo outputs (1-based) of aileron, elevator, rudder.
    pub outputs: [u8; 3],
}

/// The pusher propeller.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Pusher {
    /// Servo output (1-based) whose PWM 1000..2000 is its throttle 0..1 (speed ∝ throttle).
    pub output: u8,
    pub diameter_m: f64,
    pub c_thrust_0: f64,
    pub advance_ratio_zero: f64,
    pub c_torque_0: f64,
    pub speed_max_radps: f64,
    pub time_constant_s: f64,
    pub position_m: Vector3<f64>,
}

impl Pusher {
    /// Thrust (N, along +x) and reaction torque magnitude (N m) at `speed_radps` with the air
    /// coming at `vx_air_mps` along the body x axis.
    #[must_use]
    pub fn thrust_torque(&self, rho: f64, speed_radps: f64, vx_air_mps: f64) -> (f64, f64) {
        let n = speed_radps.max(0.0) / std::f64::consts::TAU;
        if n <= 0.0 {
            return (0.0, 0.0);
        }
        let d = self.diameter_m;
        let j = vx_air_mps.max(0.0) / (n * d);
        let ct = self.c_thrust_0 * (1.0 - j / self.advance_ratio_zero).max(0.0);
        let n2 = rho * n * n;
        (n2 * d.powi(4) * ct, n2 * d.powi(5) * self.c_torque_0)
    }
}

/// Everything forward flight adds to a vehicle.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AeroParams {
    pub air_density_kgpm3: f64,
    /// The design speeds the wing was derived from (what `vehicle` reports beside the model's).
    pub cruise_speed_mps: f64,
    pub stall_speed_mps: f64,
    /// The mass the wing was sized for (every payload on).
    pub design_mass_kg: f64,
    pub wing: Wing,
    pub surfaces: Surfaces,
    pub pusher: Pusher,
    /// In-plane drag of a lift rotor per rad/s of its speed and m/s of in-plane air speed.
    pub rotor_drag_nspm_per_radps: f64,
}

/// The surfaces' deflections and the pusher's speed (integrated by the plant, held over a step).
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct AeroActuators {
    /// Aileron, elevator, rudder.
    pub surfaces_rad: Vector3<f64>,
    pub pusher_speed_radps: f64,
}

/// Where the surfaces and the pusher are asked to go.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct AeroTargets {
    pub surfaces_rad: Vector3<f64>,
    pub pusher_speed_radps: f64,
}

impl AeroParams {
    /// The targets a set of servo PWMs asks for (an output not driven: centred, pusher off).
    #[must_use]
    pub fn targets(&self, servo_pwm_us: &[Option<u16>]) -> AeroTargets {
        let pwm = |o: u8| {
            usize::from(o)
                .checked_sub(1)
                .and_then(|i| servo_pwm_us.get(i).copied().flatten())
        };
        let s = &self.surfaces;
        let surface = |o: u8| {
            pwm(o).map_or(0.0, |p| {
                ((f64::from(p) - 1500.0) / 500.0).clamp(-1.0, 1.0) * s.max_rad
            })
        };
        let throttle = pwm(self.pusher.output)
            .map_or(0.0, |p| ((f64::from(p) - 1000.0) / 1000.0).clamp(0.0, 1.0));
        AeroTargets {
            surfaces_rad: Vector3::new(
                surface(s.outputs[0]),
                surface(s.outputs[1]),
                surface(s.outputs[2]),
            ),
            pusher_speed_radps: throttle * self.pusher.speed_max_radps,
        }
    }

    /// Moves the actuators `h_s` towards their targets: the surfaces at their rate limit, the
    /// pusher with its first-order lag (exact over the step).
    #[must_use]
    pub fn advance(&self, a: &AeroActuators, t: &AeroTargets, h_s: f64) -> AeroActuators {
        let max_move = self.surfaces.rate_radps * h_s;
        let surfaces_rad = (t.surfaces_rad - a.surfaces_rad).map(|d| d.clamp(-max_move, max_move))
            + a.surfaces_rad;
        let tau = self.pusher.time_constant_s;
        let k = if tau > 0.0 {
            1.0 - (-h_s / tau).exp()
        } else {
            1.0
        };
        AeroActuators {
            surfaces_rad,
            pusher_speed_radps: a.pusher_speed_radps
                + k * (t.pusher_speed_radps - a.pusher_speed_radps),
        }
    }

    /// Stall speed of the model at `mass_kg`: `√(2 m g / ρ S C_L,max)` with the model's own peak
    /// lift coefficient (found on its curve).
    #[must_use]
    pub fn stall_speed_at(&self, mass_kg: f64, gravity_mps2: f64) -> f64 {
        let cl_max = peak_lift(&self.wing).1;
        (2.0 * mass_kg * gravity_mps2 / (self.air_density_kgpm3 * self.wing.area_m2 * cl_max))
            .sqrt()
    }
}

/// The angle of attack (rad) and value of the lift curve's peak, by a fine scan of 0..45°.
#[must_use]
pub fn peak_lift(w: &Wing) -> (f64, f64) {
    (0..=4500)
        .map(|i| f64::from(i) * 1e-4 * std::f64::consts::FRAC_PI_2)
        .map(|a| (a, w.lift_coefficient(a, 0.0)))
        .fold((0.0, f64::MIN), |b, x| if x.1 > b.1 { x } else { b })
}

/// Aerodynamic drag of the attached payloads: their summed drag area and its centre.
#[derive(Copy, Clone, Debug, PartialEq, Default)]
pub struct PayloadDrag {
    pub area_m2: f64,
    pub centre_m: Vector3<f64>,
}

/// What the aerodynamics need of the body besides its motion.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct AeroBody {
    pub params: AeroParams,
    pub actuators: AeroActuators,
    pub payload: PayloadDrag,
    /// The point moments are taken about (the CG, or the reference point without CG shift).
    pub centre_m: Vector3<f64>,
    pub rotor_hubs_m: [Vector3<f64>; 4],
}

/// Angle of attack, sideslip and airspeed of a body-axes air velocity.
#[must_use]
pub fn air_angles(v_air_frd_mps: &Vector3<f64>) -> (f64, f64, f64) {
    let va = v_air_frd_mps.norm();
    if va < 1e-9 {
        return (0.0, 0.0, 0.0);
    }
    let alpha = v_air_frd_mps.z.atan2(v_air_frd_mps.x);
    let beta = (v_air_frd_mps.y / va).clamp(-1.0, 1.0).asin();
    (alpha, beta, va)
}

/// Force and moment (about `body.centre_m`), FRD, of the air on the vehicle: wing, surfaces,
/// pusher, lift rotors and payloads. `v_ref_air_frd_mps` is the reference point's velocity
/// relative to the air, `rate_frd_rps` the body rates, `rotor_speed_radps` the lift rotors'.
#[must_use]
pub fn wrench(
    body: &AeroBody,
    v_ref_air_frd_mps: &Vector3<f64>,
    rate_frd_rps: &Vector3<f64>,
    rotor_speed_radps: &[f64; 4],
) -> (Vector3<f64>, Vector3<f64>) {
    let p = &body.params;
    let rho = p.air_density_kgpm3;
    let c = body.centre_m;
    let (mut force, mut moment) = wing_wrench(p, &body.actuators, v_ref_air_frd_mps, rate_frd_rps);
    // The wing's force acts at the reference point.
    moment += (-c).cross(&force);
    // Pusher.
    let (t, q) =
        p.pusher
            .thrust_torque(rho, body.actuators.pusher_speed_radps, v_ref_air_frd_mps.x);
    let f_pusher = Vector3::new(t, 0.0, 0.0);
    force += f_pusher;
    moment += (p.pusher.position_m - c).cross(&f_pusher) + Vector3::new(-q, 0.0, 0.0);
    // Lift rotors' in-plane drag.
    for (hub, w) in body.rotor_hubs_m.iter().zip(rotor_speed_radps) {
        let v_hub = v_ref_air_frd_mps + rate_frd_rps.cross(hub);
        let f = Vector3::new(v_hub.x, v_hub.y, 0.0) * (-p.rotor_drag_nspm_per_radps * w.abs());
        force += f;
        moment += (hub - c).cross(&f);
    }
    // Payloads.
    if body.payload.area_m2 > 0.0 {
        let v = v_ref_air_frd_mps + rate_frd_rps.cross(&body.payload.centre_m);
        let f = v * (-0.5 * rho * body.payload.area_m2 * v.norm());
        force += f;
        moment += (body.payload.centre_m - c).cross(&f);
    }
    (force, moment)
}

/// The wing and surfaces alone: force and moment about the reference point.
#[must_use]
pub fn wing_wrench(
    p: &AeroParams,
    act: &AeroActuators,
    v_air_frd_mps: &Vector3<f64>,
    rate_frd_rps: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let va = v_air_frd_mps.norm();
    if va < 1e-6 {
        return (Vector3::zeros(), Vector3::zeros());
    }
    let w = &p.wing;
    let s = &p.surfaces;
    let (da, de, dr) = (act.surfaces_rad.x, act.surfaces_rad.y, act.surfaces_rad.z);
    let rho = p.air_density_kgpm3;
    let qbar_s = 0.5 * rho * va * va * w.area_m2;
    let (u, wz) = (v_air_frd_mps.x, v_air_frd_mps.z);
    let v_xz = (u * u + wz * wz).sqrt();
    let qbar_xz_s = 0.5 * rho * v_xz * v_xz * w.area_m2;
    // α and β as [`air_angles`] gives them; their sines and cosines from the components
    // (the same to round-off, without sin, cos and asin at every step).
    let alpha = wz.atan2(u);
    let (sa, ca) = if v_xz > 0.0 {
        (wz / v_xz, u / v_xz)
    } else {
        (0.0, 1.0)
    };
    let (cl, cd, cm) = w.coefficients_at(alpha, sa, ca, de);
    let sb = (v_air_frd_mps.y / va).clamp(-1.0, 1.0);
    let cy = w.c_side_beta * sb + s.c_side_rudder_per_rad * dr;
    // Drag against the air in the x-z plane (its direction is (cos α, 0, sin α)).
    let force = Vector3::new(sa, 0.0, -ca) * (qbar_xz_s * cl)
        - Vector3::new(ca, 0.0, sa) * (qbar_xz_s * cd)
        + Vector3::new(0.0, qbar_s * cy, 0.0);
    let (b, ch) = (w.span_m, w.chord_m);
    // Rate damping: q̄ S b C_lp (b p / 2V) = ½ ρ V S b² C_lp p / 2.
    let damp = 0.25 * rho * va * w.area_m2;
    let (pr, qr, rr) = (rate_frd_rps.x, rate_frd_rps.y, rate_frd_rps.z);
    let roll = qbar_s * b * (w.c_roll_beta * sb + s.c_roll_aileron_per_rad * da)
        + damp * b * b * (w.c_roll_p * pr + w.c_roll_r * rr);
    let pitch =
        qbar_xz_s * ch * (cm + s.c_pitch_elevator_per_rad * de) + damp * ch * ch * w.c_pitch_q * qr;
    let yaw = qbar_s * b * (w.c_yaw_beta * sb + s.c_yaw_rudder_per_rad * dr)
        + damp * b * b * (w.c_yaw_p * pr + w.c_yaw_r * rr);
    (force, Vector3::new(roll, pitch, yaw))
}

/// The 3-D lift-curve slope of a wing of aspect ratio `ar` with a 2-D aerofoil slope `a0`
/// (Helmbold's equation, good for straight wings of any aspect ratio).
#[must_use]
pub fn lift_slope_3d(a0_per_rad: f64, ar: f64) -> f64 {
    let k = a0_per_rad / (std::f64::consts::PI * ar);
    a0_per_rad / ((1.0 + k * k).sqrt() + k)
}

/// Body-axes air velocity from NED velocity and wind.
#[must_use]
pub fn air_frd(
    body_to_ned: &Matrix3<f64>,
    vel_ned_mps: &Vector3<f64>,
    wind: &Vector3<f64>,
) -> Vector3<f64> {
    body_to_ned.transpose() * (vel_ned_mps - wind)
}

pub mod trim;

#[cfg(test)]
mod tests;
