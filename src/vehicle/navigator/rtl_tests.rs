//! The return's tests: its phases, RTL_DESCEND_ALT and RTL_LAND_DELAY, the rally points and
//! RTL_TYPE.

use ::mission::geo::DEFAULT_HOME;
use nalgebra::Vector3;

use super::rtl::RtlPhase;
use super::tests::{DT_S, LIMITS, input_at};
use super::*;

#[test]
fn rtl_climbs_returns_and_lands_in_three_phases() {
    let mut nav = Navigator::new(LIMITS);
    let mut here = Vector3::new(30.0, -20.0, -10.0);
    nav.start(Task::Hold { target: here }, &here);
    nav.start(
        Task::Rtl {
            alt: 30.0,
            phase: RtlPhase::Climb,
        },
        &here,
    );
    let mut phases = vec![RtlPhase::Climb];
    let mut landed_action = false;
    for i in 0..200_000u64 {
        let inp = input_at(here, i * 4000);
        let (sp, a) = nav.step(&inp);
        here = sp.pos_ned_m;
        here.z = here.z.min(0.0);
        if let Task::Rtl { phase, .. } = nav.task()
            && phases.last() != Some(&phase)
        {
            phases.push(phase);
            if phase == RtlPhase::Return {
                assert!(
                    (here.z + 30.0).abs() < 1.0,
                    "at the return altitude: {here:?}"
                );
            }
            if phase == RtlPhase::Descend {
                assert!(here.xy().norm() < LIMITS.accept_m, "over home: {here:?}");
            }
        }
        if a.contains(&NavAction::Landed) {
            landed_action = true;
            break;
        }
    }
    assert_eq!(
        phases,
        vec![
            RtlPhase::Climb,
            RtlPhase::Return,
            RtlPhase::Approach,
            RtlPhase::Descend
        ]
    );
    assert!(landed_action && here.xy().norm() < 1e-9);
}

/// From a return at 50 m: over home, down to RTL_DESCEND_ALT (20 m), RTL_LAND_DELAY (3 s) there,
/// then the landing; with the delay -1 it holds at 20 m.
#[test]
fn rtl_descends_to_rtl_descend_alt_and_waits_rtl_land_delay_before_it_lands() {
    for delay in [3.0, -1.0] {
        let limits = NavLimits {
            rtl_descend_alt_m: 20.0,
            rtl_land_delay_s: delay,
            ..LIMITS
        };
        let mut nav = Navigator::new(limits);
        let mut here = Vector3::new(0.0, 0.0, -50.0);
        nav.start(
            Task::Rtl {
                alt: 50.0,
                phase: RtlPhase::Climb,
            },
            &here,
        );
        let mut waited_s = 0.0;
        let mut landing_from = None;
        for i in 0..100_000u64 {
            let inp = input_at(here, i * 4000);
            let (sp, _) = nav.step(&inp);
            here = sp.pos_ned_m;
            match nav.task() {
                Task::Rtl {
                    phase: RtlPhase::Approach,
                    ..
                } if (here.z + 20.0).abs() < 0.8 => waited_s += DT_S,
                Task::Rtl {
                    phase: RtlPhase::Descend,
                    ..
                } if landing_from.is_none() => landing_from = Some(here.z),
                _ => {}
            }
            assert!(
                here.z > -50.5 && (landing_from.is_some() || here.z < -19.0),
                "{here:?}"
            );
        }
        if delay < 0.0 {
            assert_eq!(landing_from, None, "held");
            assert!((here.z + 20.0).abs() < 0.1);
        } else {
            let from = landing_from.expect("landed");
            assert!((from + 20.0).abs() < 0.8, "the landing started at {from}");
            // Counted from within 0.8 m of 20 m: the delay runs once the setpoint is there too.
            assert!(
                waited_s >= delay && waited_s < delay + 2.0,
                "waited {waited_s} s"
            );
        }
    }
}

/// Where an RTL lands with rally points (PX4's RTL_TYPE): 0, the closest of home and the
/// rally points; 1, the closest rally point even when home is closer; none uploaded: home.
#[test]
fn rtl_lands_at_the_closest_rally_point_as_rtl_type_says() {
    let land_from = |rtl_type: u8, rally: &[(f64, f64)], start: Vector3<f64>| {
        let limits = NavLimits { rtl_type, ..LIMITS };
        let mut nav = Navigator::new(limits);
        nav.set_rally(
            rally
                .iter()
                .map(|&(n, e)| approach::RallyPoint {
                    at: DEFAULT_HOME.offset(&Vector3::new(n, e, 0.0)),
                    approaches: Vec::new(),
                })
                .collect(),
        );
        let mut here = start;
        nav.start(Task::Hold { target: here }, &here);
        nav.start(
            Task::Rtl {
                alt: 30.0,
                phase: RtlPhase::Climb,
            },
            &here,
        );
        for i in 0..200_000u64 {
            let inp = input_at(here, i * 4000);
            let (sp, a) = nav.step(&inp);
            here = sp.pos_ned_m;
            here.z = here.z.min(0.0);
            if a.contains(&NavAction::Landed) {
                return here.xy();
            }
        }
        panic!("never landed");
    };
    let near =
        |a: nalgebra::Vector2<f64>, n: f64, e: f64| (a - nalgebra::Vector2::new(n, e)).norm() < 0.5;
    let out = Vector3::new(80.0, 0.0, -10.0);
    let rally = [(100.0, 0.0), (-200.0, 0.0)];
    assert!(
        near(land_from(0, &rally, out), 100.0, 0.0),
        "the rally point is closer"
    );
    assert!(
        near(
            land_from(0, &rally, Vector3::new(20.0, 0.0, -10.0)),
            0.0,
            0.0
        ),
        "home is"
    );
    assert!(
        near(
            land_from(1, &rally, Vector3::new(20.0, 0.0, -10.0)),
            100.0,
            0.0
        ),
        "type 1"
    );
    assert!(
        near(land_from(1, &[], out), 0.0, 0.0),
        "no rally point: home"
    );
}

/// PX4's VTOL approaches and RTL_APPR_FORCE, as the return's first step chooses them on the
/// wing: the approach closest to the vehicle with no wind known, the one downwind of the
/// landing point with wind; with RTL_APPR_FORCE a closer rally point without approaches is
/// passed over for home, which has them; as a multicopter no approach is flown.
#[test]
fn a_return_on_the_wing_chooses_its_approach_and_rtl_appr_force_its_point() {
    let geo = |n: f64, e: f64, up: f64| DEFAULT_HOME.offset(&Vector3::new(n, e, -up));
    let approach = |n: f64, e: f64| approach::Approach {
        at: geo(n, e, 30.0),
        radius_m: Some(80.0),
    };
    let rally = vec![
        approach::RallyPoint {
            at: geo(0.0, 0.0, 0.0),
            approaches: vec![approach(300.0, 0.0), approach(-300.0, 0.0)],
        },
        approach::RallyPoint {
            at: geo(500.0, 0.0, 0.0),
            approaches: Vec::new(),
        },
    ];
    let first_step = |force: bool, wind: (f64, f64), fixed_wing: bool, from: Vector3<f64>| {
        let limits = NavLimits {
            rtl_approach_force: force,
            ..LIMITS
        };
        let mut nav = Navigator::new(limits);
        nav.set_rally(rally.clone());
        nav.start(
            Task::Rtl {
                alt: 60.0,
                phase: RtlPhase::Return,
            },
            &from,
        );
        let mut inp = input_at(from, 0);
        inp.vtol.fixed_wing = fixed_wing;
        inp.vtol.wind_ne_mps = nalgebra::Vector2::new(wind.0, wind.1);
        nav.step(&inp);
        (nav.rtl_route.map(|r| r.point().xy()), nav.rtl_approach)
    };
    let far_north = Vector3::new(700.0, 0.0, -60.0);
    let (dest, a) = first_step(false, (0.0, 0.0), true, far_north);
    let d = dest.expect("a point");
    assert!(
        (d - nalgebra::Vector2::new(500.0, 0.0)).norm() < 1e-6,
        "the closer rally point"
    );
    assert_eq!(a, None, "it has no approaches");
    let (dest, a) = first_step(true, (0.0, 0.0), true, far_north);
    assert!(
        dest.expect("a point").norm() < 1e-6,
        "RTL_APPR_FORCE: home, which has them"
    );
    let a = a.expect("an approach");
    assert!(
        (a.centre - Vector3::new(300.0, 0.0, -30.0)).norm() < 1e-6,
        "the closest: {a:?}"
    );
    assert_eq!(a.radius_m, 80.0);
    let (_, a) = first_step(true, (0.0, 0.0), true, Vector3::new(-700.0, 0.0, -60.0));
    assert!(
        (a.expect("approach").centre.x + 300.0).abs() < 1e-6,
        "closest to the south"
    );
    let (_, a) = first_step(true, (-5.0, 0.0), true, far_north);
    assert!(
        (a.expect("approach").centre.x + 300.0).abs() < 1e-6,
        "a wind blowing south: the approach south of home (landing northwards, into it)"
    );
    let (_, a) = first_step(true, (0.0, 0.0), false, far_north);
    assert_eq!(a, None, "a multicopter flies no approach");
}
