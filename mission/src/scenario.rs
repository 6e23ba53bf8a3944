//! Scenario files (`mission/scenarios/*.toml`): a desired trajectory built from the
//! [`crate::trajectory`] family, a release schedule, and the vehicle and controller that fly
//! it. Checked on load: every error names the file, the field and what is allowed.
//!
//! ```toml
//! name = "paper-staggered"
//! vehicle = "../../sitl/vehicles/paper-faithful.toml"   # relative to this file
//! controller = "paper"                                   # or "cascade"
//! duration_s = 240.0
//! yaw_deg = 0.0
//!
//! [[segment]]
//! kind = "climb"            # "hover", "climb" or "circle" (a helix with climb_m)
//! duration_s = 120.0
//! height_m = 50.0
//!
//! [[release]]
//! time_s = 160.0
//! stations = ["right"]
//! pwm_us = 1900             # optional: the PWM commanded (default: the gripper's release)
//!
//! [params]                  # autopilot parameter overrides
//! PAP_POS_P = 25.0
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::Deserialize;

use crate::trajectory::{Segment, Trajectory};

/// An error loading a scenario file.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: {field} = {value}: {allowed}")]
    Invalid {
        file: String,
        field: String,
        value: String,
        allowed: String,
    },
}

/// A release event: these stations go at this time.
#[derive(Clone, Debug, PartialEq)]
pub struct Release {
    pub time_s: f64,
    pub stations: Vec<String>,
    /// The PWM commanded on the stations' servo outputs (DO_SET_SERVO), µs; `None`: the
    /// gripper's release (DO_GRIPPER's PWM). Whether it releases is the vehicle's threshold.
    pub pwm_us: Option<u16>,
}

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Where it was loaded from.
    pub source: String,
    /// The vehicle file, resolved against the scenario's folder.
    pub vehicle: PathBuf,
    /// `cascade` or `paper`.
    pub controller: String,
    pub duration_s: f64,
    pub yaw_rad: f64,
    pub start_ned_m: Vector3<f64>,
    pub segments: Vec<Segment>,
    /// Ordered by time.
    pub releases: Vec<Release>,
    /// Autopilot parameter overrides, by name.
    pub params: BTreeMap<String, f64>,
    /// A release in forward flight instead of a trajectory (`[cruise]`).
    pub cruise: Option<Cruise>,
}

/// `[cruise]`: the flight is a VTOL take-off to `height_m`, the front transition, and straight
/// level flight north at the autopilot's trim airspeed; the scenario's clock (its releases,
/// its duration) starts `settle_s` after the transition, when the wing has settled on its line.
#[derive(Copy, Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cruise {
    pub height_m: f64,
    #[serde(default = "default_settle_s")]
    pub settle_s: f64,
}

fn default_settle_s() -> f64 {
    40.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    #[serde(default)]
    description: String,
    vehicle: String,
    controller: String,
    duration_s: f64,
    #[serde(default)]
    yaw_deg: f64,
    #[serde(default)]
    start_ned_m: [f64; 3],
    #[serde(default, rename = "segment")]
    segments: Vec<SegmentFile>,
    #[serde(default)]
    cruise: Option<Cruise>,
    #[serde(default, rename = "release")]
    releases: Vec<ReleaseFile>,
    #[serde(default)]
    params: BTreeMap<String, f64>,
    /// A Monte Carlo study's section (`vtol-sitl montecarlo` reads it; a flight ignores it).
    #[serde(default, rename = "montecarlo")]
    _montecarlo: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "kebab-case")]
enum SegmentFile {
    Hover {
        duration_s: f64,
    },
    Climb {
        duration_s: f64,
        height_m: f64,
    },
    Circle {
        duration_s: f64,
        radius_m: f64,
        turns: f64,
        #[serde(default)]
        ramp_s: f64,
        #[serde(default)]
        climb_m: f64,
        #[serde(default = "clockwise")]
        direction: Direction,
    },
}

fn clockwise() -> Direction {
    Direction::Clockwise
}

#[derive(Deserialize, Copy, Clone)]
#[serde(rename_all = "kebab-case")]
enum Direction {
    Clockwise,
    CounterClockwise,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReleaseFile {
    time_s: f64,
    stations: Vec<String>,
    #[serde(default)]
    pwm_us: Option<u16>,
}

impl Scenario {
    /// Loads and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        if crate::files::looks_like_a_mission_file(&text) {
            return Err(ScenarioError::Parse {
                file,
                message: format!(
                    "a mission file (QGC WPL 110 or QGroundControl .plan), not a scenario: fly it \
                     with `vtol-sitl fly {} --spawn`",
                    path.display()
                ),
            });
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        Scenario::from_toml(&text, &file, dir)
    }

    /// Parses and validates scenario TOML; `file` names it in errors, relative paths in it are
    /// resolved against `dir`.
    pub fn from_toml(text: &str, file: &str, dir: &Path) -> Result<Scenario, ScenarioError> {
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        })?;
        let ck = Check { file };
        if raw.name.trim().is_empty() {
            return Err(ck.fail("name", &"\"\"", "must not be empty"));
        }
        if raw.controller != "cascade" && raw.controller != "paper" {
            return Err(ck.fail(
                "controller",
                &format!("{:?}", raw.controller),
                "must be \"cascade\" or \"paper\"",
            ));
        }
        let duration_s = ck.positive("duration_s", raw.duration_s, 1e6)?;
        let yaw_rad = ck.finite("yaw_deg", raw.yaw_deg, 360.0)?.to_radians();
        let mut start = Vector3::zeros();
        for i in 0..3 {
            start[i] = ck.finite(&format!("start_ned_m[{i}]"), raw.start_ned_m[i], 1e5)?;
        }
        match &raw.cruise {
            None if raw.segments.is_empty() => {
                return Err(ck.fail(
                    "segment",
                    &"none",
                    "at least one [[segment]] is required (or a [cruise])",
                ));
            }
            Some(_) if !raw.segments.is_empty() => {
                return Err(ck.fail(
                    "cruise",
                    &"with [[segment]]s",
                    "a cruise scenario flies no trajectory: give [cruise] or [[segment]]s",
                ));
            }
            Some(c) => {
                ck.positive("cruise.height_m", c.height_m, 1e4)?;
                ck.positive("cruise.settle_s", c.settle_s, 1e4)?;
            }
            None => {}
        }
        let segments = raw
            .segments
            .iter()
            .enumerate()
            .map(|(i, s)| ck.segment(i, s))
            .collect::<Result<Vec<_>, _>>()?;
        let releases = ck.releases(&raw.releases, duration_s)?;
        for (name, v) in &raw.params {
            if !v.is_finite() {
                return Err(ck.fail(&format!("params.{name}"), v, "must be a finite number"));
            }
        }
        Ok(Scenario {
            name: raw.name.trim().to_string(),
            description: raw.description,
            source: file.to_string(),
            vehicle: dir.join(&raw.vehicle),
            controller: raw.controller,
            duration_s,
            yaw_rad,
            start_ned_m: start,
            segments,
            releases,
            params: raw.params,
            cruise: raw.cruise,
        })
    }

    /// The desired trajectory.
    #[must_use]
    pub fn trajectory(&self) -> Trajectory {
        Trajectory::new(self.start_ned_m, self.yaw_rad, &self.segments)
    }
}

/// The checks of a scenario file, naming the file and the field in each error.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn fail(&self, field: &str, value: &dyn std::fmt::Display, allowed: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    fn positive(&self, field: &str, v: f64, max: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(self.fail(field, &v, &format!("must be a number > 0 and <= {max}")))
        }
    }

    fn finite(&self, field: &str, v: f64, lim: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v.abs() <= lim {
            Ok(v)
        } else {
            Err(self.fail(
                field,
                &v,
                &format!("must be a number between -{lim} and {lim}"),
            ))
        }
    }

    fn segment(&self, i: usize, s: &SegmentFile) -> Result<Segment, ScenarioError> {
        let (positive, finite, fail) = (
            |f: &str, v, m| self.positive(f, v, m),
            |f: &str, v, m| self.finite(f, v, m),
            |f: &str, v: &dyn std::fmt::Display, a: &str| self.fail(f, v, a),
        );
        let f = |name: &str| format!("segment[{i}].{name}");
        Ok(match *s {
            SegmentFile::Hover { duration_s } => Segment::Hover {
                duration_s: positive(&f("duration_s"), duration_s, 1e6)?,
            },
            SegmentFile::Climb {
                duration_s,
                height_m,
            } => Segment::Climb {
                duration_s: positive(&f("duration_s"), duration_s, 1e6)?,
                height_m: finite(&f("height_m"), height_m, 1e4)?,
            },
            SegmentFile::Circle {
                duration_s,
                radius_m,
                turns,
                ramp_s,
                climb_m,
                direction,
            } => {
                let duration_s = positive(&f("duration_s"), duration_s, 1e6)?;
                let ramp_s = finite(&f("ramp_s"), ramp_s, 1e6)?;
                if ramp_s < 0.0 || 2.0 * ramp_s >= duration_s {
                    return Err(fail(
                        &f("ramp_s"),
                        &ramp_s,
                        &format!("must be >= 0 and less than half the segment ({duration_s} s)"),
                    ));
                }
                Segment::Circle {
                    duration_s,
                    radius_m: positive(&f("radius_m"), radius_m, 1e4)?,
                    turns: positive(&f("turns"), turns, 1e4)?,
                    ramp_s,
                    climb_m: finite(&f("climb_m"), climb_m, 1e4)?,
                    clockwise: matches!(direction, Direction::Clockwise),
                }
            }
        })
    }

    fn releases(
        &self,
        raw: &[ReleaseFile],
        duration_s: f64,
    ) -> Result<Vec<Release>, ScenarioError> {
        let fail = |f: &str, v: &dyn std::fmt::Display, a: &str| self.fail(f, v, a);
        let mut releases = Vec::new();
        let mut last = f64::NEG_INFINITY;
        for (i, r) in raw.iter().enumerate() {
            let f = |name: &str| format!("release[{i}].{name}");
            if !(r.time_s.is_finite() && r.time_s >= 0.0 && r.time_s <= duration_s) {
                return Err(fail(
                    &f("time_s"),
                    &r.time_s,
                    &format!("must be between 0 and duration_s ({duration_s})"),
                ));
            }
            if r.time_s <= last {
                return Err(fail(
                    &f("time_s"),
                    &r.time_s,
                    "must be later than the release before it",
                ));
            }
            last = r.time_s;
            if r.stations.is_empty() {
                return Err(fail(
                    &f("stations"),
                    &"[]",
                    "must name at least one station",
                ));
            }
            for (j, s) in r.stations.iter().enumerate() {
                if s.trim().is_empty() || r.stations[..j].contains(s) {
                    return Err(fail(
                        &f("stations"),
                        &format!("{:?}", r.stations),
                        "must be distinct, non-empty station names",
                    ));
                }
            }
            if let Some(pwm) = r.pwm_us.filter(|p| !(1000..=2200).contains(p)) {
                return Err(fail(
                    &f("pwm_us"),
                    &pwm,
                    "must be between 1000 and 2200 (µs)",
                ));
            }
            releases.push(Release {
                time_s: r.time_s,
                stations: r.stations.clone(),
                pwm_us: r.pwm_us,
            });
        }
        Ok(releases)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
vehicle = "v.toml"
controller = "paper"
duration_s = 100.0
[[segment]]
kind = "climb"
duration_s = 50.0
height_m = 10.0
[[segment]]
kind = "circle"
duration_s = 50.0
radius_m = 5.0
turns = 1.0
ramp_s = 10.0
[[release]]
time_s = 60.0
stations = ["right"]
[[release]]
time_s = 70.0
stations = ["left"]
"#;

    fn err(text: &str) -> String {
        Scenario::from_toml(text, "s.toml", Path::new("/x"))
            .expect_err("bad scenario accepted")
            .to_string()
    }

    #[test]
    fn loads_and_resolves_the_vehicle() {
        let s = Scenario::from_toml(GOOD, "s.toml", Path::new("/x")).expect("good");
        assert_eq!(s.vehicle, PathBuf::from("/x/v.toml"));
        assert_eq!(s.releases.len(), 2);
        assert_eq!(s.releases[0].pwm_us, None);
        assert_eq!(s.trajectory().duration_s(), 100.0);
        let s = Scenario::from_toml(
            &GOOD.replace("time_s = 70.0", "time_s = 70.0\npwm_us = 1650"),
            "s.toml",
            Path::new("/x"),
        )
        .expect("good");
        assert_eq!(s.releases[1].pwm_us, Some(1650));
    }

    #[test]
    fn bad_scenarios_give_clear_errors() {
        let cases = [
            (GOOD.replace("controller = \"paper\"", "controller = \"lqr\""), "controller"),
            (GOOD.replace("duration_s = 100.0", "duration_s = -1.0"), "duration_s"),
            (GOOD.replace("height_m = 10.0", "height_m = nan"), "segment[0].height_m"),
            (GOOD.replace("ramp_s = 10.0", "ramp_s = 30.0"), "segment[1].ramp_s"),
            (GOOD.replace("radius_m = 5.0", "radius_m = 0.0"), "segment[1].radius_m"),
            (GOOD.replace("time_s = 70.0", "time_s = 50.0"), "release[1].time_s"),
            (GOOD.replace("time_s = 70.0", "time_s = 170.0"), "release[1].time_s"),
            (GOOD.replace("stations = [\"left\"]", "stations = []"), "release[1].stations"),
            (GOOD.replace("time_s = 70.0", "time_s = 70.0\npwm_us = 900"), "release[1].pwm_us"),
            (GOOD.replace("time_s = 70.0", "time_s = 70.0\npwm_us = 2300"), "release[1].pwm_us"),
            (GOOD.replace("stations = [\"left\"]", "stations = [\"left\", \"left\"]"), "release[1].stations"),
            (GOOD.replace("kind = \"climb\"", "kind = \"loop\""), "loop"),
            (GOOD.replace("turns = 1.0", "turns = 1.0\nspeed = 3.0"), "speed"),
            (GOOD.replace("[[segment]]\nkind = \"climb\"\nduration_s = 50.0\nheight_m = 10.0\n[[segment]]\nkind = \"circle\"\nduration_s = 50.0\nradius_m = 5.0\nturns = 1.0\nramp_s = 10.0\n", "segment = []\n"), "segment"),
        ];
        for (text, field) in cases {
            let e = err(&text);
            assert!(
                e.starts_with("s.toml: ") && e.contains(field),
                "{field}: {e}"
            );
        }
    }
}
