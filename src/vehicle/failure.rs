//! Failure injection, as PX4's (`SYS_FAILURE_EN`, MAV_CMD_INJECT_FAILURE): what a ground
//! station can break, and how the vehicle flies with it broken.
//!
//! PX4 injects its failures inside the autopilot: a motor it is told is off gets a zero output
//! (the mixer still counts on it, the plant sees it stop), a sensor it is told is off stops
//! publishing. So do we; the plant only sees what the outputs say. Supported (anything else
//! is MAV_RESULT_UNSUPPORTED, as PX4 answers what no consumer applies):
//!
//! | unit (FAILURE_UNIT) | types | instance | what happens |
//! |---|---|---|---|
//! | `SYSTEM_MOTOR` 101 | OK, OFF, STUCK | 1-4 (0: all) | OFF: that rotor's output is 0; STUCK: held at its speed now (PX4 has OFF only; a stuck ESC is the other failure a user asks for). Motor N is rotor N, the paper's numbering (1 front-left, 2 front-right, 3 rear-right, 4 rear-left) |
//! | `SYSTEM_SERVO` 102 | OK, OFF, STUCK | servo output 1-16 (0: all) | the output stays where it is: a payload it should release stays on (no mass change; the vehicle says so when the release is asked for) |
//! | `SENSOR_MAG` 2 | OK, OFF, STUCK | 0 or 1 | OFF: no magnetometer readings reach the estimator (its heading dead-reckons on the gyro); STUCK: it goes on reading the field it had, whatever the heading does |
//! | `SENSOR_BARO` 3 | OK, OFF, STUCK | 0 or 1 | OFF: no barometer readings (the height rests on the GNSS, or the IMU); STUCK: the height it had, as PX4 SITL's stuck baro |
//! | `SENSOR_AIRSPEED` 8 | OK, OFF, STUCK, WRONG | 0 or 1 | OFF: no readings; STUCK (a blocked pitot): the airspeed it had; WRONG: as PX4 SITL's, the reading falls to 30 % of the truth over a second. The airspeed validator ([`super::sensing::airspeed`]) then drops the sensor, as PX4's does |
//! | `SENSOR_GPS` 4 | OK, OFF | 0 or 1 | GPS_RAW_INT shows no fix, SYS_STATUS an unhealthy GPS; the vehicle has no horizontal position: modes that need one are refused, and in the air it descends level (PX4's DESCEND, shown as LAND); POSCTL with sticks falls back to ALTCTL (COM_POSCTL_NAVL 0) |
//! | `SYSTEM_RC_SIGNAL` 104 | OK, OFF | 0 | the sticks are not heard: after COM_RC_LOSS_T, the manual-control loss failsafe |
//! | `SYSTEM_MAVLINK_SIGNAL` 105 | OFF | 0 | the ground link goes silent both ways for param4 seconds (default 15 s, 0.1-3600; no OK can arrive over a dead link): the data-link loss failsafe (COM_DL_LOSS_T, NAV_DLL_ACT) sees it |
//!
//! PX4 refuses MAV_CMD_INJECT_FAILURE with MAV_RESULT_DENIED while `SYS_FAILURE_EN` is 0, and
//! so do we. Its parameter default is 0, but PX4 SITL's start-up script sets 1, and so does
//! this SITL: failures can be injected without a parameter change, as a PX4 SITL user expects.

use super::{Outputs, SEVERITY_CRITICAL, SEVERITY_INFO, SEVERITY_WARNING};
use crate::estimator::{BaroSample, MagSample, SensorInput};
use crate::time::SimTime;

/// FAILURE_UNIT values the vehicle applies.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Unit {
    Mag,
    Airspeed,
    Baro,
    Gps,
    Motor,
    Servo,
    RcSignal,
    MavlinkSignal,
}

/// FAILURE_TYPE values the vehicle applies.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Kind {
    Ok,
    Off,
    Stuck,
    /// FAILURE_TYPE_WRONG (4): the airspeed's only.
    Wrong,
}

/// One MAV_CMD_INJECT_FAILURE, decoded.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Injection {
    pub unit: Unit,
    pub kind: Kind,
    /// 0: every instance; else the instance (1-based).
    pub instance: u8,
    /// A link drop's length, s.
    pub duration_s: f64,
}

/// Why an injection is refused while SYS_FAILURE_EN is 0.
pub const DISABLED: &str = "Failure injection disabled (SYS_FAILURE_EN)";
/// How long a link drop lasts when param4 does not say, s.
pub const LINK_DROP_DEFAULT_S: f64 = 15.0;
const LINK_DROP_RANGE_S: std::ops::RangeInclusive<f64> = 0.1..=3600.0;
const MOTORS: usize = 4;
const SERVOS: usize = 16;

impl Injection {
    /// From the command's parameters (unit, type, instance, param4 the link drop's length;
    /// NaN: unset). `None`: a combination this vehicle cannot apply (UNSUPPORTED).
    #[must_use]
    pub fn decode(
        unit: Option<f64>,
        kind: Option<f64>,
        instance: Option<f64>,
        p4: Option<f64>,
    ) -> Option<Injection> {
        let whole = |v: Option<f64>| v.filter(|x| x.fract() == 0.0 && (0.0..=255.0).contains(x));
        let unit = match whole(unit)? as u8 {
            2 => Unit::Mag,
            3 => Unit::Baro,
            4 => Unit::Gps,
            8 => Unit::Airspeed,
            101 => Unit::Motor,
            102 => Unit::Servo,
            104 => Unit::RcSignal,
            105 => Unit::MavlinkSignal,
            _ => return None,
        };
        let kind = match whole(kind)? as u8 {
            0 => Kind::Ok,
            1 => Kind::Off,
            2 => Kind::Stuck,
            4 => Kind::Wrong,
            _ => return None,
        };
        let instance = whole(Some(instance.unwrap_or(0.0)))? as u8;
        let max_instance = match unit {
            Unit::Motor => MOTORS as u8,
            Unit::Servo => SERVOS as u8,
            Unit::Mag | Unit::Baro | Unit::Gps | Unit::Airspeed => 1,
            Unit::RcSignal | Unit::MavlinkSignal => 0,
        };
        let supported = match unit {
            Unit::Airspeed => true,
            _ if kind == Kind::Wrong => false,
            Unit::Motor | Unit::Servo | Unit::Mag | Unit::Baro => true,
            Unit::Gps | Unit::RcSignal => kind != Kind::Stuck,
            Unit::MavlinkSignal => kind == Kind::Off,
        };
        let duration_s = match p4.filter(|d| *d != 0.0) {
            None => LINK_DROP_DEFAULT_S,
            Some(d) if LINK_DROP_RANGE_S.contains(&d) => d,
            Some(_) => return None,
        };
        (supported && instance <= max_instance).then_some(Injection {
            unit,
            kind,
            instance,
            duration_s,
        })
    }

    /// The instances (0-based) it names, of `n`.
    fn indices(&self, n: usize) -> std::ops::Range<usize> {
        match self.instance {
            0 => 0..n,
            i => usize::from(i - 1)..usize::from(i),
        }
    }
}

/// What is broken now.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Failures {
    /// Per rotor: `Some(speed)` = its output is that (0: off; else stuck).
    motors: [Option<f64>; MOTORS],
    /// Per servo output: `Some(pwm)` = held there.
    servos: [Option<Option<u16>>; SERVOS],
    gps_off: bool,
    rc_off: bool,
    link_down_until: Option<SimTime>,
    mag: SensorFault<MagSample>,
    baro: SensorFault<BaroSample>,
    airspeed: AirspeedFault,
}

/// The pitot's injected fault.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
enum AirspeedFault {
    #[default]
    Ok,
    Off,
    /// Blocked: the reading it had (`None`: none yet).
    Stuck(Option<f64>),
    /// Wrong since then: down to 30 % of the truth over a second (PX4 SITL's).
    Wrong(SimTime),
}

/// A sensor's injected fault: off (its readings stop), or stuck (it goes on reporting the
/// reading it had when it stuck, at its own rate).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
enum SensorFault<T> {
    #[default]
    Ok,
    Off,
    Stuck(Option<T>),
}

impl<T: Copy> SensorFault<T> {
    fn of(kind: Kind) -> SensorFault<T> {
        match kind {
            Kind::Ok => SensorFault::Ok,
            Kind::Off => SensorFault::Off,
            Kind::Stuck => SensorFault::Stuck(None),
            // Refused at decoding for these sensors.
            Kind::Wrong => SensorFault::Ok,
        }
    }

    /// What the sensor reports of `sample` (`at`: the sample restamped with a new time).
    fn reading(&mut self, sample: Option<T>, at: impl Fn(T, T) -> T) -> Option<T> {
        match self {
            SensorFault::Ok => sample,
            SensorFault::Off => None,
            SensorFault::Stuck(held) => {
                let s = sample?;
                Some(at(*held.get_or_insert(s), s))
            }
        }
    }
}

impl Failures {
    /// The outputs as the failures leave them.
    pub fn outputs(&self, out: &mut Outputs) {
        for (w, f) in out.rotor_speed_radps.iter_mut().zip(self.motors) {
            if let Some(held) = f {
                *w = held;
            }
        }
        for (p, f) in out.servo_pwm_us.iter_mut().zip(self.servos) {
            if let Some(held) = f {
                *p = held;
            }
        }
    }

    #[must_use]
    pub fn gps_ok(&self) -> bool {
        !self.gps_off
    }

    #[must_use]
    pub fn rc_ok(&self) -> bool {
        !self.rc_off
    }

    #[must_use]
    pub fn motors_ok(&self) -> bool {
        self.motors.iter().all(Option::is_none)
    }

    /// Whether servo output `output` (1-based) is held.
    #[must_use]
    pub fn servo_held(&self, output: u8) -> bool {
        output >= 1
            && self
                .servos
                .get(usize::from(output - 1))
                .is_some_and(Option::is_some)
    }

    /// The held servo outputs (1-based) whose commanded PWM went from `before` to `after`: a
    /// command the output does not follow.
    #[must_use]
    pub fn held_changed(
        &self,
        before: &[Option<u16>; SERVOS],
        after: &[Option<u16>; SERVOS],
    ) -> Vec<u8> {
        (1..=SERVOS as u8)
            .filter(|&o| {
                let i = usize::from(o - 1);
                before[i] != after[i] && self.servo_held(o)
            })
            .collect()
    }

    /// Whether the ground link is down at `now`.
    #[must_use]
    pub fn link_down(&self, now: SimTime) -> bool {
        self.link_down_until.is_some_and(|t| now < t)
    }

    /// Applies an injection with the outputs as they are `now`; what to say.
    fn inject(&mut self, inj: &Injection, out: &Outputs, now: SimTime) -> String {
        let all = inj.instance == 0;
        let which = |what: &str| {
            if all {
                format!("all {what}s")
            } else {
                format!("{what} {}", inj.instance)
            }
        };
        let kind = match inj.kind {
            Kind::Ok => "ok",
            Kind::Off => "off",
            Kind::Stuck => "stuck",
            Kind::Wrong => "wrong",
        };
        match inj.unit {
            Unit::Motor => {
                for i in inj.indices(MOTORS) {
                    self.motors[i] = match inj.kind {
                        Kind::Ok => None,
                        Kind::Off => Some(0.0),
                        Kind::Stuck | Kind::Wrong => Some(out.rotor_speed_radps[i]),
                    };
                }
                format!("Failure injected: {} {kind}", which("motor"))
            }
            Unit::Servo => {
                for i in inj.indices(SERVOS) {
                    self.servos[i] = (inj.kind != Kind::Ok).then_some(out.servo_pwm_us[i]);
                }
                format!("Failure injected: {} {kind}", which("servo"))
            }
            Unit::Gps => {
                self.gps_off = inj.kind == Kind::Off;
                format!("Failure injected: GPS {kind}")
            }
            Unit::Mag => {
                self.mag = SensorFault::of(inj.kind);
                format!("Failure injected: magnetometer {kind}")
            }
            Unit::Baro => {
                self.baro = SensorFault::of(inj.kind);
                format!("Failure injected: barometer {kind}")
            }
            Unit::Airspeed => {
                self.airspeed = match inj.kind {
                    Kind::Ok => AirspeedFault::Ok,
                    Kind::Off => AirspeedFault::Off,
                    Kind::Stuck => AirspeedFault::Stuck(None),
                    Kind::Wrong => AirspeedFault::Wrong(now),
                };
                format!("Failure injected: airspeed {kind}")
            }
            Unit::RcSignal => {
                self.rc_off = inj.kind == Kind::Off;
                format!("Failure injected: RC signal {kind}")
            }
            Unit::MavlinkSignal => {
                self.link_down_until = Some(now.plus_secs(inj.duration_s));
                format!("Failure injected: link off for {:.1} s", inj.duration_s)
            }
        }
    }
}

impl Failures {
    /// One HIL_SENSOR's readings as the failed sensors give them: an off magnetometer or
    /// barometer reports nothing, a stuck one the reading it had when it stuck.
    pub fn sensors(&mut self, s: &mut SensorInput) {
        s.mag = self.mag.reading(s.mag, |held, now| MagSample {
            time_us: now.time_us,
            ..held
        });
        s.baro = self.baro.reading(s.baro, |held, now| BaroSample {
            time_us: now.time_us,
            ..held
        });
        s.airspeed_mps = self.airspeed(s.airspeed_mps, SimTime::from_us(s.time_us));
    }

    /// What the failed pitot reads of the airspeed `reading` at `now`.
    pub fn airspeed(&mut self, reading: Option<f64>, now: SimTime) -> Option<f64> {
        match &mut self.airspeed {
            AirspeedFault::Ok => reading,
            AirspeedFault::Off => None,
            AirspeedFault::Stuck(held) => Some(*held.get_or_insert(reading?)),
            AirspeedFault::Wrong(since) => {
                let k = now.secs_since(*since).clamp(0.0, 1.0);
                reading.map(|a| a * (1.0 - 0.7 * k))
            }
        }
    }

    /// MAV_CMD_INJECT_FAILURE with the outputs last sent (`out`) at `now`: what to say of it
    /// (a motor failure as PX4's failure detector hears it from the ESCs too).
    pub fn injected(&mut self, inj: &Injection, out: &Outputs, now: SimTime) -> Vec<(u8, String)> {
        let said = self.inject(inj, out, now);
        tracing::warn!(?inj, "{said}");
        let severity = if inj.kind == Kind::Ok {
            SEVERITY_INFO
        } else {
            SEVERITY_WARNING
        };
        let mut texts = vec![(severity, said)];
        if inj.unit == Unit::Motor && inj.kind != Kind::Ok {
            texts.push((
                SEVERITY_CRITICAL,
                format!("Motor failure: {}", motor_list(self)),
            ));
        }
        texts
    }
}

/// "1, 3" of the failed motors.
fn motor_list(f: &Failures) -> String {
    let n: Vec<String> = f
        .motors
        .iter()
        .enumerate()
        .filter(|(_, m)| m.is_some())
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    format!("motor {}", n.join(", "))
}

#[cfg(test)]
#[path = "failure_tests.rs"]
mod tests;
