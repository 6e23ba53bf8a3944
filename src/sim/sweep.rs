//! `vtol-sitl sweep release-interval`: how long after the first release must the second one
//! wait? The scenario's second release is moved to `t1 + interval` for each interval, every
//! flight is flown (in parallel), and for each we report the position error at the moment of
//! the second release and the worst error after it. The shortest safe interval is the
//! shortest one from which on every interval finds the vehicle back within the band when the
//! second payload goes: the paper's "at least 25 s", for our vehicle and controller.
//!
//! Releases after the second are dropped; the flight lasts at least 40 s past the second
//! release (the trajectory holds its last point once it ends).

use mission::{Release, Scenario};
use rayon::prelude::*;
use serde::Serialize;
use sitl::Vehicle;

use crate::control::ControllerKind;
use crate::sim::{SimError, SimOptions, fly};

/// Time flown after the second release, at least.
pub const AFTER_SECOND_S: f64 = 40.0;

/// One interval's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IntervalResult {
    pub interval_s: f64,
    pub error_at_second_release_m: f64,
    pub max_error_after_m: f64,
    /// Back within the band when the second payload went.
    pub safe: bool,
}

/// The sweep's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepResult {
    pub scenario: String,
    pub vehicle: String,
    pub controller: ControllerKind,
    pub band_m: f64,
    pub intervals: Vec<IntervalResult>,
    pub shortest_safe_interval_s: Option<f64>,
}

/// Why a sweep cannot run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("{0}: the scenario needs at least two releases to move the second one")]
    TooFewReleases(String),
    #[error(
        "intervals: from {from} to {to} step {step}: need 0 < from <= to and step > 0 (at most 10000 flights)"
    )]
    BadRange { from: f64, to: f64, step: f64 },
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// The intervals `from, from + step, …, <= to`.
pub fn intervals(from: f64, to: f64, step: f64) -> Result<Vec<f64>, SweepError> {
    let bad = SweepError::BadRange { from, to, step };
    if !(from.is_finite()
        && to.is_finite()
        && step.is_finite()
        && from > 0.0
        && to >= from
        && step > 0.0)
    {
        return Err(bad);
    }
    let n = ((to - from) / step + 1e-9).floor() as usize + 1;
    if n > 10_000 {
        return Err(bad);
    }
    Ok((0..n).map(|i| from + i as f64 * step).collect())
}

/// Flies the sweep; `progress` is called once per finished flight (from any thread).
pub fn release_interval(
    scenario: &Scenario,
    vehicle: &Vehicle,
    opts: &SimOptions,
    intervals: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Result<SweepResult, SweepError> {
    if scenario.releases.len() < 2 {
        return Err(SweepError::TooFewReleases(scenario.source.clone()));
    }
    let first = scenario.releases[0].clone();
    let second = scenario.releases[1].clone();
    let results: Result<Vec<IntervalResult>, SimError> = intervals
        .par_iter()
        .map(|&interval_s| {
            let t2 = first.time_s + interval_s;
            let mut o = opts.clone();
            o.record_rate_hz = 0;
            o.releases = Some(vec![
                first.clone(),
                Release {
                    time_s: t2,
                    ..second.clone()
                },
            ]);
            o.duration_s = Some(scenario.duration_s.max(t2 + AFTER_SECOND_S));
            let flight = fly(scenario, vehicle, &o)?;
            progress();
            let ev = &flight.summary.events;
            let at = ev.first().map_or(f64::NAN, |e| e.error_at_end_m);
            Ok(IntervalResult {
                interval_s,
                error_at_second_release_m: at,
                max_error_after_m: ev.get(1).map_or(f64::NAN, |e| e.max_position_error_m),
                safe: at <= opts.band_m,
            })
        })
        .collect();
    let intervals = results?;
    // The shortest interval from which on every interval is safe.
    let shortest_safe_interval_s = intervals
        .iter()
        .rev()
        .take_while(|r| r.safe)
        .last()
        .map(|r| r.interval_s);
    Ok(SweepResult {
        scenario: scenario.name.clone(),
        vehicle: vehicle.name.clone(),
        controller: opts.controller,
        band_m: opts.band_m,
        intervals,
        shortest_safe_interval_s,
    })
}

impl std::fmt::Display for SweepResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: second release moved; controller {}, vehicle {}, band {:.2} m",
            self.scenario,
            self.controller.name(),
            self.vehicle,
            self.band_m
        )?;
        writeln!(
            f,
            "  {:>13} {:>30} {:>27} {:>16} {:>17}",
            "interval [s]",
            "position error at 2nd [m]",
            "max position error after [m]",
            "settled at 2nd",
            "safe from here on"
        )?;
        for (i, r) in self.intervals.iter().enumerate() {
            // Safe from here on: this interval and every longer one settled (the conclusion).
            let from_here = self.intervals[i..].iter().all(|x| x.safe);
            writeln!(
                f,
                "  {:>13.1} {:>30.3} {:>27.3} {:>16} {:>17}",
                r.interval_s,
                r.error_at_second_release_m,
                r.max_error_after_m,
                if r.safe { "yes" } else { "no" },
                if from_here { "yes" } else { "no" }
            )?;
        }
        match self.shortest_safe_interval_s {
            Some(s) => writeln!(
                f,
                "shortest safe interval (the first \"safe from here on\"): {s:.1} s (the paper: at least 25 s)"
            ),
            None => writeln!(
                f,
                "shortest safe interval: none in this range (the paper: at least 25 s)"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_ranges() {
        assert_eq!(intervals(5.0, 7.0, 1.0).expect("ok"), vec![5.0, 6.0, 7.0]);
        assert_eq!(intervals(5.0, 60.0, 1.0).expect("ok").len(), 56);
        assert_eq!(intervals(10.0, 10.0, 5.0).expect("ok"), vec![10.0]);
        for (a, b, c) in [
            (0.0, 5.0, 1.0),
            (5.0, 4.0, 1.0),
            (5.0, 6.0, 0.0),
            (1.0, 1e9, 1e-3),
            (f64::NAN, 1.0, 1.0),
        ] {
            assert!(intervals(a, b, c).is_err());
        }
    }
}
