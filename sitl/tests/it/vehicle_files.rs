//! Vehicle files: the shipped ones load; bad ones each give a clear error naming the file, the
//! field and what is allowed, and never panic.

use sitl::{Vehicle, VehicleError};

const PAPER: &str = include_str!("../../vehicles/paper.toml");
const FAITHFUL: &str = include_str!("../../vehicles/paper-faithful.toml");

fn edit(base: &str, from: &str, to: &str) -> String {
    assert!(
        base.contains(from),
        "test fixture: {from:?} not in the file"
    );
    base.replacen(from, to, 1)
}

fn error_of(text: &str) -> String {
    match Vehicle::from_toml(text, "bad.toml") {
        Ok(_) => panic!("accepted a bad vehicle file"),
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("bad.toml: "),
                "error does not name the file: {msg}"
            );
            msg
        }
    }
}

#[test]
fn shipped_vehicles_load() {
    for path in ["vehicles/paper.toml", "vehicles/paper-faithful.toml"] {
        let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
        Vehicle::load(&full).unwrap_or_else(|e| panic!("{e}"));
    }
    let v = Vehicle::paper();
    assert_eq!(v.name, "paper");
    assert_eq!(v.stations.len(), 2);
    assert_eq!(
        (v.stations[0].servo_output, v.stations[1].servo_output),
        (9, 10)
    );
    assert_eq!(v.step_us, 1000);
    assert_eq!((v.battery.cells, v.battery.capacity_mah), (12, 44_000.0));
    assert_eq!(v.sensors.gnss, sitl::sensors::SensorParams::DEFAULT.gnss);
    assert_eq!(
        v.sensors.imu.rotor_speed_max_radps,
        v.rotors.speed_max_radps
    );
    let ideal = Vehicle::from_toml(
        &edit(
            &std::fs::read_to_string(format!(
                "{}/vehicles/paper.toml",
                env!("CARGO_MANIFEST_DIR")
            ))
            .expect("file"),
            "model = \"default\"",
            "model = \"ideal\"\ngnss_latency_s = 0.2",
        ),
        "ideal.toml",
    )
    .expect("ideal");
    assert_eq!(ideal.sensors.imu.gyro_noise_density, 0.0);
    assert_eq!(
        ideal.sensors.gnss.latency_s, 0.2,
        "an override on the ideal set"
    );
}

#[test]
fn missing_file_is_an_io_error() {
    let e = Vehicle::load("/nonexistent/vehicle.toml").expect_err("no file");
    assert!(matches!(e, VehicleError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/vehicle.toml"));
}

/// (what is wrong, edited file, words the message must contain)
fn bad_files() -> Vec<(&'static str, String, Vec<&'static str>)> {
    let p = PAPER;
    let f = FAITHFUL;
    vec![
        ("TOML syntax", edit(p, "mass_kg = 32.47", "mass_kg = = 32.47"), vec!["line"]),
        ("misspelt key", edit(p, "arm_length_m = 0.5", "arm_length = 0.5"), vec!["unknown field", "arm_length"]),
        ("missing key", edit(p, "speed_max_radps = 470.0", ""), vec!["speed_max_radps"]),
        ("wrong type", edit(p, "arm_length_m = 0.5", "arm_length_m = \"half\""), vec!["arm_length_m"]),
        ("unknown formulation", edit(p, "rotation = \"newton-euler\"", "rotation = \"rk45\""), vec!["rk45", "newton-euler"]),
        ("zero mass", edit(p, "mass_kg = 32.47", "mass_kg = 0.0"), vec!["airframe.mass_kg", "> 0"]),
        ("NaN mass", edit(p, "mass_kg = 2.0", "mass_kg = nan"), vec!["station[0].mass_kg"]),
        (
            "asymmetric tensor",
            edit(p, "[ 0.0288, 0.0,    9.5178]", "[ 0.0388, 0.0,    9.5178]"),
            vec!["airframe.inertia_ref_kgm2", "not symmetric"],
        ),
        (
            "negative moment",
            edit(p, "[ 0.0,    1.2168, 0.0   ]", "[ 0.0,   -1.2168, 0.0   ]"),
            vec!["airframe.inertia_ref_kgm2", "positive definite"],
        ),
        (
            "triangle inequality",
            edit(p, "[ 0.0288, 0.0,    9.5178]", "[ 0.0288, 0.0,    15.0]"),
            vec!["airframe.inertia_ref_kgm2", "triangle"],
        ),
        (
            "CG so far out the airframe's own tensor is impossible",
            edit(p, "cg_m = [-0.014374245643822026, 0.0, 0.007443196081599054]", "cg_m = [0.0, 0.0, 1.0]"),
            vec!["airframe.cg_m", "still a physical tensor"],
        ),
        ("servo output 17", edit(p, "servo_output = 10", "servo_output = 17"), vec!["station[1].servo_output", "1 to 16"]),
        ("negative servo output", edit(p, "servo_output = 10", "servo_output = -3"), vec!["station[1].servo_output"]),
        ("same servo twice", edit(p, "servo_output = 10", "servo_output = 9"), vec!["station[1].servo_output", "differ"]),
        ("same name twice", edit(p, "name = \"left\"", "name = \"right\""), vec!["station[1].name", "unique"]),
        ("speed limits crossed", edit(p, "speed_min_radps = 0.0", "speed_min_radps = 500.0"), vec!["rotors.speed_max_radps", "greater than rotors.speed_min_radps"]),
        ("negative motor lag", edit(p, "time_constant_s = 0.05", "time_constant_s = -0.05"), vec!["rotors.time_constant_s"]),
        ("motor lag too short to integrate", edit(p, "time_constant_s = 0.05", "time_constant_s = 0.001"), vec!["rotors.time_constant_s", "5 integration steps"]),
        ("integrator rate", edit(p, "integrator_rate_hz = 1000", "integrator_rate_hz = 3000"), vec!["dynamics.integrator_rate_hz"]),
        ("negative gusts", edit(p, "gust_intensity_mps = 0.0", "gust_intensity_mps = -1.0"), vec!["wind.gust_intensity_mps"]),
        ("negative drag", edit(p, "coefficient_kgpm = 0.0", "coefficient_kgpm = -1.0"), vec!["drag.coefficient_kgpm"]),
        ("station without its mass", edit(p, "mass_kg = 2.0\n", ""), vec!["station[0].mass_kg", "required"]),
        ("release PWM", edit(p, "release_pwm_us = 1700", "release_pwm_us = 3000"), vec!["payload.release_pwm_us"]),
        ("no cells", edit(p, "cells = 12", "cells = 0"), vec!["battery.cells", ">= 1"]),
        ("half a cell", edit(p, "cells = 12", "cells = 6.5"), vec!["battery.cells", "whole"]),
        ("full below empty", edit(p, "cell_full_v = 4.2", "cell_full_v = 3.4"), vec!["battery.cell_full_v", "above battery.cell_empty_v"]),
        ("no capacity", edit(p, "capacity_mah = 44000", "capacity_mah = 0"), vec!["battery.capacity_mah"]),
        ("an unknown sensor model", edit(p, "model = \"default\"", "model = \"perfect\""), vec!["perfect"]),
        ("negative gyro noise", edit(p, "seed = 1", "seed = 1\ngyro_noise_density = -1.0"), vec!["sensors.gyro_noise_density"]),
        ("a GNSS at 100 Hz", edit(p, "seed = 1", "seed = 1\ngnss_rate_hz = 100.0"), vec!["sensors.gnss_rate_hz", "<= 50"]),
        ("a sensor typo", edit(p, "seed = 1", "seed = 1\ngyro_nosie_density = 1.0"), vec!["gyro_nosie_density"]),
        ("a battery typo", edit(p, "capacity_mah = 44000", "capacity_mah = 44000\nhover_powr_w = 5000"), vec!["hover_powr_w"]),
        (
            "a hover power beside the rotors' power model",
            edit(p, "capacity_mah = 44000", "capacity_mah = 44000\nhover_power_w = 5000"),
            vec!["battery.hover_power_w", "rotors.efficiency", "one of them"],
        ),
        ("an efficiency above 1", edit(p, "efficiency = 0.84", "efficiency = 1.5"), vec!["rotors.efficiency", "<= 1"]),
        ("no efficiency", edit(p, "efficiency = 0.84", "efficiency = 0.0"), vec!["rotors.efficiency", "> 0"]),
        (
            "no mass properties",
            "name = \"bare\"\n[rotors]\nlayout = \"x\"\narm_length_m = 0.5\nthrust_coefficient = 1.2\ndrag_coefficient = 0.08\nspeed_max_radps = 10.0\n".to_string(),
            vec!["airframe", "required"],
        ),
        (
            "tabulated configuration missing",
            edit(f, "released = [\"left\"]", "released = [\"left\", \"right\"]"),
            vec!["tabulated.configuration[3].released", "once"],
        ),
        (
            "tabulated unknown station",
            edit(f, "released = [\"right\"]", "released = [\"centre\"]"),
            vec!["tabulated.configuration[1].released", "centre", "right, left"],
        ),
        (
            "tabulated with station masses",
            edit(f, "servo_output = 9", "servo_output = 9\nmass_kg = 2.0"),
            vec!["station[0]", "not used"],
        ),
        (
            "tabulated and airframe",
            format!("{f}\n[airframe]\nmass_kg = 1.0\ncg_m = [0.0, 0.0, 0.0]\ninertia_ref_kgm2 = [[1.0,0.0,0.0],[0.0,1.0,0.0],[0.0,0.0,1.0]]\n"),
            vec!["one way"],
        ),
    ]
}

#[test]
fn bad_vehicle_files_give_clear_errors() {
    let cases = bad_files();
    assert!(cases.len() >= 12);
    for (what, text, words) in cases {
        let msg = error_of(&text);
        if std::env::var_os("SHOW_ERRORS").is_some() {
            eprintln!("{what}: {msg}");
        }
        for w in words {
            assert!(msg.contains(w), "{what}: {w:?} not in error: {msg}");
        }
    }
}

#[test]
fn tabulated_must_cover_every_release_order() {
    // Drop the left-only configuration: the left payload may go first in some flight.
    let start = FAITHFUL.find("# Not in the paper").expect("fixture");
    let end = FAITHFUL[start..]
        .find("[[tabulated.configuration]]\nreleased = [\"right\", \"left\"]")
        .expect("fixture")
        + start;
    let text = format!("{}{}", &FAITHFUL[..start], &FAITHFUL[end..]);
    let msg = error_of(&text);
    assert!(
        msg.contains("every combination") && msg.contains("[\"left\"]"),
        "{msg}"
    );
}

#[test]
fn wind_takes_dryden_turbulence_and_a_discrete_gust() {
    let gust =
        "\n[wind.gust]\nstart_s = 30.0\namplitude_ned_mps = [0.0, 3.0, -1.0]\nlength_m = 25.0\n";
    let text = edit(PAPER, "[wind]", "[wind]\nturbulence = \"moderate\"") + gust;
    let v = Vehicle::from_toml(&text, "t.toml").expect("valid");
    assert!((v.wind.turbulence_w20_mps - sitl::wind::W20_MODERATE_MPS).abs() < 1e-12);
    let g = v.wind.discrete_gust.expect("gust");
    assert_eq!((g.start_s, g.length_m), (30.0, 25.0));
    for (bad, field) in [
        ("turbulence = \"stormy\"", "unknown variant"),
        ("turbulence_w20_mps = -1.0", "wind.turbulence_w20_mps"),
    ] {
        let msg = error_of(&edit(PAPER, "[wind]", &format!("[wind]\n{bad}")));
        assert!(msg.contains(field), "{msg}");
    }
    let msg = error_of(&(PAPER.to_string() + &gust.replace("25.0", "0.0")));
    assert!(msg.contains("wind.gust.length_m"), "{msg}");
}
