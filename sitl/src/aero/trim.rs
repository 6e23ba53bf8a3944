//! Trim: the steady, wings-level flight the aerodynamic model allows at an airspeed, found
//! by Newton's method on the force and pitch-moment balance (an independent check of the
//! flight the controllers settle into).
//!
//! Level flight: unknowns angle of attack, elevator and pusher speed, flight path 0. Glide:
//! unknowns angle of attack, elevator and flight path, pusher stopped. The body pitch is
//! `θ = α + γ`, gravity in body axes `(−g sin θ, 0, g cos θ)`.

use nalgebra::{Matrix3, Vector3};

use super::{AeroActuators, AeroBody, wrench};

/// A trimmed, wings-level steady flight.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Trim {
    pub airspeed_mps: f64,
    pub alpha_rad: f64,
    pub pitch_rad: f64,
    /// Flight-path angle, positive climbing.
    pub gamma_rad: f64,
    pub elevator_rad: f64,
    pub pusher_speed_radps: f64,
    /// Pusher throttle 0..1 (speed over its maximum).
    pub throttle: f64,
    pub thrust_n: f64,
}

/// Which trim.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum TrimKind {
    /// Level flight under power.
    Level,
    /// Unpowered glide.
    Glide,
}

/// Residual of the balance: x force, z force, pitch moment (about `body.centre_m`).
fn residual(
    body: &AeroBody,
    mass_kg: f64,
    g: f64,
    va: f64,
    kind: TrimKind,
    x: &Vector3<f64>,
) -> Vector3<f64> {
    let (alpha, elevator, third) = (x.x, x.y, x.z);
    let (gamma, pusher) = match kind {
        TrimKind::Level => (0.0, third),
        TrimKind::Glide => (third, 0.0),
    };
    let theta = alpha + gamma;
    let mut b = *body;
    b.actuators = AeroActuators {
        surfaces_rad: Vector3::new(0.0, elevator, 0.0),
        pusher_speed_radps: pusher,
    };
    let v = Vector3::new(va * alpha.cos(), 0.0, va * alpha.sin());
    let (f, m) = wrench(&b, &v, &Vector3::zeros(), &[0.0; 4]);
    let weight = Vector3::new(-g * theta.sin(), 0.0, g * theta.cos()) * mass_kg;
    let total = f + weight;
    // Scale the moment to force-like numbers (per chord).
    Vector3::new(total.x, total.z, m.y / body.params.wing.chord_m)
}

/// Solves the trim at airspeed `va` for a body of `mass_kg`; `None` when Newton does not
/// converge (beyond the stall, or the pusher or the elevator cannot hold it).
#[must_use]
pub fn trim(body: &AeroBody, mass_kg: f64, g: f64, va: f64, kind: TrimKind) -> Option<Trim> {
    let pusher = &body.params.pusher;
    let mut x = match kind {
        TrimKind::Level => Vector3::new(0.05, 0.0, 0.5 * pusher.speed_max_radps),
        TrimKind::Glide => Vector3::new(0.05, 0.0, -0.1),
    };
    let scale = Vector3::new(
        1e-5,
        1e-5,
        if kind == TrimKind::Level { 1e-3 } else { 1e-5 },
    );
    for _ in 0..60 {
        let r = residual(body, mass_kg, g, va, kind, &x);
        if r.norm() < 1e-9 {
            return finish(body, va, kind, &x);
        }
        let mut jac = Matrix3::zeros();
        for k in 0..3 {
            let mut xp = x;
            xp[k] += scale[k];
            let rp = residual(body, mass_kg, g, va, kind, &xp);
            jac.set_column(k, &((rp - r) / scale[k]));
        }
        let dx = jac.lu().solve(&(-r))?;
        x += dx;
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    let r = residual(body, mass_kg, g, va, kind, &x);
    (r.norm() < 1e-6)
        .then(|| finish(body, va, kind, &x))
        .flatten()
}

fn finish(body: &AeroBody, va: f64, kind: TrimKind, x: &Vector3<f64>) -> Option<Trim> {
    let p = &body.params;
    let (gamma, pusher) = match kind {
        TrimKind::Level => (0.0, x.z),
        TrimKind::Glide => (x.z, 0.0),
    };
    let ok = x.x.abs() < p.wing.stall_centre_rad
        && x.y.abs() <= p.surfaces.max_rad
        && (0.0..=p.pusher.speed_max_radps).contains(&pusher);
    let thrust_n = p
        .pusher
        .thrust_torque(p.air_density_kgpm3, pusher, va * x.x.cos())
        .0;
    ok.then_some(Trim {
        airspeed_mps: va,
        alpha_rad: x.x,
        pitch_rad: x.x + gamma,
        gamma_rad: gamma,
        elevator_rad: x.y,
        pusher_speed_radps: pusher,
        throttle: pusher / p.pusher.speed_max_radps,
        thrust_n,
    })
}
