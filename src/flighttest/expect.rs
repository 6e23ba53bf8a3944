//! What a flight must do ([`Expect`]), what it did ([`Measured`]), and the checks between.

use serde::{Deserialize, Serialize};

/// What must hold. Every field is optional; `completed` and `no_crash` default to true.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// The flight completed (a mission: every item, landed and disarmed).
    pub completed: Option<bool>,
    /// No crash reported by the plant.
    pub no_crash: Option<bool>,
    /// This many release events.
    pub releases: Option<usize>,
    /// Landed within this horizontal distance of `land_at_ned_m`, m.
    pub landed_within_m: Option<f64>,
    /// North, east of home, m (default: home).
    pub land_at_ned_m: Option<[f64; 2]>,
    pub max_tilt_deg: Option<f64>,
    /// Flight time (from arming, or from the scenario's start), s.
    pub max_flight_time_s: Option<f64>,
    /// Each release's largest altitude excursion, m.
    pub max_altitude_excursion_m: Option<f64>,
    /// Each release's largest position error, m.
    pub max_position_error_m: Option<f64>,
    /// Each release's recovery time into the 5 cm band, s ("never" fails).
    pub max_recovery_s: Option<f64>,
}

/// One release's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReleaseFigures {
    pub time_s: f64,
    pub stations: Vec<String>,
    pub altitude_excursion_m: f64,
    pub position_error_m: f64,
    pub recovery_s: Option<f64>,
}

/// What a flight did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Measured {
    /// "completed", or why not.
    pub result: crate::ground::FlightOutcome,
    pub crashed: bool,
    pub flight_time_s: f64,
    pub max_tilt_deg: f64,
    /// Where it ended, north and east of home, m.
    pub landing_ned_m: Option<[f64; 2]>,
    pub releases: Vec<ReleaseFigures>,
    /// Wall time of the test, s.
    pub wall_s: f64,
}

/// One check: what, the limit, what was measured, whether it held.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    pub what: String,
    pub ok: bool,
    /// In words: "0.031 m <= 0.1 m".
    pub detail: String,
}

impl Expect {
    /// `NAME=VALUE` (as `--expect` takes it, VALUE in TOML: `0.1`, `true`, `[0, 5]`) added.
    pub fn set(&mut self, kv: &str) -> Result<(), String> {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| format!("--expect {kv:?}: expected NAME=VALUE"))?;
        let one: Expect = toml::from_str(&format!("{} = {}", k.trim(), v.trim()))
            .map_err(|e| format!("--expect {kv:?}: {}", e.message()))?;
        let merge = |a: &mut Option<f64>, b: Option<f64>| {
            if b.is_some() {
                *a = b;
            }
        };
        self.completed = one.completed.or(self.completed);
        self.no_crash = one.no_crash.or(self.no_crash);
        self.releases = one.releases.or(self.releases);
        self.land_at_ned_m = one.land_at_ned_m.or(self.land_at_ned_m);
        merge(&mut self.landed_within_m, one.landed_within_m);
        merge(&mut self.max_tilt_deg, one.max_tilt_deg);
        merge(&mut self.max_flight_time_s, one.max_flight_time_s);
        merge(
            &mut self.max_altitude_excursion_m,
            one.max_altitude_excursion_m,
        );
        merge(&mut self.max_position_error_m, one.max_position_error_m);
        merge(&mut self.max_recovery_s, one.max_recovery_s);
        Ok(())
    }

    /// Every check, in a fixed order.
    #[must_use]
    pub fn check(&self, m: &Measured) -> Vec<Check> {
        let mut out = Vec::new();
        if self.completed.unwrap_or(true) {
            push(
                &mut out,
                "completed",
                m.result.completed(),
                m.result.to_string(),
            );
        }
        if self.no_crash.unwrap_or(true) {
            let said = if m.crashed { "crashed" } else { "no crash" };
            push(&mut out, "no_crash", !m.crashed, said.into());
        }
        if let Some(n) = self.releases {
            let said = format!("{} release events, expected {n}", m.releases.len());
            push(&mut out, "releases", m.releases.len() == n, said);
        }
        if let Some(r) = self.landed_within_m {
            let [n, e] = self.land_at_ned_m.unwrap_or([0.0, 0.0]);
            match m.landing_ned_m {
                Some([ln, le]) => {
                    let d = (ln - n).hypot(le - e);
                    let said = format!("{d:.2} m from ({n}, {e}), limit {r} m");
                    push(&mut out, "landed_within_m", d <= r, said);
                }
                None => push(&mut out, "landed_within_m", false, "no position".into()),
            }
        }
        limit(
            &mut out,
            "max_tilt_deg",
            m.max_tilt_deg,
            self.max_tilt_deg,
            "deg",
        );
        let t = m.flight_time_s;
        limit(
            &mut out,
            "max_flight_time_s",
            t,
            self.max_flight_time_s,
            "s",
        );
        for (i, r) in m.releases.iter().enumerate() {
            let tag = format!("release {} ({})", i + 1, r.stations.join(" + "));
            let what = |w: &str| format!("{w}, {tag}");
            let exc = r.altitude_excursion_m;
            let lim = self.max_altitude_excursion_m;
            limit(&mut out, &what("max_altitude_excursion_m"), exc, lim, "m");
            let pe = r.position_error_m;
            limit(
                &mut out,
                &what("max_position_error_m"),
                pe,
                self.max_position_error_m,
                "m",
            );
            if let Some(l) = self.max_recovery_s {
                match r.recovery_s {
                    Some(v) => limit(&mut out, &what("max_recovery_s"), v, Some(l), "s"),
                    None => {
                        let said = format!("never recovered, limit {l} s");
                        push(&mut out, &what("max_recovery_s"), false, said);
                    }
                }
            }
        }
        out
    }
}

fn push(out: &mut Vec<Check>, what: &str, ok: bool, detail: String) {
    out.push(Check {
        what: what.to_string(),
        ok,
        detail,
    });
}

/// `v` against an upper limit, if there is one.
fn limit(out: &mut Vec<Check>, what: &str, v: f64, lim: Option<f64>, unit: &str) {
    if let Some(l) = lim {
        let ok = v <= l;
        let op = if ok { "<=" } else { ">" };
        push(out, what, ok, format!("{v:.3} {unit} {op} {l} {unit}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn flight() -> Measured {
        Measured {
            result: crate::ground::FlightOutcome::Completed,
            flight_time_s: 282.0,
            max_tilt_deg: 3.0,
            landing_ned_m: Some([0.3, -0.4]),
            releases: vec![ReleaseFigures {
                time_s: 160.0,
                stations: vec!["right".into()],
                altitude_excursion_m: 0.03,
                position_error_m: 0.1,
                recovery_s: None,
            }],
            ..Measured::default()
        }
    }

    #[test]
    fn limits_hold_or_fail_with_the_figure() {
        let mut e = Expect::default();
        e.set("max_altitude_excursion_m=0.05").expect("set");
        e.set("landed_within_m = 1").expect("set");
        e.set("releases=1").expect("set");
        let c = e.check(&flight());
        assert!(c.iter().all(|c| c.ok), "{c:?}");
        e.set("max_altitude_excursion_m=0.01").expect("set");
        e.set("max_recovery_s=10").expect("set");
        let bad: Vec<_> = e.check(&flight()).into_iter().filter(|c| !c.ok).collect();
        assert_eq!(bad.len(), 2, "{bad:?}");
        assert!(bad[0].detail.contains("0.030 m > 0.01 m"), "{bad:?}");
        assert!(bad[1].detail.contains("never"), "{bad:?}");
    }

    #[test]
    fn a_failed_flight_fails_completed_and_a_crash_no_crash() {
        let m = Measured {
            result: crate::ground::FlightOutcome::Failed("crash: touchdown at 5 m/s".into()),
            crashed: true,
            ..flight()
        };
        let bad: Vec<_> = Expect::default()
            .check(&m)
            .into_iter()
            .filter(|c| !c.ok)
            .map(|c| c.what)
            .collect();
        assert_eq!(bad, vec!["completed", "no_crash"]);
    }

    #[test]
    fn nonsense_is_an_error() {
        let mut e = Expect::default();
        assert!(e.set("max_tilt").is_err());
        assert!(e.set("tilt=3").is_err(), "unknown name");
        assert!(e.set("max_tilt_deg=yes").is_err());
    }

    proptest! {
        /// Any text is an error or a setting, never a panic; a limit at the measured value
        /// holds.
        #[test]
        fn any_expect_text(kv in ".{0,40}", v in 0.0f64..100.0) {
            let _ = Expect::default().set(&kv);
            let mut e = Expect::default();
            e.set(&format!("max_tilt_deg={v}")).expect("a number");
            let m = Measured { max_tilt_deg: v, result: crate::ground::FlightOutcome::Completed, ..Measured::default() };
            prop_assert!(e.check(&m).iter().all(|c| c.ok));
        }
    }
}
