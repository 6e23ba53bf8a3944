//! The vehicle's side of the release feed-forward ([`crate::control::release`]): a servo
//! command that asks a station to release tells both controllers (the flying one, which will
//! check the release on its mass estimate, and the fresh one the next flight starts with);
//! in the air the servo then moves `PLD_FF_LEAD` later, so the rotors' lagging response to
//! the feed-forward and the payload's going cancel. A check that finds the payload still on
//! is said as a warning, and the fresh controller forgets the release too; one that finds it
//! gone is said as information. What asks for a release is the release model's threshold
//! (`PLD_REL_PWM`, the vehicle file's `payload.release_pwm_us`).

use super::{SEVERITY_INFO, SEVERITY_WARNING, Vehicle};
use crate::control::release::ReleaseVerdict;

impl Vehicle {
    /// After a servo command: the station outputs that now ask for a release and did not
    /// before (`before`: the commanded PWMs before it) are fed forward.
    pub(super) fn releases_commanded(&mut self, before: &[Option<u16>; 16]) {
        let after = self.payload.servos();
        let release = self.config.typed().payload_outputs.release;
        let asks = |pwm| release.asks(pwm);
        for output in self.config.typed().payload_outputs.outputs {
            let i = usize::from(output).saturating_sub(1).min(15);
            if asks(before[i]) || !asks(after[i]) {
                continue;
            }
            // The check weighs the multicopter's mass estimate, which learns only while the
            // rotors carry the vehicle: a release in forward flight is fed forward, unchecked.
            // The fixed-wing loops are ours whichever multicopter controller flies: their
            // feed-forward goes with PLD_FF_EN alone.
            self.forward_release_trim(output);
            let check = !self.forward_flight();
            if !self.flight.release_commanded(output, check) {
                continue;
            }
            let lead_s = self.config.typed().release_lead_s;
            // On the ground nothing lags behind a moment: the servo moves at once (and the
            // ground hold, which waits on the outputs, lets time run only when they change).
            if lead_s > 0.0 && !self.sensing.landed() {
                self.payload
                    .lead(output, before[i], self.sensing.now().plus_secs(lead_s));
            }
        }
    }

    /// The release checks the controller made at this step, said.
    pub(super) fn release_checks(&mut self) {
        for v in self.flight.release_verdicts(self.config.table()) {
            self.events.push(super::Event::ReleaseChecked(v));
            let (output, mass_drop_kg, expected_kg) = match v {
                ReleaseVerdict::Released {
                    output,
                    mass_drop_kg,
                } => {
                    // The belief followed the command and the mass estimate agrees.
                    self.text(
                        SEVERITY_INFO,
                        format!(
                            "Release on output {output} confirmed: mass down {mass_drop_kg:.1} kg"
                        ),
                    );
                    continue;
                }
                ReleaseVerdict::NotReleased {
                    output,
                    mass_drop_kg,
                    expected_kg,
                } => (output, mass_drop_kg, expected_kg),
            };
            self.text(
                SEVERITY_WARNING,
                format!(
                    "Payload on output {output} not released: mass down {mass_drop_kg:.1} of {expected_kg:.1} kg"
                ),
            );
        }
    }
}
