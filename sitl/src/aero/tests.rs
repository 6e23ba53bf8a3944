use approx::assert_relative_eq;
use proptest::prelude::*;

use super::trim::{TrimKind, trim};
use super::*;
use crate::airframe::Vehicle;

fn paper_aero() -> (Vehicle, AeroParams) {
    let v = Vehicle::paper();
    let a = v.aero.expect("paper.toml has [aero]");
    (v, a)
}

fn body(v: &Vehicle, a: &AeroParams) -> AeroBody {
    AeroBody {
        params: *a,
        actuators: AeroActuators::default(),
        payload: v.payload_drag(v.all_stations()),
        centre_m: Vector3::zeros(),
        rotor_hubs_m: v.rotors.rotors.map(|r| r.position_m),
    }
}

#[test]
fn the_wing_is_the_one_derived_by_hand() {
    let (_, a) = paper_aero();
    let w = &a.wing;
    // S = 2 m g / (ρ V_s² C_L,max) with m = 36.47 kg, V_s = 16 m/s, C_L,max = 1.3.
    let s = 2.0 * 36.47 * 9.81 / (1.225 * 16.0 * 16.0 * 1.3);
    assert_relative_eq!(w.area_m2, s, max_relative = 1e-9);
    assert_relative_eq!(w.span_m, (7.0 * s).sqrt(), max_relative = 1e-9);
    // Helmbold by hand: k = 6 / (7π) = 0.27284, 6 / (√(1 + k²) + k) = 6 / 1.30939 = 4.5823.
    assert_relative_eq!(w.c_lift_alpha_per_rad, 4.5823, epsilon = 1e-3);
    // Elliptic-wing limit of Helmbold (large A): a0 / (1 + a0 / πA), a cross-check at A = 30.
    let big = lift_slope_3d(6.0, 30.0);
    assert_relative_eq!(
        big,
        6.0 / (1.0 + 6.0 / (std::f64::consts::PI * 30.0)),
        max_relative = 3e-3
    );
    assert_relative_eq!(w.c_lift_0, 4.5823 * 3.0_f64.to_radians(), epsilon = 1e-4);
}

#[test]
fn the_model_stalls_at_the_stated_speed() {
    let (_, a) = paper_aero();
    assert_relative_eq!(a.stall_speed_at(36.47, 9.81), 16.0, max_relative = 1e-4);
    let (alpha, cl) = peak_lift(&a.wing);
    assert_relative_eq!(cl, 1.3, max_relative = 1e-4);
    // Past the peak the lift falls (a stall), and at 90° the wing is a flat plate (no lift,
    // drag 2 + C_D0).
    assert!(a.wing.lift_coefficient(alpha + 0.1, 0.0) < 0.9 * cl);
    let ninety = std::f64::consts::FRAC_PI_2;
    assert!(a.wing.lift_coefficient(ninety, 0.0).abs() < 1e-6);
    assert_relative_eq!(
        a.wing.drag_coefficient(ninety, 0.0),
        2.0 + a.wing.c_drag_0,
        epsilon = 1e-6
    );
}

#[test]
fn the_best_glide_ratio_is_the_parabolic_polars() {
    let (_, a) = paper_aero();
    let w = &a.wing;
    // Closed form of C_D = C_D0 + C_L² / (π e A): (L/D)max = ½ √(π e A / C_D0) = 10.48.
    let closed = 0.5 * (std::f64::consts::PI * 0.8 * 7.0 / 0.04_f64).sqrt();
    let best = (0..2000)
        .map(|i| f64::from(i) * 1e-4)
        .map(|al| w.lift_coefficient(al, 0.0) / w.drag_coefficient(al, 0.0))
        .fold(0.0, f64::max);
    // The stall blend is not quite zero at the best-glide angle (7.5°): within 2 %.
    assert_relative_eq!(best, closed, max_relative = 0.02);
}

#[test]
fn level_trim_at_cruise_is_the_design_point() {
    let (v, a) = paper_aero();
    let t = trim(&body(&v, &a), 36.47, 9.81, 24.0, TrimKind::Level).expect("trims");
    // C_L = 0.578 → α = (0.578 − 0.240) / 4.578 = 4.2° (the elevator's lift moves it a little).
    assert!((t.alpha_rad.to_degrees() - 4.2).abs() < 0.4, "{t:?}");
    assert!(t.elevator_rad.abs() < 3f64.to_radians(), "{t:?}");
    // Thrust = drag: q̄ S C_D plus the payloads' drag, C_D = 0.04 + C_L² / (π 0.8 · 7).
    let cl = 2.0 * 36.47 * 9.81 / (1.225 * 576.0 * a.wing.area_m2);
    let cd = 0.04 + cl * cl / (std::f64::consts::PI * 0.8 * 7.0);
    let qbar = 0.5 * 1.225 * 576.0;
    let drag = qbar * (a.wing.area_m2 * cd + 0.012);
    assert_relative_eq!(t.thrust_n, drag, max_relative = 0.03);
    assert!((0.3..0.9).contains(&t.throttle), "{t:?}");
    // Below the stall speed there is no level trim.
    assert!(trim(&body(&v, &a), 36.47, 9.81, 14.0, TrimKind::Level).is_none());
}

#[test]
fn glide_trim_is_the_lift_to_drag_angle() {
    let (v, a) = paper_aero();
    let mut b = body(&v, &a);
    b.payload = PayloadDrag::default();
    let t = trim(&b, 36.47, 9.81, 22.0, TrimKind::Glide).expect("trims");
    let cl = a.wing.lift_coefficient(t.alpha_rad, t.elevator_rad);
    let cd = a.wing.drag_coefficient(t.alpha_rad, t.elevator_rad);
    // A steady glide: tan γ = −D / L.
    assert_relative_eq!(t.gamma_rad.tan(), -cd / cl, max_relative = 1e-6);
    assert!(t.gamma_rad < 0.0);
}

#[test]
fn surfaces_move_at_their_rate_and_stop_at_their_limits() {
    let (_, a) = paper_aero();
    let mut pwm = [None; 16];
    pwm[5] = Some(2000); // aileron full right
    pwm[6] = Some(1000); // elevator full down
    pwm[4] = Some(2000); // pusher full
    let t = a.targets(&pwm);
    assert_relative_eq!(t.surfaces_rad.x, 25f64.to_radians(), epsilon = 1e-12);
    assert_relative_eq!(t.surfaces_rad.y, -25f64.to_radians(), epsilon = 1e-12);
    assert_eq!(t.surfaces_rad.z, 0.0);
    let mut act = AeroActuators::default();
    act = a.advance(&act, &t, 0.05);
    // 200°/s for 50 ms: 10°.
    assert_relative_eq!(act.surfaces_rad.x, 10f64.to_radians(), epsilon = 1e-12);
    for _ in 0..100 {
        act = a.advance(&act, &t, 0.01);
    }
    assert_relative_eq!(act.surfaces_rad.x, 25f64.to_radians(), epsilon = 1e-12);
    assert_relative_eq!(
        act.pusher_speed_radps,
        690.0 * (1.0 - (-10.5f64).exp()),
        max_relative = 1e-9
    );
}

#[test]
fn controls_act_in_their_stated_sense() {
    let (v, a) = paper_aero();
    let mut b = body(&v, &a);
    let air = Vector3::new(24.0, 0.0, 24.0 * 0.07);
    let zero = wing_wrench(&a, &b.actuators, &air, &Vector3::zeros()).1;
    for (k, axis) in [(0, 0), (1, 1), (2, 2)] {
        b.actuators.surfaces_rad = Vector3::zeros();
        b.actuators.surfaces_rad[k] = 0.1;
        let m = wing_wrench(&a, &b.actuators, &air, &Vector3::zeros()).1;
        assert!(m[axis] > zero[axis], "surface {k}");
    }
    // Roll, pitch and yaw rates are damped.
    let b0 = AeroActuators::default();
    for axis in 0..3 {
        let mut rate = Vector3::zeros();
        rate[axis] = 0.5;
        let m = wing_wrench(&a, &b0, &air, &rate).1;
        assert!(m[axis] < zero[axis], "axis {axis}");
    }
}

#[test]
fn the_pusher_thrust_falls_with_advance_ratio() {
    let (_, a) = paper_aero();
    let p = &a.pusher;
    let (t0, q0) = p.thrust_torque(1.225, 690.0, 0.0);
    let n = 690.0 / std::f64::consts::TAU;
    assert_relative_eq!(
        t0,
        1.225 * n * n * 0.56f64.powi(4) * 0.12,
        max_relative = 1e-12
    );
    assert!(q0 > 0.0);
    let (t24, _) = p.thrust_torque(1.225, 690.0, 24.0);
    let j = 24.0 / (n * 0.56);
    assert_relative_eq!(t24, t0 * (1.0 - j / 1.2), max_relative = 1e-12);
    // Past J0 the propeller makes no thrust.
    assert_eq!(p.thrust_torque(1.225, 100.0, 60.0).0, 0.0);
}

proptest! {
    #[test]
    fn the_wrench_is_finite_for_any_motion(
        v in proptest::array::uniform3(-200.0f64..200.0),
        w in proptest::array::uniform3(-50.0f64..50.0),
        s in proptest::array::uniform3(-1.0f64..1.0),
        n in 0.0f64..700.0,
        rotors in proptest::array::uniform4(0.0f64..20.0),
    ) {
        let (veh, a) = paper_aero();
        let mut b = body(&veh, &a);
        b.actuators = AeroActuators { surfaces_rad: Vector3::from(s) * a.surfaces.max_rad, pusher_speed_radps: n };
        let (f, m) = wrench(&b, &Vector3::from(v), &Vector3::from(w), &rotors);
        prop_assert!(f.iter().chain(m.iter()).all(|x| x.is_finite()));
        // The air never adds energy to a body without a pusher: with it stopped, the force's
        // power on the motion is negative (drag) or zero.
        b.actuators.pusher_speed_radps = 0.0;
        let (f, _) = wrench(&b, &Vector3::from(v), &Vector3::zeros(), &rotors);
        prop_assert!(f.dot(&Vector3::from(v)) <= 1e-9);
    }

    #[test]
    fn the_wing_without_trigonometry_is_the_wing_in_its_angles(
        v in proptest::array::uniform3(-200.0f64..200.0),
        w in proptest::array::uniform3(-50.0f64..50.0),
        s in proptest::array::uniform3(-1.0f64..1.0),
    ) {
        // wing_wrench takes α's and β's sines and cosines from the air velocity's components;
        // here the same wing in its angles (air_angles, then sin, cos), as it was written.
        let (_, a) = paper_aero();
        let act = AeroActuators { surfaces_rad: Vector3::from(s) * a.surfaces.max_rad, pusher_speed_radps: 0.0 };
        let (v, w) = (Vector3::from(v), Vector3::from(w));
        let (f, m) = wing_wrench(&a, &act, &v, &w);
        let (alpha, beta, va) = air_angles(&v);
        prop_assume!(va > 1e-3);
        let (wing, sf) = (&a.wing, &a.surfaces);
        let rho = a.air_density_kgpm3;
        let qbar_s = 0.5 * rho * va * va * wing.area_m2;
        let qbar_xz_s = 0.5 * rho * (v.x * v.x + v.z * v.z) * wing.area_m2;
        let (cl, cd, cm) = wing.coefficients(alpha, act.surfaces_rad.y);
        let (sa, ca) = alpha.sin_cos();
        let cy = wing.c_side_beta * beta.sin() + sf.c_side_rudder_per_rad * act.surfaces_rad.z;
        let f_ref = Vector3::new(sa, 0.0, -ca) * (qbar_xz_s * cl) - Vector3::new(ca, 0.0, sa) * (qbar_xz_s * cd)
            + Vector3::new(0.0, qbar_s * cy, 0.0);
        prop_assert!((f - f_ref).norm() <= 1e-9 * (1.0 + f_ref.norm()), "{} vs {}", f, f_ref);
        let pitch_ref = qbar_xz_s * wing.chord_m * (cm + sf.c_pitch_elevator_per_rad * act.surfaces_rad.y)
            + 0.25 * rho * va * wing.area_m2 * wing.chord_m * wing.chord_m * wing.c_pitch_q * w.y;
        prop_assert!((m.y - pitch_ref).abs() <= 1e-9 * (1.0 + pitch_ref.abs()), "{} vs {}", m.y, pitch_ref);
    }
}

#[test]
#[ignore = "prints the trim table (cargo test -p sitl print_trims -- --ignored --nocapture)"]
fn print_trims() {
    let (v, a) = paper_aero();
    for speed in [17.0, 19.0, 21.0, 24.0, 28.0, 32.0] {
        for mass in [36.47, 34.47, 32.47] {
            if let Some(t) = trim(&body(&v, &a), mass, 9.81, speed, TrimKind::Level) {
                println!(
                    "V {speed} m {mass}: alpha {:.2} deg elev {:.2} deg throttle {:.3} thrust {:.1}",
                    t.alpha_rad.to_degrees(),
                    t.elevator_rad.to_degrees(),
                    t.throttle,
                    t.thrust_n
                );
            }
        }
    }
    if let Some(t) = trim(&body(&v, &a), 36.47, 9.81, 24.0, TrimKind::Glide) {
        println!(
            "glide 24: gamma {:.2} deg sink {:.2}",
            t.gamma_rad.to_degrees(),
            -24.0 * t.gamma_rad.sin()
        );
    }
}

proptest! {
    #[test]
    fn the_coefficients_at_once_are_the_three_functions(alpha in -3.2f64..3.2, de in -0.5f64..0.5) {
        let (_, a) = paper_aero();
        let w = &a.wing;
        let (cl, cd, cm) = w.coefficients(alpha, de);
        prop_assert!((cl - w.lift_coefficient(alpha, de)).abs() < 1e-12);
        prop_assert!((cd - w.drag_coefficient(alpha, de)).abs() < 1e-12);
        prop_assert!((cm - w.pitch_static(alpha)).abs() < 1e-12);
    }
}
