//! The plant's physics against independent physics: the two rotational formulations against
//! each other, conservation laws, closed-form solutions, and the hover equilibrium.

use crate::common::{Lcg, hovering, paper};
use nalgebra::{Matrix3, SVector, UnitQuaternion, Vector3, Vector4};
use sitl::dynamics::{
    angular_accel_newton_euler, euler_accel_lagrange, euler_matrix, euler_rate_matrix,
    quaternion_matrix, quaternion_of_euler, quaternion_rate, unit_of_wxyz, wxyz,
};
use sitl::integrator::rk4;
use sitl::{ActuatorCommand, InitialState, Plant, Rotation, StationSet};

const H: f64 = 1e-3;

/// Integrates the Newton-Euler rotation: returns the attitude at every step.
fn run_newton_euler(
    inertia: &Matrix3<f64>,
    q0: UnitQuaternion<f64>,
    w0: Vector3<f64>,
    torque: Vector3<f64>,
    steps: usize,
) -> Vec<(UnitQuaternion<f64>, Vector3<f64>)> {
    let inv = inertia.try_inverse().expect("invertible");
    let mut x = SVector::<f64, 7>::zeros();
    x.fixed_rows_mut::<4>(0).copy_from(&wxyz(&q0));
    x.fixed_rows_mut::<3>(4).copy_from(&w0);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        x = rk4(&x, H, |x| {
            let q: Vector4<f64> = x.fixed_rows::<4>(0).into();
            let w: Vector3<f64> = x.fixed_rows::<3>(4).into();
            let mut d = SVector::<f64, 7>::zeros();
            d.fixed_rows_mut::<4>(0).copy_from(&quaternion_rate(&q, &w));
            d.fixed_rows_mut::<3>(4)
                .copy_from(&angular_accel_newton_euler(inertia, &inv, &w, &torque));
            d
        });
        let q: Vector4<f64> = x.fixed_rows::<4>(0).into();
        x.fixed_rows_mut::<4>(0).copy_from(&(q / q.norm()));
        out.push((
            unit_of_wxyz(&x.fixed_rows::<4>(0).into()),
            x.fixed_rows::<3>(4).into(),
        ));
    }
    out
}

/// Integrates the Euler-Lagrange rotation: attitude and body rate at every step.
fn run_lagrange(
    inertia: &Matrix3<f64>,
    eta0: Vector3<f64>,
    w0: Vector3<f64>,
    torque: Vector3<f64>,
    steps: usize,
) -> Vec<(UnitQuaternion<f64>, Vector3<f64>)> {
    let w = euler_rate_matrix(&eta0).0;
    let mut x = SVector::<f64, 6>::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&eta0);
    x.fixed_rows_mut::<3>(3)
        .copy_from(&(w.try_inverse().expect("regular") * w0));
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        x = rk4(&x, H, |x| {
            let e: Vector3<f64> = x.fixed_rows::<3>(0).into();
            let ed: Vector3<f64> = x.fixed_rows::<3>(3).into();
            let mut d = SVector::<f64, 6>::zeros();
            d.fixed_rows_mut::<3>(0).copy_from(&ed);
            d.fixed_rows_mut::<3>(3).copy_from(
                &euler_accel_lagrange(&e, &ed, inertia, &torque).expect("away from gimbal lock"),
            );
            d
        });
        let e: Vector3<f64> = x.fixed_rows::<3>(0).into();
        let ed: Vector3<f64> = x.fixed_rows::<3>(3).into();
        out.push((quaternion_of_euler(&e), euler_rate_matrix(&e).0 * ed));
    }
    out
}

fn tensors() -> [(&'static str, Matrix3<f64>); 2] {
    let v = paper();
    let right_released = v
        .mass_properties(StationSet::first(2).without(0))
        .inertia_cg_kgm2;
    [
        (
            "diagonal",
            Matrix3::from_diagonal(&Vector3::new(10.4292, 1.434, 11.8074)),
        ),
        ("full Table 1 (right released, about CG)", right_released),
    ]
}

#[test]
fn rotational_formulations_agree() {
    // Random tumbling starts and body torques, 10 s. The Euler form is singular at pitch ±90°,
    // so a case whose path comes within 20° of it is drawn again.
    let mut rng = Lcg(7);
    for (name, inertia) in tensors() {
        let mut accepted = 0;
        let mut drawn = 0;
        while accepted < 6 {
            drawn += 1;
            assert!(drawn < 200, "{name}: too few cases away from gimbal lock");
            let eta0 = Vector3::new(rng.sym(3.0), rng.sym(0.6), rng.sym(3.0));
            let w0 = rng.vec(1.0);
            let torque = rng.vec(0.3);
            let ne = run_newton_euler(&inertia, quaternion_of_euler(&eta0), w0, torque, 10_000);
            if ne
                .iter()
                .any(|(q, _)| q.euler_angles().1.abs() > 70f64.to_radians())
            {
                continue;
            }
            accepted += 1;
            let el = run_lagrange(&inertia, eta0, w0, torque, 10_000);
            let worst = ne
                .iter()
                .zip(&el)
                .map(|((a, _), (b, _))| a.angle_to(b))
                .fold(0.0, f64::max);
            let worst_rate = ne
                .iter()
                .zip(&el)
                .map(|((_, a), (_, b))| (a - b).norm())
                .fold(0.0, f64::max);
            assert!(worst < 1e-8, "{name}: attitudes differ by {worst:e} rad");
            assert!(
                worst_rate < 1e-7,
                "{name}: rates differ by {worst_rate:e} rad/s"
            );
        }
    }
}

#[test]
fn plant_formulations_agree_with_rotors_and_translation() {
    // The whole plant, both formulations, asymmetric rotor speeds and a release mid-way.
    let mut results = Vec::new();
    for rotation in [Rotation::NewtonEuler, Rotation::EulerLagrange] {
        let mut v = paper();
        v.rotation = rotation;
        let (mut plant, cmd) = hovering(v);
        let mut cmd = cmd;
        cmd.rotor_speed_radps[0] *= 1.002;
        cmd.rotor_speed_radps[2] *= 0.999;
        let mut states = Vec::new();
        for i in 0..4000 {
            let c = if i >= 2000 {
                cmd.with_servo(9, 1900)
            } else {
                cmd
            };
            states.push(plant.step(&c, 1000));
        }
        results.push(states);
    }
    let (ne, el) = (&results[0], &results[1]);
    let mut worst_att: f64 = 0.0;
    let mut worst_pos: f64 = 0.0;
    for (a, b) in ne.iter().zip(el) {
        worst_att = worst_att.max(a.attitude.angle_to(&b.attitude));
        worst_pos = worst_pos.max((a.pos_ned_m - b.pos_ned_m).norm());
    }
    let last = ne.last().expect("states");
    // The vehicle really moved and turned.
    assert!(
        last.attitude.angle() > 0.1,
        "attitude {}",
        last.attitude.angle()
    );
    assert!(worst_att < 1e-8, "attitude difference {worst_att:e}");
    assert!(worst_pos < 1e-7, "position difference {worst_pos:e}");
}

#[test]
fn torque_free_motion_conserves_momentum_and_energy() {
    for (name, inertia) in tensors() {
        // Newton-Euler: a general tumble, 60 s.
        let w0 = Vector3::new(0.4, 0.9, -0.3);
        let q0 = quaternion_of_euler(&Vector3::new(0.2, -0.3, 1.0));
        let path = run_newton_euler(&inertia, q0, w0, Vector3::zeros(), 60_000);
        let h = |q: &UnitQuaternion<f64>, w: &Vector3<f64>| q * (inertia * w);
        let e = |w: &Vector3<f64>| 0.5 * w.dot(&(inertia * w));
        let (h0, e0) = (h(&q0, &w0), e(&w0));
        for (q, w) in &path {
            assert!(
                (h(q, w) - h0).norm() / h0.norm() < 1e-9,
                "{name}: NE momentum drifts"
            );
            assert!((e(w) - e0).abs() / e0 < 1e-9, "{name}: NE energy drifts");
        }
        // Euler-Lagrange: a spin about the major axis (stable, stays clear of ±90° pitch).
        let w0 = Vector3::new(0.05, -0.04, 1.0);
        let eta0 = Vector3::new(0.1, 0.2, 0.0);
        let path = run_lagrange(&inertia, eta0, w0, Vector3::zeros(), 60_000);
        let q0 = quaternion_of_euler(&eta0);
        let (h0, e0) = (h(&q0, &w0), e(&w0));
        for (q, w) in &path {
            assert!(
                (h(q, w) - h0).norm() / h0.norm() < 1e-9,
                "{name}: EL momentum drifts"
            );
            assert!((e(w) - e0).abs() / e0 < 1e-9, "{name}: EL energy drifts");
        }
    }
}

#[test]
fn euler_lagrange_rotation_matrix_is_the_quaternion_one() {
    let eta = Vector3::new(0.5, -0.2, 2.0);
    assert!(
        (euler_matrix(&eta) - quaternion_matrix(&wxyz(&quaternion_of_euler(&eta)))).norm() < 1e-14
    );
}

/// Round-off only: the hover speeds balance the torques to about 1e-14 N m (the last bit of
/// k w^2 at 317 rad/s), which tilts the body by nothing one could measure; over 60 s that is
/// tens of nanometres of drift.
#[test]
fn hover_holds_to_a_micrometre_for_60_s() {
    for rotation in [Rotation::NewtonEuler, Rotation::EulerLagrange] {
        let mut v = paper();
        v.rotation = rotation;
        let (mut plant, cmd) = hovering(v);
        let start = plant.state().pos_ned_m;
        let mut worst: f64 = 0.0;
        for _ in 0..60_000 {
            let s = plant.step(&cmd, 1000);
            worst = worst.max((s.pos_ned_m - start).norm());
        }
        assert!(worst < 1e-6, "{rotation:?}: drifted {worst:e} m");
    }
}

#[test]
fn free_fall_matches_half_g_t_squared() {
    let v = paper();
    let g = v.gravity_mps2;
    let mut plant = Plant::with_initial(
        v,
        InitialState::at_rest(Vector3::new(0.0, 0.0, -1000.0), [0.0; 4]),
    );
    let cmd = ActuatorCommand::rotors([0.0; 4]);
    for i in 1..=10_000u64 {
        let s = plant.step(&cmd, 1000);
        let t = i as f64 * 1e-3;
        let expect = -1000.0 + 0.5 * g * t * t;
        assert!(
            (s.pos_ned_m.z - expect).abs() < 1e-9,
            "t {t}: {} vs {expect}",
            s.pos_ned_m.z
        );
        assert!((s.vel_ned_mps.z - g * t).abs() < 1e-9);
        assert!(
            s.specific_force_frd_mps2.norm() < 1e-12,
            "free fall reads zero g"
        );
    }
}

#[test]
fn quadratic_drag_fall_matches_tanh_solution() {
    // m dv/dt = m g − c v²  ⇒  v(t) = v_t tanh(g t / v_t), v_t = √(m g / c).
    let mut v = paper();
    v.drag_kgpm = 0.5;
    let (m, g) = (v.mass_properties(v.all_stations()).mass_kg, v.gravity_mps2);
    let vt = (m * g / v.drag_kgpm).sqrt();
    let mut plant = Plant::with_initial(
        v,
        InitialState::at_rest(Vector3::new(0.0, 0.0, -1e5), [0.0; 4]),
    );
    let cmd = ActuatorCommand::rotors([0.0; 4]);
    for i in 1..=30_000u64 {
        let s = plant.step(&cmd, 1000);
        let t = i as f64 * 1e-3;
        let expect = vt * (g * t / vt).tanh();
        assert!(
            (s.vel_ned_mps.z - expect).abs() < 1e-9,
            "t {t}: {} vs {expect}",
            s.vel_ned_mps.z
        );
    }
}

#[test]
fn constant_wind_drags_the_vehicle_to_wind_speed() {
    // In hover, a north wind w and drag c: m dv/dt = c (w − v)², so
    // w − v(t) = 1 / (1/w + c t / m), and nothing moves sideways or vertically.
    let mut v = paper();
    v.drag_kgpm = 2.0;
    let w = 5.0;
    v.wind.velocity_ned_mps = Vector3::new(w, 0.0, 0.0);
    let m = v.mass_properties(v.all_stations()).mass_kg;
    let c = v.drag_kgpm;
    let (mut plant, cmd) = hovering(v);
    for i in 1..=60_000u64 {
        let s = plant.step(&cmd, 1000);
        let t = i as f64 * 1e-3;
        let expect = w - 1.0 / (1.0 / w + c * t / m);
        // 1e-8 m/s: the RK4 error and the round-off tilt of the hover (see the hover test).
        assert!(
            (s.vel_ned_mps.x - expect).abs() < 1e-8,
            "t {t}: {} vs {expect}",
            s.vel_ned_mps.x
        );
        // Sideways and vertically: round-off only (see the hover test).
        assert!(s.vel_ned_mps.y.abs() < 1e-9 && (s.pos_ned_m.z + 50.0).abs() < 1e-6);
    }
}

#[test]
fn motor_lag_is_first_order() {
    let v = paper();
    let tau = v.rotors.time_constant_s;
    assert!(tau > 0.0);
    // On the ground (the rotor-only path) and in the air (the full state).
    for mut plant in [
        Plant::new(v.clone()),
        Plant::with_initial(
            v.clone(),
            InitialState::at_rest(Vector3::new(0.0, 0.0, -100.0), [0.0; 4]),
        ),
    ] {
        let cmd = ActuatorCommand::rotors([4.0; 4]);
        let steps = (tau * 1000.0).round() as usize;
        let mut s = plant.state();
        for _ in 0..steps {
            s = plant.step(&cmd, 1000);
        }
        let expect = 4.0 * (1.0 - (-1f64).exp());
        for w in s.rotor_speed_radps {
            assert!((w - expect).abs() < 1e-7, "{w} vs {expect}");
        }
    }
    // Ideal rotors follow at once, and the limits hold.
    let mut ideal = paper();
    ideal.rotors.time_constant_s = 0.0;
    let mut plant = Plant::new(ideal.clone());
    let s = plant.step(&ActuatorCommand::rotors([3.0, 1e9, f64::NAN, -2.0]), 1000);
    assert_eq!(
        s.rotor_speed_radps,
        [3.0, ideal.rotors.speed_max_radps, 0.0, 0.0]
    );
}

#[test]
fn same_inputs_same_bits() {
    let run = || {
        let mut v = paper();
        v.wind.gust_intensity_mps = 1.5;
        v.drag_kgpm = 0.3;
        let mut plant = Plant::new(v);
        let hover = plant.hover_rotor_speeds().expect("hover")[0];
        let mut rng = Lcg(99);
        let mut out = Vec::new();
        for i in 0..20_000 {
            // About 3 % above hover, give or take 5 %; rotors 1 and 3 a little apart.
            let base = hover * (1.031 + rng.sym(0.046));
            let mut cmd = ActuatorCommand::rotors([
                base + hover * rng.sym(0.0116),
                base,
                base + hover * rng.sym(0.0116),
                base,
            ]);
            if i > 8000 {
                cmd = cmd.with_servo(9, 1900);
            }
            if i > 12000 {
                cmd = cmd.with_servo(10, 2000);
            }
            out.push(plant.step(&cmd, 1000));
        }
        out
    };
    let (a, b) = (run(), run());
    assert!(a.iter().zip(&b).all(|(x, y)| x == y), "runs differ");
    // The run did something: it flew and released both payloads.
    assert!(a.iter().any(|s| !s.on_ground));
    assert!(a.last().is_some_and(|s| s.attached.is_empty()));
}

#[test]
fn a_release_lands_on_a_step_boundary_and_keeps_the_airframe_moving() {
    let (mut a, cmd) = hovering(paper());
    let mut b = a.clone();
    // Set the vehicle moving and turning first.
    let mut spin = cmd;
    spin.rotor_speed_radps[1] *= 1.01;
    for _ in 0..500 {
        a.step(&spin, 1000);
        b.step(&spin, 1000);
    }
    let before = a.state();
    let release = spin.with_servo(9, 1900);
    // A zero-length step applies the release alone: the airframe has not moved.
    let at = a.step(&release, 0);
    assert_eq!(at.released_this_step, StationSet::first(1));
    assert!((at.pos_ned_m - before.pos_ned_m).norm() < 1e-12);
    assert!((at.vel_ned_mps - before.vel_ned_mps).norm() < 1e-12);
    assert_eq!(at.rate_frd_rps, before.rate_frd_rps);
    // The CG moved inside the airframe, to where the mass properties say.
    let r = before.attitude.to_rotation_matrix();
    let expect_cg = at.pos_ned_m + r * at.cg_m;
    assert!((at.cg_ned_m - expect_cg).norm() < 1e-12);
    assert!((at.cg_m - before.cg_m).norm() > 0.04);
    // One 4 ms step with the release equals the release then four 1 ms steps: it happened at
    // the start.
    let s4 = b.step(&release, 4000);
    let mut s1 = a.state();
    for _ in 0..4 {
        s1 = a.step(&release, 1000);
    }
    assert_eq!(s4.pos_ned_m, s1.pos_ned_m);
    assert_eq!(s4.attitude, s1.attitude);
    assert_eq!(s4.released_this_step, StationSet::first(1));
    assert_eq!(
        s1.released_this_step,
        StationSet::EMPTY,
        "released once only"
    );
    // A held PWM or an in-between one releases nothing.
    let mut c = Plant::new(paper());
    let s = c.step(
        &ActuatorCommand::rotors([0.0; 4]).with_servo(10, 1500),
        1000,
    );
    assert_eq!(s.attached, StationSet::first(2));
}
