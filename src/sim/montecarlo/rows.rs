//! The per-run table (`runs.csv`): one row per flight, its draw and what each release did.
//! Numbers are written in Rust's shortest round-trip form, so a table read back (a Ray
//! shard's) holds the very same values, and written again, the same bytes.

use super::draw::Draw;
use crate::sim::Summary;

/// What one release did in one run.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct EventRow {
    pub time_s: f64,
    pub altitude_excursion_m: f64,
    pub position_error_m: f64,
    /// `None`: not back within the band before the next release or the end.
    pub recovery_s: Option<f64>,
    pub tilt_deg: f64,
    pub roll_deg: f64,
    /// Position error when the next release went (or at the end).
    pub error_at_end_m: f64,
}

const EVENT_COLUMNS: [&str; 7] = [
    "time_s",
    "altitude_excursion_m",
    "position_error_m",
    "recovery_s",
    "tilt_deg",
    "roll_deg",
    "error_at_end_m",
];

/// One flight of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRow {
    /// 0 .. flights: run + runs × interval index.
    pub flight: usize,
    pub run: usize,
    pub interval_s: Option<f64>,
    pub seed: u64,
    /// The draw, by column name.
    pub draw: Vec<(String, f64)>,
    pub crashed: bool,
    pub saturated_fraction: f64,
    /// Why the flight could not be flown (an invalid drawn vehicle, say).
    pub error: Option<String>,
    pub events: Vec<EventRow>,
}

fn opt(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| v.to_string())
}

impl RunRow {
    #[must_use]
    pub fn new(flight: usize, run: usize, interval_s: Option<f64>, d: &Draw) -> RunRow {
        let mut draw = Vec::new();
        for i in 0..2 {
            draw.push((format!("payload{}_mass_kg", i + 1), d.payload_mass_kg[i]));
            for (a, x) in ["x", "y", "z"].iter().zip(d.payload_position_m[i]) {
                draw.push((format!("payload{}_{a}_m", i + 1), x));
            }
        }
        draw.push(("airframe_mass_kg".into(), d.airframe_mass_kg));
        for (a, x) in ["x", "y", "z"].iter().zip(d.airframe_cg_m) {
            draw.push((format!("airframe_cg_{a}_m"), x));
        }
        for (a, x) in ["xx", "yy", "zz"].iter().zip(d.inertia_fraction) {
            draw.push((format!("inertia_{a}_fraction"), x));
        }
        draw.push(("wind_speed_mps".into(), d.wind_speed_mps));
        draw.push(("wind_towards_deg".into(), d.wind_towards_deg));
        draw.push(("gust_intensity_mps".into(), d.gust_intensity_mps));
        draw.push(("turbulence_w20_mps".into(), d.turbulence_w20_mps));
        for (i, j) in d.release_jitter_s.iter().enumerate() {
            draw.push((format!("release{}_jitter_s", i + 1), *j));
        }
        for (n, v) in &d.params {
            draw.push((format!("param_{n}"), *v));
        }
        RunRow {
            flight,
            run,
            interval_s,
            seed: d.seed,
            draw,
            crashed: false,
            saturated_fraction: 0.0,
            error: None,
            events: Vec::new(),
        }
    }

    /// The flight's results.
    pub fn record(&mut self, s: &Summary) {
        self.crashed = s.crashed;
        self.saturated_fraction = s.saturated_fraction;
        self.events = s
            .events
            .iter()
            .map(|e| EventRow {
                time_s: e.time_s,
                altitude_excursion_m: e.max_altitude_error_m,
                position_error_m: e.max_position_error_m,
                recovery_s: e.recovery_time_s,
                tilt_deg: e.max_tilt_deg,
                roll_deg: e.max_roll_deg,
                error_at_end_m: e.error_at_end_m,
            })
            .collect();
    }

    /// Whether the flight flew (no set-up error).
    #[must_use]
    pub fn flown(&self) -> bool {
        self.error.is_none()
    }
}

/// The table's header for rows like `first` with `releases` release column groups.
fn header(first: &RunRow, releases: usize) -> Vec<String> {
    let mut h: Vec<String> = ["flight", "run", "interval_s", "seed"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(first.draw.iter().map(|(n, _)| n.clone()));
    h.extend(["crashed", "saturated_fraction", "error"].map(String::from));
    for r in 1..=releases {
        h.extend(EVENT_COLUMNS.iter().map(|c| format!("release{r}_{c}")));
    }
    h
}

/// The rows as CSV, `releases` column groups of release results.
#[must_use]
pub fn to_csv(rows: &[RunRow], releases: usize) -> String {
    let Some(first) = rows.first() else {
        return String::new();
    };
    let mut out = header(first, releases).join(",") + "\n";
    for r in rows {
        let mut f = vec![
            r.flight.to_string(),
            r.run.to_string(),
            opt(r.interval_s),
            r.seed.to_string(),
        ];
        f.extend(r.draw.iter().map(|(_, v)| v.to_string()));
        f.push(u8::from(r.crashed).to_string());
        f.push(r.saturated_fraction.to_string());
        // One field, one line: no quoting needed.
        f.push(
            r.error
                .as_deref()
                .unwrap_or("")
                .replace([',', '\n', '\r', '"'], " "),
        );
        for i in 0..releases {
            match r.events.get(i) {
                Some(e) => f.extend([
                    e.time_s.to_string(),
                    e.altitude_excursion_m.to_string(),
                    e.position_error_m.to_string(),
                    opt(e.recovery_s),
                    e.tilt_deg.to_string(),
                    e.roll_deg.to_string(),
                    e.error_at_end_m.to_string(),
                ]),
                None => f.extend(std::iter::repeat_n(String::new(), EVENT_COLUMNS.len())),
            }
        }
        out += &(f.join(",") + "\n");
    }
    out
}

/// Rows back from [`to_csv`]'s text (`file` names it in errors).
pub fn from_csv(text: &str, file: &str) -> Result<Vec<RunRow>, String> {
    let mut lines = text.lines();
    let Some(head) = lines.next() else {
        return Ok(Vec::new());
    };
    let h: Vec<&str> = head.split(',').collect();
    let col = |name: &str| {
        h.iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("{file}: no column {name:?}"))
    };
    let (crashed, error) = (col("crashed")?, col("error")?);
    let draw_cols: Vec<usize> = (4..crashed).collect();
    let releases = (h.len() - error - 1) / EVENT_COLUMNS.len();
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let at = |what: &str| format!("{file}: line {}: {what}", n + 2);
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != h.len() {
            return Err(at(&format!(
                "{} fields, the header has {}",
                f.len(),
                h.len()
            )));
        }
        let num = |i: usize| -> Result<f64, String> {
            f[i].parse()
                .map_err(|_| at(&format!("{}: not a number: {:?}", h[i], f[i])))
        };
        let onum = |i: usize| -> Result<Option<f64>, String> {
            if f[i].is_empty() {
                Ok(None)
            } else {
                num(i).map(Some)
            }
        };
        let int = |i: usize| -> Result<u64, String> {
            f[i].parse()
                .map_err(|_| at(&format!("{}: not a whole number: {:?}", h[i], f[i])))
        };
        let mut events = Vec::new();
        for r in 0..releases {
            let b = error + 1 + r * EVENT_COLUMNS.len();
            if f[b].is_empty() {
                continue;
            }
            events.push(EventRow {
                time_s: num(b)?,
                altitude_excursion_m: num(b + 1)?,
                position_error_m: num(b + 2)?,
                recovery_s: onum(b + 3)?,
                tilt_deg: num(b + 4)?,
                roll_deg: num(b + 5)?,
                error_at_end_m: num(b + 6)?,
            });
        }
        rows.push(RunRow {
            flight: int(0)? as usize,
            run: int(1)? as usize,
            interval_s: onum(2)?,
            seed: int(3)?,
            draw: draw_cols
                .iter()
                .map(|&i| Ok((h[i].to_string(), num(i)?)))
                .collect::<Result<_, String>>()?,
            crashed: int(crashed)? != 0,
            saturated_fraction: num(crashed + 1)?,
            error: (!f[error].is_empty()).then(|| f[error].to_string()),
            events,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::montecarlo::Uncertainty;
    use proptest::prelude::*;

    fn row(k: usize, seed: u64) -> RunRow {
        let mut r = RunRow::new(
            k,
            k % 7,
            Some(12.5),
            &Draw::new(&Uncertainty::default(), seed, k, 2),
        );
        r.events = vec![
            EventRow {
                time_s: 160.0,
                altitude_excursion_m: 0.1 / 3.0,
                position_error_m: 1e-17,
                recovery_s: None,
                tilt_deg: 1.0,
                roll_deg: -0.0,
                error_at_end_m: f64::MIN_POSITIVE,
            },
            EventRow {
                time_s: 200.0 + 1.0 / 7.0,
                altitude_excursion_m: 0.2,
                position_error_m: 0.3,
                recovery_s: Some(2.9),
                tilt_deg: 1.5,
                roll_deg: 0.7,
                error_at_end_m: 0.01,
            },
        ];
        r
    }

    #[test]
    fn rows_survive_the_table_to_the_bit() {
        let mut rows: Vec<RunRow> = (0..5).map(|k| row(k, 3)).collect();
        rows[2].error = Some("drawn vehicle: bad, \"really\"\nbad".into());
        rows[3].events.truncate(1);
        rows[4].interval_s = None;
        let text = to_csv(&rows, 2);
        let back = from_csv(&text, "t.csv").expect("reads");
        assert_eq!(to_csv(&back, 2), text);
        assert_eq!(back[0], rows[0]);
        assert_eq!(back[3].events.len(), 1);
        assert_eq!(
            back[2].error.as_deref(),
            Some("drawn vehicle: bad   really  bad")
        );
    }

    #[test]
    fn a_broken_table_is_named() {
        let text = to_csv(&[row(0, 1)], 2);
        let cut = text
            .trim_end()
            .rsplit_once(',')
            .expect("fields")
            .0
            .to_string();
        let e = from_csv(&cut, "t.csv").expect_err("short");
        assert!(e.contains("t.csv: line 2"), "{e}");
        let e = from_csv(&text.replace("160,", "x,"), "t.csv").expect_err("nan");
        assert!(e.contains("release1_time_s"), "{e}");
    }

    proptest! {
        #[test]
        fn any_text_reads_or_is_refused(text in ".{0,300}") {
            let _ = from_csv(&text, "t.csv");
        }

        #[test]
        fn any_numbers_round_trip(x in any::<f64>().prop_filter("finite", |x| x.is_finite()), seed in any::<u64>()) {
            let mut r = row(1, seed);
            r.events[0].altitude_excursion_m = x;
            let text = to_csv(std::slice::from_ref(&r), 2);
            prop_assert_eq!(from_csv(&text, "t").expect("reads"), vec![r]);
        }
    }
}
