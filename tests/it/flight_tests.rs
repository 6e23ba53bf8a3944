//! Issue 10, as a user sees it, through the CLI: reproducible flights (records byte for byte),
//! `run --duration` exits, `vtol-sitl test` with its table, exit code and JUnit XML, and a
//! fleet of 50 vehicles at once on free ports (`--ports auto`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_vtol-sitl")
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vtol-ft-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Every file of a records folder, by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("records")
        .map(|e| {
            let p = e.expect("entry").path();
            let name = p.file_name().expect("name").to_string_lossy().to_string();
            (name, std::fs::read(&p).expect("read"))
        })
        .collect();
    v.sort();
    v
}

#[test]
fn run_with_a_duration_exits_after_that_much_sim_time_at_any_speedup() {
    for speedup in ["max", "20"] {
        let log = tmp(&format!("duration-{speedup}"));
        let out = Command::new(exe())
            .args([
                "run",
                "--ports",
                "auto",
                "--speedup",
                speedup,
                "--duration",
                "3",
            ])
            .arg("--log")
            .arg(&log)
            .output()
            .expect("run");
        assert!(out.status.success(), "{speedup}: {out:?}");
        // The ports line, then the plant's log up to 3 s of sim time.
        let line = String::from_utf8_lossy(&out.stdout);
        assert!(line.starts_with("{\"ground\":"), "{line}");
        let csv = std::fs::read_to_string(log.join("plant.csv")).expect("plant.csv");
        let last_us: u64 = csv
            .lines()
            .last()
            .and_then(|l| l.split(',').next())
            .and_then(|t| t.parse().ok())
            .expect("a time");
        assert_eq!(last_us, 3_000_000, "{speedup}");
        let _ = std::fs::remove_dir_all(&log);
    }
}

/// `fly MISSION --spawn --speedup SPEEDUP` into `out`: its stdout, and its records.
fn fly_records(mission: &Path, speedup: &str, out: &Path) -> (String, Vec<(String, Vec<u8>)>) {
    let o = Command::new(exe())
        .arg("fly")
        .arg(mission)
        .args(["--spawn", "--speedup", speedup, "--quiet", "--out"])
        .arg(out)
        .output()
        .expect("fly");
    assert!(o.status.success(), "{o:?}");
    (String::from_utf8_lossy(&o.stdout).to_string(), files(out))
}

/// Every record but setup.tlog (paced by the wall clock while the vehicle's clock is held) is
/// the same in every run.
fn assert_same(runs: &[Vec<(String, Vec<u8>)>], what: &str) {
    for r in &runs[1..] {
        for ((a, x), (b, y)) in runs[0].iter().zip(r) {
            assert_eq!(a, b);
            if a != "setup.tlog" {
                assert!(x == y, "{a} differs between runs {what}");
            }
        }
    }
}

#[test]
fn the_same_mission_gives_the_same_records_to_the_bit() {
    let base = tmp("repro");
    let mission = root().join("mission/plans/paper-staggered.plan");
    let mut runs = Vec::new();
    for k in 0..3 {
        let (said, records) = fly_records(&mission, "max", &base.join(format!("run{k}")));
        assert!(
            said.contains("simulated s per wall s from arming to disarm"),
            "{said}"
        );
        runs.push(records);
    }
    let names: Vec<&str> = runs[0].iter().map(|(n, _)| n.as_str()).collect();
    for want in [
        "flight.tlog",
        "telemetry.csv",
        "summary.json",
        "altitude.png",
        "path3d.png",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }
    assert_same(&runs, "at --speedup max");
    // The tlog is stamped with vehicle time: it spans the flight, not the wall time.
    let tlog = &runs[0]
        .iter()
        .find(|(n, _)| n == "flight.tlog")
        .expect("tlog")
        .1;
    let stamp = |at: usize| u64::from_be_bytes(tlog[at..at + 8].try_into().expect("8 bytes"));
    assert_eq!(
        stamp(0) / 1_000_000,
        vtol_sitl::ground::TLOG_EPOCH_US / 1_000_000
    );
    let summary: serde_json::Value = serde_json::from_slice(
        &runs[0]
            .iter()
            .find(|(n, _)| n == "summary.json")
            .expect("s")
            .1,
    )
    .expect("json");
    assert!(summary["sim_time_s"].as_f64().expect("time") > 250.0);
    // At a fixed speed-up too (the plant paced by the wall clock): the same bytes.
    let hop = root().join("mission/plans/hop.waypoints");
    let paced: Vec<_> = (0..2)
        .map(|k| fly_records(&hop, "20", &base.join(format!("paced{k}"))).1)
        .collect();
    assert_same(&paced, "at --speedup 20");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_failing_flight_test_fails_in_the_table_the_exit_code_and_the_junit() {
    let out = tmp("failing");
    let junit = out.with_extension("xml");
    let o = Command::new(exe())
        .arg("test")
        .arg(root().join("tests/flights-failing"))
        .arg(root().join("tests/flights/paper-simultaneous-sim.toml"))
        .arg("--junit")
        .arg(&junit)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("test");
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    let line = |name: &str| {
        table
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_default()
            .to_string()
    };
    assert!(line("too-strict").contains("FAIL"), "{table}");
    assert!(line("paper-simultaneous-sim").contains("PASS"), "{table}");
    assert!(
        table.contains("failed max_altitude_excursion_m, release 1 (right): 0.416 m > 0.01 m"),
        "{table}"
    );
    assert!(table.contains("2 tests, 1 passed, 1 failed"), "{table}");
    let xml = std::fs::read_to_string(&junit).expect("junit");
    assert!(
        xml.contains("<testsuite name=\"test\" tests=\"2\" failures=\"1\""),
        "{xml}"
    );
    let failing = xml
        .split("<testcase ")
        .find(|c| c.starts_with("name=\"too-strict\""))
        .expect("the failing case");
    assert!(
        failing.contains("<failure message=\"max_altitude_excursion_m, release 1 (right)"),
        "{failing}"
    );
    let passing = xml
        .split("<testcase ")
        .find(|c| c.starts_with("name=\"paper-simultaneous-sim\""))
        .expect("the passing case");
    assert!(!passing.contains("<failure"), "{passing}");
    // `sim --expect` fails the same way, exit 1 with the check on stderr.
    let o = Command::new(exe())
        .arg("sim")
        .arg(root().join("mission/scenarios/paper-staggered.toml"))
        .args(["--expect", "max_altitude_excursion_m=0.01", "--out"])
        .arg(out.join("sim"))
        .output()
        .expect("sim");
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("expectation failed: max_altitude_excursion_m")
    );
    // So does `fly --expect`: the hop mission lands 10 m north of home, not at home.
    let fly = |expect: &[&str]| {
        let mut c = Command::new(exe());
        c.arg("fly")
            .arg(root().join("mission/plans/hop.waypoints"))
            .args(["--spawn", "--quiet", "--out"])
            .arg(out.join(format!("fly-{}", expect.len())));
        for e in expect {
            c.args(["--expect", e]);
        }
        c.output().expect("fly")
    };
    let o = fly(&["landed_within_m=1"]);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("landed_within_m: 10.0"),
        "{o:?}"
    );
    let o = fly(&["landed_within_m=1", "land_at_ned_m=[10, 0]"]);
    assert!(o.status.success(), "{o:?}");
    // A bad test file is an error, not a pass.
    let bad = out.join("bad.toml");
    std::fs::write(&bad, "mission = \"x.plan\"\nscenario = \"y.toml\"\n").expect("write");
    let o = Command::new(exe())
        .arg("test")
        .arg(&bad)
        .output()
        .expect("test");
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("exactly one of mission or scenario"));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&junit);
}

#[test]
fn the_projects_own_flight_tests_pass() {
    let out = tmp("own");
    let junit = out.with_extension("xml");
    let o = Command::new(exe())
        .arg("test")
        .arg(root().join("tests/flights"))
        .arg("--junit")
        .arg(&junit)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("test");
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{table}");
    let xml = std::fs::read_to_string(&junit).expect("junit");
    assert!(xml.contains("failures=\"0\""), "{xml}");
    // Each test's records in its own folder.
    for name in [
        "paper-staggered",
        "payload-drop-wind",
        "paper-simultaneous-sim",
        "cruise-release",
    ] {
        assert!(out.join(name).join("summary.json").is_file(), "{name}");
    }
    // The flight on the wing has its airspeed and bank plot; a hover flight has none.
    assert!(out.join("cruise-release/airspeed.png").is_file());
    assert!(!out.join("paper-staggered/airspeed.png").exists());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&junit);
}

#[test]
fn fifty_vehicles_at_once_each_fly_their_mission() {
    let out = tmp("fleet");
    let hop = root().join("mission/plans/hop.waypoints");
    let o = Command::new(exe())
        .arg("fleet")
        .args(std::iter::repeat_n(&hop, 50))
        .args(["--jobs", "50", "--out"])
        .arg(&out)
        .output()
        .expect("fleet");
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{table}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(table.contains("50 tests, 50 passed, 0 failed"), "{table}");
    assert_eq!(table.lines().filter(|l| l.contains(" PASS ")).count(), 50);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_spawned_sitl_that_cannot_start_says_why_in_one_line() {
    let out = tmp("nope");
    let o = Command::new(exe())
        .arg("fly")
        .arg(root().join("mission/plans/hop.waypoints"))
        .args(["--spawn", "--vehicle", "nope.toml", "--out"])
        .arg(&out)
        .output()
        .expect("fly");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(err.contains("vtol-sitl run did not start"), "{err}");
    assert!(err.contains("nope.toml"), "{err}");
    // The records say why too.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    assert!(
        s["result"]
            .as_str()
            .is_some_and(|r| r.contains("nope.toml")),
        "{s}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
