//! The actions a failsafe can fly, and their decoding from PX4's parameters.

/// What a failsafe does, least severe first (the derive's order is the severity).
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Action {
    /// Say so, nothing else.
    Warn,
    /// POSCTL (holds position without sticks): the offboard loss's fallback.
    Position,
    /// ALTCTL: POSCTL's fallback without a position.
    Altitude,
    Hold,
    Return,
    Land,
    /// Land level without a horizontal position (PX4's DESCEND, shown as LAND).
    Descend,
    Disarm,
    /// Motors off, latched until restart (PX4's flight termination).
    Terminate,
}

impl Action {
    /// What it does, for "why: what".
    #[must_use]
    pub fn what(self) -> &'static str {
        match self {
            Action::Warn => "warning",
            Action::Position => "position mode",
            Action::Altitude => "altitude mode",
            Action::Hold => "holding",
            Action::Return => "returning to launch",
            Action::Land => "landing",
            Action::Descend => "descending",
            Action::Disarm => "disarmed",
            Action::Terminate => "flight terminated",
        }
    }

    /// NAV_DLL_ACT: 0 off, 1 hold, 2 return, 3 land, 5 terminate, 6 disarm (4: land, PX4's
    /// removed "data link auto recovery").
    #[must_use]
    pub fn of_datalink(v: u8) -> Action {
        match v {
            0 => Action::Warn,
            1 => Action::Hold,
            2 => Action::Return,
            5 => Action::Terminate,
            6 => Action::Disarm,
            _ => Action::Land,
        }
    }

    /// NAV_RCL_ACT: the same values as NAV_DLL_ACT.
    #[must_use]
    pub fn of_manual_loss(v: u8) -> Action {
        Action::of_datalink(v)
    }

    /// COM_OBL_RC_ACT: 0 position, 1 altitude, 2 manual, 3 return, 4 land, 5 hold,
    /// 6 terminate, 7 disarm. Without sticks (this vehicle's offboard users have none) the
    /// altitude and manual fallbacks fly as position, which holds.
    #[must_use]
    pub fn of_offboard(v: u8) -> Action {
        match v {
            0..=2 => Action::Position,
            3 => Action::Return,
            4 => Action::Land,
            5 => Action::Hold,
            6 => Action::Terminate,
            _ => Action::Disarm,
        }
    }

    /// GF_ACTION: 0 none (no fence), 1 warning, 2 hold, 3 return, 4 terminate, 5 land.
    #[must_use]
    pub fn of_fence(v: u8) -> Option<Action> {
        match v {
            0 => None,
            1 => Some(Action::Warn),
            2 => Some(Action::Hold),
            3 => Some(Action::Return),
            4 => Some(Action::Terminate),
            _ => Some(Action::Land),
        }
    }
}

/// COM_LOW_BAT_ACT, decoded: the action at each battery level.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct BatteryActions {
    pub critical: Action,
    pub emergency: Action,
}

impl BatteryActions {
    /// 0 warn, 1 return (at critical and emergency), 2 land at critical, 3 return at critical
    /// and land at emergency. The low level is always a warning.
    #[must_use]
    pub fn of(v: u8) -> BatteryActions {
        let (critical, emergency) = match v {
            0 => (Action::Warn, Action::Warn),
            1 => (Action::Return, Action::Return),
            3 => (Action::Return, Action::Land),
            _ => (Action::Land, Action::Land),
        };
        BatteryActions {
            critical,
            emergency,
        }
    }
}

/// Every failsafe's action, decoded once from its parameter.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct FailsafeActions {
    /// NAV_DLL_ACT.
    pub data_link: Action,
    /// COM_OBL_RC_ACT.
    pub offboard: Action,
    /// NAV_RCL_ACT.
    pub manual_control: Action,
    /// GF_ACTION (`None`: no fence).
    pub fence: Option<Action>,
    /// COM_LOW_BAT_ACT.
    pub battery: BatteryActions,
    /// The failure detector: terminate unless CBRK_FLIGHTTERM is 121212 (then warn).
    pub attitude: Action,
}

impl FailsafeActions {
    /// From the parameters' values (whole numbers in their ranges: the table checks).
    #[must_use]
    pub fn of(
        nav_dll_act: u8,
        com_obl_rc_act: u8,
        nav_rcl_act: u8,
        gf_action: u8,
        com_low_bat_act: u8,
        flight_termination: bool,
    ) -> FailsafeActions {
        FailsafeActions {
            data_link: Action::of_datalink(nav_dll_act),
            offboard: Action::of_offboard(com_obl_rc_act),
            manual_control: Action::of_manual_loss(nav_rcl_act),
            fence: Action::of_fence(gf_action),
            battery: BatteryActions::of(com_low_bat_act),
            attitude: if flight_termination {
                Action::Terminate
            } else {
                Action::Warn
            },
        }
    }
}
