//! Offboard setpoints: the last one a ground station sent, stamped with the sim time it
//! arrived at. It is fresh while younger than COM_OF_LOSS_T (sim time, as PX4 measures it in
//! lockstep): OFFBOARD may be entered only with a fresh setpoint, and falls back to HOLD when
//! the setpoints stop.

use crate::control::Setpoint;

/// The offboard input.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Offboard {
    last: Option<(Setpoint, u64)>,
}

impl Offboard {
    /// A setpoint arrived at sim time `now_us`.
    pub fn set(&mut self, sp: Setpoint, now_us: u64) {
        self.last = Some((sp, now_us));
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

    /// Whether a setpoint arrived within `timeout_us` before `now_us`.
    #[must_use]
    pub fn fresh(&self, now_us: u64, timeout_us: u64) -> bool {
        self.last
            .is_some_and(|(_, t)| now_us.saturating_sub(t) <= timeout_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn freshness_is_sim_time() {
        let mut o = Offboard::default();
        assert!(!o.fresh(0, 1_000_000));
        o.set(Setpoint::hold(Vector3::zeros(), 0.0), 5_000_000);
        assert!(o.fresh(5_000_000, 1_000_000));
        assert!(o.fresh(6_000_000, 1_000_000));
        assert!(!o.fresh(6_000_001, 1_000_000));
        // A setpoint stamped after `now` (clock reset) is fresh, not a wrap-around.
        assert!(o.fresh(4_000_000, 1_000_000));
        o.clear();
        assert!(o.setpoint().is_none());
    }
}
