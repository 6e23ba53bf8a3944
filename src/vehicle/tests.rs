//! The vehicle through its front door only: commands, steps with synthetic state samples, the
//! plant's notices, the snapshot. (Flights against the real plant are in tests/it/vehicle_core.rs.)

use mission::items::{AltRef, DoCommand, RawItem, validate};
use nalgebra::Vector3;
use proptest::prelude::*;

use super::*;
use crate::control::{Setpoint, VehicleState};
use crate::time::SimTime;

pub(super) fn vehicle() -> Vehicle {
    Vehicle::new(Params::default()).expect("defaults are valid")
}

fn state(time_us: u64, pos_ned_m: Vector3<f64>) -> VehicleState {
    VehicleState::still(time_us, pos_ned_m)
}

/// Steps at 250 Hz from `t_us` for `seconds` at `pos`; returns the new time.
pub(super) fn hold_at(v: &mut Vehicle, t_us: u64, seconds: f64, pos: Vector3<f64>) -> u64 {
    let mut t = t_us;
    for _ in 0..(seconds * 250.0) as u64 {
        t += 4000;
        v.step(state(t, pos), SimTime::from_us(t));
    }
    t
}

pub(super) fn texts(v: &mut Vehicle) -> Vec<String> {
    v.take_events()
        .into_iter()
        .filter_map(|e| match e {
            Event::Text(_, t) => Some(t),
            _ => None,
        })
        .collect()
}

fn raw(seq: u16, command: u16, params: [f32; 4]) -> RawItem {
    RawItem {
        seq,
        frame: 2,
        command,
        current: 0,
        autocontinue: 1,
        params,
        x: 0,
        y: 0,
        z: 0.0,
    }
}

#[test]
fn the_issue_s_do_jump_mission_flies_instead_of_killing_the_process() {
    // DO_SET_SERVO 9 1900, then DO_JUMP to item 0 repeat 1: arm, AUTO.MISSION.
    let items = validate(&[
        raw(0, 183, [9.0, 1900.0, 0.0, 0.0]),
        raw(1, 177, [0.0, 1.0, 0.0, 0.0]),
    ])
    .expect("the vehicle accepts it");
    let mut v = vehicle();
    let t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
    v.apply(VehicleCommand::SetMission { items, plan_id: 1 })
        .expect("upload");
    v.apply(VehicleCommand::SetMode(Mode::Mission))
        .expect("mission mode");
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    hold_at(&mut v, t, 2.0, Vector3::zeros());
    let s = v.snapshot();
    assert_eq!(s.servo_pwm_us[8], Some(1900));
    assert_eq!(s.mission_state, MissionState::Complete);
    assert_eq!(s.mission_current, 2);
}

#[test]
fn offboard_needs_fresh_setpoints_and_falls_back_to_com_obl_rc_act_in_sim_time() {
    let mut v = vehicle();
    let t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    assert!(matches!(
        v.apply(VehicleCommand::SetMode(Mode::Offboard)),
        Err(Refusal::NotNow(_))
    ));
    let sp = Setpoint::hold(Vector3::new(0.0, 0.0, -5.0), 0.0).into();
    v.apply(VehicleCommand::OffboardSetpoint(sp))
        .expect("stored");
    v.apply(VehicleCommand::SetMode(Mode::Offboard))
        .expect("fresh setpoint");
    // COM_OF_LOSS_T = 1 s of sim time, however fast the wall clock runs.
    let t = hold_at(&mut v, t, 0.9, Vector3::zeros());
    assert_eq!(v.snapshot().mode, Mode::Offboard);
    texts(&mut v);
    let t = hold_at(&mut v, t, 0.2, Vector3::zeros());
    // COM_OBL_RC_ACT 0 (PX4's default): position mode.
    assert_eq!(v.snapshot().mode, Mode::Position);
    assert!(
        texts(&mut v)
            .iter()
            .any(|t| t.contains("Offboard setpoints lost"))
    );
    // Land (4) when set, in the air.
    let t = hold_at(&mut v, t, 1.0, Vector3::new(0.0, 0.0, -5.0));
    v.apply(VehicleCommand::SetParam {
        name: "COM_OBL_RC_ACT".into(),
        value: 4.0,
    })
    .expect("in range");
    v.apply(VehicleCommand::OffboardSetpoint(sp))
        .expect("stored");
    v.apply(VehicleCommand::SetMode(Mode::Offboard))
        .expect("fresh setpoint");
    hold_at(&mut v, t, 1.2, Vector3::new(0.0, 0.0, -5.0));
    assert_eq!(v.snapshot().mode, Mode::Land);
    assert!(
        texts(&mut v)
            .iter()
            .any(|t| t == "Offboard setpoints lost: landing")
    );
}

#[test]
fn a_limited_parameter_is_announced_not_silent() {
    let mut v = vehicle();
    v.take_events();
    let set = |name: &str, value| VehicleCommand::SetParam {
        name: name.into(),
        value,
    };
    v.apply(set("MPC_Z_V_AUTO_UP", 5.0)).expect("in range");
    let t = texts(&mut v);
    assert!(
        t.iter()
            .any(|t| t.contains("MPC_Z_V_AUTO_UP 5 limited to MPC_Z_VEL_MAX_UP 3")),
        "{t:?}"
    );
    assert!(matches!(
        v.apply(set("MPC_Z_V_AUTO_UP", -1.0)),
        Err(Refusal::Denied(_))
    ));
    assert!(matches!(
        v.apply(set("NO_SUCH", 1.0)),
        Err(Refusal::Denied(_))
    ));
}

#[test]
fn a_crash_notice_disarms_and_blocks_arming() {
    let mut v = vehicle();
    let t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    v.on_notice(PlantNotice::Crashed {
        vertical_speed_mps: 5.0,
        tilt_deg: 3.0,
    });
    hold_at(&mut v, t, 0.1, Vector3::zeros());
    let s = v.snapshot();
    assert!(s.crashed && !s.armed && !s.healthy());
    assert!(v.apply(VehicleCommand::Arm { force: false }).is_err());
}

#[test]
fn a_release_notice_names_the_station_on_its_output() {
    // The vehicle knows stations by output; the name is the plant's, whatever it is.
    let mut v = vehicle();
    hold_at(&mut v, 0, 0.1, Vector3::zeros());
    v.apply(VehicleCommand::Do(DoCommand::Gripper {
        instance: 2,
        release: true,
    }))
    .expect("gripper 2");
    v.on_notice(PlantNotice::Released {
        station: "port_wing".into(),
        servo_output: Some(10),
    });
    assert_eq!(v.snapshot().released_mask, 0b10);
    v.take_events();
    v.apply(VehicleCommand::Do(DoCommand::SetServo {
        output: 10,
        pwm_us: 1900,
    }))
    .expect("servo");
    assert_eq!(
        texts(&mut v),
        vec!["payload port_wing already released".to_string()]
    );
}

#[test]
fn takeoff_out_of_range_is_refused_and_below_the_minimum_goes_to_the_minimum() {
    let mut v = vehicle();
    hold_at(&mut v, 0, 0.1, Vector3::zeros());
    let home = v.snapshot().home().alt_m;
    let takeoff = |a| VehicleCommand::Takeoff {
        alt_amsl_m: Some(a),
    };
    assert!(v.apply(takeoff(home + 10.0)).is_err(), "not armed");
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    assert!(v.apply(takeoff(home + 5000.0)).is_err());
    // 15 m AMSL (a relative altitude, as MAVProxy sends it): MIS_TAKEOFF_ALT, said (PX4).
    let _ = texts(&mut v);
    v.apply(takeoff(15.0)).expect("takes off to the minimum");
    assert_eq!(v.snapshot().mode, Mode::Takeoff);
    assert!(
        texts(&mut v)
            .iter()
            .any(|t| t == "Using minimum takeoff altitude: 2.50 m")
    );
    v.apply(takeoff(home + 10.0)).expect("takes off");
    assert_eq!(v.snapshot().mode, Mode::Takeoff);
}

#[test]
fn missions_below_home_or_far_away_and_repositions_below_home_are_refused() {
    use mission::items::{Item, Target};
    let mut v = vehicle();
    hold_at(&mut v, 0, 0.1, Vector3::zeros());
    let home = v.snapshot().home();
    let at = |north_m: f64, alt_m: f64| {
        let g = home.offset(&Vector3::new(north_m, 0.0, 0.0));
        Target {
            lat_lon_deg: Some((g.lat_deg, g.lon_deg)),
            alt_m,
            alt_ref: AltRef::Home,
        }
    };
    let wp = |t| Item::Waypoint {
        target: t,
        hold_s: 0.0,
        accept_m: None,
    };
    let set = |items| VehicleCommand::SetMission { items, plan_id: 1 };
    let below = v.apply(set(vec![wp(at(10.0, 20.0)), wp(at(20.0, -5.0))]));
    assert!(
        matches!(&below, Err(Refusal::Denied(t)) if t.contains("item 1") && t.contains("below home")),
        "{below:?}"
    );
    let far = v.apply(set(vec![wp(at(5000.0, 20.0))]));
    assert!(
        matches!(&far, Err(Refusal::Denied(t)) if t.contains("MIS_DIST_1WP")),
        "{far:?}"
    );
    assert_eq!(v.snapshot().mission_total, 0, "nothing stored");
    v.apply(set(vec![wp(at(500.0, 20.0)), wp(at(5000.0, 20.0))]))
        .expect("only the first is checked");
    v.apply(VehicleCommand::SetParam {
        name: "MIS_DIST_1WP".into(),
        value: 0.0,
    })
    .expect("param");
    v.apply(set(vec![wp(at(5000.0, 20.0))])).expect("check off");
    // Reposition below home: refused, even in the air.
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    let low = VehicleCommand::Reposition {
        lat_lon_deg: None,
        alt: Some((-30.0, AltRef::Home)),
        speed_mps: None,
        yaw_rad: None,
    };
    assert!(matches!(v.apply(low), Err(Refusal::Denied(t)) if t.contains("below home")));
}

#[test]
fn data_link_loss_does_nav_dll_act_in_sim_time() {
    let air = Vector3::new(0.0, 0.0, -20.0);
    for (action, mode) in [(0.0, Mode::Hold), (2.0, Mode::Rtl), (3.0, Mode::Land)] {
        let mut v = vehicle();
        let t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
        v.apply(VehicleCommand::SetParam {
            name: "NAV_DLL_ACT".into(),
            value: action,
        })
        .expect("param");
        v.apply(VehicleCommand::Arm { force: false }).expect("arms");
        v.apply(VehicleCommand::GroundHeartbeat).expect("heartbeat");
        // Flying (off the ground), the ground station silent: COM_DL_LOSS_T = 10 s.
        let t = hold_at(&mut v, t, 9.5, air);
        assert_eq!(v.snapshot().mode, Mode::Hold, "not yet");
        texts(&mut v);
        let t = hold_at(&mut v, t, 1.0, air);
        let said = texts(&mut v);
        assert!(
            said.iter().any(|t| t.starts_with("Data link lost")),
            "{said:?}"
        );
        // A return or a landing holds COM_FAIL_ACT_T (5 s) first, and says so.
        assert_eq!(v.snapshot().mode, Mode::Hold, "NAV_DLL_ACT {action}");
        if mode != Mode::Hold {
            assert!(
                said.iter()
                    .any(|t| t.starts_with("Data link lost: ") && t.ends_with(" in 5 s"))
            );
            let t = hold_at(&mut v, t, 4.0, air);
            assert_eq!(v.snapshot().mode, Mode::Hold, "NAV_DLL_ACT {action}: 5 s");
            hold_at(&mut v, t, 1.0, air);
        }
        assert_eq!(v.snapshot().mode, mode, "NAV_DLL_ACT {action}");
    }
}

/// Any command the link can produce.
fn command() -> impl Strategy<Value = VehicleCommand> {
    let mode = prop::sample::select(Mode::ALL.to_vec());
    let f = prop_oneof![Just(f64::NAN), -1e6f64..1e6, Just(0.0), Just(488.0 + 10.0)];
    prop_oneof![
        any::<bool>().prop_map(|force| VehicleCommand::Arm { force }),
        any::<bool>().prop_map(|force| VehicleCommand::Disarm { force }),
        mode.prop_map(VehicleCommand::SetMode),
        f.clone().prop_map(|a| VehicleCommand::Takeoff {
            alt_amsl_m: a.is_finite().then_some(a)
        }),
        Just(VehicleCommand::Land),
        Just(VehicleCommand::ReturnToLaunch),
        prop::option::of(0usize..5).prop_map(|first| VehicleCommand::StartMission { first }),
        (0usize..5).prop_map(VehicleCommand::SetCurrentItem),
        (any::<u8>(), any::<u16>()).prop_map(|(output, pwm_us)| VehicleCommand::Do(
            DoCommand::SetServo { output, pwm_us }
        )),
        (any::<u8>(), any::<bool>()).prop_map(|(instance, release)| VehicleCommand::Do(
            DoCommand::Gripper { instance, release }
        )),
        (-20.0f64..20.0, -20.0f64..20.0, -30.0f64..0.0).prop_map(|(x, y, z)| {
            VehicleCommand::OffboardSetpoint(Setpoint::hold(Vector3::new(x, y, z), 0.0).into())
        }),
        (
            prop::sample::select(vec![
                "MPC_XY_CRUISE",
                "CTL_TYPE",
                "COM_OF_LOSS_T",
                "PLD_LEFT_OUT",
                "SYS_FAILURE_EN"
            ]),
            f
        )
            .prop_map(|(n, value)| VehicleCommand::SetParam {
                name: n.into(),
                value
            }),
        Just(VehicleCommand::SetMission {
            items: Vec::new(),
            plan_id: 0
        }),
        (
            prop::sample::select(vec![4.0, 101.0, 102.0, 104.0, 105.0]),
            0u8..3,
            0u8..17
        )
            .prop_filter_map("supported", |(u, k, i)| {
                failure::Injection::decode(Some(u), Some(k.into()), Some(i.into()), Some(0.5))
                    .map(VehicleCommand::InjectFailure)
            }),
        (
            47.39f64..47.41,
            8.54f64..8.56,
            400.0f64..600.0,
            any::<bool>()
        )
            .prop_map(|(lat_deg, lon_deg, alt_amsl_m, moving)| {
                VehicleCommand::FollowTarget {
                    lat_deg,
                    lon_deg,
                    alt_amsl_m,
                    vel_ned_mps: moving.then_some([2.0, -1.0, 0.0]),
                }
            }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(100))]
    /// Any sequence of commands and steps (on the ground or in the air, any time gaps) never
    /// panics, and the outputs stay finite and within the rotor limits.
    #[test]
    fn any_command_sequence_keeps_the_vehicle_sane(
        ops in prop::collection::vec((command(), 0u64..300_000, -20.0f64..0.0), 1..60)
    ) {
        let mut v = vehicle();
        let mut t = 0u64;
        for (cmd, gap_us, z) in ops {
            let _ = v.apply(cmd);
            t += gap_us + 1;
            let out = v.step(state(t, Vector3::new(0.0, 0.0, z)), SimTime::from_us(t));
            let s = v.snapshot();
            for w in out.rotor_speed_radps {
                prop_assert!(w.is_finite() && (0.0..=s.rotor_speed_max_radps + 1e-9).contains(&w));
            }
            prop_assert!(s.mission_current <= s.mission_total.max(1));
            prop_assert!(!(s.armed && s.crashed));
        }
    }
}

pub(super) fn set(v: &mut Vehicle, name: &str, value: f64) {
    v.apply(VehicleCommand::SetParam {
        name: name.into(),
        value,
    })
    .expect("in range");
}

/// A vehicle armed and flying at `air` (NED), its texts taken; returns the time.
pub(super) fn flying_at(v: &mut Vehicle, air: Vector3<f64>) -> u64 {
    let t = hold_at(v, 0, 0.1, Vector3::zeros());
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    let t = hold_at(v, t, 0.5, air);
    texts(v);
    t
}

#[test]
fn distance_limits_do_gf_action_once_per_breach() {
    for (param, limit, pos, action, mode, said) in [
        (
            "GF_MAX_HOR_DIST",
            50.0,
            Vector3::new(60.0, 0.0, -20.0),
            3.0,
            Mode::Rtl,
            "returning to launch",
        ),
        (
            "GF_MAX_VER_DIST",
            30.0,
            Vector3::new(0.0, 0.0, -40.0),
            5.0,
            Mode::Land,
            "landing",
        ),
        (
            "GF_MAX_HOR_DIST",
            50.0,
            Vector3::new(0.0, 60.0, -20.0),
            2.0,
            Mode::Hold,
            "holding",
        ),
    ] {
        let mut v = vehicle();
        set(&mut v, param, limit);
        set(&mut v, "GF_ACTION", action);
        let t = flying_at(&mut v, Vector3::new(0.0, 0.0, -20.0));
        assert!(v.snapshot().fence_enabled && !v.snapshot().failsafe);
        v.apply(VehicleCommand::SetMode(Mode::Position))
            .expect("posctl");
        let t = hold_at(&mut v, t, 0.1, pos);
        let t_said = texts(&mut v);
        if mode == Mode::Hold {
            assert_eq!(t_said, vec![format!("Geofence breached: {said}")]);
        } else {
            // A return or a landing holds COM_FAIL_ACT_T (5 s) first.
            assert_eq!(v.snapshot().mode, Mode::Hold, "{param} GF_ACTION {action}");
            let first = format!("Geofence breached: {said} in 5 s");
            assert_eq!(t_said, vec![first]);
            hold_at(&mut v, t, 5.0, pos);
            assert_eq!(texts(&mut v), vec![format!("Geofence breached: {said}")]);
        }
        let s = v.snapshot();
        assert_eq!(s.mode, mode, "{param} GF_ACTION {action}");
        assert!(s.fence_breached && s.failsafe);
    }
    // GF_ACTION 0: no fence at all.
    let mut v = vehicle();
    set(&mut v, "GF_MAX_HOR_DIST", 50.0);
    set(&mut v, "GF_ACTION", 0.0);
    let t = flying_at(&mut v, Vector3::new(0.0, 0.0, -20.0));
    hold_at(&mut v, t, 0.1, Vector3::new(80.0, 0.0, -20.0));
    assert!(!v.snapshot().fence_breached && !v.snapshot().fence_enabled);
}

#[test]
fn the_failure_detector_cuts_the_motors_unless_its_breaker_is_set() {
    let air = Vector3::new(0.0, 0.0, -20.0);
    let tipped = |t: u64| {
        let mut s = state(t, air);
        s.attitude = nalgebra::UnitQuaternion::from_euler_angles(70f64.to_radians(), 0.0, 0.0);
        s
    };
    for breaker in [0.0, 121_212.0] {
        let mut v = vehicle();
        set(&mut v, "CBRK_FLIGHTTERM", breaker);
        let mut t = flying_at(&mut v, air);
        // 0.2 s past 60 degrees: not yet (FD_FAIL_R_TTRI 0.3 s).
        for _ in 0..50 {
            t += 4000;
            v.step(tipped(t), SimTime::from_us(t));
        }
        assert!(v.snapshot().armed && !v.snapshot().terminated);
        for _ in 0..50 {
            t += 4000;
            v.step(tipped(t), SimTime::from_us(t));
        }
        let s = v.snapshot();
        let said = texts(&mut v);
        if breaker == 0.0 {
            assert!(!s.armed && s.terminated, "terminated");
            assert_eq!(s.rotor_speed_radps, [0.0; 4]);
            assert_eq!(said[0], "Attitude failure: flight terminated");
            // Latched: no arming until restart.
            hold_at(&mut v, t, 1.0, Vector3::zeros());
            assert!(v.apply(VehicleCommand::Arm { force: false }).is_err());
        } else {
            assert!(s.armed && !s.terminated, "only warned");
            assert_eq!(said, vec!["Attitude failure".to_string()]);
        }
    }
}

#[test]
fn com_low_bat_act_3_returns_at_critical_and_lands_at_emergency() {
    let air = Vector3::new(10.0, 0.0, -20.0);
    let mut v = vehicle();
    set(&mut v, "COM_LOW_BAT_ACT", 3.0);
    let t = flying_at(&mut v, air);
    set(&mut v, "SIM_BAT_CHARGE", 0.14);
    let t = hold_at(&mut v, t, 0.1, air);
    assert_eq!(texts(&mut v), vec!["Low battery level".to_string()]);
    assert!(!v.snapshot().failsafe, "low: a warning only");
    set(&mut v, "SIM_BAT_CHARGE", 0.065);
    let t = hold_at(&mut v, t, 0.1, air);
    // COM_FAIL_ACT_T: 5 s in a hold, then the return.
    assert_eq!(v.snapshot().mode, Mode::Hold);
    assert!(v.snapshot().failsafe);
    let t = hold_at(&mut v, t, 5.0, air);
    assert_eq!(v.snapshot().mode, Mode::Rtl);
    assert!(v.snapshot().failsafe);
    set(&mut v, "SIM_BAT_CHARGE", 0.04);
    // More severe while an action is in force (no delay running): at once.
    hold_at(&mut v, t, 0.1, air);
    assert_eq!(v.snapshot().mode, Mode::Land);
    let said = texts(&mut v);
    assert!(
        said.contains(&"Emergency battery level: landing".to_string()),
        "{said:?}"
    );
}

#[test]
fn a_reboot_starts_afresh_on_the_ground_and_keeps_the_mission() {
    use mission::items::{AltRef, Item, Target};
    let mut v = vehicle();
    let t = hold_at(&mut v, 0, 0.1, Vector3::zeros());
    let here = Target {
        lat_lon_deg: None,
        alt_m: 5.0,
        alt_ref: AltRef::Home,
    };
    v.apply(VehicleCommand::SetMission {
        items: vec![Item::Takeoff { target: here }, Item::Land { target: here }],
        plan_id: 7,
    })
    .expect("mission");
    v.apply(VehicleCommand::SetMode(Mode::Position))
        .expect("position");
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    assert!(
        matches!(v.apply(VehicleCommand::Reboot), Err(Refusal::Denied(_))),
        "armed"
    );
    v.apply(VehicleCommand::Disarm { force: false })
        .expect("disarms");
    v.apply(VehicleCommand::Reboot).expect("reboots");
    assert!(texts(&mut v).contains(&"Rebooted".to_string()));
    let s = v.snapshot();
    assert_eq!((s.mission_total, s.plan_id, s.armed), (2, 7, false));
    assert_eq!(s.mode, Mode::Hold, "the mode starts afresh");
    // It flies on: the same state, a fresh arm.
    let _ = hold_at(&mut v, t, 0.1, Vector3::zeros());
    assert!(v.snapshot().healthy());
    v.apply(VehicleCommand::Arm { force: false })
        .expect("arms again");
}

#[test]
fn land_start_lands_here_without_a_mission_landing() {
    let mut v = vehicle();
    let _ = hold_at(&mut v, 0, 0.1, Vector3::zeros());
    v.apply(VehicleCommand::Arm { force: false }).expect("arms");
    v.apply(VehicleCommand::LandStart).expect("lands");
    assert_eq!(v.snapshot().mode, Mode::Land);
}
