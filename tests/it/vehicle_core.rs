//! The vehicle core flown against the plant by direct calls (no sockets): arming, take-off,
//! a mission with two releases, landing and auto-disarm.

use mission::items::{DoCommand, Item, RawItem, validate};
use sitl::{Plant, Vehicle};
use vtol_sitl::params::Params;
use vtol_sitl::vehicle::{
    Event, Mode, PlantNotice, Refusal, Vehicle as Autopilot, VehicleCommand as C,
};

fn setup() -> (Autopilot, Plant) {
    let v = Vehicle::paper();
    let s = mission::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/mission/scenarios/helix-drop.toml"
    ))
    .expect("scenario");
    let o = vtol_sitl::sim::SimOptions::for_scenario(&s);
    let params: Params = vtol_sitl::sim::params_for(&s, &v, &o).expect("params");
    (Autopilot::new(params).expect("autopilot"), Plant::new(v))
}

/// Steps both for `seconds` (250 Hz), feeding plant texts back; returns the autopilot events.
fn fly(ap: &mut Autopilot, plant: &mut Plant, seconds: f64) -> Vec<Event> {
    let mut events = Vec::new();
    for _ in 0..(seconds * 250.0) as u64 {
        vtol_sitl::plant_link::step_direct(ap, plant, 4000);
        let s = plant.state();
        assert!(
            s.crash.is_none(),
            "crashed at {} s",
            s.time_us as f64 * 1e-6
        );
        events.append(&mut ap.take_events());
    }
    events
}

fn item(seq: u16, command: u16, frame: u8, params: [f32; 4], z: f32) -> RawItem {
    RawItem {
        seq,
        frame,
        command,
        current: 0,
        autocontinue: 1,
        params,
        x: 0,
        y: 0,
        z,
    }
}

#[test]
fn refuses_to_arm_without_state_then_arms() {
    let (mut ap, mut plant) = setup();
    assert!(matches!(
        ap.apply(C::Arm { force: false }),
        Err(Refusal::Denied(_))
    ));
    assert!(
        ap.take_events()
            .iter()
            .any(|e| matches!(e, Event::Text(_, t) if t.contains("Arming denied")))
    );
    fly(&mut ap, &mut plant, 0.1);
    assert!(ap.apply(C::Arm { force: false }).is_ok());
    // Into a mission without one: refused.
    ap.apply(C::Disarm { force: false })
        .expect("disarm on ground");
    assert!(ap.apply(C::SetMode(Mode::Mission)).is_err());
}

#[test]
fn takeoff_hold_land_and_auto_disarm() {
    let (mut ap, mut plant) = setup();
    fly(&mut ap, &mut plant, 0.1);
    ap.apply(C::Arm { force: false }).expect("arms");
    ap.apply(C::Takeoff {
        alt_amsl_m: Some(498.0),
    })
    .expect("takes off");
    fly(&mut ap, &mut plant, 20.0);
    let z = plant.state().pos_ned_m.z;
    assert!((z + 10.0).abs() < 0.3, "altitude {}", -z);
    assert_eq!(ap.snapshot().mode, Mode::Hold);
    ap.apply(C::Land).expect("lands");
    let ev = fly(&mut ap, &mut plant, 25.0);
    assert!(plant.state().on_ground);
    assert!(!ap.snapshot().armed, "auto-disarmed");
    assert!(ev.iter().any(|e| matches!(e, Event::Armed(false))));
}

#[test]
fn mission_with_two_releases_flown_to_landing() {
    let (mut ap, mut plant) = setup();
    // Take off to 15 m, fly 20 m north, release right, wait, release left (gripper), land.
    let raw = vec![
        item(0, 22, 3, [0.0; 4], 15.0),
        RawItem {
            x: 473_979_220,
            y: 85_455_940,
            ..item(1, 16, 3, [1.0, 0.0, 0.0, 0.0], 15.0)
        },
        item(2, 183, 2, [9.0, 1900.0, 0.0, 0.0], 0.0),
        item(3, 93, 2, [10.0, 0.0, 0.0, 0.0], 0.0),
        item(4, 211, 2, [2.0, 0.0, 0.0, 0.0], 0.0),
        item(5, 21, 3, [0.0; 4], 0.0),
    ];
    let items: Vec<Item> = validate(&raw).expect("valid");
    fly(&mut ap, &mut plant, 0.1);
    ap.apply(C::SetMission { items, plan_id: 1 })
        .expect("mission");
    ap.apply(C::SetMode(Mode::Mission)).expect("mission mode");
    ap.apply(C::Arm { force: false })
        .expect("arms into the mission");
    let ev = fly(&mut ap, &mut plant, 120.0);
    let s = plant.state();
    assert!(s.attached.is_empty(), "both released");
    assert!(s.on_ground && !ap.snapshot().armed, "landed and disarmed");
    assert!(
        (s.pos_ned_m.x - 20.0).abs() < 1.0,
        "landed at the waypoint, x {}",
        s.pos_ned_m.x
    );
    let released: Vec<_> = ev
        .iter()
        .filter_map(|e| match e {
            Event::Notice(PlantNotice::Released {
                station,
                servo_output,
            }) => Some((station.clone(), *servo_output)),
            _ => None,
        })
        .collect();
    assert_eq!(
        released,
        vec![
            ("right".to_string(), Some(9)),
            ("left".to_string(), Some(10))
        ]
    );
    assert_eq!(ap.snapshot().released_mask, 0b11);
    let reached: Vec<u16> = ev
        .iter()
        .filter_map(|e| {
            if let Event::ItemReached(s) = e {
                Some(*s)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(reached, vec![0, 1, 2, 3, 4, 5]);
    // Releasing again: acknowledged, reported, nothing changes.
    ap.apply(C::Do(DoCommand::SetServo {
        output: 9,
        pwm_us: 1900,
    }))
    .expect("ok");
    assert!(
        ap.take_events()
            .iter()
            .any(|e| matches!(e, Event::Text(_, t) if t == "payload right already released"))
    );
}

#[test]
fn rtl_climbs_to_the_return_altitude_and_no_higher_then_lands_home() {
    let (mut ap, mut plant) = setup();
    fly(&mut ap, &mut plant, 0.1);
    ap.apply(C::Arm { force: false }).expect("arms");
    ap.apply(C::Takeoff {
        alt_amsl_m: Some(498.0),
    })
    .expect("takes off");
    fly(&mut ap, &mut plant, 15.0);
    // Somewhere else first: 30 m north, 20 m west, 10 m up.
    let there = mission::geo::DEFAULT_HOME.offset(&nalgebra::Vector3::new(30.0, -20.0, -10.0));
    ap.apply(C::Reposition {
        lat_lon_deg: Some((there.lat_deg, there.lon_deg)),
        alt: Some((10.0, mission::items::AltRef::Home)),
        speed_mps: None,
        yaw_rad: None,
    })
    .expect("reposition");
    fly(&mut ap, &mut plant, 25.0);
    ap.apply(C::ReturnToLaunch).expect("rtl");
    let mut top: f64 = 0.0;
    let mut s = plant.state();
    for _ in 0..150 {
        fly(&mut ap, &mut plant, 1.0);
        s = plant.state();
        top = top.max(-s.pos_ned_m.z);
    }
    let ret = ap.params().get("RTL_RETURN_ALT").expect("param");
    // A little overshoot at the top of the climb (the setpoint stops climbing abruptly).
    assert!(
        (top - ret).abs() < 1.0,
        "climbed to {top} m for a return altitude of {ret} m"
    );
    assert!(s.on_ground && !ap.snapshot().armed, "landed and disarmed");
    assert!(
        s.pos_ned_m.xy().norm() < 1.0,
        "at home, {} m off",
        s.pos_ned_m.xy().norm()
    );
}

/// Tilt from level of the plant's attitude, degrees.
fn tilt_deg(s: &sitl::State) -> f64 {
    let z = s.attitude * nalgebra::Vector3::z();
    z.z.clamp(-1.0, 1.0).acos().to_degrees()
}

/// A half turn asked in OFFBOARD position control at 2 m, as a PX4 client flies it: the
/// vehicle turns in place within a few degrees of level, and a goto 5 m east with the half turn
/// back gets there within MPC_TILTMAX_AIR (PX4's tilt-first attitude control, MC_YAW_WEIGHT;
/// with the full quaternion error, MC_YAW_WEIGHT 1, that goto crashes).
#[test]
fn an_offboard_half_turn_at_two_metres_stays_level() {
    use nalgebra::Vector3;
    use vtol_sitl::control::Setpoint;
    let (mut ap, mut plant) = setup();
    fly(&mut ap, &mut plant, 1.0);
    let here = Vector3::new(0.0, 0.0, -2.0);
    let hold = |yaw: f64, at: Vector3<f64>| C::OffboardSetpoint(Setpoint::hold(at, yaw).into());
    ap.apply(hold(0.0, here)).expect("stored");
    ap.apply(C::Arm { force: false }).expect("arms");
    ap.apply(C::SetMode(Mode::Offboard)).expect("offboard");
    // Holds `sp` for `secs`, sent at 50 Hz: the largest tilt.
    let fly_holding = |ap: &mut Autopilot, plant: &mut Plant, secs: f64, sp: C| {
        let mut worst = 0.0f64;
        for _ in 0..(secs * 50.0) as u32 {
            ap.apply(sp.clone()).expect("stored");
            fly(ap, plant, 0.02);
            worst = worst.max(tilt_deg(&plant.state()));
        }
        worst
    };
    fly_holding(&mut ap, &mut plant, 8.0, hold(0.0, here));
    let start = plant.state().pos_ned_m;
    let worst = fly_holding(&mut ap, &mut plant, 10.0, hold(std::f64::consts::PI, here));
    let turned = plant.state();
    assert!(worst < 5.0, "tilted {worst:.1} deg in the half turn");
    assert!((turned.pos_ned_m - start).norm() < 0.2);
    let east = Vector3::new(0.0, 5.0, -2.0);
    let worst = fly_holding(&mut ap, &mut plant, 10.0, hold(0.0, east));
    assert!(
        worst < 35.0,
        "tilted {worst:.1} deg in the goto (MPC_TILTMAX_AIR 35)"
    );
    assert!((plant.state().pos_ned_m - east).norm() < 0.3);
}

/// RTL from OFFBOARD starts where the vehicle is, as PX4's: it climbs over the point it was
/// at (it flew 23 m sideways first, towards a setpoint left from before the offboard flight).
#[test]
fn rtl_from_offboard_climbs_where_the_vehicle_is() {
    use nalgebra::Vector3;
    use vtol_sitl::control::Setpoint;
    let (mut ap, mut plant) = setup();
    fly(&mut ap, &mut plant, 1.0);
    let at = |p: Vector3<f64>| C::OffboardSetpoint(Setpoint::hold(p, 0.0).into());
    ap.apply(at(Vector3::new(0.0, 0.0, -5.0))).expect("stored");
    ap.apply(C::Arm { force: false }).expect("arms");
    ap.apply(C::SetMode(Mode::Offboard)).expect("offboard");
    let far = Vector3::new(30.0, 20.0, -8.0);
    for k in 0..(30 * 50) {
        let p = if k < 250 {
            Vector3::new(0.0, 0.0, -5.0)
        } else {
            far
        };
        ap.apply(at(p)).expect("stored");
        fly(&mut ap, &mut plant, 0.02);
    }
    let start = plant.state().pos_ned_m;
    assert!((start - far).norm() < 0.5, "offboard got there: {start:?}");
    ap.apply(C::ReturnToLaunch).expect("rtl");
    // The climb (to RTL_RETURN_ALT, 60 m) over where it was: no leg towards the take-off.
    let mut worst = 0.0f64;
    for _ in 0..(8 * 50) {
        fly(&mut ap, &mut plant, 0.02);
        worst = worst.max((plant.state().pos_ned_m - start).xy().norm());
    }
    assert!(worst < 1.0, "moved {worst:.2} m sideways in the climb");
    assert!(-plant.state().pos_ned_m.z > 15.0, "climbing");
}

/// A NAV_LAND 30 m from where the multicopter hovers, as PX4 flies it ("move to land"): to
/// the point at its height first, then down there; no descent on the way (it descended at the
/// land speed while it flew over).
#[test]
fn a_land_item_far_away_is_flown_to_before_the_descent() {
    use nalgebra::Vector3;
    use vtol_sitl::control::Setpoint;
    let (mut ap, mut plant) = setup();
    fly(&mut ap, &mut plant, 1.0);
    let at = Vector3::new(30.0, 0.0, -20.0);
    let sp = || C::OffboardSetpoint(Setpoint::hold(at, 0.0).into());
    ap.apply(sp()).expect("stored");
    ap.apply(C::Arm { force: false }).expect("arms");
    ap.apply(C::SetMode(Mode::Offboard)).expect("offboard");
    for _ in 0..(25 * 50) {
        ap.apply(sp()).expect("stored");
        fly(&mut ap, &mut plant, 0.02);
    }
    assert!(
        (plant.state().pos_ned_m - at).norm() < 0.5,
        "{:?}",
        plant.state().pos_ned_m
    );
    let home = mission::geo::DEFAULT_HOME;
    let land = item(0, 21, 3, [0.0; 4], 0.0);
    let land = RawItem {
        x: (home.lat_deg * 1e7).round() as i32,
        y: (home.lon_deg * 1e7).round() as i32,
        ..land
    };
    let items = validate(&[land]).expect("valid");
    ap.apply(C::SetMission { items, plan_id: 1 })
        .expect("upload");
    ap.apply(C::SetMode(Mode::Mission)).expect("mission");
    let mut lowest_far = f64::MAX;
    for _ in 0..(120 * 10) {
        fly(&mut ap, &mut plant, 0.1);
        let s = plant.state();
        if s.pos_ned_m.xy().norm() > 4.0 {
            lowest_far = lowest_far.min(-s.pos_ned_m.z);
        }
        if !ap.snapshot().armed {
            break;
        }
    }
    let s = plant.state();
    assert!(!ap.snapshot().armed, "landed and disarmed");
    assert!(
        s.pos_ned_m.xy().norm() < 1.0,
        "at the point: {:?}",
        s.pos_ned_m
    );
    assert!(lowest_far > 19.0, "down to {lowest_far:.1} m on the way");
}

/// Offboard attitude from the ground at high thrust (a climb toward 10 m/s, where the wing's
/// post-stall pitching moment, nose-up, is tens of N m): the attitude asked is held within 5
/// deg, as PX4's allocation and integrators hold it. It pitched up 15 deg on a level setpoint
/// at thrust 0.8, and a -20 deg setpoint ended at -1.3 deg: the rate integrators were limited
/// to 3 rad/s^2, 3.7 N m on the pitch axis.
#[test]
fn offboard_attitude_at_high_thrust_is_held_through_the_climb() {
    use nalgebra::UnitQuaternion;
    use vtol_sitl::vehicle::OffboardInput;
    // At full thrust the rotors have no headroom: the pitch torque comes out of the collective,
    // which the integrator reaches a little later (3.7 and 4.0 deg at 0.8, 5.8 and 6.2 at 1).
    let cases = [
        (0.0, 0.8, 0.0, 5.0),
        (-20.0, 0.8, 1.0, 5.0),
        (0.0, 1.0, 0.0, 7.5),
        (-20.0, 1.0, 1.0, 7.5),
    ];
    for (pitch_deg, thrust, settle_s, within_deg) in cases {
        let (mut ap, mut plant) = setup();
        fly(&mut ap, &mut plant, 1.0);
        let attitude = UnitQuaternion::from_euler_angles(0.0, f64::to_radians(pitch_deg), 0.0);
        let sp = || C::OffboardSetpoint(OffboardInput::Attitude { attitude, thrust });
        ap.apply(sp()).expect("stored");
        ap.apply(C::Arm { force: false }).expect("arms");
        ap.apply(C::SetMode(Mode::Offboard)).expect("offboard");
        let (mut worst_deg, mut climb_mps) = (0.0f64, 0.0f64);
        for i in 0..(8 * 50) {
            ap.apply(sp()).expect("stored");
            fly(&mut ap, &mut plant, 0.02);
            let s = plant.state();
            climb_mps = climb_mps.max(-s.vel_ned_mps.z);
            if i as f64 * 0.02 >= settle_s {
                worst_deg = worst_deg.max(s.attitude.angle_to(&attitude).to_degrees());
            }
        }
        assert!(climb_mps > 8.0, "a fast climb: {climb_mps:.1} m/s");
        assert!(
            worst_deg < within_deg,
            "pitch {pitch_deg} at thrust {thrust}: {worst_deg:.1} deg off"
        );
    }
}
