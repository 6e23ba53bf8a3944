//! `vtol-sitl montecarlo`: the same scenario flown many times with its uncertain inputs drawn
//! afresh each run, in-process and in parallel (rayon), and the distribution of what each
//! release did: percentiles of its excursion, position error, recovery and tilt, and the
//! probability of exceeding the user's limits, with confidence intervals, optionally against
//! the interval between the first two releases.
//!
//! Determinism: run `i` draws from a generator seeded by `(seed, i)` alone, so it gets the
//! same draw however many workers fly the study, in whatever order, and a shard of the runs
//! (`--shard`, what each Ray task flies) gives exactly the rows the whole study has for them.
//! Each interval of a sweep flies the same draws (common random numbers), so the curve's
//! steps are the interval's, not the luck's. The summary is computed from the rows sorted by
//! run, so merging shards gives the local run's summary, bit for bit.
//!
//! The autopilot is told the nominal vehicle (its `VEH_*`, `PLD_*` parameters), and the plant
//! flies the drawn one: what the autopilot does not know is the uncertainty.

pub mod draw;
pub mod load;
pub mod rows;
pub mod stats;
pub mod study;

use mission::{Release, Scenario};
use rayon::prelude::*;
use sitl::Vehicle;

use super::{SimOptions, fly};
pub use draw::Draw;
pub use load::{Flown, StudyArgs};
pub use rows::RunRow;
pub use stats::StudySummary;
pub use study::{Dist, Limits, StudyFile, Uncertainty};

/// Time flown after the last release, at least (as the sweep).
pub const AFTER_LAST_S: f64 = 40.0;

/// A study ready to fly.
#[derive(Clone, Debug)]
pub struct Study {
    pub scenario: Scenario,
    /// The vehicle file's text and name: each run's vehicle is this with the draw applied.
    pub vehicle_toml: String,
    pub vehicle_file: String,
    /// The nominal vehicle (what the autopilot is told).
    pub nominal: Vehicle,
    pub opts: SimOptions,
    pub runs: usize,
    pub seed: u64,
    /// The second release's intervals (empty: the scenario's own times).
    pub intervals: Vec<f64>,
    pub limits: Limits,
    pub uncertainty: Uncertainty,
    /// The parameters the flights start from ([`crate::sim::params_for`] of the nominal
    /// vehicle and the options; `None` if those do not make a parameter set, in which case
    /// every flight reports why): the base of the drawn parameter offsets.
    pub base_params: Option<crate::params::Params>,
}

impl Study {
    /// How many flights: runs × intervals.
    #[must_use]
    pub fn flights(&self) -> usize {
        self.runs * self.intervals.len().max(1)
    }

    /// Flight `k` (0 .. flights): run `k % runs` of interval `k / runs`.
    #[must_use]
    pub fn flight_index(&self, k: usize) -> (usize, Option<f64>) {
        let run = k % self.runs;
        let interval = self.intervals.get(k / self.runs).copied();
        (run, interval)
    }

    /// The releases of a run: the scenario's, the second moved to the interval, each
    /// jittered; and how long to fly.
    fn releases(&self, interval_s: Option<f64>, jitter_s: &[f64]) -> (Vec<Release>, f64) {
        let mut rel = self.scenario.releases.clone();
        if let Some(dt) = interval_s
            && rel.len() >= 2
        {
            rel.truncate(2);
            rel[1].time_s = rel[0].time_s + dt;
        }
        for (r, j) in rel.iter_mut().zip(jitter_s) {
            r.time_s = (r.time_s + j).max(0.0);
        }
        rel.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let last = rel.last().map_or(0.0, |r| r.time_s);
        let duration_s = if interval_s.is_some() {
            self.scenario.duration_s.max(last + AFTER_LAST_S)
        } else {
            self.scenario.duration_s
        };
        (rel, duration_s)
    }

    /// Flies flight `k`. An invalid drawn vehicle or a flight that cannot be set up is a row
    /// with its error, not a failed study.
    #[must_use]
    pub fn fly_one(&self, k: usize) -> RunRow {
        let (run, interval_s) = self.flight_index(k);
        let draw = Draw::new(
            &self.uncertainty,
            self.seed,
            run,
            self.scenario.releases.len(),
        );
        let mut row = RunRow::new(k, run, interval_s, &draw);
        let vehicle = match draw.vehicle(&self.vehicle_toml, &self.vehicle_file) {
            Ok(v) => v,
            Err(e) => {
                row.error = Some(e);
                return row;
            }
        };
        let (releases, duration_s) = self.releases(interval_s, &draw.release_jitter_s);
        let mut opts = self.opts.clone();
        opts.record_rate_hz = 0;
        opts.releases = Some(releases);
        opts.duration_s = Some(duration_s);
        opts.autopilot_vehicle = Some(self.nominal.clone());
        for (name, offset) in &draw.params {
            let base = self.base_param(name);
            opts.params.insert(name.clone(), base + offset);
        }
        match fly(&self.scenario, &vehicle, &opts) {
            Ok(f) => row.record(&f.summary),
            Err(e) => row.error = Some(e.to_string()),
        }
        row
    }

    /// A parameter's value before the draw's offset: what the flight would fly with.
    fn base_param(&self, name: &str) -> f64 {
        self.base_params
            .as_ref()
            .and_then(|p| p.get(name).ok())
            .unwrap_or(0.0)
    }

    /// Flies flights `range` on `jobs` workers (0: all cores), calling `progress` after each.
    /// The rows come back in flight order whatever the workers did.
    pub fn fly_range(
        &self,
        range: std::ops::Range<usize>,
        jobs: usize,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<RunRow>, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| format!("worker pool: {e}"))?;
        Ok(pool.install(|| {
            range
                .into_par_iter()
                .map(|k| {
                    let r = self.fly_one(k);
                    progress();
                    r
                })
                .collect()
        }))
    }

    /// A row with this study's draw columns (what every row of it has).
    fn column_row(&self) -> RunRow {
        let d = Draw::new(
            &self.uncertainty,
            self.seed,
            0,
            self.scenario.releases.len(),
        );
        RunRow::new(0, 0, None, &d)
    }

    /// Release result columns: two when the interval is swept, else the scenario's releases.
    #[must_use]
    pub fn release_count(&self) -> usize {
        if self.intervals.is_empty() {
            self.scenario.releases.len()
        } else {
            2
        }
    }

    /// The uncertainties the vehicle file cannot take: a tabulated one (Table 1 as printed)
    /// has no airframe or payload masses to vary.
    #[must_use]
    pub fn not_applied(&self) -> Vec<String> {
        let tabulated = toml::from_str::<toml::Table>(&self.vehicle_toml)
            .map(|t| !t.contains_key("airframe"))
            .unwrap_or(false);
        let u = &self.uncertainty;
        if !tabulated {
            return Vec::new();
        }
        [
            ("payload_mass_kg", u.payload_mass_kg),
            ("payload_position_m", u.payload_position_m),
            ("airframe_mass_kg", u.airframe_mass_kg),
            ("airframe_cg_m", u.airframe_cg_m),
            ("inertia_fraction", u.inertia_fraction),
        ]
        .into_iter()
        .filter(|(_, d)| *d != Dist::None)
        .map(|(n, _)| format!("{n}: {} has tabulated mass properties", self.vehicle_file))
        .collect()
    }

    /// The summary of `rows`, which must be every flight of the study, in any order.
    pub fn summarize(&self, rows: &[RunRow]) -> Result<StudySummary, String> {
        let n = self.flights();
        let mut by_flight: Vec<Option<&RunRow>> = vec![None; n];
        let column_row = self.column_row();
        let columns: Vec<&String> = column_row.draw.iter().map(|(c, _)| c).collect();
        for r in rows {
            // A row of another study (another seed, file or option) is refused, not merged.
            let (run, interval_s) = self.flight_index(r.flight);
            let same_columns = r.draw.iter().map(|(c, _)| c).eq(columns.iter().copied());
            if r.run != run
                || r.interval_s != interval_s
                || r.seed != draw::run_seed(self.seed, run)
                || !same_columns
            {
                return Err(format!(
                    "flight {}: its row is not this study's (another seed, interval, or uncertainty?)",
                    r.flight
                ));
            }
            match by_flight.get_mut(r.flight) {
                Some(slot @ None) => *slot = Some(r),
                Some(Some(_)) => return Err(format!("flight {} is in the rows twice", r.flight)),
                None => return Err(format!("flight {}: the study has {n}", r.flight)),
            }
        }
        let missing = by_flight.iter().filter(|r| r.is_none()).count();
        if missing > 0 {
            return Err(format!(
                "{missing} of the study's {n} flights are not in the rows"
            ));
        }
        let ordered: Vec<&RunRow> = by_flight.into_iter().flatten().collect();
        let groups: Vec<Option<f64>> = if self.intervals.is_empty() {
            vec![None]
        } else {
            self.intervals.iter().copied().map(Some).collect()
        };
        let intervals = groups
            .iter()
            .enumerate()
            .map(|(j, &iv)| {
                let rows = &ordered[j * self.runs..(j + 1) * self.runs];
                stats::interval_stats(
                    iv,
                    rows,
                    self.release_count(),
                    &self.limits,
                    self.opts.band_m,
                )
            })
            .collect();
        Ok(StudySummary {
            scenario: self.scenario.name.clone(),
            vehicle: self.nominal.name.clone(),
            controller: self.opts.controller,
            estimator: self.opts.params.get("EST_MODE") == Some(&1.0),
            runs: self.runs,
            seed: self.seed,
            flights: n,
            band_m: self.opts.band_m,
            uncertainty: self.uncertainty.clone(),
            limits: self.limits.clone(),
            not_applied: self.not_applied(),
            intervals,
        })
    }
}
