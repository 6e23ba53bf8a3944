//! Ground contact: resting, lift-off, touchdown, crash.

use crate::common::paper;
use nalgebra::{UnitQuaternion, Vector3};
use sitl::{ActuatorCommand, InitialState, Plant};

fn hover_speed() -> [f64; 4] {
    Plant::new(paper()).hover_rotor_speeds().expect("hover")
}

#[test]
fn rests_on_the_ground_until_thrust_exceeds_weight() {
    let mut plant = Plant::new(paper());
    let s = plant.state();
    assert!(s.on_ground);
    assert_eq!(s.pos_ned_m, Vector3::zeros());
    // Stopped rotors, then just under hover thrust: it stays, without sinking.
    let under = hover_speed().map(|w| w * 0.999);
    for cmd in [[0.0; 4], under] {
        for _ in 0..2000 {
            let s = plant.step(&ActuatorCommand::rotors(cmd), 1000);
            assert!(s.on_ground);
            assert_eq!(s.pos_ned_m, Vector3::zeros());
            assert_eq!(s.vel_ned_mps, Vector3::zeros());
        }
    }
    // On the ground the accelerometer reads 1 g up.
    let s = plant.state();
    assert!((s.specific_force_frd_mps2.z + 9.81).abs() < 1e-12);
    // Above hover thrust: it lifts off and climbs.
    let over = hover_speed().map(|w| w * 1.05);
    let mut s = s;
    for _ in 0..3000 {
        s = plant.step(&ActuatorCommand::rotors(over), 1000);
    }
    assert!(!s.on_ground);
    assert!(s.pos_ned_m.z < -1.0, "z {}", s.pos_ned_m.z);
    assert!(s.last_touchdown.is_none());
}

#[test]
fn soft_landing_is_recorded_and_the_vehicle_settles() {
    let v = paper();
    let mut plant = Plant::with_initial(
        v,
        InitialState::at_rest(Vector3::new(3.0, -2.0, -2.0), hover_speed()),
    );
    let down = ActuatorCommand::rotors(hover_speed().map(|w| w * 0.98));
    let mut s = plant.state();
    for _ in 0..20_000 {
        s = plant.step(&down, 1000);
        assert!(s.pos_ned_m.z <= 0.0, "sank to {}", s.pos_ned_m.z);
        if s.on_ground {
            break;
        }
    }
    let td = s.last_touchdown.expect("touched down");
    assert!(!td.crash);
    assert!(
        td.vertical_speed_mps > 0.5 && td.vertical_speed_mps < 3.0,
        "{}",
        td.vertical_speed_mps
    );
    // Free fall from 2 m at 0.04 g less than g: v = sqrt(2 a h).
    let a = 9.81 - (0.98f64 * 0.98) * 9.81;
    assert!((td.vertical_speed_mps - (2.0 * a * 2.0f64).sqrt()).abs() < 0.01);
    assert!(s.crash.is_none());
    assert_eq!(s.vel_ned_mps, Vector3::zeros());
    assert!((s.pos_ned_m - Vector3::new(3.0, -2.0, 0.0)).norm() < 1e-9);
    // It stays down under the same command and can take off again.
    for _ in 0..1000 {
        s = plant.step(&down, 1000);
    }
    assert!(s.on_ground && s.pos_ned_m.z == 0.0);
    for _ in 0..2000 {
        s = plant.step(
            &ActuatorCommand::rotors(hover_speed().map(|w| w * 1.05)),
            1000,
        );
    }
    assert!(!s.on_ground);
}

#[test]
fn fast_touchdown_is_a_crash_and_the_plant_stops() {
    let mut plant = Plant::with_initial(
        paper(),
        InitialState::at_rest(Vector3::new(0.0, 0.0, -20.0), [0.0; 4]),
    );
    let mut s = plant.state();
    for _ in 0..5000 {
        s = plant.step(&ActuatorCommand::rotors([0.0; 4]), 1000);
    }
    let crash = s.crash.expect("crashed");
    // Falling 20 m: sqrt(2 g h) = 19.8 m/s.
    assert!((crash.vertical_speed_mps - (2.0 * 9.81 * 20.0f64).sqrt()).abs() < 0.02);
    assert!(crash.crash && s.on_ground);
    // A crashed vehicle does not fly again.
    let after = plant.step(&ActuatorCommand::rotors([14.0; 4]), 100_000);
    assert!(after.on_ground);
    assert_eq!(after.pos_ned_m, s.pos_ned_m);
}

#[test]
fn tilted_touchdown_is_a_crash() {
    let mut init = InitialState::at_rest(Vector3::new(0.0, 0.0, -0.3), [0.0; 4]);
    init.attitude = UnitQuaternion::from_euler_angles(70f64.to_radians(), 0.0, 0.0);
    let mut plant = Plant::with_initial(paper(), init);
    let mut s = plant.state();
    for _ in 0..2000 {
        s = plant.step(&ActuatorCommand::rotors([0.0; 4]), 1000);
    }
    let c = s.crash.expect("crash");
    assert!(c.vertical_speed_mps < 3.0, "slow, {}", c.vertical_speed_mps);
    assert!((c.tilt_rad - 70f64.to_radians()).abs() < 1e-9);
}

#[test]
fn a_fast_sideways_touchdown_is_a_crash_a_slow_one_is_not() {
    // Issue 9: hitting the ground at 3 m/s sideways used to count as landed.
    for (north_mps, crash) in [(3.0, true), (1.0, false)] {
        let init = InitialState {
            vel_ned_mps: Vector3::new(north_mps, 0.0, 0.5),
            ..InitialState::at_rest(Vector3::new(0.0, 0.0, -0.3), hover_speed())
        };
        let mut plant = Plant::with_initial(paper(), init);
        let cmd = ActuatorCommand::rotors(hover_speed());
        let mut s = plant.state();
        for _ in 0..5000 {
            s = plant.step(&cmd, 1000);
            if s.on_ground {
                break;
            }
        }
        let td = s.last_touchdown.expect("touched down");
        assert_eq!(td.crash, crash, "{north_mps} m/s sideways: {td:?}");
        assert_eq!(s.crash.is_some(), crash);
    }
}
