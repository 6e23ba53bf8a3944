//! `vtol-sitl bench`: what sets a test flight's speed on this machine, each figure beside the
//! limit it is measured against:
//!
//! - the floor of one HIL exchange (a 100-byte datagram each way on loopback, one thread,
//!   blocking sockets), and the lockstep rate it allows at the HIL rate;
//! - one plant step of each vehicle in hover, and the in-process rate it allows
//!   (`1 / (plant rate x step time)`);
//! - `sim --bench` of the paper's flight on both vehicles, on the truth and on the estimator;
//! - `run --speedup max --bench` (the UDP lockstep) and the main job (`fly --spawn --speedup
//!   max` of the paper's mission, timed as a user runs it, spawn included);
//! - Monte Carlo flights per second.
//!
//! The machine's speed drifts: compare builds by alternating runs (`farm-bench --vs`), not by
//! figures from different days.

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use nalgebra::Vector3;
use sitl::{ActuatorCommand, InitialState, Plant, Vehicle};
use vtol_sitl::control::ControllerKind;
use vtol_sitl::sim;

/// Options of `bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Repetitions of each flight figure (the best, or for `run` the median, is shown).
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Monte Carlo runs timed (all cores).
    #[arg(long, default_value_t = 200)]
    mc_runs: usize,
    /// The paper's scenario (in-process flights and Monte Carlo).
    #[arg(long, default_value = "mission/scenarios/paper-staggered.toml")]
    scenario: PathBuf,
    /// The main job's mission.
    #[arg(long, default_value = "mission/plans/paper-staggered.plan")]
    mission: PathBuf,
    /// The paper-faithful vehicle file.
    #[arg(long, default_value = "sitl/vehicles/paper-faithful.toml")]
    faithful: PathBuf,
}

/// One line of the table.
struct Row {
    what: String,
    figure: String,
    against: String,
}

pub fn bench_command(a: BenchArgs) -> anyhow::Result<()> {
    for p in [&a.scenario, &a.mission, &a.faithful] {
        anyhow::ensure!(
            p.exists(),
            "{}: not found (run `vtol-sitl bench` from the repository's root, or give the path)",
            p.display()
        );
    }
    let mut rows = Vec::new();
    let floor_us = exchange_floor_us();
    let hil_hz = 250.0;
    let lockstep_limit = 1e6 / (hil_hz * floor_us);
    rows.push(Row {
        what: "floor: one HIL exchange (100 B each way, loopback, blocking)".into(),
        figure: format!("{floor_us:.1} us"),
        against: format!("a {hil_hz:.0} Hz lockstep: at most {lockstep_limit:.0}x"),
    });
    let default = Vehicle::paper();
    let faithful = Vehicle::load(&a.faithful)?;
    let mut limits = Vec::new();
    for (name, v) in [
        ("paper-faithful", &faithful),
        ("default (paper.toml)", &default),
    ] {
        let (step_us, rate_hz) = plant_step_us(v);
        let limit = 1e6 / (rate_hz * step_us);
        limits.push(limit);
        rows.push(Row {
            what: format!("plant step, {name}, hover"),
            figure: format!("{step_us:.3} us"),
            against: format!("{rate_hz:.0} Hz: at most {limit:.0}x"),
        });
    }
    let scenario = mission::Scenario::load(&a.scenario)?;
    rows.extend(in_process(&scenario, &default, &faithful, &limits, a.runs)?);
    let run = vtol_sitl::run::bench(&run_options(), a.runs)?;
    let rate = run.median_rate();
    rows.push(Row {
        what: "run --speedup max --bench (UDP lockstep, 250 Hz)".into(),
        figure: format!("{rate:.0}x"),
        against: format!("{:.2} of the floor's limit", rate / lockstep_limit),
    });
    let (main_rate, main_s) = main_job(&a.mission, a.runs)?;
    rows.push(Row {
        what: format!(
            "main job: fly {} --spawn --speedup max",
            a.mission.display()
        ),
        figure: format!("{main_rate:.0}x ({main_s:.1} s wall)"),
        against: format!("{:.2} of the floor's limit", main_rate / lockstep_limit),
    });
    let (per_s, cores) = monte_carlo(&a.scenario, a.mc_runs)?;
    let flight_s = sim::bench(
        &scenario,
        &default,
        &sim::SimOptions::for_scenario(&scenario),
        1,
    )?
    .flight_s;
    let per_core = per_s * flight_s / cores as f64;
    rows.push(Row {
        what: format!("montecarlo {} ({} runs)", a.scenario.display(), a.mc_runs),
        figure: format!("{per_s:.1} flights/s"),
        against: format!(
            "{cores} cores: {per_core:.0}x a core, {:.2} of the plant's limit",
            per_core / limits[1]
        ),
    });
    print!("{}", table(&rows));
    Ok(())
}

/// `sim --bench` of the paper's flight: the paper-faithful vehicle on the paper's controller,
/// the default vehicle on the cascade, on the truth and on the estimator.
fn in_process(
    scenario: &mission::Scenario,
    default: &Vehicle,
    faithful: &Vehicle,
    limits: &[f64],
    runs: usize,
) -> anyhow::Result<Vec<Row>> {
    let mut rows = Vec::new();
    let flights = [
        (
            "paper-faithful, paper controller",
            &faithful,
            ControllerKind::Paper,
            false,
            0,
        ),
        (
            "default, cascade",
            &default,
            ControllerKind::Cascade,
            false,
            1,
        ),
        (
            "default, cascade, --estimator",
            &default,
            ControllerKind::Cascade,
            true,
            1,
        ),
    ];
    for (name, v, controller, estimator, limit) in flights {
        let mut opts = sim::SimOptions::for_scenario(scenario);
        opts.controller = controller;
        if estimator {
            opts.params.insert("EST_MODE".into(), 1.0);
        }
        let b = sim::bench(scenario, v, &opts, runs)?;
        let rate = b.flight_s / b.best_wall_s;
        rows.push(Row {
            what: format!("sim --bench, {name}"),
            figure: format!("{rate:.0}x"),
            against: format!("{:.2} of its plant's limit", rate / limits[limit]),
        });
    }
    Ok(rows)
}

fn table(rows: &[Row]) -> String {
    let mut out = String::from("| what | figure | against its limit |\n|---|---|---|\n");
    for r in rows {
        out.push_str(&format!("| {} | {} | {} |\n", r.what, r.figure, r.against));
    }
    out
}

/// The best of five batches of one datagram of 100 bytes each way between two blocking
/// loopback sockets on one thread: the floor of any UDP lockstep here.
fn exchange_floor_us() -> f64 {
    let (Ok(a), Ok(b)) = (
        UdpSocket::bind("127.0.0.1:0"),
        UdpSocket::bind("127.0.0.1:0"),
    ) else {
        return f64::NAN;
    };
    let (Ok(aa), Ok(ba)) = (a.local_addr(), b.local_addr()) else {
        return f64::NAN;
    };
    if a.connect(ba).is_err() || b.connect(aa).is_err() {
        return f64::NAN;
    }
    let out = [0x55u8; 100];
    let mut buf = [0u8; 512];
    let n = 20_000;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        for _ in 0..n {
            let ok = a.send(&out).is_ok()
                && b.recv(&mut buf).is_ok()
                && b.send(&out).is_ok()
                && a.recv(&mut buf).is_ok();
            if !ok {
                return f64::NAN;
            }
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e6 / f64::from(n));
    }
    best
}

/// One plant step of `vehicle` hovering at 50 m (best of five batches), µs, and the plant's
/// rate, Hz.
fn plant_step_us(vehicle: &Vehicle) -> (f64, f64) {
    let step_us = vehicle.step_us;
    let Ok(hover) = Plant::new(vehicle.clone()).hover_rotor_speeds() else {
        return (f64::NAN, 1e6 / step_us as f64);
    };
    let init = InitialState::at_rest(Vector3::new(0.0, 0.0, -50.0), hover);
    let cmd = ActuatorCommand::rotors(hover);
    let n = 20_000u32;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut plant = Plant::with_initial(vehicle.clone(), init);
        let start = Instant::now();
        for _ in 0..n {
            std::hint::black_box(plant.step(std::hint::black_box(&cmd), step_us));
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e6 / f64::from(n));
    }
    (best, 1e6 / step_us as f64)
}

fn run_options() -> vtol_sitl::run::RunOptions {
    vtol_sitl::run::RunOptions {
        vehicle: Vehicle::paper(),
        controller: ControllerKind::Cascade,
        speedup: vtol_sitl::plant_link::Speedup::Max,
        ports: vtol_sitl::run::Ports::Auto {
            gcs_peer: None,
            api_peer: None,
        },
        hold_on_ground: false,
        on_bound: None,
        home: mission::geo::DEFAULT_HOME,
        hil_rate_hz: 250,
        duration_s: None,
        log: None,
        vtol_type: false,
        bench: true,
        signing_key: None,
    }
}

/// The main job as a user runs it (this binary, `fly MISSION --spawn --speedup max`), best of
/// `runs`: simulated seconds of the flight per wall second, and its wall time.
fn main_job(mission: &Path, runs: usize) -> anyhow::Result<(f64, f64)> {
    let exe = std::env::current_exe().context("this program's path")?;
    let out = std::env::temp_dir().join(format!("vtol-sitl-bench-{}", std::process::id()));
    let mut best = (0.0, f64::INFINITY);
    for _ in 0..runs.max(1) {
        std::fs::remove_dir_all(&out).ok();
        let start = Instant::now();
        let status = std::process::Command::new(&exe)
            .arg("fly")
            .arg(mission)
            .args(["--spawn", "--speedup", "max", "--out"])
            .arg(&out)
            .output()
            .context("fly")?;
        let wall_s = start.elapsed().as_secs_f64();
        anyhow::ensure!(
            status.status.success(),
            "the main job failed ({}):\n{}",
            status.status,
            String::from_utf8_lossy(&status.stderr)
        );
        let sim_s = flight_time_s(&out)?;
        if wall_s < best.1 {
            best = (sim_s / wall_s, wall_s);
        }
    }
    std::fs::remove_dir_all(&out).ok();
    Ok(best)
}

/// The sim time of the flight `fly` recorded in `out` (the last row of its telemetry CSV).
fn flight_time_s(out: &Path) -> anyhow::Result<f64> {
    let csv = std::fs::read_dir(out)
        .context("the main job's records")?
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .context("no CSV in the main job's records")?;
    let text = std::fs::read_to_string(&csv)?;
    let last = text.lines().last().context("empty CSV")?;
    last.split(',')
        .next()
        .and_then(|t| t.parse::<f64>().ok())
        .context("the CSV's last time")
}

/// `montecarlo SCENARIO --runs N` as a user runs it (this binary, all cores): flights per
/// second, and the cores it had.
fn monte_carlo(scenario: &Path, runs: usize) -> anyhow::Result<(f64, usize)> {
    let exe = std::env::current_exe().context("this program's path")?;
    let out = std::env::temp_dir().join(format!("vtol-sitl-bench-mc-{}", std::process::id()));
    std::fs::remove_dir_all(&out).ok();
    let start = Instant::now();
    let status = std::process::Command::new(&exe)
        .arg("montecarlo")
        .arg(scenario)
        .args(["--runs", &runs.to_string(), "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .context("montecarlo")?;
    let wall_s = start.elapsed().as_secs_f64();
    std::fs::remove_dir_all(&out).ok();
    anyhow::ensure!(status.success(), "the Monte Carlo study failed ({status})");
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    Ok((runs as f64 / wall_s, cores))
}
