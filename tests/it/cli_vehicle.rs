//! `vtol-sitl vehicle`: the report a user sees, text and JSON, and its errors; and the CLI's
//! errors for a file of the wrong kind, a missing file or a missing mission: each once, in one
//! line, with the hint a user needs.

use std::process::Command;

fn vtol_sitl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vtol-sitl"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs")
}

#[test]
fn json_report_has_every_configuration() {
    let out = vtol_sitl(&["vehicle", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["vehicle"], "paper");
    let configs = v["configurations"].as_array().expect("configurations");
    let released: Vec<_> = configs.iter().map(|c| c["released"].to_string()).collect();
    assert_eq!(
        released,
        [
            r#"[]"#,
            r#"["right"]"#,
            r#"["left"]"#,
            r#"["right","left"]"#
        ]
    );
    let masses: Vec<_> = configs
        .iter()
        .map(|c| c["mass_kg"].as_f64().expect("mass"))
        .collect();
    for (m, want) in masses.iter().zip([36.47, 34.47, 34.47, 32.47]) {
        assert!((m - want).abs() < 1e-9);
    }
    for c in configs {
        for key in [
            "cg_m",
            "inertia_cg_kgm2",
            "inertia_ref_kgm2",
            "principal_moments_kgm2",
        ] {
            assert!(c[key].is_array(), "{key} missing");
        }
        let hover = c["hover_rotor_speed"].as_array().expect("hover speeds");
        assert_eq!(hover.len(), 4);
        assert!(
            hover
                .iter()
                .all(|w| (250.0..400.0).contains(&w.as_f64().expect("number")))
        );
    }
    // What hover costs (issue 15): a rotor's electrical power about the 1,157 W T-Motor's
    // table gives for its share, at the pack's half charge; the rotors lift 2.2 times the
    // take-off weight.
    let p = &configs[0]["hover_power"];
    let watts = p["electrical_w"].as_array().expect("electrical power");
    let amps = p["current_a"].as_array().expect("current");
    for (w, a) in watts.iter().zip(amps) {
        let (w, a) = (w.as_f64().expect("W"), a.as_f64().expect("A"));
        assert!(
            (1100.0..1250.0).contains(&w) && (a - w / 46.2).abs() < 1e-9,
            "{w} W {a} A"
        );
    }
    let t_w = v["propulsion"]["thrust_to_weight"].as_f64().expect("T/W");
    assert!((2.1..2.3).contains(&t_w), "{t_w}");
    // Right released: the CG is 4.19 cm to the left.
    let cg_y = configs[1]["cg_m"][1].as_f64().expect("cg");
    assert!((cg_y + 0.04187).abs() < 1e-4);
    // The sensor set the plant models, as the file (paper.toml: on the estimator) says.
    let s = &v["sensors"];
    assert_eq!(s["estimator"], true);
    assert_eq!(s["gnss_position_sigma_m"][0], 0.8);
    assert!(s["gnss_position_tau_s"].as_f64().is_some_and(|t| t > 0.0));
}

#[test]
fn text_report_and_other_files() {
    let out = vtol_sitl(&["vehicle", "sitl/vehicles/paper-faithful.toml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("vehicle paper-faithful"));
    assert!(text.contains("mass model tabulated"));
    assert!(text.contains("released: right, left"));
    assert!(text.contains("hover rotor speed 1-4"));
    // The paper's k and b are not a propeller's: no power model, said so.
    assert!(text.contains("power: no model"), "{text}");
    assert!(
        text.contains("sensors (") && text.contains("GNSS 10 Hz"),
        "{text}"
    );
}

#[test]
fn bad_file_fails_with_the_reason() {
    let dir = std::env::temp_dir().join(format!("vtol-sitl-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string("sitl/vehicles/paper.toml")
        .expect("paper.toml")
        .replace("mass_kg = 32.47", "mass_kg = -1.0");
    std::fs::write(&bad, text).expect("write");
    let out = vtol_sitl(&["vehicle", bad.to_str().expect("path")]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("airframe.mass_kg"),
        "{err}"
    );
    let out = vtol_sitl(&["vehicle", "/nonexistent.toml"]);
    assert_eq!(out.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_default_vehicles_wing_is_reported_and_the_paper_faithful_one_has_none() {
    let out = vtol_sitl(&["vehicle", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let w = &v["wing"];
    // Derived from the stated 16 m/s stall at C_L,max 1.3, aspect ratio 7 (paper.toml).
    assert!(
        (w["stall_speed_mps"].as_f64().expect("stall") - 16.0).abs() < 0.01,
        "{w}"
    );
    assert!(
        (w["area_m2"].as_f64().expect("area") - 1.755).abs() < 0.001,
        "{w}"
    );
    assert!(
        w["cruise_throttle"]
            .as_f64()
            .is_some_and(|t| (0.3..0.9).contains(&t)),
        "{w}"
    );
    let text = String::from_utf8_lossy(&vtol_sitl(&["vehicle"]).stdout).to_string();
    assert!(text.contains("stall 16.00 m/s"), "{text}");
    let faithful = vtol_sitl(&["vehicle", "sitl/vehicles/paper-faithful.toml", "--json"]);
    let f: serde_json::Value = serde_json::from_slice(&faithful.stdout).expect("JSON");
    assert!(f.get("wing").is_none(), "{f}");
}

/// What `args` printed on stderr, after checking it failed with one line.
fn one_error_line(args: &[&str]) -> String {
    let out = vtol_sitl(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    err
}

#[test]
fn each_error_is_said_once_in_one_line_with_its_hint() {
    // A missing file: the OS's reason once.
    let err = one_error_line(&["sim", "nope.toml"]);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    let err = one_error_line(&["fly", "nope.plan", "--spawn"]);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    // A file of the other kind: which command takes it.
    let err = one_error_line(&["sim", "mission/plans/hop.waypoints"]);
    assert!(
        err.contains("a mission file") && err.contains("vtol-sitl fly"),
        "{err}"
    );
    let err = one_error_line(&["sim", "mission/plans/cruise-release.plan"]);
    assert!(err.contains("vtol-sitl fly"), "{err}");
    let err = one_error_line(&["fly", "mission/scenarios/paper-staggered.toml", "--spawn"]);
    assert!(
        err.contains("a scenario") && err.contains("vtol-sitl sim"),
        "{err}"
    );
    // No mission: the two ways to give one.
    let err = one_error_line(&["fly"]);
    assert!(
        err.contains("--trajectory") && err.contains(".plan"),
        "{err}"
    );
    // The plant alone has no autopilot: its options are not offered.
    let out = vtol_sitl(&["plant", "--controller", "paper"]);
    assert!(!out.status.success());
    let help = String::from_utf8_lossy(&vtol_sitl(&["plant", "--help"]).stdout).to_string();
    assert!(
        !help.contains("--controller") && !help.contains("--signing-key"),
        "{help}"
    );
    // Nor does the autopilot alone take the plant's: its clock is the plant's.
    for opt in ["--speedup", "--wind", "--home", "--hil-rate"] {
        // (--help after it: were the option taken, this would print help and succeed, not
        // start an autopilot that never ends.)
        let out = vtol_sitl(&["autopilot", opt, "1", "--help"]);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(
            !out.status.success() && err.contains(opt),
            "autopilot {opt}: {err}"
        );
    }
    let help = String::from_utf8_lossy(&vtol_sitl(&["autopilot", "--help"]).stdout).to_string();
    assert!(
        help.contains("--vehicle") && help.contains("--instance") && !help.contains("--speedup"),
        "{help}"
    );
    // --speedup without --spawn is refused, not ignored.
    let out = vtol_sitl(&["fly", "mission/plans/hop.waypoints", "--speedup", "5"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--spawn"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn bench_prints_every_figure_beside_its_limit() {
    // Behaviour, not speed: one repetition of each, a small study; every row a finite figure.
    let out = vtol_sitl(&["bench", "--runs", "1", "--mc-runs", "6"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| ")).collect();
    for what in [
        "floor: one HIL exchange",
        "plant step, paper-faithful",
        "plant step, default",
        "sim --bench, paper-faithful, paper controller",
        "sim --bench, default, cascade |",
        "sim --bench, default, cascade, --estimator",
        "run --speedup max --bench",
        "main job: fly",
        "montecarlo",
    ] {
        let row = rows
            .iter()
            .find(|r| r.contains(what))
            .unwrap_or_else(|| panic!("no row {what:?} in\n{text}"));
        assert!(!row.contains("NaN") && !row.contains("inf"), "{row}");
    }
}

#[test]
fn bench_outside_the_repository_says_where_to_run_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_vtol-sitl"))
        .args(["bench"])
        .current_dir(std::env::temp_dir())
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("repository's root"), "{err}");
}
