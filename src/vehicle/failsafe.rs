//! Failsafes, in sim time, with PX4's parameters. Today: data-link loss (`COM_DL_LOSS_T`,
//! `NAV_DLL_ACT`, off by default as PX4). The link tells the vehicle of each ground station
//! heartbeat ([`super::VehicleCommand::GroundHeartbeat`]); a flying vehicle that has heard one
//! and then none for the timeout does the action once, and says so; the link coming back is
//! said too (the action stands, as in PX4, until a ground station changes the mode).

use super::navigator::Task;
use super::{Mode, SEVERITY_CRITICAL, SEVERITY_INFO, Vehicle};
use crate::time::SimTime;

/// The data link's state.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct DataLink {
    last: Option<SimTime>,
    lost: bool,
}

/// What the data link did at a step.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum LinkChange {
    Lost,
    Regained,
}

impl DataLink {
    /// A heartbeat at `now`.
    pub fn heard(&mut self, now: SimTime) {
        self.last = Some(now);
    }

    /// Whether the link was lost (no heartbeat for `timeout_us` after at least one) or came
    /// back, since the last call.
    pub fn check(&mut self, now: SimTime, timeout_us: u64) -> Option<LinkChange> {
        let silent = self.last.is_some_and(|t| now.us_since(t) > timeout_us);
        match (silent, self.lost) {
            (true, false) => {
                self.lost = true;
                Some(LinkChange::Lost)
            }
            (false, true) => {
                self.lost = false;
                Some(LinkChange::Regained)
            }
            _ => None,
        }
    }

    #[must_use]
    pub fn lost(&self) -> bool {
        self.lost
    }
}

impl Vehicle {
    /// NAV_DLL_ACT on a data-link loss while flying.
    pub(super) fn datalink_failsafe(&mut self, now: SimTime) {
        let Some(change) = self.datalink.check(now, self.cfg.datalink_loss_us) else {
            return;
        };
        if change == LinkChange::Regained {
            self.text(SEVERITY_INFO, "Data link regained");
            return;
        }
        let flying = self.commander.armed() && !self.landed;
        let action = self.cfg.datalink_action;
        if !flying || action == 0 {
            self.text(SEVERITY_CRITICAL, "Data link lost");
            return;
        }
        let here = self.here();
        let what = match action {
            1 => {
                self.set_mode_internal(Mode::Hold);
                self.nav.start(Task::Hold { target: here }, &here);
                "holding"
            }
            2 => {
                self.start_rtl();
                "returning to launch"
            }
            _ => {
                self.set_mode_internal(Mode::Land);
                self.nav.start(
                    Task::Land {
                        xy: (here.x, here.y),
                    },
                    &here,
                );
                "landing"
            }
        };
        self.text(SEVERITY_CRITICAL, format!("Data link lost: {what}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lost_after_the_timeout_once_then_regained() {
        let mut d = DataLink::default();
        let t = SimTime::from_us;
        assert_eq!(
            d.check(t(100_000_000), 10_000_000),
            None,
            "never heard: not lost"
        );
        d.heard(t(1_000_000));
        assert_eq!(d.check(t(11_000_000), 10_000_000), None);
        assert_eq!(d.check(t(11_000_001), 10_000_000), Some(LinkChange::Lost));
        assert_eq!(d.check(t(20_000_000), 10_000_000), None, "said once");
        d.heard(t(20_000_000));
        assert_eq!(
            d.check(t(20_000_100), 10_000_000),
            Some(LinkChange::Regained)
        );
        assert!(!d.lost());
    }
}
