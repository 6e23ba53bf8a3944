//! The release servos of an in-process flight: each scheduled release is commanded at the
//! first control step at or after its time (and fed forward to the controller, as the
//! vehicle's own command is); its servo outputs move then, or `PLD_FF_LEAD` later when the
//! release was fed forward (the vehicle's lead, `vehicle::release`), and stay there.

use sitl::ActuatorCommand;

use super::{RELEASE_PWM_US, Scheduled};
use crate::control::FlightControl;

pub(super) struct ReleaseServos {
    schedule: Vec<Scheduled>,
    next: usize,
    /// Outputs commanded, and when they move.
    moving: Vec<(u64, u8)>,
    /// Outputs at the release PWM.
    on: Vec<u8>,
    lead_us: u64,
}

impl ReleaseServos {
    pub(super) fn new(schedule: Vec<Scheduled>, lead_us: u64) -> ReleaseServos {
        ReleaseServos {
            schedule,
            next: 0,
            moving: Vec::new(),
            on: Vec::new(),
            lead_us,
        }
    }

    /// Commands the releases due at `t_us`; returns how many there were.
    pub(super) fn command_due(&mut self, t_us: u64, control: &mut FlightControl) -> usize {
        let t_s = t_us as f64 * 1e-6;
        let mut n = 0;
        while self.next < self.schedule.len() && self.schedule[self.next].0 <= t_s + 1e-9 {
            for &o in &self.schedule[self.next].1 {
                // The autopilot commands it, so it feeds it forward (PLD_FF_EN, PAP_REL_FF).
                let lead = if control.release_commanded(o, true) {
                    self.lead_us
                } else {
                    0
                };
                self.moving.push((t_us + lead, o));
            }
            self.next += 1;
            n += 1;
        }
        n
    }

    /// The actuator command at `t_us`: the rotors, and the servos that have moved.
    pub(super) fn actuate(&mut self, t_us: u64, rotor_speed_radps: [f64; 4]) -> ActuatorCommand {
        let on = &mut self.on;
        self.moving.retain(|&(due, o)| {
            if due <= t_us {
                on.push(o);
            }
            due > t_us
        });
        let mut cmd = ActuatorCommand::rotors(rotor_speed_radps);
        for o in &self.on {
            cmd = cmd.with_servo(*o, RELEASE_PWM_US);
        }
        cmd
    }
}
