//! `vtol-sitl montecarlo` through the CLI, as a user runs it: the same seed gives the same
//! records with one worker and with two, shards merged give the whole study's records, the
//! paper controller's exceedance curve steps where the deterministic sweep says, and bad
//! input is one clear line.

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_vtol-sitl");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vtol-mc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn mc(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(BIN)
        .current_dir(ROOT)
        .arg("montecarlo")
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(f).display()))
}

const STUDY: [&str; 9] = [
    "mission/scenarios/paper-staggered.toml",
    "--controller",
    "cascade",
    "--vehicle",
    "sitl/vehicles/paper.toml",
    "--runs",
    "12",
    "--seed",
    "42",
];

#[test]
fn the_same_seed_gives_the_same_study_on_one_worker_and_on_two_and_in_shards() {
    let (one, two, merged) = (tmp("one"), tmp("two"), tmp("merged"));
    let with = |extra: &[&str]| -> Vec<String> {
        STUDY.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let run = |args: Vec<String>| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, stdout, stderr) = mc(&a);
        assert!(ok, "{stderr}");
        stdout
    };
    let stdout = run(with(&[
        "--jobs",
        "1",
        "--limit",
        "altitude_excursion_m=0.01",
        "--out",
        one.to_str().expect("path"),
    ]));
    assert!(
        stdout.contains("12 flights") && stdout.contains("P(altitude_excursion_m > 0.01)"),
        "{stdout}"
    );
    run(with(&[
        "--jobs",
        "2",
        "--limit",
        "altitude_excursion_m=0.01",
        "--out",
        two.to_str().expect("path"),
    ]));
    assert_eq!(read(&one, "summary.json"), read(&two, "summary.json"));
    assert_eq!(read(&one, "runs.csv"), read(&two, "runs.csv"));
    for f in ["histograms.png", "runs.csv", "summary.json"] {
        assert!(one.join(f).exists(), "{f}");
    }
    // Two shards, flown apart, merged: the same records (what the Ray driver does).
    let (a, b) = (merged.join("a.csv"), merged.join("b.csv"));
    std::fs::create_dir_all(&merged).expect("dir");
    run(with(&[
        "--shard",
        "5:12",
        "--rows",
        b.to_str().expect("path"),
    ]));
    run(with(&[
        "--shard",
        "0:5",
        "--rows",
        a.to_str().expect("path"),
    ]));
    let out = merged.join("out");
    run(with(&[
        "--limit",
        "altitude_excursion_m=0.01",
        "--merge",
        b.to_str().expect("path"),
        a.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
    ]));
    assert_eq!(read(&one, "summary.json"), read(&out, "summary.json"));
    assert_eq!(read(&one, "runs.csv"), read(&out, "runs.csv"));
    // A shard missing from the merge is named, not summarised.
    let (ok, _, stderr) = mc(&with(&["--merge", a.to_str().expect("path")])
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>());
    assert!(
        !ok && stderr.contains("7 of the study's 12 flights are not in the rows"),
        "{stderr}"
    );
    // Rows of another seed are refused.
    let mut other_seed = with(&[
        "--merge",
        a.to_str().expect("path"),
        b.to_str().expect("path"),
    ]);
    other_seed[8] = "41".into();
    let (ok, _, stderr) = mc(&other_seed.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!ok && stderr.contains("not this study's"), "{stderr}");
    // Another seed, other draws.
    let other = tmp("other");
    let mut args = with(&["--out", other.to_str().expect("path")]);
    args[8] = "43".into();
    run(args);
    assert_ne!(read(&one, "runs.csv"), read(&other, "runs.csv"));
    for d in [one, two, merged, other] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn the_papers_exceedance_curve_steps_where_the_deterministic_sweep_says() {
    // The deterministic sweep of the paper's flight: the shortest safe interval.
    let s = mission::Scenario::load(format!("{ROOT}/mission/scenarios/paper-staggered.toml"))
        .expect("scenario");
    let v = sitl::Vehicle::load(&s.vehicle).expect("vehicle");
    let opts = vtol_sitl::sim::SimOptions::for_scenario(&s);
    let list: Vec<f64> = (18..=25).map(f64::from).collect();
    let sweep =
        vtol_sitl::sim::sweep::release_interval(&s, &v, &opts, &list, &|| ()).expect("sweep");
    let safe_from = sweep.shortest_safe_interval_s.expect("a safe interval");
    // The study over the same intervals: the probability of not being settled at the second
    // release is high below that interval and low from it on.
    let dir = tmp("curve");
    let (ok, _, stderr) = mc(&[
        "mission/scenarios/paper-staggered.toml",
        "--runs",
        "8",
        "--interval",
        "18:25:1",
        "--out",
        dir.to_str().expect("path"),
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&read(&dir, "summary.json")).expect("json");
    let curve: Vec<(f64, f64)> = summary["intervals"]
        .as_array()
        .expect("intervals")
        .iter()
        .map(|i| {
            (
                i["interval_s"].as_f64().expect("interval"),
                i["unsettled_at_second_release"]["probability"]
                    .as_f64()
                    .expect("p"),
            )
        })
        .collect();
    for (t, p) in &curve {
        if *t < safe_from - 1.5 {
            assert!(
                *p > 0.5,
                "{t} s: P = {p} (sweep: safe from {safe_from} s) {curve:?}"
            );
        }
        if *t > safe_from + 1.5 {
            assert!(
                *p < 0.5,
                "{t} s: P = {p} (sweep: safe from {safe_from} s) {curve:?}"
            );
        }
    }
    assert!(dir.join("exceedance.png").exists());
    // Its progress off a terminal (stderr is a pipe here, as in a CI log): plain lines, the
    // last one with the whole count once, no carriage-return redraws.
    assert_eq!(
        stderr.matches("montecarlo: 64/64 flights").count(),
        1,
        "{stderr}"
    );
    assert!(!stderr.contains('\r'), "{stderr:?}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_sweep_off_a_terminal_says_its_progress_in_plain_lines() {
    let out = Command::new(BIN)
        .current_dir(ROOT)
        .args([
            "sweep",
            "release-interval",
            "mission/scenarios/paper-staggered.toml",
            "--from",
            "20",
            "--to",
            "21",
        ])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(stderr.matches("sweep: 2/2 flights").count(), 1, "{stderr}");
    assert!(!stderr.contains('\r'), "{stderr:?}");
}

#[test]
fn bad_studies_are_one_clear_line() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).expect("dir");
    let scen = std::fs::read_to_string(format!("{ROOT}/mission/scenarios/paper-staggered.toml"))
        .expect("scenario")
        .replace("../../sitl", &format!("{ROOT}/sitl"));
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        format!("{scen}\n[montecarlo.uncertainty]\nwind_speed_mps = {{ dist = \"uniform\", min = 3.0, max = 1.0 }}\n"),
    )
    .expect("write");
    let (ok, _, stderr) = mc(&[bad.to_str().expect("path"), "--runs", "2"]);
    assert!(
        !ok && stderr.contains("bad.toml") && stderr.contains("wind_speed_mps"),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    let (ok, _, stderr) = mc(&["tests/flights/paper-staggered.toml"]);
    assert!(!ok && stderr.contains("names a mission"), "{stderr}");
    let one = dir.join("one-release.toml");
    let cut = scen
        .find("[[release]]\ntime_s = 200.0")
        .expect("the second release");
    std::fs::write(&one, &scen[..cut]).expect("write");
    let (ok, _, stderr) = mc(&[one.to_str().expect("path"), "--interval", "5:10:1"]);
    assert!(!ok && stderr.contains("two releases"), "{stderr}");
    let (ok, _, stderr) = mc(&[
        "mission/scenarios/paper-staggered.toml",
        "--limit",
        "speed=3",
    ]);
    assert!(!ok && stderr.contains("--limit"), "{stderr}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A Monte Carlo run with nothing drawn flies what `sim` flies, to the bit: both fly the
/// `Vehicle` (the autopilot `run` and `fly` fly), with the trajectory as offboard setpoints and
/// the releases as DO_SET_SERVO.
#[test]
fn one_run_with_nothing_drawn_is_the_sim_flight() {
    use vtol_sitl::control::ControllerKind;
    use vtol_sitl::sim::montecarlo::{Study, StudyArgs};
    // The paper's scenario with every uncertainty off.
    let dir = tmp("nothing-drawn");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("paper-staggered.toml");
    let off = "{ dist = \"none\" }";
    let mut text = read(Path::new(ROOT), "mission/scenarios/paper-staggered.toml");
    text.push_str("\n[montecarlo.uncertainty]\nsensor_seed = false\n");
    for k in [
        "payload_mass_kg",
        "payload_position_m",
        "airframe_mass_kg",
        "airframe_cg_m",
        "inertia_fraction",
        "wind_speed_mps",
        "gust_intensity_mps",
        "turbulence_w20_mps",
        "release_jitter_s",
    ] {
        text.push_str(&format!("{k} = {off}\n"));
    }
    std::fs::write(&file, text).expect("write");
    let vehicle_file = Path::new(ROOT).join("sitl/vehicles/paper.toml");
    let scenario = mission::Scenario::load(&file).expect("scenario");
    let args = StudyArgs {
        file: file.clone(),
        vehicle: Some(vehicle_file.clone()),
        controller: Some(ControllerKind::Cascade),
        runs: Some(1),
        band_m: 0.05,
        ..StudyArgs::default()
    };
    let study = Study::load(&args, (scenario.clone(), None, None)).expect("study");
    let row = study.fly_one(0);
    assert!(
        row.draw
            .iter()
            .all(|(k, v)| *v == 0.0 || k == "wind_towards_deg"),
        "{:?}",
        row.draw
    );
    let vehicle = sitl::Vehicle::load(&vehicle_file).expect("vehicle");
    let mut opts = vtol_sitl::sim::SimOptions::for_scenario(&scenario);
    opts.controller = ControllerKind::Cascade;
    let flight = vtol_sitl::sim::fly(&scenario, &vehicle, &opts).expect("sim");
    let sim: Vec<(f64, f64, f64)> = flight
        .summary
        .events
        .iter()
        .map(|e| (e.time_s, e.max_altitude_error_m, e.max_position_error_m))
        .collect();
    let mc: Vec<(f64, f64, f64)> = row
        .events
        .iter()
        .map(|e| (e.time_s, e.altitude_excursion_m, e.position_error_m))
        .collect();
    assert_eq!(sim.len(), 2);
    assert_eq!(mc, sim);
    // The vehicle's own release checks (its text and its event): both releases confirmed.
    assert_eq!(flight.summary.release_checks.len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}
