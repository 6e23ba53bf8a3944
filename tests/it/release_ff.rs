//! The release feed-forward (`control::release`, issue 13): the physical vehicle's CG shift
//! held within a centimetre and a few hundredths of a degree by both controllers, with it
//! against without it; a payload that sticks found on the mass estimate and flown through,
//! in the in-process flight and in the vehicle core (the STATUSTEXT a ground station sees).

use mission::Scenario;
use sitl::{Plant, Vehicle};
use vtol_sitl::control::ControllerKind;
use vtol_sitl::sim::{self, Flight, SimOptions};
use vtol_sitl::vehicle::{Event, Mode, Vehicle as Autopilot, VehicleCommand as C};

const PAPER_TOML: &str = include_str!("../../sitl/vehicles/paper.toml");

fn scenario(name: &str) -> Scenario {
    Scenario::load(format!(
        "{}/mission/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("scenario")
}

/// The physical vehicle whose right payload does not leave when its servo moves.
fn right_station_sticks() -> Vehicle {
    Vehicle::from_toml(
        &PAPER_TOML.replacen(
            "servo_output = 9 ",
            "release_fails = true\nservo_output = 9 ",
            1,
        ),
        "paper-right-stuck.toml",
    )
    .expect("valid")
}

fn fly(
    s: &Scenario,
    v: &Vehicle,
    controller: ControllerKind,
    params: &[(&str, f64)],
    no_releases: bool,
) -> Flight {
    let mut o = SimOptions::for_scenario(s);
    o.controller = controller;
    o.params = params.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    if no_releases {
        o.releases = Some(Vec::new());
    }
    sim::fly(s, v, &o).expect("flies")
}

/// Largest roll and pitch difference (deg) between two flights of the same trajectory from
/// `from_s` on: what the releases did to the attitude, the path's own banking taken out.
fn attitude_deviation_deg(a: &Flight, b: &Flight, from_s: f64) -> f64 {
    a.samples
        .iter()
        .zip(&b.samples)
        .filter(|(x, _)| x.t_s >= from_s)
        .map(|(x, y)| {
            (x.attitude_rad[0] - y.attitude_rad[0])
                .abs()
                .max((x.attitude_rad[1] - y.attitude_rad[1]).abs())
        })
        .fold(0.0, f64::max)
        .to_degrees()
}

#[test]
fn the_cascade_with_the_feed_forward_holds_the_cg_shift_within_a_centimetre() {
    let v = Vehicle::paper();
    for name in ["paper-staggered", "paper-simultaneous"] {
        let s = scenario(name);
        let calm = fly(&s, &v, ControllerKind::Cascade, &[], true);
        let on = fly(&s, &v, ControllerKind::Cascade, &[], false);
        let off = fly(
            &s,
            &v,
            ControllerKind::Cascade,
            &[("PLD_FF_EN", 0.0)],
            false,
        );
        for (e_on, e_off) in on.summary.events.iter().zip(&off.summary.events) {
            assert!(
                e_on.max_altitude_error_m < 0.01,
                "{name}: {} m",
                e_on.max_altitude_error_m
            );
            assert!(
                e_off.max_altitude_error_m > 3.0 * e_on.max_altitude_error_m + 0.02,
                "{name}: without it {} m",
                e_off.max_altitude_error_m
            );
            assert!(e_on.max_position_error_m < 0.05, "{name}");
        }
        let dev_on = attitude_deviation_deg(&on, &calm, 150.0);
        let dev_off = attitude_deviation_deg(&off, &calm, 150.0);
        assert!(dev_on < 0.3, "{name}: roll/pitch moved {dev_on} deg");
        assert!(dev_off > 1.0, "{name}: without it {dev_off} deg");
        // Each release checked on the mass estimate, and found made.
        assert_eq!(on.summary.release_checks.len(), 2, "{name}");
        assert!(on.summary.release_checks.iter().all(|c| c.released));
    }
}

#[test]
fn the_rotors_lag_is_what_the_servo_lead_takes_out() {
    // Ideal rotors: nothing to lead; the feed-forward alone leaves well under a millimetre
    // and a hundredth of a degree (an independent check of the mass model: the plant's own
    // mass properties against the autopilot's parallel-axis arithmetic).
    let ideal = Vehicle::from_toml(
        &PAPER_TOML.replace("time_constant_s = 0.05", "time_constant_s = 0.0"),
        "paper-ideal-rotors.toml",
    )
    .expect("valid");
    let s = scenario("paper-staggered");
    let calm = fly(&s, &ideal, ControllerKind::Cascade, &[], true);
    let on = fly(&s, &ideal, ControllerKind::Cascade, &[], false);
    for e in &on.summary.events {
        assert!(e.max_altitude_error_m < 1e-3, "{}", e.max_altitude_error_m);
    }
    assert!(attitude_deviation_deg(&on, &calm, 150.0) < 0.01);
    // The default rotors (50 ms lag) without the lead: several times the deviation.
    let v = Vehicle::paper();
    let calm = fly(&s, &v, ControllerKind::Cascade, &[], true);
    let lead = fly(&s, &v, ControllerKind::Cascade, &[], false);
    let no_lead = fly(
        &s,
        &v,
        ControllerKind::Cascade,
        &[("PLD_FF_LEAD", 0.0)],
        false,
    );
    let (a, b) = (
        attitude_deviation_deg(&lead, &calm, 150.0),
        attitude_deviation_deg(&no_lead, &calm, 150.0),
    );
    assert!(b > 3.0 * a, "lead {a} deg, none {b} deg");
}

#[test]
fn the_papers_controller_with_the_feed_forward_holds_the_physical_vehicle() {
    let v = Vehicle::paper();
    let s = scenario("paper-staggered");
    let with = fly(&s, &v, ControllerKind::Paper, &[("PAP_REL_FF", 1.0)], false);
    let without = fly(&s, &v, ControllerKind::Paper, &[], false);
    assert!(!with.summary.crashed);
    for e in &with.summary.events {
        assert!(
            e.max_altitude_error_m < 0.01 && e.max_position_error_m < 0.1,
            "{e:?}"
        );
    }
    // Without it the CG shift's 14 N m tips it away (the README's "flies off").
    assert!(
        without.summary.crashed
            || without
                .summary
                .events
                .iter()
                .any(|e| e.max_position_error_m > 5.0),
        "{:?}",
        without.summary.events
    );
    // Off by default: the paper's own figures are the paper's controller's.
    let faithful = fly(
        &s,
        &Vehicle::load(&s.vehicle).expect("vehicle"),
        ControllerKind::Paper,
        &[],
        false,
    );
    let e = &faithful.summary.events[0];
    assert!(
        (e.max_altitude_error_m - 0.416).abs() < 0.002,
        "{}",
        e.max_altitude_error_m
    );
}

#[test]
fn a_payload_that_sticks_is_found_and_the_feed_forward_taken_back() {
    let stuck = right_station_sticks();
    assert!(stuck.stations[0].release_fails);
    let s = scenario("paper-staggered");
    // The autopilot is told the normal vehicle (what it believes); the plant keeps the payload.
    let mut o = SimOptions::for_scenario(&s);
    o.controller = ControllerKind::Cascade;
    o.autopilot_vehicle = Some(Vehicle::paper());
    let f = sim::fly(&s, &stuck, &o).expect("flies");
    assert!(!f.summary.crashed);
    let checks = &f.summary.release_checks;
    assert!(
        !checks[0].released && checks[0].servo_output == 9 && checks[0].mass_drop_kg.abs() < 0.5,
        "{checks:?}"
    );
    assert!(checks[1].released, "the left one went: {checks:?}");
    // The wrong feed-forward cost a few centimetres, then the estimators put it right: back
    // within the band long before the next release.
    let e = &f.summary.events[0];
    assert!(e.max_altitude_error_m < 0.1, "{e:?}");
    assert!(e.recovery_time_s.is_some_and(|t| t < 20.0), "{e:?}");
    assert!(e.error_at_end_m < 0.02, "{e:?}");
}

/// The vehicle core in a hover at 10 m, flown against `plant` by direct calls.
fn hover(plant: &mut Plant) -> Autopilot {
    let s = scenario("helix-drop");
    let mut o = SimOptions::for_scenario(&s);
    o.controller = ControllerKind::Cascade;
    let params = sim::params_for(&s, &Vehicle::paper(), &o).expect("params");
    let mut ap = Autopilot::new(params).expect("autopilot");
    step(&mut ap, plant, 0.1);
    ap.apply(C::Arm { force: false }).expect("arms");
    // Home is PX4 SITL's, 488 m above sea level: 10 m up.
    ap.apply(C::Takeoff {
        alt_amsl_m: Some(498.0),
    })
    .expect("takes off");
    step(&mut ap, plant, 25.0);
    assert_eq!(ap.snapshot().mode, Mode::Hold);
    ap
}

fn step(
    ap: &mut Autopilot,
    plant: &mut Plant,
    seconds: f64,
) -> (Vec<Event>, Vec<[Option<u16>; 16]>, f64) {
    let mut events = Vec::new();
    let mut outputs = Vec::new();
    let mut worst_alt_err: f64 = 0.0;
    let start_alt = -plant.state().pos_ned_m.z;
    for _ in 0..(seconds * 250.0) as u64 {
        let out = vtol_sitl::plant_link::step_direct(ap, plant, 4000);
        outputs.push(out.servo_pwm_us);
        let s = plant.state();
        assert!(s.crash.is_none());
        worst_alt_err = worst_alt_err.max((-s.pos_ned_m.z - start_alt).abs());
        events.append(&mut ap.take_events());
    }
    (events, outputs, worst_alt_err)
}

fn texts(ev: &[Event]) -> Vec<String> {
    ev.iter()
        .filter_map(|e| match e {
            Event::Text(_, t) => Some(t.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn the_vehicle_leads_the_servo_by_the_rotor_lag_and_says_when_a_payload_stuck() {
    // A good release from a hover: the servo moves 50 ms (PLD_FF_LEAD, the rotors' time
    // constant) after the command; the hover holds within a centimetre.
    let mut plant = Plant::new(Vehicle::paper());
    let mut ap = hover(&mut plant);
    let _ = step(&mut ap, &mut plant, 5.0);
    ap.apply(C::Do(mission::items::DoCommand::SetServo {
        output: 9,
        pwm_us: 1900,
    }))
    .expect("release");
    let (ev, outs, alt) = step(&mut ap, &mut plant, 10.0);
    let moved = outs
        .iter()
        .position(|o| o[8] == Some(1900))
        .expect("the servo moved");
    assert!(
        (11..=14).contains(&moved),
        "servo moved after {moved} steps of 4 ms"
    );
    assert!(alt < 0.01, "altitude moved {alt} m");
    assert!(!texts(&ev).iter().any(|t| t.contains("not released")));
    // A payload that sticks: said once, and the vehicle holds.
    let stuck = right_station_sticks();
    let mut plant = Plant::new(stuck);
    let mut ap = hover(&mut plant);
    let _ = step(&mut ap, &mut plant, 5.0);
    ap.apply(C::Do(mission::items::DoCommand::SetServo {
        output: 9,
        pwm_us: 1900,
    }))
    .expect("release");
    let (ev, _, alt) = step(&mut ap, &mut plant, 20.0);
    let said: Vec<String> = texts(&ev)
        .into_iter()
        .filter(|t| t.contains("not released"))
        .collect();
    assert_eq!(said.len(), 1, "{:?}", texts(&ev));
    assert!(
        said[0].starts_with("Payload on output 9 not released"),
        "{said:?}"
    );
    assert!(alt < 0.1, "altitude moved {alt} m");
    let end = plant.state();
    assert!(!end.attached.is_empty(), "the payload is still on");
    // The failure injection's stuck servo (MAVSDK's failure.inject, SERVO STUCK): the
    // command is taken, the output and the payload stay; the check says so too.
    let mut plant = Plant::new(Vehicle::paper());
    let mut ap = hover(&mut plant);
    ap.apply(C::SetParam {
        name: "SYS_FAILURE_EN".into(),
        value: 1.0,
    })
    .expect("param");
    let inj =
        vtol_sitl::vehicle::failure::Injection::decode(Some(102.0), Some(2.0), Some(9.0), None)
            .expect("servo 9 stuck");
    ap.apply(C::InjectFailure(inj)).expect("injected");
    ap.apply(C::Do(mission::items::DoCommand::SetServo {
        output: 9,
        pwm_us: 1900,
    }))
    .expect("release");
    let (ev, _, alt) = step(&mut ap, &mut plant, 20.0);
    let t = texts(&ev);
    assert!(
        t.iter()
            .any(|t| t.starts_with("Payload on output 9 not released")),
        "{t:?}"
    );
    assert!(alt < 0.1, "altitude moved {alt} m");
    assert!(!plant.state().attached.is_empty());
}
