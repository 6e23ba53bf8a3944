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
                .map(|&(n, e)| DEFAULT_HOME.offset(&Vector3::new(n, e, 0.0)))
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
