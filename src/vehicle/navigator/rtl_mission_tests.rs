//! The mission returns (RTL_TYPE 2 and 3) and the return cone (RTL_CONE_ANG) against a perfect
//! follower.

use ::mission::geo::DEFAULT_HOME;
use ::mission::items::{AltRef, DoCommand, Item, Target};
use nalgebra::{Vector2, Vector3};

use super::rtl::RtlPhase;
use super::tests::{LIMITS, input_at};
use super::*;

/// `(north, east)` of home at 20 m.
fn at(n: f64, e: f64) -> Target {
    let g = DEFAULT_HOME.offset(&Vector3::new(n, e, 0.0));
    Target {
        lat_lon_deg: Some((g.lat_deg, g.lon_deg)),
        alt_m: 20.0,
        alt_ref: AltRef::Home,
    }
}

fn wp(n: f64, e: f64) -> Item {
    Item::Waypoint {
        target: at(n, e),
        hold_s: 5.0,
        accept_m: None,
    }
}

fn land_start() -> Item {
    Item::Skipped {
        command: ::mission::items::CMD_DO_LAND_START,
        what: None,
    }
}

const RELEASE: Item = Item::Do(DoCommand::Gripper {
    instance: 1,
    release: true,
});

/// Where a return flies: the points the follower passed within 1 m of (of `watch`), the
/// actions, where it landed.
struct Return {
    passed: Vec<usize>,
    actions: Vec<NavAction>,
    landed: Vector2<f64>,
}

/// Flies the mission to item `to` (its first point reached), then RTL as `rtl_type` says.
fn fly_return(rtl_type: u8, items: Vec<Item>, to: usize, watch: &[(f64, f64)]) -> Return {
    let mut nav = Navigator::new(NavLimits { rtl_type, ..LIMITS });
    nav.set_mission(items);
    let mut here = Vector3::new(0.0, 0.0, -20.0);
    nav.start(Task::Hold { target: here }, &here);
    nav.start(Task::Mission, &here);
    let mut t = 0u64;
    let mut step = |nav: &mut Navigator, here: &mut Vector3<f64>| {
        t += 4000;
        let (sp, a) = nav.step(&input_at(*here, t));
        *here = sp.pos_ned_m;
        here.z = here.z.min(0.0);
        a
    };
    for n in 0.. {
        if nav.current() >= to {
            break;
        }
        step(&mut nav, &mut here);
        assert!(n < 250 * 600, "never reached item {to}");
    }
    nav.start(
        Task::Rtl {
            alt: 30.0,
            phase: RtlPhase::Climb,
        },
        &here,
    );
    let mut r = Return {
        passed: Vec::new(),
        actions: Vec::new(),
        landed: Vector2::zeros(),
    };
    for _ in 0..250 * 900 {
        let a = step(&mut nav, &mut here);
        for (k, &(n, e)) in watch.iter().enumerate() {
            if (here.xy() - Vector2::new(n, e)).norm() < 1.0 && r.passed.last() != Some(&k) {
                r.passed.push(k);
            }
        }
        if a.contains(&NavAction::Landed) {
            r.actions.extend(a);
            r.landed = here.xy();
            return r;
        }
        r.actions.extend(a);
    }
    panic!("never landed: at {here:?}, {:?}", nav.task());
}

/// RTL_TYPE 2 with a landing: on from the item being flown, through the rest (no hold, no
/// release), to the landing after DO_LAND_START.
#[test]
fn rtl_type_2_flies_the_mission_on_to_its_landing() {
    let items = vec![
        wp(40.0, 0.0),
        RELEASE,
        wp(40.0, 40.0),
        land_start(),
        wp(0.0, 60.0),
        Item::Land {
            target: at(0.0, 80.0),
        },
    ];
    let watch = [(40.0, 0.0), (40.0, 40.0), (0.0, 60.0)];
    let r = fly_return(2, items, 1, &watch);
    assert_eq!(r.passed, vec![0, 1, 2], "on through the mission");
    assert!(
        (r.landed - Vector2::new(0.0, 80.0)).norm() < 0.5,
        "{:?}",
        r.landed
    );
    assert!(
        !r.actions.iter().any(|a| matches!(a, NavAction::Do(_))),
        "no DO item acted on in the return: {:?}",
        r.actions
    );
}

/// RTL_TYPE 2 without a landing: back along the mission to its first point, then home at that
/// height and down there.
#[test]
fn rtl_type_2_flies_a_mission_without_a_landing_back_then_home() {
    let items = vec![
        wp(40.0, 0.0),
        wp(40.0, 40.0),
        wp(0.0, 60.0),
        wp(-20.0, 60.0),
    ];
    let watch = [(40.0, 0.0), (40.0, 40.0), (0.0, 60.0)];
    let r = fly_return(2, items, 3, &watch);
    assert_eq!(r.passed, vec![2, 1, 0], "back the way it came");
    assert!(r.landed.norm() < 0.5, "home: {:?}", r.landed);
}

/// RTL_TYPE 3: the mission's landing start when it is closer than home (reached at the return
/// altitude, then the landing flown); home when home is closer. Types 0 and 1 ignore the
/// mission's landing.
#[test]
fn rtl_type_3_takes_the_closest_of_home_and_the_mission_landing() {
    let items = vec![
        wp(150.0, 0.0),
        wp(150.0, 10.0),
        land_start(),
        wp(120.0, 0.0),
        Item::Land {
            target: at(100.0, 0.0),
        },
    ];
    let watch = [(120.0, 0.0)];
    let far = fly_return(3, items.clone(), 2, &watch);
    assert_eq!(far.passed, vec![0], "via the landing start");
    assert!(
        (far.landed - Vector2::new(100.0, 0.0)).norm() < 0.5,
        "{:?}",
        far.landed
    );
    let direct = fly_return(0, items.clone(), 2, &watch);
    assert!(
        direct.landed.norm() < 0.5,
        "type 0 goes home: {:?}",
        direct.landed
    );
    let near = vec![
        wp(10.0, 0.0),
        wp(10.0, 10.0),
        land_start(),
        wp(120.0, 0.0),
        Item::Land {
            target: at(100.0, 0.0),
        },
    ];
    let home = fly_return(3, near, 2, &[]);
    assert!(
        home.landed.norm() < 0.5,
        "home is closer: {:?}",
        home.landed
    );
}

/// RTL_TYPE 2 with no mission: straight home.
#[test]
fn rtl_type_2_without_a_mission_goes_home() {
    let mut nav = Navigator::new(NavLimits {
        rtl_type: 2,
        ..LIMITS
    });
    let mut here = Vector3::new(30.0, 0.0, -20.0);
    nav.start(Task::Hold { target: here }, &here);
    nav.start(
        Task::Rtl {
            alt: 30.0,
            phase: RtlPhase::Climb,
        },
        &here,
    );
    for i in 0..250 * 300u64 {
        let (sp, a) = nav.step(&input_at(here, i * 4000));
        here = sp.pos_ned_m;
        here.z = here.z.min(0.0);
        if a.contains(&NavAction::Landed) {
            assert!(here.xy().norm() < 0.5, "{here:?}");
            return;
        }
    }
    panic!("never landed");
}

/// RTL_CONE_ANG (PX4's, 45 deg by default): a multicopter's return started within
/// RTL_MIN_DIST of home climbs only to the cone (6 m up at 6 m out; at 1 m out, twice that;
/// never below where it is), beyond it to the return altitude; with the cone off, always
/// the return altitude.
#[test]
fn the_return_cone_caps_the_climb_near_home() {
    let top = |cone_deg: f64, start: Vector3<f64>| {
        let mut nav = Navigator::new(NavLimits {
            rtl_cone_deg: cone_deg,
            ..LIMITS
        });
        let mut here = start;
        nav.start(Task::Hold { target: here }, &here);
        nav.start(
            Task::Rtl {
                alt: 30.0f64.max(-here.z),
                phase: RtlPhase::Climb,
            },
            &here,
        );
        let mut top = 0.0f64;
        for i in 0..250 * 300u64 {
            let (sp, a) = nav.step(&input_at(here, i * 4000));
            here = sp.pos_ned_m;
            here.z = here.z.min(0.0);
            top = top.max(-here.z);
            if a.contains(&NavAction::Landed) {
                assert!(here.xy().norm() < 0.5, "{here:?}");
                return top;
            }
        }
        panic!("never landed");
    };
    let near = |a: f64, b: f64| (a - b).abs() < 0.1;
    assert!(near(top(45.0, Vector3::new(6.0, 0.0, -3.0)), 6.0));
    assert!(near(top(45.0, Vector3::new(0.0, 1.0, -1.0)), 2.0));
    assert!(
        near(top(45.0, Vector3::new(5.0, 0.0, -8.0)), 8.0),
        "never down"
    );
    assert!(near(
        top(25.0, Vector3::new(6.0, 0.0, -3.0)),
        6.0 / 25f64.to_radians().tan()
    ));
    assert!(near(top(45.0, Vector3::new(20.0, 0.0, -3.0)), 30.0));
    assert!(near(top(0.0, Vector3::new(6.0, 0.0, -3.0)), 30.0));
}
