//! Mission items: the raw form they travel in (MISSION_ITEM_INT's fields, protocol-neutral)
//! and the typed form the navigator flies, with validation that refuses, at upload, anything
//! the vehicle would not fly as written.
//!
//! Supported commands (MAV_CMD numbers): NAV_WAYPOINT 16, NAV_LOITER_UNLIM 17,
//! NAV_LOITER_TURNS 18, NAV_LOITER_TIME 19, NAV_RETURN_TO_LAUNCH 20, NAV_LAND 21,
//! NAV_TAKEOFF 22, NAV_DELAY 93, CONDITION_DELAY 112, DO_JUMP 177, DO_CHANGE_SPEED 178,
//! DO_SET_SERVO 183, DO_SET_ACTUATOR 187, DO_GRIPPER 211; NAV_VTOL_TAKEOFF 84 and NAV_VTOL_LAND
//! 85 as take-off and land, NAV_LOITER_TO_ALT 31 as a waypoint; camera, gimbal and ROI items
//! ([`NOT_ON_THIS_VEHICLE`]) and DO_LAND_START 189 accepted and skipped. Frames: GLOBAL (0, 5: altitude AMSL),
//! GLOBAL_RELATIVE_ALT (3, 6: above home); DO_ and CONDITION_ items also MISSION (2).
//! Positions are degE7 in `x`, `y` for every global frame (as MISSION_ITEM_INT sends them);
//! `x = y = 0` on a navigation item means "here".

/// A mission item as MISSION_ITEM_INT carries it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawItem {
    pub seq: u16,
    pub frame: u8,
    pub command: u16,
    pub current: u8,
    pub autocontinue: u8,
    pub params: [f32; 4],
    pub x: i32,
    pub y: i32,
    pub z: f32,
}

pub use crate::do_command::DoCommand;
pub use crate::plan_id::plan_id;

pub const CMD_NAV_WAYPOINT: u16 = 16;
pub const CMD_NAV_LOITER_UNLIM: u16 = 17;
pub const CMD_NAV_LOITER_TURNS: u16 = 18;
pub const CMD_NAV_LOITER_TIME: u16 = 19;
pub const CMD_NAV_RETURN_TO_LAUNCH: u16 = 20;
pub const CMD_NAV_LAND: u16 = 21;
pub const CMD_NAV_TAKEOFF: u16 = 22;
pub const CMD_NAV_DELAY: u16 = 93;
pub const CMD_CONDITION_DELAY: u16 = 112;
pub const CMD_DO_JUMP: u16 = 177;
pub const CMD_DO_CHANGE_SPEED: u16 = 178;
pub const CMD_DO_SET_SERVO: u16 = 183;
pub const CMD_DO_SET_ACTUATOR: u16 = 187;
pub const CMD_DO_GRIPPER: u16 = 211;
pub const CMD_NAV_LOITER_TO_ALT: u16 = 31;
pub const CMD_NAV_VTOL_TAKEOFF: u16 = 84;
pub const CMD_NAV_VTOL_LAND: u16 = 85;
pub const CMD_DO_VTOL_TRANSITION: u16 = 3000;
pub const CMD_DO_LAND_START: u16 = 189;

/// Items PX4 accepts in a multicopter's mission for equipment this vehicle does not have
/// (cameras, gimbals, regions of interest, a parachute, a winch) or for forward flight: they
/// are accepted at upload and skipped in flight, said once ([`Item::Skipped`]).
pub const NOT_ON_THIS_VEHICLE: &[(u16, &str)] = &[
    (80, "region of interest"),
    (195, "region of interest"),
    (196, "region of interest"),
    (197, "region of interest"),
    (201, "region of interest"),
    (200, "camera"),
    (202, "camera"),
    (203, "camera"),
    (206, "camera"),
    (214, "camera"),
    (530, "camera"),
    (531, "camera"),
    (532, "camera"),
    (2000, "camera"),
    (2001, "camera"),
    (2003, "camera"),
    (2500, "camera"),
    (2501, "camera"),
    (204, "gimbal"),
    (205, "gimbal"),
    (1000, "gimbal"),
    (1001, "gimbal"),
    (208, "parachute"),
    (212, "autotune"),
    (42600, "winch"),
];

/// What an altitude is measured from.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum AltRef {
    Amsl,
    Home,
}

/// A global position; `None` latitude/longitude means "where the vehicle is".
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Target {
    pub lat_lon_deg: Option<(f64, f64)>,
    pub alt_m: f64,
    pub alt_ref: AltRef,
}

/// A typed mission item.
#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Takeoff {
        target: Target,
    },
    Waypoint {
        target: Target,
        hold_s: f64,
        accept_m: Option<f64>,
    },
    LoiterTime {
        target: Target,
        time_s: f64,
    },
    LoiterTurns {
        target: Target,
        turns: f64,
        radius_m: f64,
        clockwise: bool,
    },
    LoiterUnlim {
        target: Target,
    },
    Land {
        target: Target,
    },
    /// NAV_VTOL_TAKEOFF: climb as a multicopter, then transition to forward flight.
    VtolTakeoff {
        target: Target,
    },
    /// NAV_VTOL_LAND: (in forward flight) to the point, back transition, land.
    VtolLand {
        target: Target,
    },
    ReturnToLaunch,
    Delay {
        seconds: f64,
    },
    ConditionDelay {
        seconds: f64,
    },
    Jump {
        target_seq: u16,
        repeat: i32,
    },
    /// A DO_ command: acts at once, then the mission goes on.
    Do(DoCommand),
    /// An item for something this vehicle does not have ([`NOT_ON_THIS_VEHICLE`]), or a marker
    /// (DO_LAND_START): passed over in flight; `what` is said once, `None` passes silently.
    Skipped {
        command: u16,
        what: Option<&'static str>,
    },
}

/// Why an item is refused (the MAV_MISSION_RESULT to answer).
#[derive(Copy, Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ItemError {
    #[error("command {0} is not supported")]
    Unsupported(u16),
    #[error("frame {0} is not supported for this command")]
    UnsupportedFrame(u8),
    /// Parameter 1-7 (5, 6, 7 are x, y, z).
    #[error("parameter {0} is out of range")]
    InvalidParam(u8),
    #[error("sequence: {0}")]
    InvalidSequence(u16),
}

/// Whether `command` is an item passed over in flight, and what to say of it
/// ([`Item::Skipped`]): `Some(None)` for the DO_LAND_START marker.
fn skipped(command: u16) -> Option<Option<&'static str>> {
    if command == CMD_DO_LAND_START {
        return Some(None);
    }
    NOT_ON_THIS_VEHICLE
        .iter()
        .find(|(c, _)| *c == command)
        .map(|(_, w)| Some(*w))
}

fn p(v: f32) -> Option<f64> {
    let v = f64::from(v);
    v.is_finite().then_some(v)
}

impl RawItem {
    fn target(&self) -> Result<Target, ItemError> {
        let alt_ref = match self.frame {
            0 | 5 => AltRef::Amsl,
            3 | 6 => AltRef::Home,
            f => return Err(ItemError::UnsupportedFrame(f)),
        };
        let lat_lon_deg = if self.x == 0 && self.y == 0 {
            None
        } else {
            let (lat, lon) = (f64::from(self.x) * 1e-7, f64::from(self.y) * 1e-7);
            if !(-90.0..=90.0).contains(&lat) {
                return Err(ItemError::InvalidParam(5));
            }
            if !(-180.0..=180.0).contains(&lon) {
                return Err(ItemError::InvalidParam(6));
            }
            Some((lat, lon))
        };
        let alt_m = p(self.z).ok_or(ItemError::InvalidParam(7))?;
        if alt_m.abs() > 1e5 {
            return Err(ItemError::InvalidParam(7));
        }
        Ok(Target {
            lat_lon_deg,
            alt_m,
            alt_ref,
        })
    }

    fn do_frame(&self) -> Result<(), ItemError> {
        if matches!(self.frame, 0 | 2 | 3 | 5 | 6) {
            Ok(())
        } else {
            Err(ItemError::UnsupportedFrame(self.frame))
        }
    }

    /// DO_JUMP: to item param 1, param 2 more times (-1: for ever).
    fn jump(&self) -> Result<Item, ItemError> {
        self.do_frame()?;
        let [p1, p2, _, _] = self.params;
        let t = p(p1).filter(|t| *t >= 0.0 && t.fract() == 0.0 && *t < 65535.0);
        let r = p(p2).filter(|r| *r >= -1.0 && r.fract() == 0.0 && *r < 1e6);
        Ok(Item::Jump {
            target_seq: t.ok_or(ItemError::InvalidParam(1))? as u16,
            repeat: r.ok_or(ItemError::InvalidParam(2))? as i32,
        })
    }

    /// NAV_VTOL_TAKEOFF (up as a multicopter, then the front transition) or NAV_VTOL_LAND
    /// (in forward flight: to the point, the back transition, then down).
    fn vtol_item(&self) -> Result<Item, ItemError> {
        let target = self.target()?;
        Ok(if self.command == CMD_NAV_VTOL_TAKEOFF {
            Item::VtolTakeoff { target }
        } else {
            Item::VtolLand { target }
        })
    }

    /// The typed item, or why not.
    pub fn decode(&self) -> Result<Item, ItemError> {
        let [p1, p2, p3, p4] = self.params;
        let nonneg = |v: f32, n: u8, max: f64| -> Result<f64, ItemError> {
            match p(v) {
                None => Ok(0.0),
                Some(x) if (0.0..=max).contains(&x) => Ok(x),
                Some(_) => Err(ItemError::InvalidParam(n)),
            }
        };
        let _ = p4;
        Ok(match self.command {
            CMD_NAV_TAKEOFF => Item::Takeoff {
                target: self.target()?,
            },
            CMD_NAV_VTOL_TAKEOFF | CMD_NAV_VTOL_LAND => self.vtol_item()?,
            // A multicopter goes to the point at that altitude.
            CMD_NAV_LOITER_TO_ALT => Item::Waypoint {
                target: self.target()?,
                hold_s: 0.0,
                accept_m: None,
            },
            CMD_NAV_WAYPOINT => Item::Waypoint {
                target: self.target()?,
                hold_s: nonneg(p1, 1, 1e5)?,
                accept_m: match p(p2) {
                    Some(a) if a > 0.0 && a <= 1e4 => Some(a),
                    None | Some(0.0) => None,
                    Some(_) => return Err(ItemError::InvalidParam(2)),
                },
            },
            CMD_NAV_LOITER_TIME => Item::LoiterTime {
                target: self.target()?,
                time_s: nonneg(p1, 1, 1e6)?,
            },
            CMD_NAV_LOITER_TURNS => {
                let turns = p(p1)
                    .filter(|t| *t > 0.0 && *t <= 1e4)
                    .ok_or(ItemError::InvalidParam(1))?;
                let r = p(p3).unwrap_or(10.0);
                if r == 0.0 || r.abs() > 1e4 {
                    return Err(ItemError::InvalidParam(3));
                }
                Item::LoiterTurns {
                    target: self.target()?,
                    turns,
                    radius_m: r.abs(),
                    clockwise: r > 0.0,
                }
            }
            CMD_NAV_LOITER_UNLIM => Item::LoiterUnlim {
                target: self.target()?,
            },
            CMD_NAV_LAND => Item::Land {
                target: self.target()?,
            },
            other if let Some(what) = skipped(other) => {
                self.do_frame()?;
                Item::Skipped {
                    command: other,
                    what,
                }
            }
            CMD_NAV_RETURN_TO_LAUNCH => Item::ReturnToLaunch,
            CMD_NAV_DELAY => {
                self.do_frame()?;
                Item::Delay {
                    seconds: nonneg(p1, 1, 1e6)?,
                }
            }
            CMD_CONDITION_DELAY => {
                self.do_frame()?;
                Item::ConditionDelay {
                    seconds: nonneg(p1, 1, 1e6)?,
                }
            }
            CMD_DO_JUMP => self.jump()?,
            other if DoCommand::handles(other) => {
                self.do_frame()?;
                match DoCommand::decode(other, self.params.map(p))? {
                    Some(d) => Item::Do(d),
                    None => return Err(ItemError::Unsupported(other)),
                }
            }
            other => return Err(ItemError::Unsupported(other)),
        })
    }
}

/// Checks a whole mission: every item decodes, sequence numbers are 0..n in order, jump
/// targets exist, no endless jump loop lacks a navigation item. Returns the typed items, or the first bad item's seq and why.
pub fn validate(raw: &[RawItem]) -> Result<Vec<Item>, (u16, ItemError)> {
    let mut items = Vec::with_capacity(raw.len());
    for (i, r) in raw.iter().enumerate() {
        if usize::from(r.seq) != i {
            return Err((r.seq, ItemError::InvalidSequence(r.seq)));
        }
        items.push(r.decode().map_err(|e| (r.seq, e))?);
    }
    for (i, it) in items.iter().enumerate() {
        if let Item::Jump { target_seq, repeat } = it {
            let t = usize::from(*target_seq);
            if t >= items.len() || t == i {
                return Err((i as u16, ItemError::InvalidParam(1)));
            }
            // An endless loop back over DO items and jumps only would hold the vehicle where
            // it is for ever, saying nothing: refused (a finite one runs its DO items again).
            let only_do = items[t..i]
                .iter()
                .all(|x| matches!(x, Item::Do(_) | Item::Jump { .. } | Item::Skipped { .. }));
            if *repeat < 0 && t < i && only_do {
                return Err((i as u16, ItemError::InvalidParam(2)));
            }
        }
    }
    Ok(items)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A raw item at seq 0 (the plan id's tests use it too).
    pub(crate) fn raw(
        command: u16,
        frame: u8,
        params: [f32; 4],
        x: i32,
        y: i32,
        z: f32,
    ) -> RawItem {
        RawItem {
            seq: 0,
            frame,
            command,
            current: 0,
            autocontinue: 1,
            params,
            x,
            y,
            z,
        }
    }

    #[test]
    fn decodes_the_release_forms() {
        let servo = raw(183, 2, [9.0, 1900.0, 0.0, 0.0], 0, 0, 0.0).decode();
        assert_eq!(
            servo,
            Ok(Item::Do(DoCommand::SetServo {
                output: 9,
                pwm_us: 1900
            }))
        );
        let grip = raw(211, 2, [2.0, 0.0, 0.0, 0.0], 0, 0, 0.0).decode();
        assert_eq!(
            grip,
            Ok(Item::Do(DoCommand::Gripper {
                instance: 2,
                release: true
            }))
        );
        let wp = raw(
            16,
            3,
            [2.0, 0.0, 0.0, f32::NAN],
            473_977_420,
            85_455_940,
            20.0,
        )
        .decode();
        let Ok(Item::Waypoint {
            target,
            hold_s,
            accept_m,
        }) = wp
        else {
            panic!("{wp:?}")
        };
        assert_eq!(
            (hold_s, accept_m, target.alt_ref),
            (2.0, None, AltRef::Home)
        );
        assert!((target.lat_lon_deg.expect("pos").0 - 47.397742).abs() < 1e-9);
    }

    #[test]
    fn takes_what_px4_takes_and_skips_what_is_not_here() {
        // MAVSDK's gimbal items, a camera shot, a ROI: accepted, passed over in flight.
        for c in [1000u16, 1001, 2000, 201, 205] {
            let it = raw(c, 2, [0.0; 4], 0, 0, 0.0).decode();
            assert!(
                matches!(it, Ok(Item::Skipped { command, what: Some(_) }) if command == c),
                "{c}: {it:?}"
            );
        }
        assert!(matches!(
            raw(189, 2, [0.0; 4], 0, 0, 0.0).decode(),
            Ok(Item::Skipped { what: None, .. })
        ));
        // VTOL take-off, landing and transitions; loiter-to-altitude as a waypoint.
        assert!(matches!(
            raw(84, 3, [0.0; 4], 0, 0, 10.0).decode(),
            Ok(Item::VtolTakeoff { .. })
        ));
        assert!(matches!(
            raw(85, 3, [0.0; 4], 0, 0, 0.0).decode(),
            Ok(Item::VtolLand { .. })
        ));
        for (state, fw) in [(4.0, true), (3.0, false)] {
            assert_eq!(
                raw(3000, 2, [state, 0.0, 0.0, 0.0], 0, 0, 0.0).decode(),
                Ok(Item::Do(DoCommand::VtolTransition { to_fixed_wing: fw }))
            );
        }
        assert_eq!(
            raw(3000, 2, [1.0, 0.0, 0.0, 0.0], 0, 0, 0.0).decode(),
            Err(ItemError::InvalidParam(1))
        );
        assert!(matches!(
            raw(31, 3, [0.0; 4], 1, 1, 10.0).decode(),
            Ok(Item::Waypoint { hold_s: 0.0, .. })
        ));
        // A skipped item still needs a frame a DO item may have.
        assert_eq!(
            raw(1000, 1, [0.0; 4], 0, 0, 0.0).decode(),
            Err(ItemError::UnsupportedFrame(1))
        );
    }

    #[test]
    fn refuses_what_it_would_not_fly() {
        assert_eq!(
            raw(179, 3, [0.0; 4], 0, 0, 10.0).decode(),
            Err(ItemError::Unsupported(179))
        );
        assert_eq!(
            raw(16, 1, [0.0; 4], 0, 0, 10.0).decode(),
            Err(ItemError::UnsupportedFrame(1))
        );
        assert_eq!(
            raw(16, 3, [0.0; 4], 0, 0, f32::NAN).decode(),
            Err(ItemError::InvalidParam(7))
        );
        assert_eq!(
            raw(16, 3, [0.0; 4], 950_000_000, 0, 1.0).decode(),
            Err(ItemError::InvalidParam(5))
        );
        assert_eq!(
            raw(183, 2, [17.0, 1900.0, 0.0, 0.0], 0, 0, 0.0).decode(),
            Err(ItemError::InvalidParam(1))
        );
        assert_eq!(
            raw(183, 2, [9.0, 9000.0, 0.0, 0.0], 0, 0, 0.0).decode(),
            Err(ItemError::InvalidParam(2))
        );
        assert_eq!(
            raw(18, 3, [0.0, 0.0, 5.0, 0.0], 0, 0, 5.0).decode(),
            Err(ItemError::InvalidParam(1))
        );
    }

    #[test]
    fn validates_sequence_and_jumps() {
        let mut a = raw(22, 3, [0.0; 4], 0, 0, 10.0);
        let mut b = raw(177, 2, [0.0, 1.0, 0.0, 0.0], 0, 0, 0.0);
        b.seq = 1;
        assert!(validate(&[a, b]).is_ok());
        b.params[0] = 5.0;
        assert_eq!(validate(&[a, b]), Err((1, ItemError::InvalidParam(1))));
        a.seq = 3;
        assert_eq!(validate(&[a]), Err((3, ItemError::InvalidSequence(3))));
        // DO_SET_SERVO then DO_JUMP back to it for ever: no navigation item in the loop.
        let servo = raw(183, 2, [9.0, 1900.0, 0.0, 0.0], 0, 0, 0.0);
        let mut endless = raw(177, 2, [0.0, -1.0, 0.0, 0.0], 0, 0, 0.0);
        endless.seq = 1;
        assert_eq!(
            validate(&[servo, endless]),
            Err((1, ItemError::InvalidParam(2)))
        );
        let mut twice = endless;
        twice.params[1] = 1.0;
        assert!(validate(&[servo, twice]).is_ok(), "a finite loop is fine");
        // With a waypoint in the loop, endless is a patrol: fine.
        let wp = raw(16, 3, [0.0; 4], 473_977_420, 85_455_940, 10.0);
        let mut back = endless;
        back.seq = 2;
        let mut wp1 = wp;
        wp1.seq = 1;
        assert!(validate(&[servo, wp1, back]).is_ok());
    }
}
