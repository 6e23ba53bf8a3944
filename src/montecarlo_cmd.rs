//! `vtol-sitl montecarlo`: wiring for [`vtol_sitl::sim::montecarlo`]. Three ways in:
//! the whole study here (rayon, all cores by default), one shard of it (`--shard A:B
//! --rows FILE`: what a Ray task runs), or the merge of shards into the study's records
//! (`--merge FILES`). `--engine ray` hands the study to the Python driver
//! (`python -m vtol_sitl.montecarlo`), which does the last two on a Ray cluster.

use std::path::PathBuf;

use anyhow::Context;
use vtol_sitl::control::ControllerKind;
use vtol_sitl::flighttest::{Flight, FlightTest};
use vtol_sitl::records;
use vtol_sitl::sim::montecarlo::rows::{self, RunRow};
use vtol_sitl::sim::montecarlo::study::IntervalSweep;
use vtol_sitl::sim::montecarlo::{Flown, Study, StudyArgs};

/// Where the study runs.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// In this process, on this machine's cores (rayon).
    Local,
    /// On a Ray cluster, through the Python driver (`pip install ./python[ray]`).
    Ray,
}

#[derive(clap::Args)]
pub struct MonteCarloArgs {
    /// A scenario (mission/scenarios/*.toml) or a flight test naming one; its [montecarlo]
    /// section (optional) gives the uncertainties, limits, runs, seed and interval sweep.
    file: PathBuf,
    /// Runs (per interval when swept) [default: the file's, else 100].
    #[arg(long)]
    runs: Option<usize>,
    /// Study seed: run i always draws the same, from (seed, i) [default: the file's, else 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
    /// Sweep the interval between the first two releases, FROM:TO:STEP seconds.
    #[arg(long, value_parser = parse_interval)]
    interval: Option<IntervalSweep>,
    /// A limit whose exceedance probability is estimated, NAME=VALUE (repeatable):
    /// altitude_excursion_m, position_error_m, recovery_s, tilt_deg.
    #[arg(long = "limit")]
    limits: Vec<String>,
    /// Vehicle file instead of the scenario's (the autopilot is told its nominal values; the
    /// plant flies each run's draw of it).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Controller instead of the scenario's: cascade or paper.
    #[arg(long)]
    controller: Option<ControllerKind>,
    /// Fly on the onboard estimator (each run's sensor noise from its own seed).
    #[arg(long)]
    estimator: bool,
    /// Set an autopilot parameter, NAME=VALUE (repeatable), for every run.
    #[arg(long = "param", value_parser = crate::parse_param)]
    params: Vec<(String, f64)>,
    /// Position error band for the recovery time, m.
    #[arg(long, default_value_t = 0.05)]
    band: f64,
    /// Where the records go (default: flights/montecarlo-<scenario>-<UTC time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Fly only flights A..B (0-based, B excluded) and write their rows to --rows.
    #[arg(long, value_parser = parse_shard, requires = "rows")]
    shard: Option<(usize, usize)>,
    /// The shard's rows file (CSV).
    #[arg(long)]
    rows: Option<PathBuf>,
    /// Merge shards' rows files into the study's records instead of flying.
    #[arg(long, num_args = 1.., conflicts_with = "shard")]
    merge: Vec<PathBuf>,
    /// Print the study's size as one JSON object (flights, runs, intervals) and exit: what the
    /// Ray driver shards.
    #[arg(long)]
    plan: bool,
    /// Where to run: local (default) or ray.
    #[arg(long, value_enum, default_value_t = Engine::Local)]
    engine: Engine,
    /// With --engine ray: the cluster's address (default: start a local one).
    #[arg(long)]
    ray_address: Option<String>,
}

fn parse_interval(s: &str) -> Result<IntervalSweep, String> {
    let v: Vec<f64> = s
        .split(':')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected FROM:TO:STEP in seconds"))?;
    match v[..] {
        [from, to, step] => Ok(IntervalSweep { from, to, step }),
        _ => Err(format!("{s:?}: expected FROM:TO:STEP in seconds")),
    }
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("{s:?}: expected A:B, whole numbers with A < B");
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let (a, b): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a < b { Ok((a, b)) } else { Err(bad()) }
}

fn progress_bar(n: usize) -> crate::progress_cmd::FlightProgress {
    crate::progress_cmd::FlightProgress::new(
        n,
        "montecarlo",
        "{bar:40} {pos}/{len} flights {elapsed} elapsed, ETA {eta} ({per_sec})",
    )
}

pub fn montecarlo_command(a: MonteCarloArgs) -> anyhow::Result<()> {
    if a.engine == Engine::Ray {
        return ray(&a);
    }
    let flown = scenario_of(&a.file).map_err(anyhow::Error::msg)?;
    let study = Study::load(
        &StudyArgs {
            file: a.file.clone(),
            vehicle: a.vehicle.clone(),
            controller: a.controller,
            estimator: a.estimator,
            params: a.params.clone(),
            runs: a.runs,
            seed: a.seed,
            interval: a.interval,
            limits: a.limits.clone(),
            band_m: a.band,
        },
        flown,
    )
    .map_err(anyhow::Error::msg)?;
    let n = study.flights();
    if a.plan {
        let plan = serde_json::json!({
            "flights": n,
            "runs": study.runs,
            "seed": study.seed,
            "intervals": study.intervals,
            "releases": study.release_count(),
        });
        return crate::write_stdout(&format!("{plan}\n"));
    }
    if let Some((from, to)) = a.shard {
        let to = to.min(n);
        let bar = progress_bar(to.saturating_sub(from));
        let rows = study
            .fly_range(from..to.max(from), a.jobs, &|| bar.inc())
            .map_err(anyhow::Error::msg)?;
        bar.finish();
        let file = a.rows.as_ref().context("--shard needs --rows FILE")?;
        std::fs::write(file, rows::to_csv(&rows, study.release_count()))
            .with_context(|| format!("writing {}", file.display()))?;
        return Ok(());
    }
    let start = std::time::Instant::now();
    let rows: Vec<RunRow> = if a.merge.is_empty() {
        let bar = progress_bar(n);
        let rows = study
            .fly_range(0..n, a.jobs, &|| bar.inc())
            .map_err(anyhow::Error::msg)?;
        bar.finish();
        rows
    } else {
        let mut all = Vec::new();
        for f in &a.merge {
            let text =
                std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
            all.extend(
                rows::from_csv(&text, &f.display().to_string()).map_err(anyhow::Error::msg)?,
            );
        }
        all.sort_by_key(|r| r.flight);
        all
    };
    let wall_s = start.elapsed().as_secs_f64();
    let summary = study.summarize(&rows).map_err(anyhow::Error::msg)?;
    let dir = match &a.out {
        Some(d) => d.clone(),
        None => records::new_flight_dir(
            std::path::Path::new("flights"),
            &format!("montecarlo-{}", study.scenario.name),
        )?,
    };
    records::study::write(&dir, &study, &rows, &summary).map_err(anyhow::Error::msg)?;
    let speed = if a.merge.is_empty() {
        format!(
            "  {n} flights in {wall_s:.1} s wall: {:.1} flights per second\n",
            n as f64 / wall_s.max(1e-9)
        )
    } else {
        format!("  merged {} rows files\n", a.merge.len())
    };
    crate::write_stdout(&format!("{summary}{speed}  records: {}\n", dir.display()))
}

/// `--engine ray`: the Python driver, with the same study options.
fn ray(a: &MonteCarloArgs) -> anyhow::Result<()> {
    let python = std::env::var("VTOL_SITL_PYTHON").unwrap_or_else(|_| "python3".into());
    let exe = std::env::current_exe().context("finding this binary")?;
    let mut cmd = std::process::Command::new(&python);
    cmd.args(["-m", "vtol_sitl.montecarlo"]).arg(&a.file);
    cmd.arg("--binary").arg(exe);
    if let Some(addr) = &a.ray_address {
        cmd.args(["--ray", addr]);
    }
    let mut pass = |flag: &str, v: Option<String>| {
        if let Some(v) = v {
            cmd.arg(flag).arg(v);
        }
    };
    pass("--runs", a.runs.map(|r| r.to_string()));
    pass("--seed", a.seed.map(|s| s.to_string()));
    pass(
        "--interval",
        a.interval
            .map(|i| format!("{}:{}:{}", i.from, i.to, i.step)),
    );
    pass(
        "--vehicle",
        a.vehicle.as_ref().map(|v| v.display().to_string()),
    );
    pass("--controller", a.controller.map(|c| c.name().to_string()));
    pass("--band", Some(a.band.to_string()));
    pass("--out", a.out.as_ref().map(|o| o.display().to_string()));
    for l in &a.limits {
        cmd.arg("--limit").arg(l);
    }
    for (n, v) in &a.params {
        cmd.arg("--param").arg(format!("{n}={v}"));
    }
    if a.estimator {
        cmd.arg("--estimator");
    }
    let status = cmd
        .status()
        .with_context(|| format!("starting {python} -m vtol_sitl.montecarlo (pip install ./python[ray]; VTOL_SITL_PYTHON picks the interpreter)"))?;
    anyhow::ensure!(status.success(), "the Ray driver failed ({status})");
    Ok(())
}

/// The scenario a study file flies, and the vehicle and controller a flight test names (a
/// scenario has segments or a cruise; anything else must be a flight test naming a scenario).
fn scenario_of(path: &std::path::Path) -> Result<Flown, String> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: {e}"))?;
    let table = toml::from_str::<toml::Table>(&text).map_err(|e| format!("{name}: {e}"))?;
    let is_scenario = table.contains_key("segment") || table.contains_key("cruise");
    Ok(if is_scenario {
        (
            mission::Scenario::load(path).map_err(|e| e.to_string())?,
            None,
            None,
        )
    } else {
        let t = FlightTest::load(path)?;
        let Flight::Scenario(s) = &t.flight else {
            return Err(format!(
                "{name}: montecarlo flies scenarios in-process; this test names a mission (fly it with `vtol-sitl test` or `fly`)"
            ));
        };
        let controller = t
            .controller
            .as_deref()
            .map(str::parse::<ControllerKind>)
            .transpose()
            .map_err(|e| format!("{name}: {e}"))?;
        (
            mission::Scenario::load(s).map_err(|e| e.to_string())?,
            t.vehicle.clone(),
            controller,
        )
    })
}
