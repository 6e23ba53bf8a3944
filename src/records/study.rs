//! A Monte Carlo study's records: `runs.csv` (one row per flight), `summary.json`, and the
//! plots ([`super::montecarlo_plot`]).

use std::path::Path;

use crate::sim::montecarlo::rows::{self, RunRow};
use crate::sim::montecarlo::{Study, StudySummary};

/// Writes the study's records into `dir` (created if need be).
pub fn write(
    dir: &Path,
    study: &Study,
    rows: &[RunRow],
    summary: &StudySummary,
) -> Result<(), String> {
    let io = |what: &Path, e: std::io::Error| format!("{}: {e}", what.display());
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let file = dir.join("runs.csv");
    std::fs::write(&file, rows::to_csv(rows, study.release_count())).map_err(|e| io(&file, e))?;
    let file = dir.join("summary.json");
    let json =
        serde_json::to_string_pretty(summary).map_err(|e| format!("the summary: {e}"))? + "\n";
    std::fs::write(&file, json).map_err(|e| io(&file, e))?;
    super::montecarlo_plot::write_all(dir, rows, summary, study.release_count())
        .map_err(|e| e.to_string())
}
