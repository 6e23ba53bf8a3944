//! One release threshold for the plant and the autopilot (issue 28 part 3): a vehicle file's
//! `payload.release_pwm_us` is told to the autopilot as `PLD_REL_PWM` by `run` and `sim`, so a
//! PWM that makes the plant release makes the autopilot's belief (the feed-forward, the
//! release check) follow, and one that does not leaves both alone. Flown with a copy of the
//! default vehicle whose threshold is 1600 µs: 1650 releases and flies as the default vehicle
//! flies its 1900 µs release; 1550 releases nothing.

use std::time::{Duration, Instant};

use mavlink::dialects::common::*;
use mission::Scenario;
use sitl::Vehicle;
use vtol_sitl::sim::{self, Flight, SimOptions};

const PAPER_TOML: &str = include_str!("../../sitl/vehicles/paper.toml");
const HELIX: &str = include_str!("../../mission/scenarios/helix-drop.toml");

/// The default vehicle, released at 1600 µs instead of 1700.
fn vehicle_1600() -> Vehicle {
    let text = PAPER_TOML.replacen("release_pwm_us = 1700", "release_pwm_us = 1600", 1);
    assert_ne!(text, PAPER_TOML, "paper.toml's threshold line moved");
    let v = Vehicle::from_toml(&text, "paper-release-1600.toml").expect("valid");
    assert_eq!(v.release_pwm_us, 1600);
    v
}

/// helix-drop (the default vehicle, the cascade, a release on each turn), its releases
/// commanded at `pwm_us` (the scenario file's `pwm_us`), or the gripper's 1900 µs.
fn helix(pwm_us: Option<u16>) -> Scenario {
    let dir = format!("{}/mission/scenarios", env!("CARGO_MANIFEST_DIR"));
    let text = match pwm_us {
        Some(p) => HELIX.replace("stations = [", &format!("pwm_us = {p}\nstations = [")),
        None => HELIX.to_string(),
    };
    let s = Scenario::from_toml(&text, "helix-drop.toml", std::path::Path::new(&dir))
        .expect("scenario");
    assert_eq!(s.releases.len(), 2);
    assert!(s.releases.iter().all(|r| r.pwm_us == pwm_us));
    s
}

fn fly(s: &Scenario, v: &Vehicle, params: &[(&str, f64)]) -> Flight {
    let mut o = SimOptions::for_scenario(s);
    o.params = params.iter().map(|(n, x)| (n.to_string(), *x)).collect();
    sim::fly(s, v, &o).expect("flies")
}

/// The largest difference of the events' path errors (max and at the window's end) between
/// two flights, m.
fn path_error_difference_m(a: &Flight, b: &Flight) -> f64 {
    assert_eq!(a.summary.events.len(), b.summary.events.len());
    a.summary
        .events
        .iter()
        .zip(&b.summary.events)
        .map(|(x, y)| {
            (x.max_position_error_m - y.max_position_error_m)
                .abs()
                .max((x.error_at_end_m - y.error_at_end_m).abs())
        })
        .fold(
            (a.summary.rms_position_error_m - b.summary.rms_position_error_m).abs(),
            f64::max,
        )
}

fn attached_at_end(f: &Flight) -> u16 {
    f.samples.last().expect("samples").attached
}

#[test]
fn sim_a_1600_us_vehicle_releases_at_1650_with_the_belief_following_and_not_at_1550() {
    let v = vehicle_1600();
    let p =
        sim::params_for_vehicle(&v, vtol_sitl::control::ControllerKind::Cascade).expect("params");
    assert_eq!(
        p.get("PLD_REL_PWM"),
        Ok(1600.0),
        "told the vehicle file's threshold"
    );
    let default = fly(&helix(None), &Vehicle::paper(), &[]);
    assert_eq!(
        attached_at_end(&default),
        0,
        "the default flight releases both"
    );

    // 1650 µs: the plant releases both, the feed-forward follows (each release checked on the
    // mass estimate and found made), and the path is the default 1900 µs flight's.
    let at_1650 = fly(&helix(Some(1650)), &v, &[]);
    assert!(!at_1650.summary.crashed);
    assert_eq!(attached_at_end(&at_1650), 0, "both released");
    let checks = &at_1650.summary.release_checks;
    assert!(
        checks.len() == 2 && checks.iter().all(|c| c.released),
        "{checks:?}"
    );
    let d = path_error_difference_m(&at_1650, &default);
    assert!(d < 0.02, "path error {d} m from the default flight's");

    // The defect this fixes: the autopilot told the old fixed threshold (1700) does not
    // believe 1650 releases while the plant releases: no feed-forward, no check, a worse path.
    let unbelieved = fly(&helix(Some(1650)), &v, &[("PLD_REL_PWM", 1700.0)]);
    assert_eq!(attached_at_end(&unbelieved), 0, "the plant released");
    assert!(unbelieved.summary.release_checks.is_empty());
    let d_unbelieved = path_error_difference_m(&unbelieved, &default);
    assert!(
        d_unbelieved > d + 0.02,
        "without the belief {d_unbelieved} m, with it {d} m"
    );

    // 1550 µs: below the threshold, nothing goes and the autopilot believes nothing went.
    let at_1550 = fly(&helix(Some(1550)), &v, &[]);
    assert!(!at_1550.summary.crashed);
    assert_eq!(attached_at_end(&at_1550), 0b11, "nothing released");
    assert!(at_1550.summary.release_checks.is_empty());
    assert!(
        at_1550
            .summary
            .events
            .iter()
            .all(|e| e.max_position_error_m < 0.05),
        "{:?}",
        at_1550.summary.events
    );
}

/// Reads positions until the vehicle's clock has run `secs` of sim time.
fn wait_sim(g: &mut crate::common::Gcs, secs: f64) {
    let t0 = g.position().time_boot_ms;
    let wall = Instant::now();
    while f64::from(g.position().time_boot_ms.saturating_sub(t0)) < secs * 1e3 {
        assert!(wall.elapsed() < Duration::from_secs(60), "sim time stalled");
    }
}

fn servo9_us(g: &mut crate::common::Gcs) -> u16 {
    g.wait(5.0, |m| match m {
        MavMessage::SERVO_OUTPUT_RAW(s) => Some(s.servo9_raw),
        _ => None,
    })
    .expect("SERVO_OUTPUT_RAW")
}

/// An integer parameter (it travels byte-wise).
fn read_int_param(g: &mut crate::common::Gcs, name: &str) -> i32 {
    g.param_value(name).param_value.to_bits() as i32
}

fn set_servo(g: &mut crate::common::Gcs, output: f32, pwm_us: f32) {
    assert_eq!(
        g.command(183, [output, pwm_us, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
}

#[test]
fn run_a_1600_us_vehicle_does_not_release_at_1550_and_releases_at_1650_with_the_belief_following() {
    let mut g = crate::common::start_vehicle(vehicle_1600(), 20.0, 300.0);
    assert_eq!(read_int_param(&mut g, "PLD_REL_PWM"), 1600, "run told it");
    g.take_off(10.0, 9_500);
    wait_sim(&mut g, 10.0);
    // 1550 µs over DO_SET_SERVO: on the output, and neither the plant nor the autopilot
    // releases.
    set_servo(&mut g, 9.0, 1550.0);
    wait_sim(&mut g, 5.0);
    assert_eq!(servo9_us(&mut g), 1550);
    assert!(
        !g.texts
            .iter()
            .any(|t| t.contains("released") || t.contains("Release")),
        "{:?}",
        g.texts
    );
    // 1650 µs: the plant releases (its notice) and the autopilot's belief follows: the
    // feed-forward's check finds the mass gone (a belief that did not follow has nothing to
    // check; one the plant did not match would say "not released").
    set_servo(&mut g, 9.0, 1650.0);
    assert_eq!(
        g.text_containing(10.0, "payload right released").as_deref(),
        Some("payload right released")
    );
    let confirmed = g.text_containing(10.0, "Release on output 9 confirmed");
    assert!(
        confirmed.is_some(),
        "the belief did not follow: {:?}",
        g.texts
    );
    assert_eq!(servo9_us(&mut g), 1650);
    wait_sim(&mut g, 3.0);
    assert!(
        !g.texts.iter().any(|t| t.contains("not released")),
        "{:?}",
        g.texts
    );
    let alt_mm = g.relative_alt_mm();
    assert!(
        (9_800..=10_200).contains(&alt_mm),
        "holds 10 m: {alt_mm} mm"
    );
}
