//! Closed-loop flights: the controllers hold and step, the paper's scenarios reproduce its
//! figures with its controller, and the production cascade does better on the physical
//! vehicle. Everything through the library calls `vtol-sitl sim` is built on.

use std::path::{Path, PathBuf};

use mission::Scenario;
use nalgebra::Vector3;
use sitl::{ActuatorCommand, InitialState, Plant, Vehicle};
use vtol_sitl::control::{ControllerKind, FlightControl, Setpoint, VehicleState};
use vtol_sitl::sim::{Flight, SimOptions, fly, params_for};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(root().join("mission/scenarios").join(name)).expect("scenario")
}

fn vehicle(name: &str) -> Vehicle {
    Vehicle::load(root().join("sitl/vehicles").join(name)).expect("vehicle")
}

fn flight(
    scenario_name: &str,
    vehicle_name: Option<&str>,
    controller: Option<ControllerKind>,
) -> Flight {
    let s = scenario(scenario_name);
    let v = match vehicle_name {
        Some(n) => vehicle(n),
        None => Vehicle::load(&s.vehicle).expect("scenario's vehicle"),
    };
    let mut o = SimOptions::for_scenario(&s);
    if let Some(c) = controller {
        o.controller = c;
    }
    fly(&s, &v, &o).expect("flies")
}

/// Holds `sp` from a hover at `start` for `seconds`, returns the position error at each step.
fn closed_loop(kind: ControllerKind, start: Vector3<f64>, sp: Setpoint, seconds: f64) -> Vec<f64> {
    let v = vehicle("paper.toml");
    let s = scenario("paper-staggered.toml");
    let mut o = SimOptions::for_scenario(&s);
    o.controller = kind;
    let params = params_for(&s, &v, &o).expect("params");
    let mut control = FlightControl::from_params(&params).expect("control");
    let hover = Plant::new(v.clone()).hover_rotor_speeds().expect("hover");
    let mut plant = Plant::with_initial(v, InitialState::at_rest(start, hover));
    let mut state = plant.state();
    let mut errors = Vec::new();
    for k in 0..(seconds * 250.0) as u64 {
        let vs = VehicleState {
            time_us: k * 4000,
            ..vtol_sitl::plant_link::true_vehicle_state(&state)
        };
        let out = control.update(&vs, &sp, 0.004);
        errors.push((sp.pos_ned_m - state.pos_ned_m).norm());
        state = plant.step(&ActuatorCommand::rotors(out.mixer.rotor_speed_radps), 4000);
        assert!(state.crash.is_none());
    }
    errors
}

#[test]
fn both_controllers_hold_a_hover() {
    let p = Vector3::new(0.0, 0.0, -20.0);
    for kind in [ControllerKind::Cascade, ControllerKind::Paper] {
        let e = closed_loop(kind, p, Setpoint::hold(p, 0.0), 30.0);
        let worst = e.iter().fold(0.0f64, |a, b| a.max(*b));
        assert!(worst < 1e-6, "{kind:?}: drifted {worst:e} m");
    }
}

#[test]
fn a_one_metre_step_settles() {
    let p = Vector3::new(0.0, 0.0, -20.0);
    // Cascade: 1 m north, within 5 cm in 8 s, overshoot under 20 %.
    let e = closed_loop(
        ControllerKind::Cascade,
        p,
        Setpoint::hold(p + Vector3::new(1.0, 0.0, 0.0), 0.0),
        20.0,
    );
    let settled = e
        .iter()
        .rposition(|x| *x > 0.05)
        .map_or(0.0, |i| (i + 1) as f64 * 0.004);
    assert!(settled < 8.0, "cascade settles in {settled} s");
    assert!(e.last().copied().unwrap_or(1.0) < 0.01);
    // Overshoot: once the error first falls below 1 cm, how far it comes back out.
    let first_in = e
        .iter()
        .position(|x| *x < 0.01)
        .expect("reaches the setpoint");
    let overshoot = e[first_in..].iter().fold(0.0f64, |a, b| a.max(*b));
    assert!(overshoot < 0.2, "overshoot {overshoot} m");
    // Paper: 1 m up, within 5 cm (its vertical loop is slow: the integral makes it overshoot).
    let e = closed_loop(
        ControllerKind::Paper,
        p,
        Setpoint::hold(p + Vector3::new(0.0, 0.0, -1.0), 0.0),
        90.0,
    );
    let settled = e
        .iter()
        .rposition(|x| *x > 0.05)
        .map_or(0.0, |i| (i + 1) as f64 * 0.004);
    assert!(settled < 60.0, "paper settles in {settled} s");
    assert!(e.last().copied().unwrap_or(1.0) < 0.02);
}

#[test]
fn paper_controller_on_the_paper_vehicle_reproduces_the_paper() {
    // Section 5: 0.83 m with both released at once, 0.42 m with one (within 10 %).
    let both = flight("paper-simultaneous.toml", None, None);
    let s = &both.summary;
    assert_eq!(s.controller, ControllerKind::Paper);
    assert_eq!(s.vehicle, "paper-faithful");
    assert!(!s.crashed && s.saturated_fraction == 0.0);
    let e = &s.events[0];
    assert_eq!(e.stations, ["right", "left"]);
    assert!(
        (e.max_altitude_error_m - 0.83).abs() <= 0.083,
        "both: {}",
        e.max_altitude_error_m
    );
    let one = flight("paper-staggered.toml", None, None);
    let s = &one.summary;
    assert!(!s.crashed && s.saturated_fraction == 0.0);
    assert_eq!(s.events.len(), 2);
    for e in &s.events {
        assert!(
            (e.max_altitude_error_m - 0.42).abs() <= 0.042,
            "one: {}",
            e.max_altitude_error_m
        );
    }
    // Before the releases it tracks the trajectory within a few centimetres.
    assert!(s.max_error_before_first_release_m < 0.1);
    // Recovery takes tens of seconds, as the paper says ("at least 25 s" between releases).
    let rec = s.events[0].recovery_time_s.expect("recovers");
    assert!((15.0..40.0).contains(&rec), "recovery {rec}");
}

#[test]
fn cascade_on_the_physical_vehicle_does_better() {
    let both = flight(
        "paper-simultaneous.toml",
        Some("paper.toml"),
        Some(ControllerKind::Cascade),
    );
    let s = &both.summary;
    assert!(!s.crashed && s.saturated_fraction == 0.0);
    let e = &s.events[0];
    assert!(
        e.max_altitude_error_m <= 0.83 / 3.0,
        "both: {}",
        e.max_altitude_error_m
    );
    let rec = e.recovery_time_s.expect("recovers");
    assert!(rec < 10.0, "recovery {rec} s");
    let stag = flight(
        "paper-staggered.toml",
        Some("paper.toml"),
        Some(ControllerKind::Cascade),
    );
    for e in &stag.summary.events {
        // The 14 N m of roll after a single release is held within a few degrees.
        assert!(e.max_roll_deg < 3.0, "roll {}", e.max_roll_deg);
        assert!(e.recovery_time_s.is_some_and(|r| r < 10.0));
    }
    // The helix example flies too.
    let helix = flight("helix-drop.toml", None, None);
    assert!(!helix.summary.crashed && helix.summary.events.len() == 2);
}

#[test]
fn same_scenario_same_flight() {
    let a = flight(
        "paper-staggered.toml",
        Some("paper.toml"),
        Some(ControllerKind::Cascade),
    );
    let b = flight(
        "paper-staggered.toml",
        Some("paper.toml"),
        Some(ControllerKind::Cascade),
    );
    assert_eq!(a, b);
    assert_eq!(a.samples.len(), 240 * 50);
}

#[test]
fn releases_reach_the_plant_at_their_time() {
    let f = flight("paper-staggered.toml", None, None);
    let at = |t: f64| f.samples.iter().find(|s| s.t_s >= t).expect("sample");
    assert_eq!(at(159.9).attached, 0b11);
    assert_eq!(at(160.1).attached, 0b10);
    assert!((at(160.1).mass_kg - 34.47).abs() < 1e-12);
    assert_eq!(at(200.1).attached, 0);
}

#[test]
fn unknown_station_in_a_scenario_is_a_clear_error() {
    let mut s = scenario("paper-staggered.toml");
    s.releases[1].stations = vec!["centre".into()];
    let v = vehicle("paper.toml");
    let e = fly(&s, &v, &SimOptions::for_scenario(&s)).expect_err("unknown station");
    let msg = e.to_string();
    assert!(
        msg.contains("release[1]") && msg.contains("centre") && msg.contains("right, left"),
        "{msg}"
    );
    let mut o = SimOptions::for_scenario(&s);
    o.params.insert("PAP_POS_P".into(), -3.0);
    let s = scenario("paper-staggered.toml");
    let e = fly(&s, &v, &o).expect_err("bad param");
    assert!(e.to_string().contains("PAP_POS_P"));
}

#[test]
fn sim_command_writes_what_the_library_computes() {
    let out: PathBuf = std::env::temp_dir().join(format!("vtol-sitl-sim-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_vtol-sitl"))
        .args(["sim", "mission/scenarios/paper-simultaneous.toml", "--out"])
        .arg(&out)
        .current_dir(root())
        .output()
        .expect("runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(
        stdout.contains("0.83 m") && stdout.contains("records:"),
        "{stdout}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let lib = flight("paper-simultaneous.toml", None, None);
    let e = &lib.summary.events[0];
    let j = &summary["events"][0];
    assert_eq!(
        j["max_altitude_error_m"].as_f64(),
        Some(e.max_altitude_error_m)
    );
    assert_eq!(
        j["max_position_error_m"].as_f64(),
        Some(e.max_position_error_m)
    );
    assert_eq!(j["recovery_time_s"].as_f64(), e.recovery_time_s);
    assert_eq!(j["time_s"].as_f64(), Some(160.0));
    assert_eq!(
        summary["rms_position_error_m"].as_f64(),
        Some(lib.summary.rms_position_error_m)
    );
    assert!(summary["wall_time_s"].as_f64().is_some_and(|w| w > 0.0));
    for key in [
        "max_error_before_first_release_m",
        "controller",
        "vehicle",
        "sim_time_s",
    ] {
        assert!(!summary[key].is_null(), "{key}");
    }
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 1 + lib.samples.len());
    assert!(csv.starts_with("t_s,x_des_m"));
    for png in ["path3d.png", "altitude.png", "attitude.png", "rotors.png"] {
        let bytes = std::fs::read(out.join(png)).expect("plot");
        assert!(
            bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000,
            "{png}"
        );
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn sweep_finds_the_release_interval() {
    let s = scenario("paper-staggered.toml");
    let v = Vehicle::load(&s.vehicle).expect("vehicle");
    let o = SimOptions::for_scenario(&s);
    let list = [10.0, 20.0, 30.0, 40.0];
    let r = vtol_sitl::sim::sweep::release_interval(&s, &v, &o, &list, &|| {}).expect("sweep");
    assert_eq!(r.intervals.len(), 4);
    // The first release's recovery time is where the sweep turns safe.
    let rec = flight("paper-staggered.toml", None, None).summary.events[0]
        .recovery_time_s
        .expect("recovers");
    for i in &r.intervals {
        assert_eq!(
            i.safe,
            i.interval_s > rec,
            "interval {} vs recovery {rec}",
            i.interval_s
        );
    }
    assert_eq!(r.shortest_safe_interval_s, Some(30.0));
    // And the staggered scenario's own interval (40 s) is the sim's second event.
    let own = &r.intervals[3];
    let f = flight("paper-staggered.toml", None, None);
    assert!((own.max_error_after_m - f.summary.events[1].max_position_error_m).abs() < 0.05);
}

/// A half turn in place, as PX4 flies it (tilt first, the heading weighted by MC_YAW_WEIGHT):
/// the cascade on the physical vehicle turns 179 deg at 20 m within a few degrees of level and
/// 0.1 m of where it was, and ends on the new heading.
#[test]
fn a_half_turn_in_place_stays_level_and_in_place() {
    let v = vehicle("paper.toml");
    let s = scenario("paper-staggered.toml");
    let mut o = SimOptions::for_scenario(&s);
    o.controller = ControllerKind::Cascade;
    let params = params_for(&s, &v, &o).expect("params");
    let mut control = FlightControl::from_params(&params).expect("control");
    let start = Vector3::new(0.0, 0.0, -20.0);
    let hover = Plant::new(v.clone()).hover_rotor_speeds().expect("hover");
    let mut plant = Plant::with_initial(v, InitialState::at_rest(start, hover));
    let yaw_sp = 179f64.to_radians();
    let sp = Setpoint::hold(start, yaw_sp);
    let mut state = plant.state();
    let (mut tilt_max_deg, mut off_max_m) = (0.0f64, 0.0f64);
    let mut yaw = 0.0;
    for k in 0..(15.0 * 250.0) as u64 {
        let vs = VehicleState {
            time_us: k * 4000,
            ..vtol_sitl::plant_link::true_vehicle_state(&state)
        };
        let (roll, pitch, y) = vs.attitude.euler_angles();
        let tilt = (roll.cos() * pitch.cos()).clamp(-1.0, 1.0).acos();
        tilt_max_deg = tilt_max_deg.max(tilt.to_degrees());
        off_max_m = off_max_m.max((state.pos_ned_m - start).norm());
        yaw = y;
        let out = control.update(&vs, &sp, 0.004);
        state = plant.step(&ActuatorCommand::rotors(out.mixer.rotor_speed_radps), 4000);
        assert!(state.crash.is_none());
    }
    assert!(tilt_max_deg < 3.0, "tilted {tilt_max_deg:.1} deg");
    assert!(off_max_m < 0.1, "moved {off_max_m:.3} m");
    assert!(
        (yaw - yaw_sp).abs() < 2f64.to_radians(),
        "heading {:.1} deg",
        yaw.to_degrees()
    );
}
