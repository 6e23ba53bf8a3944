//! The navigator against a perfect follower (the vehicle is where the setpoint is, each step):
//! every mission item kind, DO_JUMP bounds, RTL phases; and any mission that validates flies
//! without a panic.

use ::mission::geo::{DEFAULT_HOME, Geo};
use ::mission::items::{AltRef, DoCommand, Item, RawItem, Target, validate};
use nalgebra::Vector3;
use proptest::prelude::*;

use super::*;
use crate::time::SimTime;

/// The limits the navigator's tests fly with (the orbit's and the follower's start from them).
pub(super) const LIMITS: NavLimits = NavLimits {
    cruise_mps: 3.0,
    up_mps: 2.0,
    down_mps: 1.5,
    land_mps: 0.7,
    accept_m: 2.0,
    mc_alt_accept_m: 0.8,
    fw_alt_accept_m: 10.0,
    rtl_descend_alt_m: 30.0,
    rtl_land_delay_s: 0.0,
    rtl_type: 0,
    rtl_cone_deg: 0.0,
    rtl_min_dist_m: 10.0,
    rtl_approach_force: false,
    loiter_radius_m: 80.0,
    loiter_mps: 3.0,
    follow: super::follow::FollowParams::PX4,
};
pub(super) const DT_S: f64 = 0.004;

/// The navigator's input at `here` at `t_us`: a multicopter, home at the origin, landed below
/// 0.05 m, heading north.
pub(super) fn input_at(here: Vector3<f64>, t_us: u64) -> NavInput {
    NavInput {
        here,
        vel_ned_mps: Vector3::zeros(),
        landed: here.z > -0.05,
        home: Vector3::zeros(),
        origin: DEFAULT_HOME,
        now: SimTime::from_us(t_us),
        dt_s: DT_S,
        yaw_rad: 0.0,
        vtol: super::VtolNav::default(),
    }
}

/// Flies the navigator's setpoints for up to `seconds`; landed below 0.05 m. Returns the
/// actions and the positions, and stops early once the mission is complete.
struct Follower {
    nav: Navigator,
    here: Vector3<f64>,
    t_us: u64,
    actions: Vec<NavAction>,
    reached: Vec<u16>,
    top_m: f64,
}

impl Follower {
    fn new(items: Vec<Item>) -> Follower {
        let mut nav = Navigator::new(LIMITS);
        nav.set_mission(items);
        Follower {
            nav,
            here: Vector3::zeros(),
            t_us: 0,
            actions: Vec::new(),
            reached: Vec::new(),
            top_m: 0.0,
        }
    }

    fn fly(&mut self, seconds: f64) {
        for _ in 0..(seconds / DT_S) as u64 {
            self.t_us += 4000;
            let inp = input_at(self.here, self.t_us);
            let (sp, a) = self.nav.step(&inp);
            assert!(sp.pos_ned_m.iter().all(|v| v.is_finite()), "{sp:?}");
            self.here = sp.pos_ned_m;
            self.here.z = self.here.z.min(0.0);
            self.top_m = self.top_m.max(-self.here.z);
            self.actions.extend(a);
            self.reached.extend(self.nav.take_reached());
            if self.nav.mission_state() == MissionState::Complete {
                return;
            }
        }
    }
}

fn home_target(alt_m: f64) -> Target {
    Target {
        lat_lon_deg: None,
        alt_m,
        alt_ref: AltRef::Home,
    }
}

fn north_of_home(m: f64, alt_m: f64) -> Target {
    let g: Geo = DEFAULT_HOME.offset(&Vector3::new(m, 0.0, 0.0));
    Target {
        lat_lon_deg: Some((g.lat_deg, g.lon_deg)),
        alt_m,
        alt_ref: AltRef::Home,
    }
}

fn start_mission(f: &mut Follower) {
    let here = f.here;
    f.nav.start(Task::Mission, &here);
}

#[test]
fn takeoff_waypoint_servo_delay_land() {
    let servo = DoCommand::SetServo {
        output: 9,
        pwm_us: 1900,
    };
    let mut f = Follower::new(vec![
        Item::Takeoff {
            target: home_target(10.0),
        },
        Item::Waypoint {
            target: north_of_home(20.0, 10.0),
            hold_s: 1.0,
            accept_m: None,
        },
        Item::Do(servo),
        Item::Delay { seconds: 2.0 },
        Item::Land {
            target: home_target(0.0),
        },
    ]);
    start_mission(&mut f);
    f.fly(120.0);
    assert_eq!(f.nav.mission_state(), MissionState::Complete);
    assert_eq!(f.reached, vec![0, 1, 2, 3, 4]);
    assert_eq!(f.actions, vec![NavAction::Do(servo), NavAction::Landed]);
    assert!(
        (f.here.x - 20.0).abs() < 0.05 && f.here.z > -0.05,
        "landed at {:?}",
        f.here
    );
    assert!((f.top_m - 10.0).abs() < 0.01, "climbed to {}", f.top_m);
}

#[test]
fn items_not_on_this_vehicle_are_passed_over_and_said_once() {
    let gimbal = Item::Skipped {
        command: 1000,
        what: Some("gimbal"),
    };
    let mut f = Follower::new(vec![
        Item::Takeoff {
            target: home_target(5.0),
        },
        gimbal.clone(),
        Item::Waypoint {
            target: north_of_home(10.0, 5.0),
            hold_s: 0.0,
            accept_m: None,
        },
        gimbal,
        Item::Skipped {
            command: 189,
            what: None,
        },
        Item::Land {
            target: home_target(0.0),
        },
    ]);
    start_mission(&mut f);
    f.fly(120.0);
    assert_eq!(f.nav.mission_state(), MissionState::Complete);
    assert_eq!(f.reached, vec![0, 1, 2, 3, 4, 5]);
    assert_eq!(
        f.actions,
        vec![
            NavAction::Skipped {
                seq: 1,
                command: 1000,
                what: "gimbal"
            },
            NavAction::Landed
        ]
    );
}

#[test]
fn loiter_turns_fly_the_circle_at_the_loiter_speed() {
    let mut f = Follower::new(vec![
        Item::Takeoff {
            target: home_target(5.0),
        },
        Item::LoiterTurns {
            target: home_target(5.0),
            turns: 1.0,
            radius_m: 10.0,
            clockwise: true,
        },
    ]);
    start_mission(&mut f);
    let mut max_r: f64 = 0.0;
    for _ in 0..200 {
        f.fly(0.5);
        max_r = max_r.max(f.here.xy().norm());
        if f.nav.mission_state() == MissionState::Complete {
            break;
        }
    }
    assert_eq!(f.nav.mission_state(), MissionState::Complete);
    assert!((max_r - 10.0).abs() < 0.01, "radius {max_r}");
    // One turn of 2π·10 m at 3 m/s is 21 s, plus the climb and the way out.
    assert!(
        f.t_us > 21_000_000 && f.t_us < 40_000_000,
        "{} s",
        f.t_us as f64 * 1e-6
    );
}

#[test]
fn loiter_time_and_condition_delay_wait_in_sim_time() {
    let mut f = Follower::new(vec![
        Item::LoiterTime {
            target: home_target(0.0),
            time_s: 3.0,
        },
        Item::ConditionDelay { seconds: 2.0 },
    ]);
    start_mission(&mut f);
    f.fly(60.0);
    assert_eq!(f.nav.mission_state(), MissionState::Complete);
    let t_s = f.t_us as f64 * 1e-6;
    assert!((5.0..5.1).contains(&t_s), "{t_s} s");
}

#[test]
fn do_jump_repeats_then_goes_on_and_stays_in_bounds() {
    // The mission: a release, then a jump back to it once. It used to index past the
    // end of the mission and kill the vehicle process.
    let servo = DoCommand::SetServo {
        output: 9,
        pwm_us: 1900,
    };
    let mut f = Follower::new(vec![
        Item::Do(servo),
        Item::Jump {
            target_seq: 0,
            repeat: 1,
        },
    ]);
    start_mission(&mut f);
    f.fly(1.0);
    assert_eq!(f.nav.mission_state(), MissionState::Complete);
    assert_eq!(f.actions, vec![NavAction::Do(servo); 2], "done twice");
    assert_eq!(f.reached, vec![0, 1, 0, 1]);
    assert_eq!(f.nav.current(), 2);
}

#[test]
fn endless_jumps_over_do_items_do_not_hang_the_step() {
    let speed = DoCommand::ChangeSpeed {
        speed_mps: Some(2.0),
    };
    let mut f = Follower::new(vec![
        Item::Do(speed),
        Item::Jump {
            target_seq: 0,
            repeat: -1,
        },
    ]);
    start_mission(&mut f);
    f.fly(0.1);
    assert_eq!(
        f.nav.mission_state(),
        MissionState::Active,
        "still jumping, never stuck"
    );
    assert!(!f.actions.is_empty());
}

#[test]
fn set_current_out_of_range_is_refused() {
    let mut nav = Navigator::new(LIMITS);
    assert!(!nav.set_current(0), "no mission");
    nav.set_mission(vec![Item::Delay { seconds: 1.0 }]);
    assert!(nav.set_current(0) && !nav.set_current(1));
    assert_eq!(nav.mission_state(), MissionState::NotStarted);
    nav.set_mission(Vec::new());
    assert_eq!(nav.mission_state(), MissionState::NoMission);
}

/// Raw items from any command the vehicle knows (and some it does not), in any frame.
fn raw_item() -> impl Strategy<Value = RawItem> {
    let commands = prop::sample::select(vec![
        16u16, 17, 18, 19, 20, 21, 22, 93, 112, 177, 178, 183, 187, 211, 31,
    ]);
    (
        commands,
        prop::sample::select(vec![0u8, 2, 3, 5, 6]),
        prop::array::uniform4(prop_oneof![
            Just(f32::NAN),
            -3.0f32..20.0,
            Just(0.0f32),
            Just(1900.0)
        ]),
        -200i32..200,
        -200i32..200,
        -5.0f32..40.0,
    )
        .prop_map(|(command, frame, params, dx, dy, z)| RawItem {
            seq: 0,
            frame,
            command,
            current: 0,
            autocontinue: 1,
            params,
            x: if dx == 0 { 0 } else { 473_977_420 + dx * 10 },
            y: if dy == 0 { 0 } else { 85_455_940 + dy * 10 },
            z,
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Any mission the vehicle accepts flies (or waits) without a panic, with finite setpoints,
    /// and its current item stays within the mission.
    #[test]
    fn any_accepted_mission_flies_without_panic(raw in prop::collection::vec(raw_item(), 1..10)) {
        let raw: Vec<RawItem> = raw
            .into_iter()
            .enumerate()
            .map(|(i, r)| RawItem { seq: i as u16, ..r })
            .collect();
        let Ok(items) = validate(&raw) else { return Ok(()) };
        let n = items.len();
        let mut f = Follower::new(items);
        start_mission(&mut f);
        f.fly(30.0);
        prop_assert!(f.nav.current() <= n);
        let bad_servo = f
            .actions
            .iter()
            .any(|a| matches!(a, NavAction::Do(DoCommand::SetServo { output: 0, .. })));
        prop_assert!(!bad_servo);
    }
}

#[test]
fn a_hold_speed_limits_the_way_to_the_hold_point_until_the_next_task() {
    let mut f = Follower::new(Vec::new());
    f.here = Vector3::new(0.0, 0.0, -10.0);
    f.nav.start(
        Task::Hold {
            target: Vector3::new(30.0, 0.0, -10.0),
        },
        &f.here.clone(),
    );
    f.nav.set_hold_speed(Some(1.0));
    f.fly(5.0);
    assert!((f.here.x - 5.0).abs() < 0.1, "1 m/s: {}", f.here.x);
    // A new task: the cruise speed again (3 m/s here).
    let here = f.here;
    f.nav.start(
        Task::Hold {
            target: Vector3::new(30.0, 0.0, -10.0),
        },
        &here,
    );
    f.fly(2.0);
    assert!(
        (f.here.x - here.x - 6.0).abs() < 0.1,
        "3 m/s: {}",
        f.here.x - here.x
    );
}

/// Waypoints with no hold are flown through, as PX4 flies them: on a straight line at the
/// cruise speed, at a right angle at about half of it; the last one is stopped at.
#[test]
fn waypoints_without_a_hold_are_flown_through_at_the_corner_speed() {
    let wp = |north: f64, east: f64| {
        let g = DEFAULT_HOME.offset(&Vector3::new(north, east, 0.0));
        Item::Waypoint {
            target: Target {
                lat_lon_deg: Some((g.lat_deg, g.lon_deg)),
                alt_m: 10.0,
                alt_ref: AltRef::Home,
            },
            hold_s: 0.0,
            accept_m: None,
        }
    };
    let mut nav = Navigator::new(LIMITS);
    let mut here = Vector3::new(0.0, 0.0, -10.0);
    nav.set_mission(vec![wp(40.0, 0.0), wp(80.0, 0.0), wp(80.0, 40.0)]);
    nav.start(Task::Mission, &here);
    let mut speed_at = [None::<f64>; 3];
    let mut last = here;
    for i in 0..40_000u64 {
        let inp = input_at(here, i * 4000);
        let (sp, _) = nav.step(&inp);
        here = sp.pos_ned_m;
        let v = (here - last).xy().norm() / DT_S;
        last = here;
        for (k, p) in [(40.0, 0.0), (80.0, 0.0), (80.0, 40.0)].iter().enumerate() {
            if speed_at[k].is_none() && (here.xy() - nalgebra::Vector2::new(p.0, p.1)).norm() < 0.01
            {
                speed_at[k] = Some(v);
            }
        }
    }
    let [straight, corner, end] = speed_at.map(|s| s.expect("passed every waypoint"));
    assert!(straight > 0.95 * LIMITS.cruise_mps, "straight {straight}");
    assert!(
        (corner - 0.5 * LIMITS.cruise_mps).abs() < 0.3,
        "corner {corner}"
    );
    assert!(end < 0.3, "end {end}"); // braking: sqrt(2 a d) within 1 cm of the point
    assert!(matches!(nav.mission_state(), MissionState::Complete));
}
