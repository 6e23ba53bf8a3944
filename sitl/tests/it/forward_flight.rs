//! Forward flight through the plant: a trimmed cruise and a glide hold as the trim solver says,
//! and a release in cruise takes the payload's drag with it.

use crate::common::paper_with_wing;
use nalgebra::{UnitQuaternion, Vector3};
use sitl::aero::trim::{Trim, TrimKind, trim};
use sitl::{ActuatorCommand, InitialState, Plant, Vehicle};

fn solve(v: &Vehicle, speed: f64, kind: TrimKind) -> Trim {
    let props = v.mass_properties(v.all_stations());
    let body = v.aero_body(v.all_stations()).expect("wing");
    trim(&body, props.mass_kg, v.gravity_mps2, speed, kind).expect("trims")
}

/// The plant flying the trim (pusher and elevator on their outputs, surfaces' PWM exact to the
/// microsecond, so a few hundredths of a degree off).
fn flying(v: Vehicle, t: &Trim) -> (Plant, ActuatorCommand) {
    let a = v.aero.expect("wing");
    let mut init = InitialState::at_rest(Vector3::new(0.0, 0.0, -200.0), [0.0; 4]);
    init.attitude = UnitQuaternion::from_euler_angles(0.0, t.pitch_rad, 0.0);
    init.vel_ned_mps = Vector3::new(t.gamma_rad.cos(), 0.0, -t.gamma_rad.sin()) * t.airspeed_mps;
    let elevator = (1500.0 + 500.0 * t.elevator_rad / a.surfaces.max_rad).round() as u16;
    let pusher = (1000.0 + 1000.0 * t.throttle).round() as u16;
    let mut cmd = ActuatorCommand::rotors([0.0; 4])
        .with_servo(a.surfaces.outputs[0], 1500)
        .with_servo(a.surfaces.outputs[1], elevator)
        .with_servo(a.surfaces.outputs[2], 1500);
    if t.throttle > 0.0 {
        cmd = cmd.with_servo(a.pusher.output, pusher);
    }
    let mut plant = Plant::with_initial(v, init);
    // Let the surfaces and the pusher reach their trim (they start at zero) in a moment of
    // sim time, then start from the trim state again.
    plant.step(&cmd, 2_000_000);
    let mut p2 = Plant::with_initial(plant.vehicle().clone(), init);
    p2.preset_aero(plant.state().aero);
    (p2, cmd)
}

#[test]
fn a_trimmed_cruise_holds_its_speed_and_height() {
    let v = paper_with_wing();
    let t = solve(&v, 24.0, TrimKind::Level);
    let (mut plant, cmd) = flying(v, &t);
    let s = plant.step(&cmd, 3_000_000);
    let va = s.air_frd_mps.norm();
    assert!((va - 24.0).abs() < 0.3, "airspeed {va}");
    assert!(
        (s.pos_ned_m.z + 200.0).abs() < 1.0,
        "height {}",
        -s.pos_ned_m.z
    );
    let (_, pitch, _) = s.attitude.euler_angles();
    assert!(
        (pitch - t.pitch_rad).abs() < 1f64.to_radians(),
        "pitch {pitch} vs {}",
        t.pitch_rad
    );
}

#[test]
fn the_air_held_over_a_step_flies_as_the_air_at_every_stage() {
    // A cruise knocked off its trim (body rates, a sideslip), flown open loop for 5 s: the
    // plant that evaluates the air's wrench once per 1 ms step (extrapolated through it)
    // against the one that evaluates it at every RK4 stage. Bound: 1 mm and 0.01 deg, the
    // README flights' figures' resolution.
    let v = paper_with_wing();
    let t = solve(&v, 24.0, TrimKind::Level);
    let (plant, cmd) = flying(v, &t);
    let mut init = plant.state();
    init.rate_frd_rps = Vector3::new(0.3, 0.2, -0.15);
    init.vel_ned_mps += Vector3::new(0.0, 3.0, 0.5);
    let start_at = |every_stage: bool, step_us: u64| {
        let mut v = plant.vehicle().clone();
        v.step_us = step_us;
        let mut p = Plant::with_initial(
            v,
            InitialState {
                attitude: init.attitude,
                rate_frd_rps: init.rate_frd_rps,
                vel_ned_mps: init.vel_ned_mps,
                ..InitialState::at_rest(init.pos_ned_m, [0.0; 4])
            },
        );
        p.preset_aero(init.aero);
        if every_stage {
            p.air_at_every_stage();
        }
        p
    };
    let step_us = plant.vehicle().step_us;
    let (mut held, mut reference) = (start_at(false, step_us), start_at(true, step_us));
    let mut fine = start_at(true, plant.vehicle().step_us / 4);
    let (mut worst_m, mut worst_deg) = (0.0f64, 0.0f64);
    let (mut rk_m, mut rk_deg) = (0.0f64, 0.0f64);
    for _ in 0..250 {
        let a = held.step(&cmd, 20_000);
        let b = reference.step(&cmd, 20_000);
        let c = fine.step(&cmd, 20_000);
        worst_m = worst_m.max((a.pos_ned_m - b.pos_ned_m).norm());
        worst_deg = worst_deg.max(a.attitude.angle_to(&b.attitude).to_degrees());
        rk_m = rk_m.max((c.pos_ned_m - b.pos_ned_m).norm());
        rk_deg = rk_deg.max(c.attitude.angle_to(&b.attitude).to_degrees());
    }
    let moved = (reference.state().pos_ned_m - init.pos_ned_m).norm();
    assert!(moved > 100.0, "it flew: {moved} m");
    assert!(worst_m < 1e-3, "{worst_m} m apart");
    assert!(worst_deg < 0.01, "{worst_deg} deg apart");
    // The reference itself has converged: a quarter of its step moves it by nanometres, so
    // the bound above is the held wrench's own error (0.07 mm, 1e-4 deg measured).
    assert!(rk_m < 1e-6 && rk_deg < 1e-6, "{rk_m} m, {rk_deg} deg");
}

#[test]
fn a_glide_with_the_pusher_off_sinks_at_its_closed_form_rate() {
    let v = paper_with_wing();
    let t = solve(&v, 22.0, TrimKind::Glide);
    let a = v.aero.expect("wing");
    // Closed form of a steady glide: sink = V sin(−γ), tan γ = −C_D / C_L at the trim α.
    let cl = a.wing.lift_coefficient(t.alpha_rad, t.elevator_rad);
    let payload = 0.012 / a.wing.area_m2;
    let cd = a.wing.drag_coefficient(t.alpha_rad, t.elevator_rad) + payload;
    let sink = 22.0 * (cd / cl).atan().sin();
    let (mut plant, cmd) = flying(v, &t);
    let z0 = plant.state().pos_ned_m.z;
    let s = plant.step(&cmd, 4_000_000);
    let measured = (s.pos_ned_m.z - z0) / 4.0;
    assert!(
        (measured - sink).abs() < 0.03 * sink,
        "sink {measured} vs {sink}"
    );
    assert!((s.air_frd_mps.norm() - 22.0).abs() < 0.3);
}

#[test]
fn a_release_in_cruise_takes_the_payloads_drag_with_it() {
    let v = paper_with_wing();
    let t = solve(&v, 24.0, TrimKind::Level);
    let (mut plant, cmd) = flying(v.clone(), &t);
    let before = plant.step(&cmd, 1000);
    let out = v.stations[0].servo_output;
    let after = plant.step(&cmd.with_servo(out, 2000), 1000);
    assert_eq!(after.attached.len(), 1);
    // Half the stores' drag area went: ½ ρ V² · 0.006 m² = 2.1 N less drag along x (the rest of
    // the force barely moved in a millisecond).
    let q = 0.5 * 1.225 * 24.0f64 * 24.0;
    let dx = after.aero_force_frd_n.x - before.aero_force_frd_n.x;
    assert!((dx - q * 0.006).abs() < 0.1, "drag change {dx}");
}
