//! The VTOL state machine's steps: the blend, the transitions, the quad-chute.

use super::*;

fn forward() -> Forward {
    let mut p = Params::default();
    p.set("VT_TYPE", 2.0).expect("in range");
    Forward::new(&p).expect("defaults")
}

/// Level at `alt_m`, flying north at `speed_mps`.
fn cruising(alt_m: f64, speed_mps: f64) -> VehicleState {
    let mut s = VehicleState::still(0, Vector3::new(0.0, 0.0, -alt_m));
    s.vel_ned_mps = Vector3::new(speed_mps, 0.0, 0.0);
    s.airspeed_mps = Some(speed_mps);
    s
}

fn input<'a>(state: &'a VehicleState, target: &'a Target, t_s: f64) -> VtolInput<'a> {
    VtolInput {
        state,
        target,
        now: SimTime::from_us((t_s * 1e6) as u64),
        dt_s: 0.004,
        flying: true,
        landing: false,
        path: None,
        mass_kg: 36.47,
        nominal_mass_kg: 36.47,
    }
}

#[test]
fn as_a_multicopter_the_rotors_fly_the_target_and_the_wing_rests() {
    let mut f = forward();
    let s = cruising(30.0, 0.0);
    let t = Target::Trajectory(Setpoint::hold(s.pos_ned_m, 0.0));
    let out = f.step(&input(&s, &t, 1.0));
    assert_eq!(out.rotors, Some(t));
    assert_eq!((out.fw, out.notes.len()), (None, 0));
    assert!(!f.wing_flies());
}

#[test]
fn a_transition_is_refused_on_the_ground_and_started_in_the_air() {
    let mut f = forward();
    let s = cruising(30.0, 0.0);
    assert!(f.request(true, Some(&s), SimTime::ZERO, false).is_err());
    assert!(f.request(true, None, SimTime::ZERO, true).is_err());
    let said = f
        .request(true, Some(&s), SimTime::ZERO, true)
        .expect("flying");
    assert_eq!(said.as_deref(), Some("Transition to fixed-wing started"));
    assert_eq!(
        f.request(true, Some(&s), SimTime::ZERO, true),
        Ok(None),
        "on the way"
    );
    assert!(f.wing_flies());
    let mut p = Params::default();
    p.set("VT_TYPE", 0.0).expect("in range");
    let mut mc = Forward::new(&p).expect("defaults");
    assert!(
        mc.request(true, Some(&s), SimTime::ZERO, true).is_err(),
        "VT_TYPE 0"
    );
}

#[test]
fn a_front_transition_blends_then_completes_at_the_transition_airspeed() {
    let mut f = forward();
    let slow = cruising(30.0, 5.0);
    f.request(true, Some(&slow), SimTime::ZERO, true)
        .expect("flying");
    let t = Target::Trajectory(Setpoint::hold(slow.pos_ned_m, 0.0));
    let out = f.step(&input(&slow, &t, 1.0));
    let w = out.torque_weight.expect("blended");
    assert!((0.0..=1.0).contains(&w));
    assert!(out.rotors.is_some() && out.fw.is_some());
    // Fast enough after the shortest time: the wing carries it, the rotors stop.
    let fast = cruising(30.0, 25.0);
    let out = f.step(&input(&fast, &t, 10.0));
    assert!(out.notes.contains(&VtolNote::Said(
        SEVERITY_INFO,
        "Transition to fixed-wing complete".into()
    )));
    let out = f.step(&input(&fast, &t, 10.1));
    assert_eq!(out.rotors, None, "the wing flies");
    assert!(out.fw.is_some());
}

#[test]
fn a_climb_on_the_wing_to_a_higher_point_is_no_quad_chute_and_a_sink_is() {
    let mut f = forward();
    let s = cruising(30.0, 5.0);
    f.request(true, Some(&s), SimTime::ZERO, true)
        .expect("flying");
    let fast = cruising(30.0, 25.0);
    let here = Target::Trajectory(Setpoint::hold(fast.pos_ned_m, 0.0));
    f.step(&input(&fast, &here, 10.0));
    // A waypoint 60 m up: 60 m below it is a climb, not a loss (it fired here before).
    let up = Target::Trajectory(Setpoint::hold(Vector3::new(500.0, 0.0, -90.0), 0.0));
    let out = f.step(&input(&fast, &up, 10.1));
    assert!(!out.notes.contains(&VtolNote::QuadChute), "{:?}", out.notes);
    assert!(f.wing_flies());
    // Sinking 12 m from there while it asks for the climb: uncommanded.
    let sunk = cruising(18.0, 25.0);
    let out = f.step(&input(&sunk, &up, 10.2));
    assert!(out.notes.contains(&VtolNote::QuadChute), "{:?}", out.notes);
}

#[test]
fn losing_height_in_a_transition_is_a_quad_chute_and_landing_turns_back() {
    let mut f = forward();
    let s = cruising(30.0, 5.0);
    f.request(true, Some(&s), SimTime::ZERO, true)
        .expect("flying");
    let low = cruising(9.0, 5.0); // VT_QC_T_ALT_LOSS 20 m below the 30 m it started at
    let t = Target::Trajectory(Setpoint::hold(s.pos_ned_m, 0.0));
    let out = f.step(&input(&low, &t, 1.0));
    assert!(out.notes.contains(&VtolNote::QuadChute));
    assert_eq!((out.fw, out.torque_weight), (None, Some(1.0)));
    assert!(!f.wing_flies());
    // In forward flight, a landing asks for the back transition first.
    let mut f = forward();
    f.request(true, Some(&s), SimTime::ZERO, true)
        .expect("flying");
    let fast = cruising(30.0, 25.0);
    f.step(&input(&fast, &t, 10.0));
    let landing = VtolInput {
        landing: true,
        ..input(&fast, &t, 10.1)
    };
    let out = f.step(&landing);
    assert!(out.notes.contains(&VtolNote::Said(
        SEVERITY_INFO,
        "Transition to multicopter started".into()
    )));
}
