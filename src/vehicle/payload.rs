//! Payload stations and the servo outputs. A station is known by the servo output that
//! releases it (PLD_RIGHT_OUT, PLD_LEFT_OUT: DO_GRIPPER instances 1 and 2); its name is what
//! the plant calls it when it says the station has gone (a [`super::PlantNotice`]), so no
//! name is written into the autopilot.

use super::commander::Refusal;
use crate::control::release::{ReleaseModel, ReleaseThreshold};
use crate::time::SimTime;

/// What DO_GRIPPER puts on the output to release, and to grab.
pub const GRIPPER_RELEASE_PWM_US: u16 = 1900;
pub const GRIPPER_GRAB_PWM_US: u16 = 1100;
/// Servo outputs 1-16.
pub const SERVO_OUTPUTS: usize = 16;
/// Outputs 1-4 are the rotors (the mixer's): no servo command may drive them.
pub const ROTOR_OUTPUTS: u8 = 4;

/// How the payload is wired: the stations' servo outputs (1 and 2) and the PWM at or above
/// which an output asks for its station's release (`PLD_REL_PWM`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct PayloadOutputs {
    pub outputs: [u8; 2],
    pub release: ReleaseThreshold,
}

impl PayloadOutputs {
    /// The release model's stations and threshold.
    #[must_use]
    pub fn of(model: &ReleaseModel) -> PayloadOutputs {
        PayloadOutputs {
            outputs: model.outputs(),
            release: model.threshold,
        }
    }
}

/// A station as the autopilot knows it.
#[derive(Clone, Debug, PartialEq)]
pub struct Station {
    pub output: u8,
    /// The plant's name for it, once the plant has said it released it.
    pub released_as: Option<String>,
}

/// The servo outputs and the stations on them.
#[derive(Clone, Debug, PartialEq)]
pub struct Payloads {
    stations: Vec<Station>,
    release: ReleaseThreshold,
    servos: [Option<u16>; SERVO_OUTPUTS],
    /// Outputs whose new PWM waits (the release feed-forward's lead, `PLD_FF_LEAD`): the
    /// output, the PWM it shows meanwhile, and until when.
    leads: Vec<(u8, Option<u16>, SimTime)>,
}

/// What a servo command did that the ground should hear about.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ServoNote {
    /// A release asked of a station already gone.
    AlreadyReleased(String),
}

impl Payloads {
    #[must_use]
    pub fn new(wiring: PayloadOutputs) -> Payloads {
        Payloads {
            release: wiring.release,
            stations: wiring
                .outputs
                .iter()
                .map(|&output| Station {
                    output,
                    released_as: None,
                })
                .collect(),
            servos: [None; SERVO_OUTPUTS],
            leads: Vec::new(),
        }
    }

    /// New outputs and threshold from the parameters (released stations stay released).
    pub fn set_outputs(&mut self, wiring: PayloadOutputs) {
        for (s, o) in self.stations.iter_mut().zip(wiring.outputs) {
            s.output = o;
        }
        self.release = wiring.release;
    }

    /// Whether a PWM on a station's output asks for its release (`PLD_REL_PWM`).
    #[must_use]
    pub fn asks_release(&self, pwm_us: Option<u16>) -> bool {
        self.release.asks(pwm_us)
    }

    #[must_use]
    pub fn servos(&self) -> [Option<u16>; SERVO_OUTPUTS] {
        self.servos
    }

    #[must_use]
    pub fn stations(&self) -> &[Station] {
        &self.stations
    }

    /// The PWMs on the outputs at `now`: the commanded ones, but an output in its lead still
    /// shows what it showed before.
    #[must_use]
    pub fn outputs_at(&self, now: SimTime) -> [Option<u16>; SERVO_OUTPUTS] {
        let mut out = self.servos;
        for &(o, shown, until) in &self.leads {
            if now < until {
                out[usize::from(o) - 1] = shown;
            }
        }
        out
    }

    /// Output `output` keeps showing `shown` until `until` (its command has been given).
    pub fn lead(&mut self, output: u8, shown: Option<u16>, until: SimTime) {
        if (1..=SERVO_OUTPUTS as u8).contains(&output) {
            self.leads.retain(|l| l.0 != output);
            self.leads.push((output, shown, until));
        }
    }

    /// The stations' outputs that ask for a release now and did not with the PWMs `before`.
    #[must_use]
    pub fn newly_asked(&self, before: &[Option<u16>; SERVO_OUTPUTS]) -> Vec<u8> {
        let at = |pwms: &[Option<u16>; SERVO_OUTPUTS], o: u8| {
            pwms[usize::from(o).saturating_sub(1).min(SERVO_OUTPUTS - 1)]
        };
        self.stations
            .iter()
            .map(|s| s.output)
            .filter(|&o| {
                !self.release.asks(at(before, o)) && self.release.asks(at(&self.servos, o))
            })
            .collect()
    }

    /// Bit i set: station i (instance i + 1) has been released.
    #[must_use]
    pub fn released_mask(&self) -> u16 {
        self.stations
            .iter()
            .enumerate()
            .filter(|(_, s)| s.released_as.is_some())
            .fold(0, |m, (i, _)| m | (1 << i))
    }

    /// Servo output `output` (1-16) to `pwm_us`.
    pub fn set_servo(&mut self, output: u8, pwm_us: u16) -> Result<Option<ServoNote>, Refusal> {
        if !(1..=SERVO_OUTPUTS as u8).contains(&output) {
            return Err(Refusal::Denied(format!("no servo output {output}")));
        }
        if output <= ROTOR_OUTPUTS {
            return Err(Refusal::Denied(format!("output {output} drives a rotor")));
        }
        let note = self
            .stations
            .iter()
            .find(|s| s.output == output)
            .and_then(|s| s.released_as.clone())
            .filter(|_| self.release.asks(Some(pwm_us)))
            .map(ServoNote::AlreadyReleased);
        self.servos[usize::from(output) - 1] = Some(pwm_us);
        self.leads.retain(|l| l.0 != output);
        Ok(note)
    }

    /// DO_GRIPPER: instance 1 or 2; release or grab.
    pub fn gripper(&mut self, instance: u8, release: bool) -> Result<Option<ServoNote>, Refusal> {
        let Some(s) = self.stations.get(usize::from(instance).wrapping_sub(1)) else {
            return Err(Refusal::Denied(format!("no gripper {instance}")));
        };
        let pwm = if release {
            GRIPPER_RELEASE_PWM_US
        } else {
            GRIPPER_GRAB_PWM_US
        };
        self.set_servo(s.output, pwm)
    }

    /// DO_SET_ACTUATOR: value N (−1..1) on output 8 + N.
    pub fn set_actuator(&mut self, values: [Option<f64>; 4]) -> Result<Vec<ServoNote>, Refusal> {
        let mut notes = Vec::new();
        for (i, v) in values.iter().enumerate() {
            if let Some(v) = v {
                let pwm = (1500.0 + 500.0 * v.clamp(-1.0, 1.0)).round() as u16;
                notes.extend(self.set_servo(9 + i as u8, pwm)?);
            }
        }
        Ok(notes)
    }

    /// The plant released the station on `output` (or, when the plant did not say which
    /// output, the one whose output asks for a release and is not yet released), calling it
    /// `name`. False if no station matches.
    pub fn released(&mut self, output: Option<u8>, name: &str) -> bool {
        let (servos, release) = (self.servos, self.release);
        let asks = |s: &Station| {
            release.asks(
                servos[usize::from(s.output)
                    .saturating_sub(1)
                    .min(SERVO_OUTPUTS - 1)],
            )
        };
        let found = match output {
            Some(o) => self.stations.iter_mut().find(|s| s.output == o),
            None => self
                .stations
                .iter_mut()
                .find(|s| s.released_as.is_none() && asks(s)),
        };
        match found {
            Some(s) => {
                s.released_as = Some(name.to_string());
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::config::{Params, VehicleParams};
    use proptest::prelude::*;

    const WIRING: PayloadOutputs = PayloadOutputs {
        outputs: [9, 10],
        release: ReleaseThreshold::DEFAULT,
    };

    #[test]
    fn the_threshold_parameter_decides_what_asks_for_a_release() {
        // A vehicle file's payload.release_pwm_us = 1600, told as PLD_REL_PWM: 1650 asks for
        // the release (the plant's notice then finds the station), 1550 does not.
        let mut params = Params::default();
        params.set("PLD_REL_PWM", 1600.0).expect("in range");
        let wiring = VehicleParams::from_params(&params)
            .expect("valid")
            .payload_outputs;
        assert_eq!(wiring.release.pwm_us, 1600);
        let mut p = Payloads::new(wiring);
        assert_eq!(p.set_servo(9, 1550), Ok(None));
        assert!(!p.asks_release(p.servos()[8]));
        assert!(!p.released(None, "right"), "1550 asks for nothing");
        assert_eq!(p.set_servo(9, 1650), Ok(None));
        assert!(p.asks_release(p.servos()[8]));
        assert!(p.released(None, "right"));
        assert_eq!(
            p.set_servo(9, 1650),
            Ok(Some(ServoNote::AlreadyReleased("right".into())))
        );
        // The default threshold (the plant's default, 1700): 1650 asks for nothing.
        let mut p = Payloads::new(
            VehicleParams::from_params(&Params::default())
                .expect("defaults")
                .payload_outputs,
        );
        assert_eq!(p.set_servo(9, 1650), Ok(None));
        assert!(!p.released(None, "right"));
        // A parameter change moves the threshold of the payloads flying.
        p.set_outputs(wiring);
        assert!(p.released(None, "right"));
    }

    #[test]
    fn only_a_station_output_crossing_the_threshold_is_newly_asked() {
        let wiring = VehicleParams::from_params(&Params::default())
            .expect("defaults")
            .payload_outputs;
        let [a, b] = wiring.outputs;
        let mut p = Payloads::new(wiring);
        let before = p.servos();
        p.set_servo(a, 1900).expect("a station");
        p.set_servo(12, 1900).expect("not a station");
        assert_eq!(p.newly_asked(&before), vec![a]);
        let before = p.servos();
        p.set_servo(a, 2000).expect("still asks");
        p.set_servo(b, 1100).expect("grab");
        assert!(p.newly_asked(&before).is_empty());
    }

    #[test]
    fn stations_by_output_and_names_from_the_plant() {
        let mut p = Payloads::new(WIRING);
        assert_eq!(p.set_servo(9, 1900), Ok(None));
        assert!(p.released(Some(9), "starboard"));
        assert_eq!(p.released_mask(), 0b01);
        assert_eq!(
            p.set_servo(9, 1900),
            Ok(Some(ServoNote::AlreadyReleased("starboard".into())))
        );
        assert_eq!(p.set_servo(9, 1100), Ok(None), "not a release request");
        assert!(!p.released(Some(12), "x"), "no station on output 12");
        // Without an output: the one that was asked to release.
        assert_eq!(p.gripper(2, true), Ok(None));
        assert_eq!(p.servos()[9], Some(GRIPPER_RELEASE_PWM_US));
        assert!(p.released(None, "port"));
        assert_eq!(p.released_mask(), 0b11);
        assert!(p.gripper(3, true).is_err());
        assert!(p.set_servo(0, 1500).is_err() && p.set_servo(17, 1500).is_err());
        assert!(p.set_servo(3, 1900).is_err(), "a rotor output");
    }

    #[test]
    fn actuator_values_map_to_outputs_nine_on() {
        let mut p = Payloads::new(WIRING);
        p.set_actuator([Some(0.8), None, Some(-1.0), None])
            .expect("valid");
        let s = p.servos();
        assert_eq!((s[8], s[9], s[10]), (Some(1900), None, Some(1000)));
    }

    proptest! {
        #[test]
        fn any_servo_command_is_refused_or_recorded(out in any::<u8>(), pwm in any::<u16>(), inst in any::<u8>(), rel in any::<bool>()) {
            let mut p = Payloads::new(WIRING);
            match p.set_servo(out, pwm) {
                Ok(_) => prop_assert_eq!(p.servos()[usize::from(out) - 1], Some(pwm)),
                Err(_) => prop_assert!(out <= 4 || out > 16),
            }
            prop_assert_eq!(p.gripper(inst, rel).is_ok(), inst == 1 || inst == 2);
            let _ = p.released(Some(out), "x");
            let _ = p.released(None, "y");
        }
    }
}
