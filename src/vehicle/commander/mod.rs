//! The commander: flight modes (PX4's numbering), the arming state machine and its pre-arm
//! checks, auto-disarm. Pure state; the vehicle ([`super::Vehicle`]) carries out what it
//! decides (starting navigator tasks, resetting the controllers).

pub mod arbiter;
pub mod failsafe;

use crate::time::SimTime;

/// Flight modes, with PX4's numbering (`custom_mode = main << 16 | sub << 24`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Mode {
    /// POSCTL: the sticks (MANUAL_CONTROL, RC_CHANNELS_OVERRIDE) fly velocities, centred
    /// sticks hold the position; with no sticks at all it holds where it is.
    Position,
    /// ALTCTL: the sticks tilt the vehicle (an acceleration) and climb or descend; centred
    /// throttle holds the altitude.
    Altitude,
    /// STABILIZED: the sticks set roll and pitch and the yaw rate, the throttle the thrust.
    Stabilized,
    /// ORBIT (PX4's POSCTL sub-mode): round the circle DO_ORBIT gave.
    Orbit,
    Hold,
    /// GOTO (PX4's, multicopter only): a DO_REPOSITION to a point, flown and held there.
    Goto,
    Takeoff,
    Mission,
    Rtl,
    Land,
    Offboard,
    /// FOLLOW_TARGET (PX4's AUTO sub-mode): follow what FOLLOW_TARGET reports.
    Follow,
}

const MAIN_ALTCTL: u8 = 2;
const MAIN_POSCTL: u8 = 3;
const MAIN_STABILIZED: u8 = 7;
const MAIN_AUTO: u8 = 4;
const MAIN_OFFBOARD: u8 = 6;
const SUB_POSCTL_ORBIT: u8 = 1;
const SUB_TAKEOFF: u8 = 2;
const SUB_LOITER: u8 = 3;
const SUB_MISSION: u8 = 4;
const SUB_RTL: u8 = 5;
const SUB_LAND: u8 = 6;
const SUB_FOLLOW_TARGET: u8 = 8;
const SUB_GOTO: u8 = 21;

impl Mode {
    /// Every mode.
    pub const ALL: [Mode; 12] = [
        Mode::Position,
        Mode::Altitude,
        Mode::Stabilized,
        Mode::Orbit,
        Mode::Hold,
        Mode::Goto,
        Mode::Takeoff,
        Mode::Mission,
        Mode::Rtl,
        Mode::Land,
        Mode::Offboard,
        Mode::Follow,
    ];

    /// PX4 (main, sub) mode numbers.
    #[must_use]
    pub fn px4(self) -> (u8, u8) {
        match self {
            Mode::Position => (MAIN_POSCTL, 0),
            Mode::Altitude => (MAIN_ALTCTL, 0),
            Mode::Stabilized => (MAIN_STABILIZED, 0),
            Mode::Orbit => (MAIN_POSCTL, SUB_POSCTL_ORBIT),
            Mode::Hold => (MAIN_AUTO, SUB_LOITER),
            Mode::Goto => (MAIN_AUTO, SUB_GOTO),
            Mode::Takeoff => (MAIN_AUTO, SUB_TAKEOFF),
            Mode::Mission => (MAIN_AUTO, SUB_MISSION),
            Mode::Rtl => (MAIN_AUTO, SUB_RTL),
            Mode::Land => (MAIN_AUTO, SUB_LAND),
            Mode::Offboard => (MAIN_OFFBOARD, 0),
            Mode::Follow => (MAIN_AUTO, SUB_FOLLOW_TARGET),
        }
    }

    /// HEARTBEAT.custom_mode.
    #[must_use]
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.px4();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// From PX4 (main, sub) numbers; `None` for modes this vehicle does not have.
    #[must_use]
    pub fn from_px4(main: u8, sub: u8) -> Option<Mode> {
        match (main, sub) {
            (MAIN_POSCTL, SUB_POSCTL_ORBIT) => Some(Mode::Orbit),
            (MAIN_POSCTL, _) => Some(Mode::Position),
            (MAIN_ALTCTL, _) => Some(Mode::Altitude),
            (MAIN_STABILIZED, _) => Some(Mode::Stabilized),
            (MAIN_AUTO, SUB_LOITER) => Some(Mode::Hold),
            (MAIN_AUTO, SUB_GOTO) => Some(Mode::Goto),
            (MAIN_AUTO, SUB_TAKEOFF) => Some(Mode::Takeoff),
            (MAIN_AUTO, SUB_MISSION) => Some(Mode::Mission),
            (MAIN_AUTO, SUB_RTL) => Some(Mode::Rtl),
            (MAIN_AUTO, SUB_LAND) => Some(Mode::Land),
            (MAIN_AUTO, SUB_FOLLOW_TARGET) => Some(Mode::Follow),
            (MAIN_OFFBOARD, _) => Some(Mode::Offboard),
            _ => None,
        }
    }

    /// From HEARTBEAT / SET_MODE's custom_mode.
    #[must_use]
    pub fn from_custom_mode(custom_mode: u32) -> Option<Mode> {
        Mode::from_px4(
            ((custom_mode >> 16) & 0xFF) as u8,
            ((custom_mode >> 24) & 0xFF) as u8,
        )
    }

    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Mode::Position => "POSCTL",
            Mode::Altitude => "ALTCTL",
            Mode::Stabilized => "STABILIZED",
            Mode::Orbit => "ORBIT",
            Mode::Hold => "HOLD",
            Mode::Goto => "GOTO",
            Mode::Takeoff => "TAKEOFF",
            Mode::Mission => "MISSION",
            Mode::Rtl => "RTL",
            Mode::Land => "LAND",
            Mode::Offboard => "OFFBOARD",
            Mode::Follow => "FOLLOW_TARGET",
        }
    }

    /// HOLD, or GOTO (a hold at the point a reposition gave): what a hold's rules apply to.
    #[must_use]
    pub fn holds(self) -> bool {
        matches!(self, Mode::Hold | Mode::Goto)
    }

    /// A mode the sticks fly (PX4's manual modes).
    #[must_use]
    pub fn is_manual(self) -> bool {
        matches!(self, Mode::Position | Mode::Altitude | Mode::Stabilized)
    }
}

/// Why a request was refused (it maps to a MAVLink result).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// Not now, maybe later (TEMPORARILY_REJECTED).
    #[error("{0}")]
    NotNow(String),
    /// Not in this state, or not valid (DENIED).
    #[error("{0}")]
    Denied(String),
    /// Not something this vehicle does (UNSUPPORTED).
    #[error("{0}")]
    Unsupported(String),
}

/// What the pre-arm checks look at.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct PrearmInput {
    pub has_state: bool,
    pub landed: bool,
    pub mission_loaded: bool,
    /// Inside the geofence (or GF_ACTION none).
    pub inside_fence: bool,
    pub battery: super::battery::BatteryLevel,
    /// Flight termination happened (latched until restart, as PX4).
    pub terminated: bool,
}

/// The arming state and the mode.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Commander {
    mode: Mode,
    armed: bool,
    crashed: bool,
    armed_at: SimTime,
    took_off: bool,
    /// The controllers lift the vehicle off (since a setpoint asked for the air in this
    /// arming): it stays flying near the ground until it has flown and landed.
    lifting: bool,
    landed_since: Option<SimTime>,
    /// Arm as soon as the pre-arm checks pass (a flight with no ground station: `run --bench`).
    arm_when_ready: bool,
}

/// Why the commander disarmed on its own.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum AutoDisarm {
    /// Landed (after a flight) for COM_DISARM_LAND.
    Landed,
    /// Armed on the ground for COM_DISARM_PRFLT without taking off.
    NoTakeoff,
}

impl Default for Commander {
    fn default() -> Self {
        Commander {
            mode: Mode::Hold,
            armed: false,
            crashed: false,
            armed_at: SimTime::ZERO,
            took_off: false,
            lifting: false,
            landed_since: None,
            arm_when_ready: false,
        }
    }
}

impl Commander {
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    #[must_use]
    pub fn armed(&self) -> bool {
        self.armed
    }

    #[must_use]
    pub fn crashed(&self) -> bool {
        self.crashed
    }

    #[must_use]
    pub fn took_off(&self) -> bool {
        self.took_off
    }

    /// Arm as soon as the pre-arm checks pass.
    pub fn arm_when_ready(&mut self) {
        self.arm_when_ready = true;
    }

    /// Whether an arm is still wanted as soon as the checks pass (until it is done: a later
    /// disarm is not undone).
    #[must_use]
    pub fn arm_wanted(&self) -> bool {
        self.arm_when_ready
    }

    /// The arm wanted is done.
    pub fn arm_done(&mut self) {
        self.arm_when_ready = false;
    }

    /// Whether a lift-off is under way or done (see [`Commander::note_lift`]).
    #[must_use]
    pub fn lifting(&self) -> bool {
        self.lifting
    }

    /// The controllers fly the vehicle off the ground: until it has flown (above 1 m) and
    /// landed, it is not put back to idle near the ground, where the land detector still says
    /// landed (a slowly rising setpoint would otherwise hop it: idle, lifted, idle again).
    pub fn note_lift(&mut self) {
        if self.armed {
            self.lifting = true;
        }
    }

    /// Sets the mode; true if it changed.
    pub fn set_mode(&mut self, mode: Mode) -> bool {
        let changed = self.mode != mode;
        self.mode = mode;
        changed
    }

    /// Which pre-arm check fails for arming into `self.mode`, if any.
    #[must_use]
    pub fn prearm(&self, inp: &PrearmInput) -> Option<&'static str> {
        if !inp.has_state {
            return Some("no state estimate yet");
        }
        if self.crashed {
            return Some("vehicle crashed");
        }
        if !inp.landed {
            return Some("not landed");
        }
        if self.mode == Mode::Mission && !inp.mission_loaded {
            return Some("no mission");
        }
        if inp.terminated {
            return Some("flight terminated, restart the vehicle");
        }
        if !inp.inside_fence {
            return Some("vehicle outside geofence");
        }
        if inp.battery >= super::battery::BatteryLevel::Critical {
            return Some("battery critically low");
        }
        None
    }

    /// Arms at `now` (pre-arm checks unless `force`). Ok(true) if it armed now.
    pub fn arm(&mut self, force: bool, inp: &PrearmInput, now: SimTime) -> Result<bool, Refusal> {
        if self.armed {
            return Ok(false);
        }
        if !force && let Some(why) = self.prearm(inp) {
            return Err(Refusal::Denied(why.into()));
        }
        self.armed = true;
        self.armed_at = now;
        self.took_off = false;
        self.lifting = false;
        self.landed_since = None;
        Ok(true)
    }

    /// Disarms (only on the ground unless `force`). Ok(true) if it disarmed now.
    pub fn disarm(&mut self, force: bool, landed: bool) -> Result<bool, Refusal> {
        if !self.armed {
            return Ok(false);
        }
        if !force && !landed {
            return Err(Refusal::Denied("not landed".into()));
        }
        self.armed = false;
        Ok(true)
    }

    /// The plant said the vehicle crashed.
    pub fn crashed_now(&mut self) {
        self.crashed = true;
    }

    /// Notes a take-off: armed, off the ground and above 1 m.
    pub fn note_flight(&mut self, landed: bool, alt_m: f64) {
        if !landed && self.armed && alt_m > 1.0 {
            self.took_off = true;
        }
        if landed && self.took_off {
            self.lifting = false;
        }
    }

    /// Auto-disarm at `now`: after landing (`disarm_land_s`) or when a take-off does not
    /// come (`disarm_preflight_s`, if > 0, while `idle_on_ground`).
    pub fn auto_disarm(
        &mut self,
        now: SimTime,
        landed: bool,
        idle_on_ground: bool,
        disarm_land_s: f64,
        disarm_preflight_s: f64,
    ) -> Option<AutoDisarm> {
        if !self.armed {
            return None;
        }
        if landed && self.took_off {
            let since = *self.landed_since.get_or_insert(now);
            if now.secs_since(since) >= disarm_land_s {
                self.armed = false;
                return Some(AutoDisarm::Landed);
            }
        } else {
            self.landed_since = None;
        }
        if idle_on_ground
            && !self.took_off
            && landed
            && disarm_preflight_s > 0.0
            && now.secs_since(self.armed_at) > disarm_preflight_s
        {
            self.armed = false;
            return Some(AutoDisarm::NoTakeoff);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_lift_off_lasts_until_flown_and_landed_and_a_new_arming_starts_afresh() {
        let mut c = Commander::default();
        c.note_lift();
        assert!(!c.lifting(), "disarmed: nothing lifts");
        c.arm(true, &READY, SimTime::ZERO).expect("arms");
        assert!(!c.lifting());
        c.note_lift();
        assert!(c.lifting());
        c.note_flight(true, 0.1);
        assert!(c.lifting(), "a hop near the ground is not a landing");
        c.note_flight(false, 2.0);
        c.note_flight(true, 0.0);
        assert!(!c.lifting(), "flown and landed");
        c.note_lift();
        let _ = c.disarm(true, true);
        c.arm(true, &READY, SimTime::ZERO).expect("arms again");
        assert!(!c.lifting(), "a new arming");
    }

    const READY: PrearmInput = PrearmInput {
        has_state: true,
        landed: true,
        mission_loaded: true,
        inside_fence: true,
        battery: crate::vehicle::battery::BatteryLevel::Ok,
        terminated: false,
    };

    #[test]
    fn outside_the_fence_a_critical_battery_or_a_termination_refuse_arming() {
        let c = Commander::default();
        assert_eq!(c.prearm(&READY), None);
        let out = PrearmInput {
            inside_fence: false,
            ..READY
        };
        assert_eq!(c.prearm(&out), Some("vehicle outside geofence"));
        use crate::vehicle::battery::BatteryLevel as L;
        assert_eq!(
            c.prearm(&PrearmInput {
                battery: L::Low,
                ..READY
            }),
            None
        );
        for b in [L::Critical, L::Emergency] {
            let low = PrearmInput {
                battery: b,
                ..READY
            };
            assert_eq!(c.prearm(&low), Some("battery critically low"));
        }
        let t = PrearmInput {
            terminated: true,
            ..READY
        };
        assert!(c.prearm(&t).is_some_and(|w| w.contains("terminated")));
    }

    #[test]
    fn px4_mode_numbers() {
        assert_eq!(Mode::Mission.custom_mode(), (4 << 16) | (4 << 24));
        assert_eq!(Mode::Offboard.custom_mode(), 6 << 16);
        for m in Mode::ALL {
            let (a, b) = m.px4();
            assert_eq!(Mode::from_px4(a, b), Some(m));
            assert_eq!(Mode::from_custom_mode(m.custom_mode()), Some(m));
        }
        assert_eq!(Mode::from_px4(1, 0), None);
        assert_eq!(Mode::from_px4(4, 9), None);
    }

    #[test]
    fn prearm_refusals() {
        let mut c = Commander::default();
        let no_state = PrearmInput {
            has_state: false,
            ..READY
        };
        assert_eq!(
            c.arm(false, &no_state, SimTime::from_us(0)),
            Err(Refusal::Denied("no state estimate yet".into()))
        );
        let flying = PrearmInput {
            landed: false,
            ..READY
        };
        assert_eq!(
            c.arm(false, &flying, SimTime::from_us(0)),
            Err(Refusal::Denied("not landed".into()))
        );
        c.set_mode(Mode::Mission);
        let empty = PrearmInput {
            mission_loaded: false,
            ..READY
        };
        assert_eq!(
            c.arm(false, &empty, SimTime::from_us(0)),
            Err(Refusal::Denied("no mission".into()))
        );
        assert_eq!(
            c.arm(true, &empty, SimTime::from_us(0)),
            Ok(true),
            "force skips the checks"
        );
        let mut crashed = Commander::default();
        crashed.crashed_now();
        assert_eq!(
            crashed.arm(false, &READY, SimTime::ZERO),
            Err(Refusal::Denied("vehicle crashed".into()))
        );
    }

    #[test]
    fn arming_transitions() {
        let mut c = Commander::default();
        assert_eq!(c.disarm(false, true), Ok(false), "already disarmed");
        assert_eq!(c.arm(false, &READY, SimTime::from_us(7)), Ok(true));
        assert_eq!(
            c.arm(false, &READY, SimTime::from_us(8)),
            Ok(false),
            "already armed"
        );
        assert_eq!(
            c.disarm(false, false),
            Err(Refusal::Denied("not landed".into()))
        );
        assert!(c.armed());
        assert_eq!(c.disarm(true, false), Ok(true), "force disarms in the air");
        assert!(!c.armed());
    }

    #[test]
    fn auto_disarm_after_landing_and_without_takeoff() {
        let mut c = Commander::default();
        c.arm(false, &READY, SimTime::from_us(0)).expect("arms");
        // No take-off within 10 s.
        assert_eq!(
            c.auto_disarm(SimTime::from_us(10_000_000), true, true, 2.0, 10.0),
            None
        );
        assert_eq!(
            c.auto_disarm(SimTime::from_us(10_000_001), true, true, 2.0, 10.0),
            Some(AutoDisarm::NoTakeoff)
        );
        // A flight, then 2 s on the ground.
        c.arm(false, &READY, SimTime::from_us(20_000_000))
            .expect("arms");
        c.note_flight(false, 5.0);
        assert!(c.took_off());
        assert_eq!(
            c.auto_disarm(SimTime::from_us(30_000_000), true, false, 2.0, 10.0),
            None
        );
        assert_eq!(
            c.auto_disarm(SimTime::from_us(31_000_000), false, false, 2.0, 10.0),
            None,
            "bounced"
        );
        assert_eq!(
            c.auto_disarm(SimTime::from_us(32_000_000), true, false, 2.0, 10.0),
            None
        );
        assert_eq!(
            c.auto_disarm(SimTime::from_us(34_000_000), true, false, 2.0, 10.0),
            Some(AutoDisarm::Landed)
        );
    }

    proptest! {
        /// Any sequence of requests keeps the machine consistent: armed only through a
        /// successful arm, never disarmed in the air without force, crashed is forever.
        #[test]
        fn any_request_sequence_is_consistent(ops in proptest::collection::vec((0u8..6, any::<bool>(), any::<bool>()), 0..60)) {
            let mut c = Commander::default();
            let mut t = 0u64;
            for (op, flag, landed) in ops {
                t += 100_000;
                let inp = PrearmInput { landed, mission_loaded: flag, ..READY };
                let was_armed = c.armed();
                match op {
                    0 => { let r = c.arm(flag, &inp, SimTime::from_us(t)); prop_assert!(r.is_err() || c.armed()); }
                    1 => {
                        let r = c.disarm(flag, landed);
                        if was_armed && !flag && !landed { prop_assert!(r.is_err() && c.armed()); }
                    }
                    2 => { c.set_mode(Mode::ALL[usize::from(t as u8) % Mode::ALL.len()]); }
                    3 => { c.crashed_now(); }
                    4 => { c.note_flight(landed, if flag { 5.0 } else { 0.1 }); }
                    _ => { let _ = c.auto_disarm(SimTime::from_us(t), landed, flag, 2.0, 10.0); }
                }
                if c.crashed() {
                    prop_assert!(c.arm(false, &inp, SimTime::from_us(t)).is_err() || c.armed());
                }
                if !was_armed && c.armed() { prop_assert!(op == 0); }
            }
        }
    }
}
