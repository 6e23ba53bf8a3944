//! A release's figures and the flight's records (telemetry.csv, summary.json, plots).

use std::path::Path;

use super::{FlightSummary, FlyError, FlyOptions, ReleaseEvent, Telemetry, fail};

/// Rounded to thousandths (mm, ms): what the telemetry resolves, no float noise in records.
#[must_use]
pub(super) fn mm(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The tilt (angle of the body z axis from the vertical) of a roll and pitch, degrees.
#[must_use]
pub fn tilt_deg(roll_rad: f64, pitch_rad: f64) -> f64 {
    (roll_rad.cos() * pitch_rad.cos())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// Status texts with their times from `t0` (the arm) on, ms.
pub(super) fn since(texts: &[(f64, String)], t0: f64) -> Vec<(f64, String)> {
    texts.iter().map(|(t, x)| (mm(t - t0), x.clone())).collect()
}

/// A release's figures over its window `w`: largest altitude and path errors, and the time
/// from the release until the path error is back within `band` for good (`None` if the
/// window ends outside it).
pub(super) fn release_event(
    time_s: f64,
    stations: Vec<String>,
    w: &[&Telemetry],
    band: f64,
) -> ReleaseEvent {
    let truth: Vec<_> = w.iter().filter_map(|s| s.truth).collect();
    let true_max = |f: fn(&super::TruthSample) -> f64| {
        (!truth.is_empty()).then(|| mm(truth.iter().map(f).fold(0.0, f64::max)))
    };
    let first = w.first();
    let change = |f: fn(&Telemetry) -> f64| {
        first.map_or(0.0, |a| {
            mm(w.iter().map(|s| (f(s) - f(a)).abs()).fold(0.0, f64::max))
        })
    };
    ReleaseEvent {
        max_airspeed_change_mps: change(|s| s.airspeed_mps),
        max_bank_change_deg: change(|s| s.roll_deg),
        true_altitude_excursion_m: true_max(|t| t.alt_error_m),
        true_position_error_m: true_max(|t| t.path_error_m),
        time_s,
        stations,
        max_altitude_excursion_m: mm(w.iter().map(|s| s.alt_error_m).fold(0.0, f64::max)),
        max_position_error_m: mm(w.iter().map(|s| s.path_error_m).fold(0.0, f64::max)),
        recovery_time_s: match w.last() {
            Some(last) if last.path_error_m <= band => Some(
                w.iter()
                    .rev()
                    .find(|s| s.path_error_m > band)
                    .map_or(0.0, |s| mm(s.t_s - time_s)),
            ),
            _ => None,
        },
    }
}

/// Ends a flight: the outcome in the summary, the records written, the outcome returned.
pub(super) fn conclude(
    outcome: Option<Result<(), String>>,
    mut summary: FlightSummary,
    samples: &[Telemetry],
    opts: &FlyOptions,
) -> Result<FlightSummary, FlyError> {
    summary.result = super::FlightOutcome::of(outcome.as_ref());
    summary.landing_ned_m = samples.last().map(|s| [mm(s.ned_m[0]), mm(s.ned_m[1])]);
    summary.sim_time_s = mm(summary.sim_time_s);
    summary.max_tilt_deg = mm(summary.max_tilt_deg);
    write_records(&opts.out, &summary, samples)?;
    Ok(summary)
}

/// A flight's summary as the outcome: `Err` with the reason unless it completed.
pub(super) fn outcome(s: Result<FlightSummary, FlyError>) -> Result<FlightSummary, FlyError> {
    match s {
        Ok(s) if !s.result.completed() => fail(s.result.to_string()),
        r => r,
    }
}

/// A flight that failed before it could be followed (no vehicle, upload refused): a
/// summary.json that says why, so the records folder is never silent.
pub fn record_failure(out: &Path, mission: &Path, e: &FlyError) {
    let done = out.join("summary.json");
    if done.exists() {
        return;
    }
    let j =
        serde_json::json!({ "mission": mission.display().to_string(), "result": e.to_string() });
    if let Err(w) = std::fs::write(&done, format!("{j:#}\n")) {
        tracing::warn!(error = %w, "summary.json of a failed flight not written");
    }
}

/// telemetry.csv: one row per sample; the truth's columns empty when the vehicle does not
/// stream it.
fn telemetry_csv(samples: &[Telemetry]) -> String {
    let mut csv = String::from(
        "t_s,lat_deg,lon_deg,alt_m,rel_alt_m,north_m,east_m,down_m,vn_mps,ve_mps,vd_mps,item,path_error_m,alt_error_m,sp_north_m,sp_east_m,sp_down_m,true_north_m,true_east_m,true_down_m,true_path_error_m,true_alt_error_m,roll_deg,airspeed_mps\n",
    );
    for s in samples {
        // The truth's columns are empty when the vehicle does not stream it.
        let truth = s.truth.map_or_else(
            || ",,,,".to_string(),
            |t| {
                format!(
                    "{},{},{},{},{}",
                    t.ned_m[0], t.ned_m[1], t.ned_m[2], t.path_error_m, t.alt_error_m
                )
            },
        );
        csv += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{truth},{},{}\n",
            s.t_s,
            s.lat_deg,
            s.lon_deg,
            s.alt_m,
            s.rel_alt_m,
            s.ned_m[0],
            s.ned_m[1],
            s.ned_m[2],
            s.vel_ned_mps[0],
            s.vel_ned_mps[1],
            s.vel_ned_mps[2],
            s.item,
            s.path_error_m,
            s.alt_error_m,
            s.sp_ned_m[0],
            s.sp_ned_m[1],
            s.sp_ned_m[2],
            s.roll_deg,
            s.airspeed_mps
        );
    }
    csv
}

/// The airspeed above which a flight counts as having flown on the wing (hover and the
/// multicopter legs stay well below it): `fly` then also writes airspeed.png.
const AIRSPEED_PLOT_ABOVE_MPS: f64 = 10.0;

fn write_records(
    dir: &Path,
    summary: &FlightSummary,
    samples: &[Telemetry],
) -> Result<(), FlyError> {
    let io = |file: &str| FlyError::io(format!("writing {}", dir.join(file).display()));
    let record = |file: &str, why: String| FlyError::Record {
        what: format!("writing {}", dir.join(file).display()),
        why,
    };
    let csv = telemetry_csv(samples);
    std::fs::write(dir.join("telemetry.csv"), csv).map_err(io("telemetry.csv"))?;
    let json =
        serde_json::to_string_pretty(summary).map_err(|e| record("summary.json", e.to_string()))?;
    std::fs::write(dir.join("summary.json"), json + "\n").map_err(io("summary.json"))?;
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let pos: Vec<[f64; 3]> = samples.iter().map(|s| s.ned_m).collect();
    let plan: Vec<[f64; 3]> = samples.iter().map(|s| s.sp_ned_m).collect();
    let alt: Vec<f64> = pos.iter().map(|p| -p[2]).collect();
    let sp: Vec<f64> = plan.iter().map(|p| -p[2]).collect();
    let marks: Vec<crate::records::plot::Mark> = summary
        .events
        .iter()
        .map(|e| crate::records::plot::Mark {
            t_s: e.time_s,
            label: e.stations.join(" + "),
            excursion_m: e.max_altitude_excursion_m,
        })
        .collect();
    crate::records::plot::flight_altitude(
        &dir.join("altitude.png"),
        &format!("{}: altitude", summary.mission),
        &t,
        &alt,
        &sp,
        &marks,
    )
    .map_err(|e| record("altitude.png", e.to_string()))?;
    // A flight that went into forward flight: airspeed and bank, the release's effect on the
    // wing (the same plot as `sim`'s airspeed.png; the release times as green lines).
    if samples
        .iter()
        .any(|s| s.airspeed_mps > AIRSPEED_PLOT_ABOVE_MPS)
    {
        use crate::records::series_plot::{Series, time_series};
        let series = [
            Series {
                name: "airspeed [m/s]",
                values: samples.iter().map(|s| s.airspeed_mps).collect(),
            },
            Series {
                name: "bank (roll) [deg]",
                values: samples.iter().map(|s| s.roll_deg).collect(),
            },
        ];
        let release_s: Vec<f64> = marks.iter().map(|m| m.t_s).collect();
        time_series(
            &dir.join("airspeed.png"),
            &format!("{}: airspeed and bank; green: releases", summary.mission),
            ("time since arming [s]", "airspeed [m/s], bank [deg]"),
            &t,
            &series,
            &release_s,
        )
        .map_err(|e| record("airspeed.png", e.to_string()))?;
    }
    // Each release where the vehicle was (the first sample at or after it).
    let at = |t_s: f64| {
        samples
            .iter()
            .find(|s| s.t_s >= t_s)
            .or(samples.last())
            .map_or([0.0; 3], |s| s.ned_m)
    };
    let releases: Vec<([f64; 3], String)> =
        marks.iter().map(|m| (at(m.t_s), m.label.clone())).collect();
    crate::records::plot::path_with_plan(
        &dir.join("path3d.png"),
        &format!("{}: planned and flown path, releases", summary.mission),
        Some(&plan),
        &pos,
        &releases,
    )
    .map_err(|e| record("path3d.png", e.to_string()))?;
    Ok(())
}
