//! The ground hold: the vehicle's clock waits on the ground, so a flight does not depend on how
//! long (in wall time) the ground station took to set it up.
//!
//! In lockstep the plant steps only when the autopilot has answered its state. While the
//! vehicle is *waiting* (it has a state, is disarmed and landed, not crashed or terminated) and
//! its answer would give the plant exactly what the last one did, the autopilot keeps the
//! answer back: sim time stands still. Whatever the ground does meanwhile (upload a mission,
//! set parameters, set the mode) happens at that one sim time. The answer goes out, and time
//! runs again, when the vehicle stops waiting (it is armed) or an output changes (a servo set
//! on the ground, which the plant must see).
//!
//! So the flight from arming on depends only on what was set, not on when: with the mode set
//! before arming, the same mission gives the same flight to the bit at any speed-up. The
//! point where time stops is itself deterministic: the first step at which the vehicle waits
//! with unchanged outputs.
//!
//! While held, the telemetry streams go out paced by the wall clock (a ground station must
//! keep seeing the vehicle), all stamped with the held time. Their number depends on the wall
//! time, so at the release the link restores the stream schedule as it was at the hold and
//! restarts its MAVLink sequence numbers: what follows is the same every run.

use std::net::SocketAddr;
use std::time::Instant;

/// A held answer.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Held {
    /// Where the answer goes (the plant).
    pub to: SocketAddr,
    /// The sim time of the state it answers, µs.
    pub time_us: u64,
    /// Wall time the hold began.
    pub since: Instant,
    /// The servo outputs the held answer carries.
    pub servo_pwm_us: [Option<u16>; 16],
}

/// The hold's state machine: pure, fed by the link task.
#[derive(Clone, Debug, Default)]
pub struct GroundHold {
    enabled: bool,
    held: Option<Held>,
    /// The controls (as bits) of the last answer sent.
    last_sent: Option<[u32; 16]>,
}

/// The controls of an answer as bits (NaN means "not driven", and compares equal to itself).
#[must_use]
pub fn control_bits(controls: &[f32; 16]) -> [u32; 16] {
    controls.map(f32::to_bits)
}

impl GroundHold {
    #[must_use]
    pub fn new(enabled: bool) -> GroundHold {
        GroundHold {
            enabled,
            ..GroundHold::default()
        }
    }

    /// The answer held back, if any.
    #[must_use]
    pub fn held(&self) -> Option<&Held> {
        self.held.as_ref()
    }

    /// After a step at `time_us`: `true` if its answer (`controls`) is to be held back,
    /// `false` if it goes out now (and is then the last one sent).
    pub fn after_step(
        &mut self,
        waiting: bool,
        controls: &[f32; 16],
        servo_pwm_us: [Option<u16>; 16],
        to: SocketAddr,
        time_us: u64,
        now: Instant,
    ) -> bool {
        let bits = control_bits(controls);
        if self.enabled && waiting && self.held.is_none() && self.last_sent == Some(bits) {
            self.held = Some(Held {
                to,
                time_us,
                since: now,
                servo_pwm_us,
            });
            return true;
        }
        self.last_sent = Some(bits);
        false
    }

    /// After the ground changed the vehicle: the held answer, if it is to go out now (the
    /// vehicle no longer waits, or its servo outputs are no longer the held answer's).
    pub fn release_if(&mut self, waiting: bool, servo_pwm_us: [Option<u16>; 16]) -> Option<Held> {
        let h = self.held?;
        if waiting && h.servo_pwm_us == servo_pwm_us {
            return None;
        }
        self.held.take()
    }

    /// Lets the held answer go (shutdown).
    pub fn release(&mut self) -> Option<Held> {
        self.held.take()
    }
}

/// Whether the vehicle waits on the ground (the hold's condition): a state, disarmed, landed,
/// not crashed or terminated.
#[must_use]
pub fn waiting(s: &crate::vehicle::Snapshot) -> bool {
    s.healthy() && !s.armed && s.landed && !s.terminated
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn addr() -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], 4560))
    }

    #[test]
    fn holds_the_second_identical_answer_while_waiting_and_lets_go_at_arming() {
        let mut h = GroundHold::new(true);
        let now = Instant::now();
        let zero = [0.0f32; 16];
        let servos = [None; 16];
        assert!(
            !h.after_step(true, &zero, servos, addr(), 4000, now),
            "first answer goes"
        );
        assert!(
            h.after_step(true, &zero, servos, addr(), 8000, now),
            "the same again: held"
        );
        assert_eq!(h.held().map(|x| x.time_us), Some(8000));
        assert_eq!(h.release_if(true, servos), None, "still waiting: held");
        let released = h.release_if(false, servos).expect("armed: released");
        assert_eq!(released.time_us, 8000);
        assert!(h.held().is_none());
    }

    #[test]
    fn a_servo_set_on_the_ground_lets_time_run_until_the_plant_has_it() {
        let mut h = GroundHold::new(true);
        let now = Instant::now();
        let mut c = [f32::NAN; 16];
        let mut servos = [None; 16];
        assert!(!h.after_step(true, &c, servos, addr(), 4000, now));
        assert!(h.after_step(true, &c, servos, addr(), 8000, now));
        servos[8] = Some(1900);
        assert!(h.release_if(true, servos).is_some(), "a new servo output");
        // The next answer carries it: it goes out; the one after is the same: held.
        c[8] = 0.8;
        assert!(!h.after_step(true, &c, servos, addr(), 12_000, now));
        assert!(h.after_step(true, &c, servos, addr(), 16_000, now));
    }

    #[test]
    fn disabled_or_flying_never_holds() {
        let now = Instant::now();
        let mut off = GroundHold::new(false);
        let mut on = GroundHold::new(true);
        for k in 0..10 {
            assert!(!off.after_step(true, &[0.0; 16], [None; 16], addr(), k, now));
            assert!(!on.after_step(false, &[0.0; 16], [None; 16], addr(), k, now));
        }
    }

    proptest! {
        /// Whatever the sequence, an answer is held only while waiting with the outputs of the
        /// last answer sent, never two at once, and every held answer is let go when waiting
        /// ends.
        #[test]
        fn held_only_when_nothing_would_change(
            steps in proptest::collection::vec((any::<bool>(), 0u8..3, any::<bool>()), 1..200)
        ) {
            let mut h = GroundHold::new(true);
            let now = Instant::now();
            let mut last: Option<[u32; 16]> = None;
            for (k, (waiting, level, poke)) in steps.into_iter().enumerate() {
                if h.held().is_some() {
                    let r = h.release_if(waiting, [None; 16]);
                    prop_assert_eq!(r.is_some(), !waiting);
                    if poke { h.release(); }
                    if h.held().is_some() { continue; }
                }
                let c = [f32::from(level); 16];
                let held = h.after_step(waiting, &c, [None; 16], addr(), k as u64, now);
                prop_assert_eq!(held, waiting && last == Some(control_bits(&c)));
                if !held { last = Some(control_bits(&c)); }
            }
        }
    }
}
