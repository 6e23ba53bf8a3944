//! What a ground station (or the vehicle's own mission) can ask of the vehicle, decoded once
//! at the edge: the link turns COMMAND_LONG / COMMAND_INT, SET_MODE, the mission and
//! parameter protocols and offboard setpoints into these; a mission's DO_ items are the same
//! [`DoCommand`]s. [`super::Vehicle::apply`] answers each with Ok or a [`super::Refusal`].

use mission::items::{AltRef, DoCommand, Item};

use super::commander::Mode;
pub use super::navigator::offboard::OffboardInput;

/// A request to the vehicle.
#[derive(Clone, Debug, PartialEq)]
pub enum VehicleCommand {
    /// COMPONENT_ARM_DISARM param1 = 1 (`force`: the magic param2).
    Arm { force: bool },
    /// COMPONENT_ARM_DISARM param1 = 0.
    Disarm { force: bool },
    /// DO_SET_MODE / SET_MODE.
    SetMode(Mode),
    /// NAV_TAKEOFF to an altitude above mean sea level (`None`: MIS_TAKEOFF_ALT above home).
    Takeoff { alt_amsl_m: Option<f64> },
    /// NAV_LAND here.
    Land,
    /// NAV_RETURN_TO_LAUNCH.
    ReturnToLaunch,
    /// MISSION_START, from item `first` if given.
    StartMission { first: Option<usize> },
    /// MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT.
    SetCurrentItem(usize),
    /// DO_REPOSITION (with its change-mode flag): HOLD at a point; `None` keeps that
    /// coordinate, the cruise speed, the heading.
    Reposition {
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, AltRef)>,
        speed_mps: Option<f64>,
        yaw_rad: Option<f64>,
    },
    /// DO_REPOSITION without its change-mode flag, as PX4's navigator takes it: in HOLD (and
    /// flying, no failsafe acting) the hold point moves there and the mode stays; anywhere
    /// else nothing happens (PX4 keeps it for a later loiter; this drops it).
    MoveHold {
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, AltRef)>,
        speed_mps: Option<f64>,
        yaw_rad: Option<f64>,
    },
    /// The uploaded rally points (none: a clear): where a return may land (RTL_TYPE).
    SetRally(Vec<super::navigator::approach::RallyPoint>),
    /// DO_SET_SERVO, DO_SET_ACTUATOR, DO_GRIPPER, DO_CHANGE_SPEED.
    Do(DoCommand),
    /// A whole new mission (upload) or none (clear), with its plan id
    /// ([`mission::items::plan_id`] of the uploaded items; 0: none).
    SetMission { items: Vec<Item>, plan_id: u32 },
    /// An offboard setpoint: a trajectory (local NED), an attitude or body rates.
    OffboardSetpoint(OffboardInput),
    /// DO_ORBIT: round a circle about a centre (`None`: here), radius signed (positive
    /// clockwise; `None`: the orbit's radius, or 10 m), tangential speed (`None`: the orbit's,
    /// or 1 m/s), ORBIT_YAW_BEHAVIOUR (`None`: front to the centre).
    Orbit {
        radius_m: Option<f64>,
        speed_mps: Option<f64>,
        yaw_behaviour: Option<f64>,
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, AltRef)>,
    },
    /// DO_FIGURE_EIGHT (a fixed wing's): major radius signed (positive: the first loop
    /// clockwise; `None`: 2.5 × the minor), minor radius (`None`: NAV_LOITER_RAD), the major
    /// axis' orientation from north (rad; `None`: 0), the centre (`None`: here).
    FigureEight {
        major_m: Option<f64>,
        minor_m: Option<f64>,
        orientation_rad: Option<f64>,
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, AltRef)>,
    },
    /// DO_SET_HOME: home here (`current`), or at the point given (both coordinates needed).
    SetHome {
        current: bool,
        lat_lon_deg: Option<(f64, f64)>,
        alt: Option<(f64, AltRef)>,
    },
    /// FOLLOW_TARGET: where the target is (AMSL), and its velocity (NED) if it says.
    FollowTarget {
        lat_deg: f64,
        lon_deg: f64,
        alt_amsl_m: f64,
        vel_ned_mps: Option<[f64; 3]>,
    },
    /// Stick positions (MANUAL_CONTROL, RC_CHANNELS_OVERRIDE).
    ManualInput(super::manual::Sticks),
    /// PARAM_SET.
    SetParam { name: String, value: f64 },
    /// A whole new geofence (upload) or none (clear).
    SetFence(mission::fence::Fence),
    /// A ground station's HEARTBEAT arrived (the data link is there).
    GroundHeartbeat,
    /// DO_LAND_START: fly the mission from its DO_LAND_START item, or land here if it has none.
    LandStart,
    /// MAV_CMD_INJECT_FAILURE (with SYS_FAILURE_EN 1; see [`super::failure`]).
    InjectFailure(super::failure::Injection),
    /// PREFLIGHT_REBOOT_SHUTDOWN (reboot the autopilot): the vehicle starts afresh, on the
    /// ground only; what PX4 keeps in storage (parameters, mission, fence) stays.
    Reboot,
}

/// A centre's latitude and longitude, and its altitude (each `None`: where the vehicle is).
pub type PatternCentre = (Option<(f64, f64)>, Option<(f64, AltRef)>);

impl VehicleCommand {
    /// The centre an orbit or a figure eight asked for (`None` in it: here).
    #[must_use]
    pub fn pattern_centre(&self) -> Option<PatternCentre> {
        match self {
            VehicleCommand::Orbit {
                lat_lon_deg, alt, ..
            }
            | VehicleCommand::FigureEight {
                lat_lon_deg, alt, ..
            } => Some((*lat_lon_deg, *alt)),
            _ => None,
        }
    }

    /// Whether it asks for another mode (a user's takeover of a failsafe in force: the mode
    /// commands, take-off, land, return, the mission, a reposition, an orbit).
    #[must_use]
    pub fn changes_mode(&self) -> bool {
        matches!(
            self,
            VehicleCommand::SetMode(_)
                | VehicleCommand::Takeoff { .. }
                | VehicleCommand::Land
                | VehicleCommand::ReturnToLaunch
                | VehicleCommand::StartMission { .. }
                | VehicleCommand::Reposition { .. }
                | VehicleCommand::Orbit { .. }
                | VehicleCommand::FigureEight { .. }
                | VehicleCommand::LandStart
        )
    }
}
