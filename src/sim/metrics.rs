//! The in-process flight's metrics: per-release error windows, and the release checks.

use mission::Release;
use nalgebra::Vector3;
use serde::Serialize;

use crate::control::release::ReleaseVerdict;

use super::EventSummary;

/// A release check's finding.
#[derive(Copy, Clone, Debug, PartialEq, Serialize)]
pub struct ReleaseCheck {
    pub time_s: f64,
    pub servo_output: u8,
    /// The mass estimate fell by at least half the payload's mass.
    pub released: bool,
    pub mass_drop_kg: f64,
}

impl ReleaseCheck {
    pub(super) fn new(time_s: f64, v: crate::control::release::ReleaseVerdict) -> ReleaseCheck {
        use crate::control::release::ReleaseVerdict as V;
        let (servo_output, released, mass_drop_kg) = match v {
            V::Released {
                output,
                mass_drop_kg,
            } => (output, true, mass_drop_kg),
            V::NotReleased {
                output,
                mass_drop_kg,
                ..
            } => (output, false, mass_drop_kg),
        };
        ReleaseCheck {
            time_s,
            servo_output,
            released,
            mass_drop_kg,
        }
    }
}

/// Per-release error statistics, accumulated at every control step.
pub(super) struct Metrics {
    band_m: f64,
    dt_s: f64,
    sum_sq: f64,
    n: u64,
    before_first: f64,
    windows: Vec<Window>,
    checks: Vec<ReleaseCheck>,
}

struct Window {
    start_s: f64,
    max_pos: f64,
    max_alt: f64,
    max_roll: f64,
    max_tilt: f64,
    /// Last time the position error was outside the band.
    last_out_s: Option<f64>,
    /// The error at the last step of the window.
    last_err: f64,
    /// The airspeed at the window's first step, and the largest change from it.
    airspeed0: Option<f64>,
    max_airspeed_change: f64,
}

impl Metrics {
    pub(super) fn new(band_m: f64, dt_s: f64) -> Metrics {
        Metrics {
            band_m,
            dt_s,
            sum_sq: 0.0,
            n: 0,
            before_first: 0.0,
            windows: Vec::new(),
            checks: Vec::new(),
        }
    }

    pub(super) fn start_event(&mut self, t_s: f64) {
        self.windows.push(Window {
            start_s: t_s,
            max_pos: 0.0,
            max_alt: 0.0,
            max_roll: 0.0,
            max_tilt: 0.0,
            last_out_s: None,
            last_err: 0.0,
            airspeed0: None,
            max_airspeed_change: 0.0,
        });
    }

    /// One step of the plant's state `s` against the setpoint's position.
    pub(super) fn add_state(&mut self, t_s: f64, pos_sp_ned_m: &Vector3<f64>, s: &sitl::State) {
        let err = pos_sp_ned_m - s.pos_ned_m;
        let roll = s.attitude.euler_angles().0;
        let tilt = (s.attitude * Vector3::z()).z.clamp(-1.0, 1.0).acos();
        self.add(t_s, err.norm(), err.z.abs(), roll.abs(), tilt);
        if let Some(w) = self.windows.last_mut() {
            let v = s.air_frd_mps.norm();
            let v0 = *w.airspeed0.get_or_insert(v);
            w.max_airspeed_change = w.max_airspeed_change.max((v - v0).abs());
        }
    }

    /// The release checks the controller made at `t_s`.
    pub(super) fn release_checks(&mut self, t_s: f64, verdicts: Vec<ReleaseVerdict>) {
        self.checks
            .extend(verdicts.into_iter().map(|v| ReleaseCheck::new(t_s, v)));
    }

    /// One step: position and altitude error, |roll| and tilt (body z from the vertical), rad.
    fn add(&mut self, t_s: f64, pos_err: f64, alt_err: f64, roll: f64, tilt: f64) {
        self.sum_sq += pos_err * pos_err;
        self.n += 1;
        match self.windows.last_mut() {
            None => self.before_first = self.before_first.max(pos_err),
            Some(w) => {
                w.max_pos = w.max_pos.max(pos_err);
                w.max_alt = w.max_alt.max(alt_err);
                w.max_roll = w.max_roll.max(roll);
                w.max_tilt = w.max_tilt.max(tilt);
                w.last_err = pos_err;
                if pos_err > self.band_m || pos_err.is_nan() {
                    w.last_out_s = Some(t_s);
                }
            }
        }
    }

    /// (events, RMS position error, max error before the first release, release checks).
    pub(super) fn finish(
        self,
        releases: &[Release],
    ) -> (Vec<EventSummary>, f64, f64, Vec<ReleaseCheck>) {
        let events = self
            .windows
            .iter()
            .zip(releases)
            .map(|(w, r)| EventSummary {
                time_s: w.start_s,
                stations: r.stations.clone(),
                max_altitude_error_m: w.max_alt,
                max_airspeed_change_mps: w.max_airspeed_change,
                max_position_error_m: w.max_pos,
                recovery_time_s: if w.last_err > self.band_m {
                    None
                } else {
                    Some(w.last_out_s.map_or(0.0, |t| t + self.dt_s - w.start_s))
                },
                max_roll_deg: w.max_roll.to_degrees(),
                max_tilt_deg: w.max_tilt.to_degrees(),
                error_at_end_m: w.last_err,
            })
            .collect();
        let rms = if self.n > 0 {
            (self.sum_sq / self.n as f64).sqrt()
        } else {
            0.0
        };
        (events, rms, self.before_first, self.checks)
    }
}
