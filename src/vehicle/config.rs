//! The vehicle's configuration ([`Config`]): the parameter table ([`crate::params`],
//! re-exported here for the vehicle's users) and the typed figures the core reads while it
//! flies ([`VehicleParams`]), decoded once from it and again only when a parameter changes.

use super::navigator::NavLimits;

pub use crate::params::{PARAMS, ParamDef, ParamError, ParamKind, Params};

/// The geofence's limits (its action, GF_ACTION, is [`VehicleParams::failsafe`]'s `fence`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FenceParams {
    /// 0: no limit.
    pub max_hor_m: f64,
    pub max_ver_m: f64,
}

/// The failure detector's limits (0 rad: that axis off).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FailureParams {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub roll_for_us: u64,
    pub pitch_for_us: u64,
    /// SYS_FAILURE_EN: failures may be injected.
    pub injection_enabled: bool,
}

/// The parameter table and its typed reading, always in step: a change that does not decode
/// leaves both as they were.
#[derive(Clone, Debug)]
pub struct Config {
    table: Params,
    typed: VehicleParams,
}

impl Config {
    /// The table's typed reading, or why it has none.
    pub fn new(table: Params) -> Result<Config, ParamError> {
        let typed = VehicleParams::from_params(&table)?;
        Ok(Config { table, typed })
    }

    /// The parameter table.
    #[must_use]
    pub fn table(&self) -> &Params {
        &self.table
    }

    /// The typed figures.
    #[must_use]
    pub fn typed(&self) -> &VehicleParams {
        &self.typed
    }

    /// This configuration with `name` set to `value`, or why not (a parameter that does not
    /// exist, a value out of its range, a table that does not decode).
    pub fn with(&self, name: &str, value: f64) -> Result<Config, ParamError> {
        let mut table = self.table.clone();
        table.set(name, value)?;
        Config::new(table)
    }
}

/// The parameters the vehicle core reads while it flies, looked up once from the table and
/// again only when a parameter changes. Where one parameter limits another, the limit is
/// applied here and said in [`VehicleParams::notes`], never silently.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleParams {
    /// Weight the controllers compensate: VEH_MASS × VEH_GRAVITY.
    pub hover_thrust_n: f64,
    /// That weight as a fraction (0-1) of the rotors' largest collective thrust,
    /// 4 · ROT_K · ROT_W_MAX²: what a normalised thrust holds the nominal vehicle up with.
    pub hover_fraction: f64,
    pub rotor_speed_max_radps: f64,
    pub idle_radps: f64,
    pub disarm_land_s: f64,
    pub disarm_preflight_s: f64,
    pub offboard_loss_us: u64,
    /// Data-link loss: the timeout (its action is in `failsafe`).
    pub datalink_loss_us: u64,
    /// COM_FAIL_ACT_T, µs.
    pub action_delay_us: u64,
    pub takeoff_alt_m: f64,
    pub rtl_return_alt_m: f64,
    pub fence: FenceParams,
    pub battery: super::sensing::battery::BatteryParams,
    pub manual: super::manual::ManualParams,
    /// SIM_BAT_CHARGE: the pack's charge at start.
    pub battery_start: f64,
    /// Every failsafe's action (NAV_DLL_ACT, COM_OBL_RC_ACT, NAV_RCL_ACT, GF_ACTION,
    /// COM_LOW_BAT_ACT, CBRK_FLIGHTTERM), decoded once.
    pub failsafe: super::failsafe::FailsafeActions,
    pub failure: FailureParams,
    /// Farthest first waypoint from the vehicle a mission may have, m (0: no check).
    pub mission_first_wp_max_m: f64,
    /// MIS_TKO_LAND_REQ.
    pub mission_takeoff_land_req: u8,
    pub nav: NavLimits,
    /// Servo outputs of payload stations 1 and 2 (DO_GRIPPER instances 1 and 2) and the PWM
    /// that releases them (`PLD_REL_PWM`): the release model's, as the payloads need them.
    pub payload_outputs: super::payload::PayloadOutputs,
    /// The release model: the take-off vehicle, its stations and the release threshold, read
    /// once; the mass properties after any set of releases.
    pub release: crate::control::release::ReleaseModel,
    /// `PLD_FF_EN`: the fixed-wing loops' release trim (ours, whichever multicopter
    /// controller flies).
    pub release_ff: bool,
    /// A fed-forward release's servo waits this long in the air (`PLD_FF_LEAD`), s.
    pub release_lead_s: f64,
    /// What was limited by another parameter, one sentence each.
    pub notes: Vec<String>,
}

/// Every failsafe's action from its parameter.
fn failsafe_actions(p: &Params) -> Result<super::failsafe::FailsafeActions, ParamError> {
    Ok(super::failsafe::FailsafeActions::of(
        p.get("NAV_DLL_ACT")? as u8,
        p.get("COM_OBL_RC_ACT")? as u8,
        p.get("NAV_RCL_ACT")? as u8,
        p.get("GF_ACTION")? as u8,
        p.get("COM_LOW_BAT_ACT")? as u8,
        p.get("CBRK_FLIGHTTERM")? != 121_212.0,
    ))
}

/// `name`, at least `limit` (said in `notes` when it is limited).
fn at_least(
    p: &Params,
    name: &str,
    limit: &str,
    notes: &mut Vec<String>,
) -> Result<f64, ParamError> {
    let (v, min) = (p.get(name)?, p.get(limit)?);
    if v < min {
        notes.push(format!("{name} {v} raised to {limit} {min}"));
    }
    Ok(v.max(min))
}

impl VehicleParams {
    /// From the table (every name is in it: an error here is a bug in the table).
    pub fn from_params(p: &Params) -> Result<VehicleParams, ParamError> {
        let mut notes = Vec::new();
        let mut at_most = |name: &str, limit: &str| -> Result<f64, ParamError> {
            let (v, max) = (p.get(name)?, p.get(limit)?);
            if v > max {
                notes.push(format!("{name} {v} limited to {limit} {max}"));
            }
            Ok(v.min(max))
        };
        let nav = NavLimits {
            cruise_mps: p.get("MPC_XY_CRUISE")?,
            up_mps: at_most("MPC_Z_V_AUTO_UP", "MPC_Z_VEL_MAX_UP")?,
            down_mps: at_most("MPC_Z_V_AUTO_DN", "MPC_Z_VEL_MAX_DN")?,
            land_mps: p.get("MPC_LAND_SPEED")?,
            accept_m: p.get("NAV_ACC_RAD")?,
            mc_alt_accept_m: p.get("NAV_MC_ALT_RAD")?,
            fw_alt_accept_m: p.get("NAV_FW_ALT_RAD")?,
            rtl_descend_alt_m: p.get("RTL_DESCEND_ALT")?,
            rtl_land_delay_s: p.get("RTL_LAND_DELAY")?,
            rtl_type: p.get("RTL_TYPE")? as u8,
            rtl_cone_deg: p.get("RTL_CONE_ANG")?,
            rtl_min_dist_m: p.get("RTL_MIN_DIST")?,
            rtl_approach_force: p.get("RTL_APPR_FORCE")? == 1.0,
            loiter_mps: p.get("NAV_LOITER_SPD")?,
            loiter_radius_m: p.get("NAV_LOITER_RAD")?,
            follow: super::navigator::follow::FollowParams::from_params(p)?,
        };
        let crit = at_most("BAT_CRIT_THR", "BAT_LOW_THR")?;
        let emergency = p.get("BAT_EMERGEN_THR")?;
        if emergency > crit {
            notes.push(format!(
                "BAT_EMERGEN_THR {emergency} limited to BAT_CRIT_THR {crit}"
            ));
        }
        let battery = super::sensing::battery::BatteryParams {
            cells: p.get("BAT1_N_CELLS")? as u8,
            v_empty: p.get("BAT1_V_EMPTY")?,
            v_charged: at_least(p, "BAT1_V_CHARGED", "BAT1_V_EMPTY", &mut notes)?,
            capacity_mah: p.get("BAT1_CAPACITY")?,
            hover_w: p.get("SIM_BAT_HOVER_W")?,
            rotor_b: p.get("ROT_B")?,
            motor_efficiency: p.get("SIM_BAT_MOT_EFF")?,
            low: p.get("BAT_LOW_THR")?,
            critical: crit,
            emergency: emergency.min(crit),
        };
        let failure = FailureParams {
            roll_rad: p.get("FD_FAIL_R")?.to_radians(),
            pitch_rad: p.get("FD_FAIL_P")?.to_radians(),
            roll_for_us: (p.get("FD_FAIL_R_TTRI")? * 1e6) as u64,
            pitch_for_us: (p.get("FD_FAIL_P_TTRI")? * 1e6) as u64,
            injection_enabled: p.get("SYS_FAILURE_EN")? == 1.0,
        };
        let release = crate::control::release::ReleaseModel::from_params(p)?;
        let hover_thrust_n = p.get("VEH_MASS")? * p.get("VEH_GRAVITY")?;
        let max_thrust_n = 4.0 * p.get("ROT_K")? * p.get("ROT_W_MAX")?.powi(2);
        let hover_fraction = (hover_thrust_n / max_thrust_n).clamp(0.0, 1.0);
        Ok(VehicleParams {
            hover_thrust_n,
            hover_fraction,
            rotor_speed_max_radps: p.get("ROT_W_MAX")?,
            idle_radps: p.get("ROT_W_IDLE")?,
            disarm_land_s: p.get("COM_DISARM_LAND")?,
            disarm_preflight_s: p.get("COM_DISARM_PRFLT")?,
            offboard_loss_us: (p.get("COM_OF_LOSS_T")? * 1e6) as u64,
            datalink_loss_us: (p.get("COM_DL_LOSS_T")? * 1e6) as u64,
            action_delay_us: (p.get("COM_FAIL_ACT_T")? * 1e6) as u64,
            takeoff_alt_m: p.get("MIS_TAKEOFF_ALT")?,
            rtl_return_alt_m: p.get("RTL_RETURN_ALT")?,
            mission_first_wp_max_m: p.get("MIS_DIST_1WP")?,
            mission_takeoff_land_req: p.get("MIS_TKO_LAND_REQ")? as u8,
            failsafe: failsafe_actions(p)?,
            fence: FenceParams {
                max_hor_m: p.get("GF_MAX_HOR_DIST")?,
                max_ver_m: p.get("GF_MAX_VER_DIST")?,
            },
            battery,
            manual: super::manual::ManualParams::from_params(p, hover_fraction)?,
            battery_start: p.get("SIM_BAT_CHARGE")?,
            failure,
            nav,
            payload_outputs: super::payload::PayloadOutputs::of(&release),
            release,
            release_ff: p.get("PLD_FF_EN")? == 1.0,
            release_lead_s: p.get("PLD_FF_LEAD")?,
            notes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_is_read_at_once_and_a_bad_one_changes_nothing() {
        let c = Config::new(Params::default()).expect("defaults");
        let landed = c.with("COM_DISARM_LAND", 5.0).expect("in range");
        assert_eq!(landed.table().get("COM_DISARM_LAND").ok(), Some(5.0));
        assert_eq!(landed.typed().disarm_land_s, 5.0);
        assert!(c.with("COM_DISARM_LAND", 1e9).is_err());
        assert!(c.with("NO_SUCH_PARAM", 1.0).is_err());
        assert_eq!(
            c.typed(),
            &VehicleParams::from_params(&Params::default()).expect("defaults")
        );
    }

    #[test]
    fn table_is_well_formed() {
        let mut names = std::collections::BTreeSet::new();
        for p in PARAMS {
            assert!(p.name.len() <= 16, "{} is longer than 16", p.name);
            assert!(names.insert(p.name), "{} twice", p.name);
            assert!(
                p.min <= p.default && p.default <= p.max,
                "{} default out of range",
                p.name
            );
            assert!(!p.doc.is_empty());
            if p.kind == ParamKind::Int {
                assert_eq!(p.default.fract(), 0.0);
            }
        }
    }

    #[test]
    fn set_checks_range_and_kind() {
        let mut p = Params::default();
        assert_eq!(p.get("PAP_POS_P"), Ok(25.0));
        p.set("PAP_POS_P", 30.0).expect("in range");
        assert_eq!(p.get("PAP_POS_P"), Ok(30.0));
        assert!(matches!(
            p.set("PAP_POS_P", -1.0),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set("PAP_POS_P", f64::NAN),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            p.set("CTL_TYPE", 0.5),
            Err(ParamError::NotInteger { .. })
        ));
        assert!(matches!(p.set("NOPE", 1.0), Err(ParamError::Unknown(_))));
        assert_eq!(p.get("PAP_POS_P"), Ok(30.0));
    }

    #[test]
    fn typed_parameters_say_what_limits_them() {
        let mut p = Params::default();
        let v = VehicleParams::from_params(&p).expect("defaults");
        assert!(v.notes.is_empty(), "{:?}", v.notes);
        assert_eq!((v.nav.up_mps, v.nav.down_mps), (2.0, 1.5));
        assert!((v.hover_thrust_n - 36.47 * 9.81).abs() < 1e-12);
        p.set("MPC_Z_V_AUTO_UP", 5.0).expect("in range");
        let v = VehicleParams::from_params(&p).expect("valid");
        assert_eq!(v.nav.up_mps, 3.0);
        assert_eq!(
            v.notes,
            vec!["MPC_Z_V_AUTO_UP 5 limited to MPC_Z_VEL_MAX_UP 3".to_string()]
        );
    }
}
