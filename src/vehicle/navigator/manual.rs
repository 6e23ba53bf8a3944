//! Manual flight, as PX4 flies its sticks: MANUAL_CONTROL (x pitch, y roll, r yaw in
//! ±1000, z throttle 0-1000 with 500 centred) or RC_CHANNELS_OVERRIDE (channels 1-4 roll,
//! pitch, throttle, yaw in 1000-2000 µs, PX4's default RC_MAP) become [`Sticks`], each in
//! ±1 (throttle 0 centred).
//!
//! - POSCTL: pitch/roll fly a horizontal velocity up to `MPC_VEL_MANUAL` (turned by the
//!   heading), the throttle a climb/descent rate up to `MPC_Z_VEL_MAX_UP`/`_DN`, yaw a yaw
//!   rate up to `MPC_MAN_Y_MAX`; each through PX4's dead zone (`MAN_DEADZONE`) and expo
//!   (`MPC_XY_MAN_EXPO`, `MPC_Z_MAN_EXPO`, `MPC_YAW_EXPO`). Centred, an axis brakes and then
//!   holds where it stopped. With no sticks ever received it holds where it is.
//! - ALTCTL: vertical and yaw as POSCTL; pitch/roll ask for a horizontal acceleration
//!   `g tan(MPC_MAN_TILT_MAX)` at full stick (PX4's tilt from the sticks), nothing holds the
//!   horizontal position.
//! - STABILIZED: pitch/roll set the tilt (full stick `MPC_MAN_TILT_MAX`), yaw the yaw rate,
//!   the throttle the thrust through PX4's curve (`MPC_THR_CURVE` 0): the bottom is
//!   `MPC_MANTHR_MIN`, the centre the hover thrust, the top `MPC_THR_MAX`.
//! - Loss: sticks that were coming and stop for `COM_RC_LOSS_T` (sim time) are lost:
//!   `NAV_RCL_ACT` in any mode but those `COM_RCL_EXCEPT` exempts (bit 0 mission, 1 hold,
//!   2 offboard), and not while already returning or landing; lost sticks read centred.

use nalgebra::{UnitQuaternion, Vector2, Vector3};

use crate::control::{Setpoint, Target, VehicleState, wrap_pi};
use crate::params::{ParamError, Params};
use crate::time::SimTime;
use crate::vehicle::Mode;
use crate::vehicle::failsafe::{Action, DataLink, LinkChange};

/// Below this speed a centred axis stops braking and holds its position, m/s.
const HOLD_SPEED_XY_MPS: f64 = 0.3;
const HOLD_SPEED_Z_MPS: f64 = 0.2;

/// Stick positions, each in −1..=1; throttle 0 is centred.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Sticks {
    /// Right is positive.
    pub roll: f64,
    /// Forward is positive.
    pub pitch: f64,
    /// Clockwise (nose right) is positive.
    pub yaw: f64,
    /// Up is positive.
    pub throttle: f64,
}

impl Sticks {
    /// MANUAL_CONTROL's axes; INT16_MAX marks an axis not given (read as centred).
    #[must_use]
    pub fn from_manual_control(x: i16, y: i16, z: i16, r: i16) -> Sticks {
        let axis = |v: i16, centre: f64, scale: f64| {
            if v == i16::MAX {
                0.0
            } else {
                ((f64::from(v) - centre) / scale).clamp(-1.0, 1.0)
            }
        };
        Sticks {
            roll: axis(y, 0.0, 1000.0),
            pitch: axis(x, 0.0, 1000.0),
            yaw: axis(r, 0.0, 1000.0),
            throttle: axis(z, 500.0, 500.0),
        }
    }

    /// RC_CHANNELS_OVERRIDE's channels 1-4 (roll, pitch, throttle, yaw, µs); 0 (release) and
    /// UINT16_MAX (ignore) read as centred. `None` when none of the four is given.
    #[must_use]
    pub fn from_rc_channels(ch: [u16; 4]) -> Option<Sticks> {
        let given = |c: u16| c != 0 && c != u16::MAX;
        if !ch.iter().any(|&c| given(c)) {
            return None;
        }
        let axis = |c: u16| {
            if given(c) {
                ((f64::from(c) - 1500.0) / 500.0).clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        Some(Sticks {
            roll: axis(ch[0]),
            pitch: axis(ch[1]),
            throttle: axis(ch[2]),
            yaw: axis(ch[3]),
        })
    }
}

/// What the manual modes read from the parameters.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ManualParams {
    pub vel_xy_mps: f64,
    pub vel_up_mps: f64,
    pub vel_down_mps: f64,
    pub tilt_max_rad: f64,
    pub yaw_rate_max_rps: f64,
    pub deadzone: f64,
    pub xy_expo: f64,
    pub z_expo: f64,
    pub yaw_expo: f64,
    pub thrust_min: f64,
    pub thrust_max: f64,
    /// The hover thrust as a fraction of the rotors' largest (4 ROT_K ROT_W_MAX²).
    pub thrust_hover: f64,
    pub gravity_mps2: f64,
    pub loss_us: u64,
    pub loss_except: u8,
}

impl ManualParams {
    /// `hover_fraction`: [`super::config::VehicleParams::hover_fraction`].
    pub fn from_params(p: &Params, hover_fraction: f64) -> Result<ManualParams, ParamError> {
        let thrust_max = p.get("MPC_THR_MAX")?;
        let thrust_min = p.get("MPC_MANTHR_MIN")?.min(thrust_max);
        Ok(ManualParams {
            vel_xy_mps: p.get("MPC_VEL_MANUAL")?,
            vel_up_mps: p.get("MPC_Z_VEL_MAX_UP")?,
            vel_down_mps: p.get("MPC_Z_VEL_MAX_DN")?,
            tilt_max_rad: p.get("MPC_MAN_TILT_MAX")?.to_radians(),
            yaw_rate_max_rps: p.get("MPC_MAN_Y_MAX")?.to_radians(),
            deadzone: p.get("MAN_DEADZONE")?,
            xy_expo: p.get("MPC_XY_MAN_EXPO")?,
            z_expo: p.get("MPC_Z_MAN_EXPO")?,
            yaw_expo: p.get("MPC_YAW_EXPO")?,
            thrust_min,
            thrust_max,
            thrust_hover: hover_fraction.clamp(thrust_min, thrust_max),
            gravity_mps2: p.get("VEH_GRAVITY")?,
            loss_us: (p.get("COM_RC_LOSS_T")? * 1e6) as u64,
            loss_except: p.get("COM_RCL_EXCEPT")? as u8,
        })
    }

    /// The normalised thrust for a throttle stick (PX4's curve through the hover thrust).
    #[must_use]
    pub fn thrust_of(&self, throttle: f64) -> f64 {
        let t = throttle.clamp(-1.0, 1.0);
        if t < 0.0 {
            self.thrust_hover + (self.thrust_hover - self.thrust_min) * t
        } else {
            self.thrust_hover + (self.thrust_max - self.thrust_hover) * t
        }
    }
}

/// PX4's dead zone then expo: 0 inside `dz`, rescaled to ±1 outside; `(1−e) v + e v³`.
#[must_use]
pub fn expo_deadzone(v: f64, expo: f64, dz: f64) -> f64 {
    let v = v.clamp(-1.0, 1.0);
    let dz = dz.clamp(0.0, 0.99);
    let d = if v.abs() <= dz {
        0.0
    } else {
        (v - dz * v.signum()) / (1.0 - dz)
    };
    let e = expo.clamp(0.0, 1.0);
    (1.0 - e) * d + e * d * d * d
}

/// The sticks and what the manual modes hold.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Manual {
    sticks: Option<Sticks>,
    link: DataLink,
    hold_xy: Option<Vector2<f64>>,
    hold_z: Option<f64>,
    yaw_sp: Option<f64>,
    /// The sticks were already lost when the vehicle armed: PX4 then treats them as optional
    /// (no loss failsafe) until they come back.
    lost_at_arming: bool,
}

impl Manual {
    /// The vehicle armed now.
    pub fn armed(&mut self) {
        self.lost_at_arming = self.link.lost();
    }

    /// Sticks arrived at `now`.
    pub fn input(&mut self, s: Sticks, now: SimTime) {
        self.sticks = Some(s);
        self.link.heard(now);
    }

    /// Sticks have come (since boot).
    #[must_use]
    pub fn received(&self) -> bool {
        self.sticks.is_some()
    }

    /// Sticks are coming (not lost).
    #[must_use]
    pub fn present(&self) -> bool {
        self.sticks.is_some() && !self.link.lost()
    }

    /// What the sticks say: centred when none came or they were lost.
    #[must_use]
    pub fn sticks(&self) -> Sticks {
        if self.link.lost() {
            Sticks::default()
        } else {
            self.sticks.unwrap_or_default()
        }
    }

    /// A manual mode starts: nothing held yet.
    pub fn enter(&mut self) {
        self.hold_xy = None;
        self.hold_z = None;
        self.yaw_sp = None;
    }

    /// What the controllers follow in manual `mode` over the next `dt_s`.
    pub fn target(
        &mut self,
        mode: Mode,
        state: &VehicleState,
        dt_s: f64,
        p: &ManualParams,
        max_thrust_n: f64,
    ) -> Target {
        let s = self.sticks();
        let yaw_now = state.attitude.euler_angles().2;
        let yaw_rate = expo_deadzone(s.yaw, p.yaw_expo, p.deadzone) * p.yaw_rate_max_rps;
        let yaw_sp = wrap_pi(self.yaw_sp.unwrap_or(yaw_now) + yaw_rate * dt_s);
        self.yaw_sp = Some(yaw_sp);
        if mode == Mode::Stabilized {
            let (roll, pitch) = (s.roll * p.tilt_max_rad, -s.pitch * p.tilt_max_rad);
            return Target::Attitude {
                attitude: UnitQuaternion::from_euler_angles(roll, pitch, yaw_sp),
                thrust_n: p.thrust_of(s.throttle) * max_thrust_n,
            };
        }
        let mut sp = Setpoint::hold(Vector3::repeat(f64::NAN), yaw_sp);
        sp.vel_ned_mps = Vector3::repeat(f64::NAN);
        self.vertical(&mut sp, s.throttle, state, p);
        let (sn, c) = yaw_now.sin_cos();
        let turn = |f: f64, r: f64| Vector2::new(c * f - sn * r, sn * f + c * r);
        let mut xy = Vector2::new(
            expo_deadzone(s.pitch, p.xy_expo, p.deadzone),
            expo_deadzone(s.roll, p.xy_expo, p.deadzone),
        );
        if xy.norm() > 1.0 {
            xy /= xy.norm();
        }
        if mode == Mode::Altitude {
            self.hold_xy = None;
            let a = turn(xy.x, xy.y) * p.gravity_mps2 * p.tilt_max_rad.tan();
            sp.acc_ned_mps2 = Vector3::new(a.x, a.y, 0.0);
            return Target::Trajectory(sp);
        }
        let here = state.pos_ned_m.xy();
        if xy.norm() > 0.0 {
            self.hold_xy = None;
            let v = turn(xy.x, xy.y) * p.vel_xy_mps;
            (sp.vel_ned_mps.x, sp.vel_ned_mps.y) = (v.x, v.y);
        } else if let Some(h) = self
            .hold_xy
            .or_else(|| (state.vel_ned_mps.xy().norm() < HOLD_SPEED_XY_MPS).then_some(here))
        {
            self.hold_xy = Some(h);
            (sp.pos_ned_m.x, sp.pos_ned_m.y) = (h.x, h.y);
            (sp.vel_ned_mps.x, sp.vel_ned_mps.y) = (0.0, 0.0);
        } else {
            (sp.vel_ned_mps.x, sp.vel_ned_mps.y) = (0.0, 0.0);
        }
        Target::Trajectory(sp)
    }

    /// The throttle's climb or descent rate; centred, brake and hold the altitude.
    fn vertical(
        &mut self,
        sp: &mut Setpoint,
        throttle: f64,
        state: &VehicleState,
        p: &ManualParams,
    ) {
        let t = expo_deadzone(throttle, p.z_expo, p.deadzone);
        if t != 0.0 {
            self.hold_z = None;
            let rate = if t > 0.0 {
                p.vel_up_mps
            } else {
                p.vel_down_mps
            };
            sp.vel_ned_mps.z = -t * rate;
            return;
        }
        sp.vel_ned_mps.z = 0.0;
        let z = self.hold_z.or_else(|| {
            (state.vel_ned_mps.z.abs() < HOLD_SPEED_Z_MPS).then_some(state.pos_ned_m.z)
        });
        if let Some(z) = z {
            self.hold_z = Some(z);
            sp.pos_ned_m.z = z;
        }
    }
}

/// The manual-control loss trigger's view of a step.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct StickLoss {
    /// The sticks came back since the last step.
    pub regained: bool,
    /// They are lost: what that asks for ([`crate::vehicle::failsafe::Action::Warn`] in an exempt mode).
    pub lost: Option<Action>,
}

impl Manual {
    /// The manual-control loss trigger at `now` in `mode`: NAV_RCL_ACT (`action`) while sticks
    /// that were coming have stopped for COM_RC_LOSS_T, a warning in the modes
    /// COM_RCL_EXCEPT exempts (and in RTL and LAND, which fly without sticks).
    pub fn loss(
        &mut self,
        now: SimTime,
        mode: Mode,
        p: &ManualParams,
        action: Action,
    ) -> StickLoss {
        let regained = self.link.check(now, p.loss_us) == Some(LinkChange::Regained);
        if regained {
            self.lost_at_arming = false;
        }
        if !self.link.lost() || self.lost_at_arming {
            return StickLoss {
                regained,
                lost: None,
            };
        }
        let exempt = match mode {
            Mode::Mission => p.loss_except & 1 != 0,
            Mode::Hold | Mode::Goto => p.loss_except & 2 != 0,
            Mode::Offboard => p.loss_except & 4 != 0,
            Mode::Rtl | Mode::Land => true,
            _ => false,
        };
        StickLoss {
            regained,
            lost: Some(if exempt { Action::Warn } else { action }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ManualParams {
        let p = Params::default();
        let hover = crate::vehicle::config::VehicleParams::from_params(&p)
            .expect("defaults")
            .hover_fraction;
        ManualParams::from_params(&p, hover).expect("defaults")
    }

    #[test]
    fn sticks_map_as_px4_maps_manual_control_and_rc_channels() {
        let s = Sticks::from_manual_control(1000, -500, 500, i16::MAX);
        assert_eq!(
            s,
            Sticks {
                roll: -0.5,
                pitch: 1.0,
                yaw: 0.0,
                throttle: 0.0
            }
        );
        assert_eq!(Sticks::from_manual_control(0, 0, 0, 0).throttle, -1.0);
        assert_eq!(Sticks::from_manual_control(0, 0, 1000, 0).throttle, 1.0);
        let rc = Sticks::from_rc_channels([2000, 1500, 1000, 0]).expect("given");
        assert_eq!(
            (rc.roll, rc.pitch, rc.throttle, rc.yaw),
            (1.0, 0.0, -1.0, 0.0)
        );
        assert_eq!(Sticks::from_rc_channels([0, u16::MAX, 0, 0]), None);
    }

    #[test]
    fn stick_loss_asks_nav_rcl_act_except_where_com_rcl_except_exempts() {
        let mut p = params();
        p.loss_except = 2; // hold exempt
        let t = |s: f64| SimTime::from_us((s * 1e6) as u64);
        let mut m = Manual::default();
        assert_eq!(
            m.loss(t(5.0), Mode::Position, &p, Action::Return),
            StickLoss::default(),
            "never heard: not lost"
        );
        m.input(Sticks::default(), t(1.0));
        let late = SimTime::from_us(1_000_000 + p.loss_us + 1);
        let lost = |m: &mut Manual, mode| m.loss(late, mode, &p, Action::Return);
        assert_eq!(lost(&mut m, Mode::Position).lost, Some(Action::Return));
        assert_eq!(lost(&mut m, Mode::Hold).lost, Some(Action::Warn));
        assert_eq!(lost(&mut m, Mode::Rtl).lost, Some(Action::Warn));
        m.input(Sticks::default(), t(3.0));
        let back = m.loss(t(3.0), Mode::Position, &p, Action::Return);
        assert_eq!((back.regained, back.lost), (true, None));
    }

    #[test]
    fn dead_zone_and_expo_are_px4_s() {
        assert_eq!(expo_deadzone(0.05, 0.6, 0.1), 0.0);
        assert_eq!(expo_deadzone(1.0, 0.6, 0.1), 1.0);
        assert_eq!(expo_deadzone(-1.0, 0.6, 0.1), -1.0);
        // Half way out of the dead zone: 0.5 → 0.4 (1 − 0.6) · 0.5 + 0.6 · 0.125 = 0.275.
        assert!((expo_deadzone(0.55, 0.6, 0.1) - 0.275).abs() < 1e-12);
    }

    #[test]
    fn the_throttle_curve_passes_through_the_hover_thrust() {
        let p = params();
        assert!((p.thrust_of(0.0) - p.thrust_hover).abs() < 1e-12);
        assert!((p.thrust_of(-1.0) - p.thrust_min).abs() < 1e-12);
        assert!((p.thrust_of(1.0) - p.thrust_max).abs() < 1e-12);
        // 36.47 kg, 4 × 8.823e-4 × 470² N (the default vehicle's rotors): hover at 0.459 of
        // the rotors' thrust.
        let max_n = 4.0 * 8.823e-4 * 470f64.powi(2);
        assert!((p.thrust_hover - 36.47 * 9.81 / max_n).abs() < 1e-12);
    }

    #[test]
    fn posctl_flies_the_sticks_and_holds_where_it_stops() {
        let p = params();
        let mut m = Manual::default();
        m.input(
            Sticks {
                pitch: 1.0,
                ..Sticks::default()
            },
            SimTime::ZERO,
        );
        // Heading east: full forward stick is MPC_VEL_MANUAL east, no position held.
        let mut st = VehicleState::still(0, Vector3::new(3.0, 4.0, -10.0));
        st.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let Target::Trajectory(sp) = m.target(Mode::Position, &st, 0.004, &p, 940.0) else {
            panic!("trajectory")
        };
        assert!(sp.pos_ned_m.x.is_nan() && sp.pos_ned_m.y.is_nan());
        assert!(
            (sp.vel_ned_mps.y - p.vel_xy_mps).abs() < 1e-9 && sp.vel_ned_mps.x.abs() < 1e-9,
            "{sp:?}"
        );
        assert_eq!(
            sp.pos_ned_m.z, -10.0,
            "centred throttle, still: holds the altitude"
        );
        // Centred while moving: brake (zero velocity), then hold where it is slow.
        m.input(Sticks::default(), SimTime::ZERO);
        st.vel_ned_mps = Vector3::new(0.0, 4.0, 0.0);
        let Target::Trajectory(sp) = m.target(Mode::Position, &st, 0.004, &p, 940.0) else {
            panic!("trajectory")
        };
        assert!(sp.pos_ned_m.x.is_nan() && sp.vel_ned_mps.xy().norm() == 0.0);
        st.vel_ned_mps = Vector3::new(0.0, 0.1, 0.0);
        st.pos_ned_m = Vector3::new(3.0, 9.0, -10.0);
        let Target::Trajectory(sp) = m.target(Mode::Position, &st, 0.004, &p, 940.0) else {
            panic!("trajectory")
        };
        assert_eq!((sp.pos_ned_m.x, sp.pos_ned_m.y), (3.0, 9.0));
    }

    #[test]
    fn stabilized_tilts_by_the_sticks_and_altctl_accelerates() {
        let p = params();
        let mut m = Manual::default();
        let s = Sticks {
            roll: 1.0,
            pitch: 0.0,
            yaw: 0.0,
            throttle: 0.0,
        };
        m.input(s, SimTime::ZERO);
        let st = VehicleState::still(0, Vector3::new(0.0, 0.0, -10.0));
        let Target::Attitude { attitude, thrust_n } =
            m.target(Mode::Stabilized, &st, 0.004, &p, 940.0)
        else {
            panic!("attitude")
        };
        let (roll, pitch, _) = attitude.euler_angles();
        assert!((roll - p.tilt_max_rad).abs() < 1e-9 && pitch.abs() < 1e-9);
        assert!((thrust_n - p.thrust_hover * 940.0).abs() < 1e-9);
        let Target::Trajectory(sp) = m.target(Mode::Altitude, &st, 0.004, &p, 940.0) else {
            panic!("trajectory")
        };
        assert!(sp.pos_ned_m.y.is_nan() && sp.vel_ned_mps.y.is_nan());
        let a = p.gravity_mps2 * p.tilt_max_rad.tan();
        assert!((sp.acc_ned_mps2.y - a).abs() < 1e-9);
    }

    #[test]
    fn sticks_that_stop_are_lost_after_com_rc_loss_t_and_nav_rcl_act_returns() {
        use crate::vehicle::VehicleCommand;
        use crate::vehicle::tests::{flying_at, hold_at, set, texts, vehicle};
        let mut v = vehicle();
        let air = Vector3::new(0.0, 0.0, -10.0);
        let t = flying_at(&mut v, air);
        // ALTCTL needs sticks; with them it is granted.
        assert!(v.apply(VehicleCommand::SetMode(Mode::Altitude)).is_err());
        v.apply(VehicleCommand::ManualInput(Sticks::default()))
            .expect("sticks");
        v.apply(VehicleCommand::SetMode(Mode::Altitude))
            .expect("sticks present");
        // COM_RC_LOSS_T 0.5 s of sim time: 0.4 s is not a loss, 0.6 s is; NAV_RCL_ACT 2.
        let t = hold_at(&mut v, t, 0.4, air);
        assert_eq!(v.snapshot().mode, Mode::Altitude);
        let t = hold_at(&mut v, t, 0.2, air);
        // Held COM_FAIL_ACT_T (5 s) first, then the return.
        assert_eq!(v.snapshot().mode, Mode::Hold);
        let t = hold_at(&mut v, t, 5.0, air);
        assert_eq!(v.snapshot().mode, Mode::Rtl);
        assert!(
            texts(&mut v)
                .iter()
                .any(|s| s.contains("Manual control lost"))
        );
        // Back: said once; losing them again while returning changes nothing.
        v.apply(VehicleCommand::ManualInput(Sticks::default()))
            .expect("sticks");
        let t = hold_at(&mut v, t, 0.1, air);
        assert!(texts(&mut v).iter().any(|s| s == "Manual control regained"));
        hold_at(&mut v, t, 1.0, air);
        assert_eq!(v.snapshot().mode, Mode::Rtl);
        // Exempt in HOLD with COM_RCL_EXCEPT bit 1.
        let mut v = vehicle();
        let t = flying_at(&mut v, air);
        set(&mut v, "COM_RCL_EXCEPT", 2.0);
        v.apply(VehicleCommand::ManualInput(Sticks::default()))
            .expect("sticks");
        v.apply(VehicleCommand::SetMode(Mode::Hold)).expect("hold");
        hold_at(&mut v, t, 1.0, air);
        assert_eq!(v.snapshot().mode, Mode::Hold);
    }
}
