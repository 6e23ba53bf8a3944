//! The paper's vehicle: Table 1 reproduced from the airframe and the payload stations, the CG
//! after a release, and the moment the thrust makes about it.

use crate::common::{hovering, paper, paper_faithful, table1};
use nalgebra::{Matrix3, Vector3};
use sitl::mass::MassModel;
use sitl::paper::tensor_frd_to_table;
use sitl::{ActuatorCommand, StationSet};

const RIGHT: usize = 0;
const LEFT: usize = 1;

fn configurations() -> [StationSet; 3] {
    let all = StationSet::first(2);
    [all, all.without(RIGHT), StationSet::EMPTY]
}

#[test]
fn stations_reproduce_table_1_about_the_reference_point() {
    // Every entry to Table 1's printed precision (4 decimals), with its printed sign, once our
    // FRD tensor is written back the way the paper prints it: its z-up body axes (x forward,
    // y left, z up), products of inertia +∫ x_i x_j dm off the diagonal.
    let v = paper();
    for ((name, mass, table), set) in table1().into_iter().zip(configurations()) {
        let p = v.mass_properties(set);
        assert!(
            (p.mass_kg - mass).abs() < 1e-12,
            "{name}: mass {}",
            p.mass_kg
        );
        let ours = tensor_frd_to_table(&p.inertia_ref_kgm2);
        for r in 0..3 {
            for c in 0..3 {
                let d = (ours[(r, c)] - table[(r, c)]).abs();
                assert!(
                    d <= 0.5e-4 + 1e-12,
                    "{name} ({r},{c}): {} vs {}",
                    ours[(r, c)],
                    table[(r, c)]
                );
            }
        }
    }
    // All attached, the CG is the reference point.
    assert!(v.mass_properties(StationSet::first(2)).cg_m.norm() < 1e-15);
}

#[test]
fn cg_and_inertia_after_one_release_follow_the_parallel_axis_arithmetic() {
    let v = paper();
    let MassModel::Stations { airframe, stations } = &v.mass_model else {
        panic!("paper.toml uses stations");
    };
    let left = stations[LEFT];
    let p = v.mass_properties(StationSet::first(2).without(RIGHT));
    // Hand computation: CG = (m_a c_a + m_l r_l) / (m_a + m_l).
    let m = airframe.mass_kg + left.mass_kg;
    let cg = (airframe.cg_m * airframe.mass_kg + left.cg_m * left.mass_kg) / m;
    assert!((p.cg_m - cg).norm() < 1e-15);
    // About 4 cm towards the remaining (left, −y) payload.
    assert!((-0.043..-0.040).contains(&p.cg_m.y), "cg y {}", p.cg_m.y);
    assert!((p.cg_m.y - (-2.0 * 0.7216136370210527 / 34.47)).abs() < 1e-12);
    // The tensor about the new CG, summed body by body about that point (written out here,
    // not through the crate's parallel-axis code).
    let pa = |m: f64, d: Vector3<f64>| {
        Matrix3::new(
            m * (d.y * d.y + d.z * d.z),
            -m * d.x * d.y,
            -m * d.x * d.z,
            -m * d.x * d.y,
            m * (d.x * d.x + d.z * d.z),
            -m * d.y * d.z,
            -m * d.x * d.z,
            -m * d.y * d.z,
            m * (d.x * d.x + d.y * d.y),
        )
    };
    let expect = airframe.inertia_cg_kgm2
        + pa(airframe.mass_kg, airframe.cg_m - cg)
        + left.inertia_cg_kgm2
        + pa(left.mass_kg, left.cg_m - cg);
    assert!((p.inertia_cg_kgm2 - expect).norm() < 1e-12);
    // And the airframe's own-CG tensor plus its offset gives back Table 1's last row.
    let back = airframe.inertia_cg_kgm2 + pa(airframe.mass_kg, airframe.cg_m);
    assert!((back - v.mass_properties(StationSet::EMPTY).inertia_ref_kgm2).norm() < 1e-12);
    // After both releases the CG is 1.44 cm aft (and 0.74 cm below) the reference point.
    let both = v.mass_properties(StationSet::EMPTY);
    assert!((both.cg_m.x + 0.014374).abs() < 1e-5 && both.cg_m.y == 0.0);
}

#[test]
fn payload_geometry_is_the_one_the_issue_describes() {
    let MassModel::Stations { stations, .. } = paper().mass_model else {
        panic!("stations");
    };
    for s in &stations {
        // 0.72 m out on the wing, 0.12 m forward, 0.06 m above.
        assert!((s.cg_m.y.abs() - 0.7216).abs() < 1e-4);
        assert!((s.cg_m.x - 0.1167).abs() < 1e-4);
        assert!((s.cg_m.z + 0.0604).abs() < 1e-4);
        // A slender body along x: radius from Ixx = m r²/2, length from Iyy = m(3r² + L²)/12.
        let i = s.inertia_cg_kgm2;
        let r = (2.0 * i[(0, 0)] / s.mass_kg).sqrt();
        let len = (12.0 * i[(1, 1)] / s.mass_kg - 3.0 * r * r).sqrt();
        assert!((0.045..0.055).contains(&r), "radius {r}");
        assert!((0.64..0.69).contains(&len), "length {len}");
    }
}

#[test]
fn tabulated_vehicle_uses_table_1_to_the_letter() {
    let v = paper_faithful();
    assert!(!v.cg_shift);
    for ((name, mass, table), set) in table1().into_iter().zip(configurations()) {
        let p = v.mass_properties(set);
        assert_eq!(p.mass_kg, mass, "{name}");
        assert_eq!(p.cg_m, Vector3::zeros());
        // "paper" products sign: the printed entries are tensor elements in the paper's axes,
        // so writing the tensor back "as printed" negates the off-diagonal.
        let back = tensor_frd_to_table(&p.inertia_ref_kgm2);
        for r in 0..3 {
            for c in 0..3 {
                let want = if r == c {
                    table[(r, c)]
                } else {
                    -table[(r, c)]
                };
                assert!((back[(r, c)] - want).abs() < 1e-12, "{name} ({r},{c})");
            }
        }
    }
}

#[test]
fn right_release_in_hover_rolls_the_vehicle_left_wing_down() {
    // Hovering with both payloads, the right one goes: the CG moves 4.19 cm left while the
    // thrust still acts at the rotor centre, so it pushes the right side up (negative roll in
    // FRD) with ≈ the left payload's weight times its arm, 2 × 9.81 × 0.7216 ≈ 14.2 N m,
    // once the thrust is the remaining weight.
    let v = paper();
    let g = v.gravity_mps2;
    let (mut plant, cmd) = hovering(v);
    let s = plant.step(&cmd.with_servo(9, 1900), 0);
    assert_eq!(s.attached, StationSet::first(2).without(RIGHT));
    // τ_x = c_y T exactly (equal rotor thrusts about the reference point).
    assert!((s.torque_frd_nm.x - s.cg_m.y * s.thrust_n).abs() < 1e-9);
    let at_remaining_weight = s.torque_frd_nm.x * (s.mass_kg * g) / s.thrust_n;
    assert!(
        (at_remaining_weight + 2.0 * g * 0.7216136370210527).abs() < 1e-9,
        "{at_remaining_weight}"
    );
    assert!(
        s.torque_frd_nm.x < -13.5,
        "roll moment {}",
        s.torque_frd_nm.x
    );
    // And the vehicle does roll that way.
    let mut s = s;
    for _ in 0..500 {
        s = plant.step(&cmd, 1000);
    }
    assert!(s.rate_frd_rps.x < -0.5, "roll rate {}", s.rate_frd_rps.x);
    assert!(s.attitude.euler_angles().0 < 0.0);

    // With cg_shift = false (the paper's model) the same release makes no moment.
    let mut v = paper();
    v.cg_shift = false;
    let (mut plant, cmd) = hovering(v);
    let s = plant.step(&cmd.with_servo(9, 1900), 0);
    assert!(s.torque_frd_nm.norm() < 1e-12, "torque {}", s.torque_frd_nm);
}

#[test]
fn both_releases_pitch_the_nose_up() {
    // After both go, the CG is 1.44 cm aft of the rotor centre: the thrust pitches the nose up
    // by ≈ 32.47 × 9.81 × 0.01437 ≈ 4.6 N m at the remaining weight.
    let v = paper();
    let g = v.gravity_mps2;
    let (mut plant, cmd) = hovering(v);
    let s = plant.step(&cmd.with_servo(9, 1900).with_servo(10, 1900), 0);
    assert!(s.attached.is_empty());
    let at_weight = s.torque_frd_nm.y * s.mass_kg * g / s.thrust_n;
    assert!((at_weight - 4.58).abs() < 0.01, "pitch moment {at_weight}");
    assert!(s.torque_frd_nm.x.abs() < 1e-12);
}

#[test]
fn releasing_an_empty_station_changes_nothing() {
    let (mut plant, cmd) = hovering(paper());
    let release = cmd.with_servo(9, 1900);
    plant.step(&release, 1000);
    let before = plant.clone().step(&cmd, 1000);
    let again = plant.step(&release, 1000);
    assert_eq!(again.released_this_step, StationSet::EMPTY);
    assert_eq!(before, again);
    // An ActuatorCommand for an output that does not exist is ignored.
    let _ = ActuatorCommand::rotors([0.0; 4])
        .with_servo(0, 1900)
        .with_servo(40, 1900);
}
