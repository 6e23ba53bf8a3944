//! Flight records written to disk: the time series as CSV, the summary as JSON, and the
//! headline table printed next to the paper's figures.

mod chart;
pub mod montecarlo_plot;
pub mod plot;
pub mod series_plot;
pub mod study;

use std::fmt::Write as _;
use std::path::Path;

use crate::sim::{Flight, Summary};

/// The paper's figures (section 5).
pub const PAPER_BOTH_RELEASED_M: f64 = 0.83;
pub const PAPER_ONE_RELEASED_M: f64 = 0.42;
pub const PAPER_SECOND_RELEASE_AFTER_S: f64 = 25.0;

/// The time series as CSV (one row per recorded sample).
#[must_use]
pub fn timeseries_csv(flight: &Flight) -> String {
    let mut out = String::from(
        "t_s,x_des_m,y_des_m,z_des_m,vx_des_mps,vy_des_mps,vz_des_mps,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,\
roll_rad,pitch_rad,yaw_rad,p_rps,q_rps,r_rps,w1_radps,w2_radps,w3_radps,w4_radps,thrust_n,\
tau_x_nm,tau_y_nm,tau_z_nm,mass_kg,cg_x_m,cg_y_m,cg_z_m,attached,position_error_m,altitude_error_m\n",
    );
    for s in &flight.samples {
        let mut row: Vec<f64> = vec![s.t_s];
        row.extend(s.pos_des_ned_m);
        row.extend(s.vel_des_ned_mps);
        row.extend(s.pos_ned_m);
        row.extend(s.vel_ned_mps);
        row.extend(s.attitude_rad);
        row.extend(s.rate_frd_rps);
        row.extend(s.rotor_speed_radps);
        row.push(s.thrust_n);
        row.extend(s.torque_frd_nm);
        row.push(s.mass_kg);
        row.extend(s.cg_m);
        let mut line = row
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",");
        let _ = write!(
            line,
            ",{},{},{}",
            s.attached, s.position_error_m, s.altitude_error_m
        );
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// Writes `timeseries.csv` and `summary.json` into `dir` (created if needed).
pub fn write(dir: &Path, flight: &Flight) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("timeseries.csv"), timeseries_csv(flight))?;
    let json = serde_json::to_string_pretty(&flight.summary).map_err(std::io::Error::other)?;
    std::fs::write(dir.join("summary.json"), json + "\n")?;
    Ok(())
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_string(), |v| format!("{v:.1} s"))
}

/// The headline figures next to the paper's.
#[must_use]
pub fn table(summary: &Summary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: controller {}, vehicle {}, {:.0} s flown in {:.3} s ({:.0}x real time){}",
        summary.scenario,
        summary.controller.name(),
        summary.vehicle,
        summary.sim_time_s,
        summary.wall_time_s,
        summary.sim_time_s / summary.wall_time_s.max(1e-9),
        if summary.crashed { ", CRASHED" } else { "" }
    );
    let _ = writeln!(
        t,
        "  {:<28} {:>12} {:>12} {:>12} {:>14} {:>9}",
        "release", "max alt err", "paper", "max pos err", "recovery", "max roll"
    );
    for e in &summary.events {
        let paper = if e.stations.len() >= 2 {
            format!("{PAPER_BOTH_RELEASED_M:.2} m")
        } else {
            format!("{PAPER_ONE_RELEASED_M:.2} m")
        };
        let _ = writeln!(
            t,
            "  {:<28} {:>10.3} m {:>12} {:>10.3} m {:>14} {:>7.2}°",
            format!("{:.1} s: {}", e.time_s, e.stations.join(", ")),
            e.max_altitude_error_m,
            paper,
            e.max_position_error_m,
            fmt_opt(e.recovery_time_s),
            e.max_roll_deg
        );
    }
    let _ = writeln!(
        t,
        "  recovery = back within {:.2} m for good; the paper: a second release needs >= {PAPER_SECOND_RELEASE_AFTER_S:.0} s",
        summary.band_m
    );
    let _ = writeln!(
        t,
        "  rms position error {:.3} m, max before the first release {:.3} m, mixer saturated {:.1} % of the time",
        summary.rms_position_error_m,
        summary.max_error_before_first_release_m,
        100.0 * summary.saturated_fraction
    );
    t
}

/// `YYYYmmdd-HHMMSS` (UTC) of Unix time `secs`.
#[must_use]
pub fn utc_stamp(secs: u64) -> String {
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// A new records folder `<parent>/<name>-<YYYYmmdd-HHMMSS>/` (UTC, now), created here and
/// now: a second flight of the same name in the same second gets `-2`, `-3`, ... (flights
/// in parallel never share a folder).
pub fn new_flight_dir(parent: &Path, name: &str) -> std::io::Result<std::path::PathBuf> {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    std::fs::create_dir_all(parent)?;
    let base = format!("{name}-{}", utc_stamp(secs));
    for k in 1..10_000 {
        let dir = if k == 1 {
            parent.join(&base)
        } else {
            parent.join(format!("{base}-{k}"))
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other(format!(
        "no free records folder for {name} in {}",
        parent.display()
    )))
}

#[cfg(test)]
mod stamp_tests {
    use super::*;

    #[test]
    fn utc_stamps_of_known_dates() {
        assert_eq!(utc_stamp(0), "19700101-000000");
        assert_eq!(utc_stamp(1_767_225_600), "20260101-000000");
        assert_eq!(
            utc_stamp(951_782_400 + 3661),
            "20000229-010101",
            "a leap day"
        );
    }

    #[test]
    fn flights_in_the_same_second_get_their_own_folders() {
        let parent = std::env::temp_dir().join(format!("vtol-dirs-{}", std::process::id()));
        let a = new_flight_dir(&parent, "m").expect("first");
        let b = new_flight_dir(&parent, "m").expect("second");
        assert_ne!(a, b);
        assert!(a.is_dir() && b.is_dir());
        let _ = std::fs::remove_dir_all(&parent);
    }
}
