//! Offboard setpoints: the last one a ground station sent, stamped with the sim time it
//! arrived at. It is fresh while younger than COM_OF_LOSS_T (sim time, as PX4 measures it in
//! lockstep): OFFBOARD may be entered only with a fresh setpoint, and falls back to HOLD when
//! the setpoints stop.

use crate::control::Setpoint;
use crate::time::SimTime;

/// The offboard input.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Offboard {
    last: Option<(Setpoint, SimTime)>,
}

impl Offboard {
    /// A setpoint arrived at sim time `now`.
    pub fn set(&mut self, sp: Setpoint, now: SimTime) {
        self.last = Some((sp, now));
    }

    /// Forget the setpoint (the link to it was lost).
    pub fn clear(&mut self) {
        self.last = None;
    }

    /// The setpoint, if one has arrived.
    #[must_use]
    pub fn setpoint(&self) -> Option<Setpoint> {
        self.last.map(|(sp, _)| sp)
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
    use nalgebra::Vector3;

    #[test]
    fn freshness_is_sim_time() {
        let mut o = Offboard::default();
        assert!(!o.fresh(SimTime::from_us(0), 1_000_000));
        o.set(
            Setpoint::hold(Vector3::zeros(), 0.0),
            SimTime::from_us(5_000_000),
        );
        assert!(o.fresh(SimTime::from_us(5_000_000), 1_000_000));
        assert!(o.fresh(SimTime::from_us(6_000_000), 1_000_000));
        assert!(!o.fresh(SimTime::from_us(6_000_001), 1_000_000));
        // A setpoint stamped after `now` (clock reset) is fresh, not a wrap-around.
        assert!(o.fresh(SimTime::from_us(4_000_000), 1_000_000));
        o.clear();
        assert!(o.setpoint().is_none());
    }
}
