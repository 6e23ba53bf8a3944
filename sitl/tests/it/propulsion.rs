//! The default vehicle's propulsion against independent physics: the plant holds it in hover on
//! the hover speeds, momentum theory bounds its power, and the class figures the vehicle file
//! cites (sitl/vehicles/paper.toml) come back out of its coefficients. The paper-faithful
//! vehicle keeps the paper's dimensionless k and b.

use crate::common::{hovering, paper, paper_faithful};

/// The propeller class the file cites: 30 in diameter.
const DIAMETER_M: f64 = 30.0 * 0.0254;
const AIR_DENSITY_KGPM3: f64 = 1.225;

#[test]
fn the_default_vehicle_hovers_on_the_rotor_speeds_a_real_propeller_turns() {
    let v = paper();
    let weight_n = v.mass_properties(v.all_stations()).mass_kg * v.gravity_mps2;
    let (mut plant, cmd) = hovering(v.clone());
    let w = cmd.rotor_speed_radps;
    for s in w {
        // 30-inch propellers turn at a few thousand rpm: hundreds of rad/s, not the paper's 8.6.
        assert!((250.0..400.0).contains(&s), "hover speed {s} rad/s");
    }
    // Hover thrust = weight, from the plant itself: 10 s on the hover speeds and the vehicle
    // has neither climbed nor sunk.
    let mut s = plant.step(&cmd, 0);
    assert!(
        (s.thrust_n - weight_n).abs() < 1e-9 * weight_n,
        "{} N",
        s.thrust_n
    );
    for _ in 0..10_000 {
        s = plant.step(&cmd, 1000);
    }
    assert!(s.vel_ned_mps.norm() < 1e-6, "drift {} m/s", s.vel_ned_mps);
    assert!(
        (s.pos_ned_m.z + 50.0).abs() < 1e-5,
        "height {}",
        -s.pos_ned_m.z
    );
    // Margin: thrust-to-weight about 2, hover near half the thrust.
    let t_w = v.rotors.max_thrust_n() / weight_n;
    assert!((2.0..2.4).contains(&t_w), "thrust-to-weight {t_w}");
    assert!(
        (0.4..0.55).contains(&(1.0 / t_w)),
        "hover at {} of the thrust",
        1.0 / t_w
    );
}

/// T-Motor's load-testing table of its G30x10.5 propeller on the P80 III KV100, as the
/// vehicle file cites it: (thrust gf, speed rpm, torque N m, current A, power W).
const TABLE: [(f64, f64, f64, f64, f64); 3] = [
    (4114.0, 2040.0, 1.39, 7.99, 382.0),
    (9074.0, 3030.0, 3.07, 24.34, 1157.0),
    (14011.0, 3747.0, 4.78, 46.99, 2215.0),
];

#[test]
fn its_coefficients_are_the_cited_propeller_class() {
    let r = paper().rotors;
    // Each cited row back out of k and b, within 3 %; and its electrical power at that thrust.
    for (gf, rpm, torque_nm, amps, watts) in TABLE {
        // The transcription is the table's own: power = V I at 47.9 V (the voltage sags 1.6 %
        // over the sweep).
        assert!(
            (watts / (47.9 * amps) - 1.0).abs() < 0.02,
            "{gf} gf: {watts} W, {amps} A"
        );
        let w = rpm * std::f64::consts::TAU / 60.0;
        let thrust_gf = r.thrust_coefficient * w * w / 9.80665e-3;
        let model_torque_nm = r.drag_coefficient * w * w;
        assert!(
            (thrust_gf / gf - 1.0).abs() < 0.03,
            "{rpm} rpm: {thrust_gf} gf, table {gf}"
        );
        assert!(
            (model_torque_nm / torque_nm - 1.0).abs() < 0.03,
            "{rpm} rpm: {model_torque_nm} N m, table {torque_nm}"
        );
        let at_thrust_radps = (gf * 9.80665e-3 / r.thrust_coefficient).sqrt();
        let electrical_w = r
            .electrical_power_w(at_thrust_radps)
            .expect("a power model");
        // From 76 % up the table's efficiency is the file's 0.84; at 50 % it is 0.78.
        let band = if gf > 5000.0 { 0.05 } else { 0.12 };
        assert!(
            (electrical_w / watts - 1.0).abs() < band,
            "{gf} gf: {electrical_w} W, table {watts}"
        );
    }
    // An independent measurement of the same propeller: Dombrovschi et al., "Ground Effect
    // Influence on UAV Propeller Thrust", Technologies 13 (2025) 542, Table 5 (G30x10.5 on a
    // T-Motor MN1010 KV135, a plate 5 cm behind it, which they find adds thrust): (rpm, N).
    for (rpm, force_n) in [(1200.0, 15.18), (1686.0, 29.31), (2305.0, 55.68)] {
        let w: f64 = rpm * std::f64::consts::TAU / 60.0;
        let thrust_n = r.thrust_coefficient * w * w;
        assert!(
            (thrust_n / force_n - 1.0).abs() < 0.1,
            "{rpm} rpm: {thrust_n} N, measured {force_n} N"
        );
    }
    // Momentum theory, independently of k and b: an ideal rotor of this disc needs
    // T^1.5 / sqrt(2 rho A) to hover; a good carbon rotor's figure of merit is 0.7-0.85.
    let weight_n: f64 = 36.47 * 9.81;
    let thrust_n = weight_n / 4.0;
    let disc_m2 = std::f64::consts::PI * DIAMETER_M * DIAMETER_M / 4.0;
    let ideal_w = thrust_n.powf(1.5) / (2.0 * AIR_DENSITY_KGPM3 * disc_m2).sqrt();
    let hover_radps = (thrust_n / r.thrust_coefficient).sqrt();
    let shaft_w = r.shaft_power_w(hover_radps);
    let merit = ideal_w / shaft_w;
    assert!((0.7..0.85).contains(&merit), "figure of merit {merit}");
    // Shaft power is torque x speed; the pack pays it over the motor and ESC efficiency.
    let torque_hover_nm = r.drag_coefficient * hover_radps * hover_radps;
    assert!((shaft_w - torque_hover_nm * hover_radps).abs() < 1e-9);
    let electrical_w = r.electrical_power_w(hover_radps).expect("a power model");
    assert!(
        (1100.0..1250.0).contains(&electrical_w),
        "{electrical_w} W a rotor"
    );
    // Reaction torque per newton: C_P D / (2 pi C_T), a few centimetres for a 30-inch propeller
    // (the paper's 0.069 m is twice this one's).
    let arm_m = r.drag_coefficient / r.thrust_coefficient;
    assert!((0.03..0.04).contains(&arm_m), "b/k {arm_m} m");
}

#[test]
fn the_paper_faithful_vehicle_keeps_the_papers_rotors() {
    let v = paper_faithful();
    let r = v.rotors;
    assert_eq!((r.thrust_coefficient, r.drag_coefficient), (1.2, 0.083));
    assert_eq!((r.speed_max_radps, r.time_constant_s), (14.0, 0.0));
    // Its k and b are not a propeller's: no power model, the battery drains by its hover power.
    assert_eq!(r.efficiency, None);
    assert_eq!(v.battery.hover_power_w, Some(5000.0));
    let hover = v
        .rotors
        .hover_speeds(36.47 * 9.81, &nalgebra::Vector3::zeros())
        .expect("hover");
    assert!((hover[0] - 8.6334).abs() < 1e-4, "{}", hover[0]);
}
