//! The study's summary (`summary.json`) from its rows: per interval and release, the
//! percentiles of each figure, and the probability of exceeding each limit with its 95 %
//! Wilson score interval. Computed from the rows in flight order only, so the same rows give
//! the same summary to the bit, however they were flown.

use serde::Serialize;

use super::rows::{EventRow, RunRow};
use super::study::{Limits, Uncertainty};
use crate::control::ControllerKind;

/// Nearest-rank percentiles (`p50` is the ⌈n/2⌉-th smallest). `None` where the rank falls on
/// a run that never recovered (an infinite time), or there are no values.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct Percentiles {
    pub n: usize,
    pub mean: Option<f64>,
    pub p50: Option<f64>,
    pub p95: Option<f64>,
    pub p99: Option<f64>,
    pub max: Option<f64>,
}

impl Percentiles {
    /// Of `values`; `f64::INFINITY` stands for "never".
    #[must_use]
    pub fn of(mut values: Vec<f64>) -> Percentiles {
        values.retain(|v| !v.is_nan());
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let finite = |v: f64| v.is_finite().then_some(v);
        let rank = |p: f64| {
            if n == 0 {
                None
            } else {
                let k = ((p * n as f64).ceil() as usize).clamp(1, n);
                finite(values[k - 1])
            }
        };
        let mean = (n > 0)
            .then(|| values.iter().sum::<f64>() / n as f64)
            .and_then(finite);
        Percentiles {
            n,
            mean,
            p50: rank(0.50),
            p95: rank(0.95),
            p99: rank(0.99),
            max: rank(1.0),
        }
    }
}

/// A probability estimated from `exceeded` of `of` flights.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Exceedance {
    pub metric: String,
    pub limit: f64,
    pub exceeded: usize,
    pub of: usize,
    pub probability: f64,
    /// 95 % Wilson score interval.
    pub ci95: [f64; 2],
}

/// The 95 % Wilson score interval of `k` successes in `n` trials.
#[must_use]
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    [(c - h).max(0.0), (c + h).min(1.0)]
}

impl Exceedance {
    fn new(metric: &str, limit: f64, exceeded: usize, of: usize) -> Exceedance {
        Exceedance {
            metric: metric.to_string(),
            limit,
            exceeded,
            of,
            probability: if of == 0 {
                0.0
            } else {
                exceeded as f64 / of as f64
            },
            ci95: wilson95(exceeded, of),
        }
    }
}

/// One release's figures over the flights of an interval.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReleaseStats {
    pub release: usize,
    pub altitude_excursion_m: Percentiles,
    pub position_error_m: Percentiles,
    /// Over every flight, never recovering counted as an infinite time.
    pub recovery_s: Percentiles,
    pub never_recovered: usize,
    pub tilt_deg: Percentiles,
}

/// One interval's (or the scenario's own timing's) results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IntervalStats {
    pub interval_s: Option<f64>,
    pub flights: usize,
    /// Flights that could not be set up (their error is in the table).
    pub not_flown: usize,
    pub crashed: usize,
    pub releases: Vec<ReleaseStats>,
    /// Any release beyond the limit (a crash exceeds every limit).
    pub exceedance: Vec<Exceedance>,
    /// The sweep's criterion: not back within the band when the second release goes.
    pub unsettled_at_second_release: Option<Exceedance>,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudySummary {
    pub scenario: String,
    pub vehicle: String,
    pub controller: ControllerKind,
    pub estimator: bool,
    pub runs: usize,
    pub seed: u64,
    pub flights: usize,
    pub band_m: f64,
    pub uncertainty: Uncertainty,
    pub limits: Limits,
    /// Uncertainties the vehicle file cannot take (a tabulated one has no masses to vary).
    pub not_applied: Vec<String>,
    pub intervals: Vec<IntervalStats>,
}

fn metric(e: &EventRow, name: &str) -> f64 {
    match name {
        "altitude_excursion_m" => e.altitude_excursion_m,
        "position_error_m" => e.position_error_m,
        "recovery_s" => e.recovery_s.unwrap_or(f64::INFINITY),
        _ => e.tilt_deg,
    }
}

/// The statistics of the flights of one interval.
#[must_use]
pub fn interval_stats(
    interval_s: Option<f64>,
    rows: &[&RunRow],
    releases: usize,
    limits: &Limits,
    band_m: f64,
) -> IntervalStats {
    let flown: Vec<&&RunRow> = rows.iter().filter(|r| r.flown()).collect();
    let per = |i: usize, name: &str| -> Vec<f64> {
        flown
            .iter()
            .filter_map(|r| r.events.get(i).map(|e| metric(e, name)))
            .collect()
    };
    let stats = (0..releases)
        .map(|i| ReleaseStats {
            release: i + 1,
            altitude_excursion_m: Percentiles::of(per(i, "altitude_excursion_m")),
            position_error_m: Percentiles::of(per(i, "position_error_m")),
            recovery_s: Percentiles::of(per(i, "recovery_s")),
            never_recovered: per(i, "recovery_s")
                .iter()
                .filter(|v| v.is_infinite())
                .count(),
            tilt_deg: Percentiles::of(per(i, "tilt_deg")),
        })
        .collect();
    let exceedance = limits
        .set()
        .into_iter()
        .map(|(name, limit)| {
            let k = flown
                .iter()
                .filter(|r| r.crashed || r.events.iter().any(|e| metric(e, name) > limit))
                .count();
            Exceedance::new(name, limit, k, flown.len())
        })
        .collect();
    let unsettled = (releases >= 2).then(|| {
        let k = flown
            .iter()
            .filter(|r| {
                r.crashed
                    || r.events
                        .first()
                        // NaN (no error known) counts as not settled.
                        .is_none_or(|e| e.error_at_end_m.is_nan() || e.error_at_end_m > band_m)
            })
            .count();
        Exceedance::new("error_at_second_release_m", band_m, k, flown.len())
    });
    IntervalStats {
        interval_s,
        flights: rows.len(),
        not_flown: rows.len() - flown.len(),
        crashed: flown.iter().filter(|r| r.crashed).count(),
        releases: stats,
        exceedance,
        unsettled_at_second_release: unsettled,
    }
}

fn cell(x: Option<f64>, digits: usize) -> String {
    x.map_or("never".to_string(), |v| format!("{v:.digits$}"))
}

impl std::fmt::Display for StudySummary {
    /// The table `montecarlo` prints: per interval and release, p50 / p95 / p99 / max of each
    /// figure, then each limit's exceedance probability.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: {} flights ({} runs{}, seed {}), controller {}, vehicle {}{}",
            self.scenario,
            self.flights,
            self.runs,
            if self.intervals.len() > 1 {
                format!(" x {} intervals", self.intervals.len())
            } else {
                String::new()
            },
            self.seed,
            self.controller.name(),
            self.vehicle,
            if self.estimator {
                ", on the estimator"
            } else {
                ""
            }
        )?;
        for n in &self.not_applied {
            writeln!(f, "  not applied: {n}")?;
        }
        for iv in &self.intervals {
            if let Some(t) = iv.interval_s {
                writeln!(f, "  interval {t} s:")?;
            }
            if iv.not_flown + iv.crashed > 0 {
                writeln!(
                    f,
                    "  {} not flown (see runs.csv's error column), {} crashed",
                    iv.not_flown, iv.crashed
                )?;
            }
            writeln!(
                f,
                "  release  altitude excursion m (p50 p95 p99 max)   position error m (p95 max)   recovery s (p50 p95 max)   tilt deg (p95 max)"
            )?;
            for r in &iv.releases {
                let (a, p, t, rc) = (
                    &r.altitude_excursion_m,
                    &r.position_error_m,
                    &r.tilt_deg,
                    &r.recovery_s,
                );
                writeln!(
                    f,
                    "  {:>7}  {:>8} {:>8} {:>8} {:>8}          {:>8} {:>8}        {:>7} {:>7} {:>7}        {:>6} {:>6}",
                    r.release,
                    cell(a.p50, 4),
                    cell(a.p95, 4),
                    cell(a.p99, 4),
                    cell(a.max, 4),
                    cell(p.p95, 3),
                    cell(p.max, 3),
                    cell(rc.p50, 1),
                    cell(rc.p95, 1),
                    cell(rc.max, 1),
                    cell(t.p95, 2),
                    cell(t.max, 2),
                )?;
            }
            for e in iv
                .exceedance
                .iter()
                .chain(iv.unsettled_at_second_release.iter())
            {
                writeln!(
                    f,
                    "  P({} > {}) = {:.4}  ({} of {}; 95 % {:.4} - {:.4})",
                    e.metric, e.limit, e.probability, e.exceeded, e.of, e.ci95[0], e.ci95[1]
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let p = Percentiles::of((1..=100).map(f64::from).collect());
        assert_eq!(
            (p.p50, p.p95, p.p99, p.max, p.mean),
            (Some(50.0), Some(95.0), Some(99.0), Some(100.0), Some(50.5))
        );
        let p = Percentiles::of(vec![3.0, f64::INFINITY, 1.0, 2.0]);
        assert_eq!((p.p50, p.max, p.mean), (Some(2.0), None, None));
        assert_eq!(Percentiles::of(vec![]).p50, None);
    }

    #[test]
    fn wilson_interval_matches_hand_values() {
        // 10 of 100: 0.0552 .. 0.1744 (the textbook figures).
        let [lo, hi] = wilson95(10, 100);
        assert!(
            (lo - 0.0552).abs() < 1e-4 && (hi - 0.1744).abs() < 1e-4,
            "{lo} {hi}"
        );
        // None of 200: the upper bound is about 3.7/n's rule of thumb, 0.0188.
        let [lo, hi] = wilson95(0, 200);
        assert!(lo.abs() < 1e-12 && (hi - 0.0188).abs() < 1e-3, "{lo} {hi}");
        assert_eq!(wilson95(0, 0), [0.0, 1.0]);
        let [lo, hi] = wilson95(200, 200);
        assert!(hi == 1.0 && lo > 0.98);
    }
}
