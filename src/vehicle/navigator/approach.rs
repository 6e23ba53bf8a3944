//! PX4's VTOL return approaches. A rally plan may follow a NAV_RALLY_POINT with
//! NAV_LOITER_TO_ALT items: the approach loiters of that landing point (a rally point placed
//! on home gives home its approaches). A VTOL returning on the wing to a point that has them
//! flies to the one it chooses at the return altitude, loiters down it to its altitude (its
//! radius is the item's param2, else NAV_LOITER_RAD), leaves it where the circle heads for
//! the landing point, transitions back and lands as a multicopter. PX4 chooses the approach
//! that lands into the wind (the one downwind of the point); with under 1 m/s of wind known,
//! this takes the closest to the vehicle. `RTL_APPR_FORCE` 1: a VTOL on the wing returns only
//! to a point with approaches (home and rally points without any are passed over; if none has
//! any, the return goes as without the parameter).

use std::f64::consts::FRAC_PI_2;

use ::mission::geo::Geo;
use nalgebra::Vector3;

use super::rtl::RtlPhase;
use super::{NavAction, NavInput, Navigator, Task};
use crate::control::fixedwing::guidance::Path;
use crate::control::{Setpoint, wrap_pi};

/// Within this of its landing point an approach's rally point is that point's, m.
const SAME_POINT_M: f64 = 1.0;
/// The loiter is left once the circle heads within this of the landing point, rad.
const EXIT_HEADING_RAD: f64 = 0.26;
/// Within this of the circle the wing is on it, m.
const ON_CIRCLE_M: f64 = 10.0;
/// On the circle this long, the wing is settled on it, s.
const SETTLED_S: f64 = 5.0;
/// The loiter's altitude is reached within this, m.
const ALT_REACHED_M: f64 = 2.0;
/// Wind below this does not choose the approach, m/s.
const WIND_CHOOSES_MPS: f64 = 1.0;

/// One approach loiter: its centre and altitude (AMSL), and radius (`None`: NAV_LOITER_RAD).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Approach {
    pub at: Geo,
    pub radius_m: Option<f64>,
}

/// A rally point and its approaches.
#[derive(Clone, Debug, PartialEq)]
pub struct RallyPoint {
    pub at: Geo,
    pub approaches: Vec<Approach>,
}

/// A chosen approach in local NED (`centre.z`: its altitude), with its radius.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ApproachLoiter {
    pub centre: Vector3<f64>,
    pub radius_m: f64,
}

impl Navigator {
    /// The uploaded rally points (a clear: none).
    pub fn set_rally(&mut self, points: Vec<RallyPoint>) {
        self.rally = points;
    }

    #[must_use]
    pub fn rally(&self) -> &[RallyPoint] {
        &self.rally
    }

    /// The approach loiters of the landing point `dest` (local NED): those of the rally
    /// points on it.
    pub(super) fn approaches_of(&self, dest: &Vector3<f64>, inp: &NavInput) -> Vec<ApproachLoiter> {
        self.rally
            .iter()
            .filter(|r| (inp.origin.ned_to(&r.at) - dest).xy().norm() < SAME_POINT_M)
            .flat_map(|r| r.approaches.iter())
            .map(|a| ApproachLoiter {
                centre: inp.origin.ned_to(&a.at),
                radius_m: a
                    .radius_m
                    .filter(|r| *r > 0.0)
                    .unwrap_or(self.limits.loiter_radius_m),
            })
            .collect()
    }

    /// The approach to fly to `dest` (on the wing only): into the wind, or the closest.
    pub(super) fn choose_approach(
        &self,
        dest: &Vector3<f64>,
        inp: &NavInput,
    ) -> Option<ApproachLoiter> {
        if !inp.vtol.fixed_wing {
            return None;
        }
        let all = self.approaches_of(dest, inp);
        let wind = inp.vtol.wind_ne_mps;
        let score = |a: &ApproachLoiter| {
            if wind.norm() >= WIND_CHOOSES_MPS {
                // The approach downwind of the point: from the point towards it is where the
                // wind blows to.
                let out = a.centre.xy() - dest.xy();
                wrap_pi(out.y.atan2(out.x) - wind.y.atan2(wind.x)).abs()
            } else {
                (a.centre.xy() - inp.here.xy()).norm()
            }
        };
        all.into_iter().min_by(|a, b| score(a).total_cmp(&score(b)))
    }

    /// On the wing, the return to `dest` by way of the approach `a` at height `alt` (up):
    /// to the loiter at the return altitude, round it down to its altitude, out of it where
    /// it heads for `dest`, and the back transition; the multicopter goes on to `dest` at the
    /// approach's altitude.
    pub(super) fn approach_step(
        &mut self,
        a: ApproachLoiter,
        (alt, phase): (f64, RtlPhase),
        dest: &Vector3<f64>,
        inp: &NavInput,
        actions: &mut Vec<NavAction>,
    ) -> Setpoint {
        let from_centre = inp.here.xy() - a.centre.xy();
        let loitering = phase == RtlPhase::ApproachLoiter;
        // Down the circle once settled on it (the wing converges onto it at the return
        // altitude, overshooting it at first).
        if !loitering {
            if (from_centre.norm() - a.radius_m).abs() < ON_CIRCLE_M {
                let since = *self.rtl_waiting_since.get_or_insert(inp.now);
                if inp.now.secs_since(since) >= SETTLED_S {
                    self.task = Task::Rtl {
                        alt,
                        phase: RtlPhase::ApproachLoiter,
                    };
                }
            } else {
                self.rtl_waiting_since = None;
            }
        }
        self.wing_path = Some(Path::Loiter {
            centre: a.centre.xy(),
            radius_m: a.radius_m,
            clockwise: true,
        });
        let height = if loitering { -a.centre.z } else { alt };
        // Down to its altitude (within NAV_FW_ALT_RAD, and at most ALT_REACHED_M: the circle
        // brings the wing down before it heads for the point, so the multicopter is not left
        // a descent off the circle).
        let reached = self.limits.fw_alt_accept_m.min(ALT_REACHED_M);
        let level = (-inp.here.z - -a.centre.z).abs() < reached;
        // Round a clockwise circle the course is the angle about the centre plus a quarter.
        let course = from_centre.y.atan2(from_centre.x) + FRAC_PI_2;
        let to_dest = dest.xy() - inp.here.xy();
        let heading_home = wrap_pi(to_dest.y.atan2(to_dest.x) - course).abs() < EXIT_HEADING_RAD;
        if loitering && level && heading_home {
            actions.push(NavAction::Do(
                ::mission::do_command::DoCommand::VtolTransition {
                    to_fixed_wing: false,
                },
            ));
            self.rtl_approach = None;
            self.task = Task::Rtl {
                alt: -a.centre.z,
                phase: RtlPhase::Return,
            };
        }
        Setpoint::hold(Vector3::new(a.centre.x, a.centre.y, -height), inp.yaw_rad)
    }
}
