//! Offboard input: the last setpoint a ground station sent, stamped with the sim time it
//! arrived at. It is fresh while younger than COM_OF_LOSS_T (sim time, as PX4 measures it in
//! lockstep): OFFBOARD may be entered only with a fresh setpoint, and falls back to
//! COM_OBL_RC_ACT when the setpoints stop.
//!
//! A setpoint is a trajectory (position, velocity, acceleration, any axis NaN = not set; a
//! heading or a yaw rate), an attitude or body rates with a thrust normalised 0-1 (of the
//! rotors' largest collective thrust, as PX4 reads SET_ATTITUDE_TARGET's thrust).

use nalgebra::{UnitQuaternion, Vector3};

use crate::control::{Setpoint, Target, wrap_pi};
use crate::time::SimTime;

/// One offboard setpoint.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum OffboardInput {
    /// `sp.yaw_rad` NaN and `yaw_rate_rps` given: turn at that rate.
    Trajectory {
        sp: Setpoint,
        yaw_rate_rps: Option<f64>,
    },
    Attitude {
        attitude: UnitQuaternion<f64>,
        thrust: f64,
    },
    Rates {
        rate_frd_rps: Vector3<f64>,
        thrust: f64,
    },
}

impl From<Setpoint> for OffboardInput {
    fn from(sp: Setpoint) -> Self {
        OffboardInput::Trajectory {
            sp,
            yaw_rate_rps: None,
        }
    }
}

/// The offboard input.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Offboard {
    last: Option<(OffboardInput, SimTime)>,
    /// The heading a yaw-rate setpoint has turned to so far.
    yaw_integrated_rad: Option<f64>,
}

impl Offboard {
    /// A setpoint arrived at sim time `now`.
    pub fn set(&mut self, input: OffboardInput, now: SimTime) {
        let turning = matches!(
            input,
            OffboardInput::Trajectory { sp, yaw_rate_rps: Some(_) } if !sp.yaw_rad.is_finite()
        );
        if !turning {
            self.yaw_integrated_rad = None;
        }
        self.last = Some((input, now));
    }

    /// Forget the setpoint (the link to it was lost).
    pub fn clear(&mut self) {
        self.last = None;
        self.yaw_integrated_rad = None;
    }

    /// The setpoint, if one has arrived.
    #[must_use]
    pub fn input(&self) -> Option<OffboardInput> {
        self.last.map(|(input, _)| input)
    }

    /// What the controllers follow for the last setpoint over the next `dt_s`, the vehicle
    /// heading `yaw_rad`, its rotors giving at most `max_thrust_n`.
    pub fn target(&mut self, yaw_rad: f64, dt_s: f64, max_thrust_n: f64) -> Option<Target> {
        let thrust_n = |t: f64| t.clamp(0.0, 1.0) * max_thrust_n;
        Some(match self.input()? {
            OffboardInput::Trajectory {
                mut sp,
                yaw_rate_rps,
            } => {
                if !sp.yaw_rad.is_finite() {
                    let rate = yaw_rate_rps.unwrap_or(0.0);
                    let yaw = wrap_pi(self.yaw_integrated_rad.unwrap_or(yaw_rad) + rate * dt_s);
                    self.yaw_integrated_rad = Some(yaw);
                    sp.yaw_rad = yaw;
                }
                Target::Trajectory(sp)
            }
            OffboardInput::Attitude { attitude, thrust } => Target::Attitude {
                attitude,
                thrust_n: thrust_n(thrust),
            },
            OffboardInput::Rates {
                rate_frd_rps,
                thrust,
            } => Target::Rates {
                rate_frd_rps,
                thrust_n: thrust_n(thrust),
            },
        })
    }

    /// Whether a setpoint arrived within `timeout_us` before `now`.
    #[must_use]
    pub fn fresh(&self, now: SimTime, timeout_us: u64) -> bool {
        self.last
            .is_some_and(|(_, t)| now.us_since(t) <= timeout_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn freshness_is_sim_time() {
        let mut o = Offboard::default();
        assert!(!o.fresh(SimTime::from_us(0), 1_000_000));
        o.set(
            Setpoint::hold(Vector3::zeros(), 0.0).into(),
            SimTime::from_us(5_000_000),
        );
        assert!(o.fresh(SimTime::from_us(5_000_000), 1_000_000));
        assert!(o.fresh(SimTime::from_us(6_000_000), 1_000_000));
        assert!(!o.fresh(SimTime::from_us(6_000_001), 1_000_000));
        // A setpoint stamped after `now` (clock reset) is fresh, not a wrap-around.
        assert!(o.fresh(SimTime::from_us(4_000_000), 1_000_000));
        o.clear();
        assert!(o.input().is_none());
    }

    #[test]
    fn a_yaw_rate_turns_the_heading_in_sim_time_and_thrust_is_a_fraction_of_the_rotors() {
        let mut o = Offboard::default();
        let mut sp = Setpoint::hold(Vector3::zeros(), f64::NAN);
        sp.pos_ned_m = Vector3::repeat(f64::NAN);
        let input = OffboardInput::Trajectory {
            sp,
            yaw_rate_rps: Some(0.5),
        };
        o.set(input, SimTime::from_us(0));
        let mut yaw = 0.0;
        for _ in 0..100 {
            let Some(Target::Trajectory(t)) = o.target(1.0, 0.01, 900.0) else {
                panic!("trajectory");
            };
            yaw = t.yaw_rad;
        }
        // From the heading it had (1 rad), 0.5 rad/s for 1 s; a new rate keeps the heading.
        assert!((yaw - 1.5).abs() < 1e-9, "{yaw}");
        o.set(input, SimTime::from_us(10_000));
        let Some(Target::Trajectory(t)) = o.target(0.0, 0.01, 900.0) else {
            panic!("trajectory");
        };
        assert!((t.yaw_rad - 1.505).abs() < 1e-9);
        let attitude = UnitQuaternion::identity();
        o.set(
            OffboardInput::Attitude {
                attitude,
                thrust: 1.5,
            },
            SimTime::from_us(20_000),
        );
        assert_eq!(
            o.target(0.0, 0.01, 900.0),
            Some(Target::Attitude {
                attitude,
                thrust_n: 900.0
            })
        );
    }
}
