//! The release servos of an in-process flight: each scheduled release is commanded at the
//! first control step at or after its time; when its PWM asks for a release by the
//! autopilot's threshold (`PLD_REL_PWM`, as the vehicle's own command is judged) it is fed
//! forward to the controller. Its servo outputs move then, or `PLD_FF_LEAD` later when the
//! release was fed forward (the vehicle's lead, `vehicle::release`), and stay there; the plant
//! releases by its own threshold (the vehicle file's, which `PLD_REL_PWM` is set from).

use sitl::ActuatorCommand;

use super::Scheduled;
use crate::control::FlightControl;
use crate::control::release::ReleaseThreshold;
use crate::vehicle::params::{ParamError, Params};

pub(super) struct ReleaseServos {
    schedule: Vec<Scheduled>,
    next: usize,
    /// Outputs commanded, when they move, and to what.
    moving: Vec<(u64, u8, u16)>,
    /// Outputs moved, at their PWM.
    on: Vec<(u8, u16)>,
    lead_us: u64,
    threshold: ReleaseThreshold,
}

impl ReleaseServos {
    /// The servos of `schedule`, with the autopilot's threshold and lead (`PLD_REL_PWM`,
    /// `PLD_FF_LEAD`: a fed-forward release moves its servo that much later, as the vehicle
    /// does).
    pub(super) fn new(schedule: Vec<Scheduled>, p: &Params) -> Result<ReleaseServos, ParamError> {
        Ok(ReleaseServos {
            schedule,
            next: 0,
            moving: Vec::new(),
            on: Vec::new(),
            lead_us: (p.get("PLD_FF_LEAD")? * 1e6).round() as u64,
            threshold: ReleaseThreshold::from_params(p)?,
        })
    }

    /// Commands the releases due at `t_us`; returns how many there were.
    pub(super) fn command_due(&mut self, t_us: u64, control: &mut FlightControl) -> usize {
        let t_s = t_us as f64 * 1e-6;
        let mut n = 0;
        while self.next < self.schedule.len() && self.schedule[self.next].0 <= t_s + 1e-9 {
            let pwm = self.schedule[self.next].3;
            for &o in &self.schedule[self.next].1 {
                // The autopilot commands it, so it feeds it forward (PLD_FF_EN, PAP_REL_FF) if
                // the PWM asks for a release.
                let fed = self.threshold.asks(Some(pwm)) && control.release_commanded(o, true);
                let lead = if fed { self.lead_us } else { 0 };
                self.moving.push((t_us + lead, o, pwm));
            }
            self.next += 1;
            n += 1;
        }
        n
    }

    /// The actuator command at `t_us`: the rotors, and the servos that have moved.
    pub(super) fn actuate(&mut self, t_us: u64, rotor_speed_radps: [f64; 4]) -> ActuatorCommand {
        let on = &mut self.on;
        self.moving.retain(|&(due, o, pwm)| {
            if due <= t_us {
                on.retain(|m| m.0 != o);
                on.push((o, pwm));
            }
            due > t_us
        });
        let mut cmd = ActuatorCommand::rotors(rotor_speed_radps);
        for &(o, pwm) in &self.on {
            cmd = cmd.with_servo(o, pwm);
        }
        cmd
    }
}
