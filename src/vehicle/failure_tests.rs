//! The failure injection's tests: decoding, each unit's effect, and through the vehicle.

use super::*;
use proptest::prelude::*;

fn inj(unit: f64, kind: f64, instance: f64) -> Option<Injection> {
    Injection::decode(Some(unit), Some(kind), Some(instance), None)
}

#[test]
fn decodes_what_the_vehicle_applies_and_nothing_else() {
    assert_eq!(
        inj(101.0, 1.0, 2.0).map(|i| (i.unit, i.kind, i.instance)),
        Some((Unit::Motor, Kind::Off, 2))
    );
    assert!(inj(101.0, 1.0, 5.0).is_none(), "a fifth motor");
    assert!(inj(0.0, 1.0, 0.0).is_none(), "gyro: no sensors to fail yet");
    assert!(inj(4.0, 2.0, 0.0).is_none(), "GPS stuck");
    assert!(inj(105.0, 0.0, 0.0).is_none(), "link OK cannot arrive");
    assert!(inj(101.0, 3.0, 0.0).is_none(), "garbage");
    assert!(inj(101.0, 1.5, 0.0).is_none());
    let drop = Injection::decode(Some(105.0), Some(1.0), None, Some(3.0)).expect("drop");
    assert_eq!(drop.duration_s, 3.0);
    assert!(Injection::decode(Some(105.0), Some(1.0), None, Some(-1.0)).is_none());
    assert_eq!(
        inj(8.0, 4.0, 0.0).map(|i| i.kind),
        Some(Kind::Wrong),
        "airspeed wrong"
    );
    assert!(inj(3.0, 4.0, 0.0).is_none(), "only the airspeed goes wrong");
}

/// The pitot: off reads nothing, stuck its reading when it stuck, wrong falls to 30 % of the
/// truth over a second (PX4 SITL's), ok again reads the truth.
#[test]
fn the_airspeed_off_stuck_and_wrong() {
    let mut f = Failures::default();
    let out = Outputs {
        rotor_speed_radps: [0.0; 4],
        servo_pwm_us: [None; 16],
    };
    let t = |s: f64| SimTime::from_us((s * 1e6) as u64);
    f.inject(&inj(8.0, 1.0, 0.0).unwrap(), &out, t(0.0));
    assert_eq!(f.airspeed(Some(20.0), t(0.1)), None);
    f.inject(&inj(8.0, 2.0, 0.0).unwrap(), &out, t(1.0));
    assert_eq!(f.airspeed(Some(20.0), t(1.1)), Some(20.0));
    assert_eq!(f.airspeed(Some(25.0), t(1.2)), Some(20.0), "blocked");
    f.inject(&inj(8.0, 4.0, 0.0).unwrap(), &out, t(2.0));
    assert_eq!(f.airspeed(Some(20.0), t(2.0)), Some(20.0));
    assert!((f.airspeed(Some(20.0), t(2.5)).unwrap() - 13.0).abs() < 1e-9);
    assert!((f.airspeed(Some(20.0), t(9.0)).unwrap() - 6.0).abs() < 1e-9);
    f.inject(&inj(8.0, 0.0, 0.0).unwrap(), &out, t(10.0));
    assert_eq!(f.airspeed(Some(20.0), t(10.1)), Some(20.0));
}

#[test]
fn motors_off_stuck_and_ok_again() {
    let mut f = Failures::default();
    let mut out = Outputs {
        rotor_speed_radps: [7.0, 8.0, 9.0, 10.0],
        servo_pwm_us: [None; 16],
    };
    f.inject(&inj(101.0, 1.0, 1.0).unwrap(), &out, SimTime::ZERO);
    f.inject(&inj(101.0, 2.0, 3.0).unwrap(), &out, SimTime::ZERO);
    out.rotor_speed_radps = [1.0; 4];
    let mut o = out;
    f.outputs(&mut o);
    assert_eq!(o.rotor_speed_radps, [0.0, 1.0, 9.0, 1.0]);
    assert!(!f.motors_ok());
    f.inject(&inj(101.0, 0.0, 0.0).unwrap(), &out, SimTime::ZERO);
    let mut o = out;
    f.outputs(&mut o);
    assert_eq!(o.rotor_speed_radps, [1.0; 4]);
    assert!(f.motors_ok());
}

#[test]
fn a_held_servo_output_is_named_when_its_command_changes() {
    let mut f = Failures::default();
    let mut out = Outputs {
        rotor_speed_radps: [0.0; 4],
        servo_pwm_us: [None; 16],
    };
    out.servo_pwm_us[5] = Some(1100);
    f.inject(&inj(102.0, 2.0, 6.0).unwrap(), &out, SimTime::ZERO);
    let before = out.servo_pwm_us;
    let mut after = before;
    assert!(f.held_changed(&before, &after).is_empty(), "no change");
    after[5] = Some(1900);
    after[6] = Some(1900);
    assert_eq!(f.held_changed(&before, &after), vec![6]);
}

#[test]
fn an_off_sensor_reports_nothing_and_a_stuck_one_its_old_reading() {
    let mut f = Failures::default();
    let input = |t: u64, alt: f64| SensorInput {
        time_us: t,
        imu: None,
        mag: Some(MagSample {
            time_us: t,
            field_frd_gauss: nalgebra::Vector3::new(alt, 0.0, 0.0),
        }),
        baro: Some(BaroSample {
            time_us: t,
            alt_amsl_m: alt,
        }),
        airspeed_mps: None,
    };
    let out = Outputs {
        rotor_speed_radps: [0.0; 4],
        servo_pwm_us: [None; 16],
    };
    assert!(inj(2.0, 1.0, 1.0).is_some() && inj(3.0, 2.0, 0.0).is_some());
    assert!(inj(3.0, 1.0, 2.0).is_none(), "a second barometer");
    f.inject(&inj(3.0, 2.0, 0.0).unwrap(), &out, SimTime::ZERO);
    f.inject(&inj(2.0, 1.0, 0.0).unwrap(), &out, SimTime::ZERO);
    let mut s = input(1_000, 400.0);
    f.sensors(&mut s);
    assert_eq!(s.mag, None, "magnetometer off");
    assert_eq!(
        s.baro.map(|b| (b.time_us, b.alt_amsl_m)),
        Some((1_000, 400.0))
    );
    let mut s = input(2_000, 430.0);
    f.sensors(&mut s);
    assert_eq!(
        s.baro.map(|b| (b.time_us, b.alt_amsl_m)),
        Some((2_000, 400.0)),
        "stuck"
    );
    f.inject(&inj(3.0, 0.0, 0.0).unwrap(), &out, SimTime::ZERO);
    f.inject(&inj(2.0, 0.0, 0.0).unwrap(), &out, SimTime::ZERO);
    let mut s = input(3_000, 431.0);
    f.sensors(&mut s);
    assert_eq!(s, input(3_000, 431.0), "both OK again");
}

#[test]
fn a_link_drop_ends_by_itself() {
    let mut f = Failures::default();
    let out = Outputs {
        rotor_speed_radps: [0.0; 4],
        servo_pwm_us: [None; 16],
    };
    let d = Injection::decode(Some(105.0), Some(1.0), None, Some(2.0)).unwrap();
    f.inject(&d, &out, SimTime::from_us(1_000_000));
    assert!(f.link_down(SimTime::from_us(2_999_999)));
    assert!(!f.link_down(SimTime::from_us(3_000_000)));
}

mod through_the_vehicle {
    use nalgebra::Vector3;

    use super::*;
    use crate::vehicle::navigator::Task;
    use crate::vehicle::tests::{flying_at, hold_at, set, texts, vehicle};
    use crate::vehicle::{Mode, Vehicle, VehicleCommand};
    use mission::items::DoCommand;

    fn inject(
        v: &mut Vehicle,
        unit: f64,
        kind: f64,
        instance: f64,
    ) -> Result<(), super::super::super::Refusal> {
        let i = inj(unit, kind, instance).expect("supported");
        v.apply(VehicleCommand::InjectFailure(i))
    }

    #[test]
    fn denied_unless_sys_failure_en() {
        let mut v = vehicle();
        inject(&mut v, 101.0, 0.0, 0.0).expect("enabled by default, as PX4 SITL");
        set(&mut v, "SYS_FAILURE_EN", 0.0);
        assert!(inject(&mut v, 101.0, 1.0, 1.0).is_err());
        set(&mut v, "SYS_FAILURE_EN", 1.0);
        inject(&mut v, 101.0, 1.0, 1.0).expect("enabled");
    }

    #[test]
    fn a_motor_off_stops_its_rotor_only_and_is_reported() {
        let air = Vector3::new(0.0, 0.0, -20.0);
        let mut v = vehicle();
        set(&mut v, "SYS_FAILURE_EN", 1.0);
        let t = flying_at(&mut v, air);
        inject(&mut v, 101.0, 1.0, 2.0).expect("motor 2 off");
        let said = texts(&mut v);
        assert!(
            said.iter().any(|s| s == "Motor failure: motor 2"),
            "{said:?}"
        );
        hold_at(&mut v, t, 0.1, air);
        let s = v.snapshot();
        assert_eq!(s.rotor_speed_radps[1], 0.0);
        assert!(
            s.rotor_speed_radps
                .iter()
                .enumerate()
                .all(|(i, w)| i == 1 || *w > 1.0)
        );
        assert!(!s.failures.motors_ok());
        inject(&mut v, 101.0, 0.0, 0.0).expect("all ok");
        assert!(v.snapshot().failures.motors_ok());
    }

    #[test]
    fn a_stuck_servo_keeps_its_payload_and_says_so() {
        let mut v = vehicle();
        set(&mut v, "SYS_FAILURE_EN", 1.0);
        let t = flying_at(&mut v, Vector3::new(0.0, 0.0, -20.0));
        let out = v.snapshot().servo_pwm_us;
        inject(&mut v, 102.0, 2.0, 9.0).expect("servo 9 stuck");
        v.apply(VehicleCommand::Do(DoCommand::Gripper {
            instance: 1,
            release: true,
        }))
        .expect("the command is taken");
        assert!(
            texts(&mut v)
                .iter()
                .any(|s| s == "Servo 9 stuck: payload not released")
        );
        assert_eq!(v.snapshot().servo_pwm_us, out, "the output did not move");
        hold_at(&mut v, t, 0.1, Vector3::new(0.0, 0.0, -20.0));
        assert_eq!(v.snapshot().servo_pwm_us, out);
        // Unstuck: the output goes where it was last asked to.
        inject(&mut v, 102.0, 0.0, 0.0).expect("ok");
        assert_ne!(v.snapshot().servo_pwm_us, out);
    }

    #[test]
    fn without_gps_it_descends_level_and_refuses_position_modes() {
        let air = Vector3::new(5.0, 0.0, -20.0);
        let mut v = vehicle();
        set(&mut v, "SYS_FAILURE_EN", 1.0);
        let t = flying_at(&mut v, air);
        assert_eq!(v.snapshot().mode, Mode::Hold);
        inject(&mut v, 4.0, 1.0, 0.0).expect("GPS off");
        let t = hold_at(&mut v, t, 0.1, air);
        assert_eq!(v.snapshot().mode, Mode::Land);
        assert!(
            texts(&mut v)
                .iter()
                .any(|s| s == "No position estimate: descending")
        );
        let Task::Land { xy } = v.nav.task() else {
            panic!("land")
        };
        assert!(xy.0.is_nan() && xy.1.is_nan());
        assert!(v.apply(VehicleCommand::SetMode(Mode::Hold)).is_err());
        assert!(v.apply(VehicleCommand::ReturnToLaunch).is_err());
        v.apply(VehicleCommand::SetMode(Mode::Land))
            .expect("land needs no position");
        // Said once.
        let t = hold_at(&mut v, t, 0.5, air);
        assert!(texts(&mut v).iter().all(|s| !s.contains("No position")));
        inject(&mut v, 4.0, 0.0, 0.0).expect("GPS back");
        hold_at(&mut v, t, 0.1, air);
        v.apply(VehicleCommand::SetMode(Mode::Hold))
            .expect("position again");
    }

    #[test]
    fn an_rc_failure_is_a_manual_control_loss() {
        let air = Vector3::new(0.0, 0.0, -10.0);
        let mut v = vehicle();
        set(&mut v, "SYS_FAILURE_EN", 1.0);
        let mut t = flying_at(&mut v, air);
        let sticks = crate::vehicle::manual::Sticks::default();
        v.apply(VehicleCommand::ManualInput(sticks))
            .expect("sticks");
        v.apply(VehicleCommand::SetMode(Mode::Position))
            .expect("posctl");
        inject(&mut v, 104.0, 1.0, 0.0).expect("RC off");
        // Lost after COM_RC_LOSS_T, then COM_FAIL_ACT_T (5 s) held, then the return.
        for _ in 0..60 {
            v.apply(VehicleCommand::ManualInput(sticks))
                .expect("sent, not heard");
            t = hold_at(&mut v, t, 0.1, air);
        }
        assert_eq!(v.snapshot().mode, Mode::Rtl, "NAV_RCL_ACT 2");
    }
}

proptest! {
    /// Any parameters: a supported injection or none, never a panic; a decoded one names
    /// an instance that exists.
    #[test]
    fn any_parameters_decode_or_are_unsupported(
        u in prop::option::of(-10.0f64..300.0),
        k in prop::option::of(-2.0f64..10.0),
        i in prop::option::of(-2.0f64..300.0),
        p4 in prop::option::of(-10.0f64..5000.0),
        whole in any::<bool>(),
    ) {
        let r = |v: Option<f64>| if whole { v.map(f64::round) } else { v };
        if let Some(inj) = Injection::decode(r(u), r(k), r(i), p4) {
            let n = match inj.unit { Unit::Motor => 4, Unit::Servo => 16, _ => 1 };
            prop_assert!(inj.indices(n).end <= n);
            prop_assert!(LINK_DROP_RANGE_S.contains(&inj.duration_s));
        }
    }
}
