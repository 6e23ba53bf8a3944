//! The arbiter's table and property tests.

use super::*;
use proptest::prelude::*;

/// Each condition with an action that the parameters can give it.
fn actions_of(c: Condition) -> Vec<Action> {
    use Action::*;
    match c {
        Condition::DataLinkLost | Condition::ManualControlLost => {
            vec![Warn, Hold, Return, Land, Terminate, Disarm]
        }
        Condition::OffboardLost => vec![Position, Return, Land, Hold, Terminate, Disarm],
        Condition::PositionLost => vec![Warn, Altitude, Descend],
        Condition::BatteryLow => vec![Warn],
        Condition::BatteryCritical => vec![Warn, Return, Land],
        Condition::BatteryEmergency => vec![Warn, Return, Land],
        Condition::GeofenceBreached => vec![Warn, Hold, Return, Terminate, Land],
        Condition::AttitudeFailure => vec![Warn, Terminate],
        Condition::QuadChute => vec![Hold],
    }
}

fn one(c: Condition, a: Action) -> Conditions {
    let mut n = Conditions::default();
    n.raise(c, a);
    n
}

#[test]
fn the_issues_case_a_critical_battery_landing_is_not_turned_into_a_return() {
    let mut arb = Arbiter::default();
    let mut now = one(Condition::BatteryCritical, Action::Land);
    assert_eq!(
        arb.update(0, &now, true, None),
        vec![Decision::Act {
            started: Condition::BatteryCritical,
            cause: Condition::BatteryCritical,
            action: Action::Land
        }]
    );
    now.raise(Condition::DataLinkLost, Action::Return);
    assert_eq!(
        arb.update(0, &now, true, None),
        vec![Decision::Said {
            started: Condition::DataLinkLost,
            in_force: Some(Action::Land)
        }]
    );
    assert_eq!(
        arb.in_force(),
        Some((Condition::BatteryCritical, Action::Land))
    );
}

#[test]
fn a_return_for_the_link_escalates_to_a_landing_for_the_battery() {
    let mut arb = Arbiter::default();
    let mut now = one(Condition::DataLinkLost, Action::Return);
    arb.update(0, &now, true, None);
    now.raise(Condition::BatteryCritical, Action::Land);
    assert_eq!(
        arb.update(0, &now, true, None),
        vec![Decision::Act {
            started: Condition::BatteryCritical,
            cause: Condition::BatteryCritical,
            action: Action::Land
        }]
    );
}

/// Every pair of conditions, with every action each can have, in both orders and at
/// once: the action in force at the end is the more severe of the two (or none when both
/// warn), and the second acts only if it is more severe than the first.
#[test]
fn every_pair_in_both_orders_ends_in_the_more_severe() {
    for &c1 in &Condition::ALL {
        for &c2 in Condition::ALL.iter().filter(|c| **c != c1) {
            for &a1 in &actions_of(c1) {
                for &a2 in &actions_of(c2) {
                    let most = a1.max(a2);
                    let expect = (most > Action::Warn).then_some(most);
                    // One after the other.
                    let mut arb = Arbiter::default();
                    let first = arb.update(0, &one(c1, a1), true, None);
                    let mut both = one(c1, a1);
                    both.raise(c2, a2);
                    let second = arb.update(0, &both, true, None);
                    assert_eq!(
                        arb.in_force().map(|f| f.1),
                        expect,
                        "{c1:?} {a1:?} then {c2:?} {a2:?}"
                    );
                    assert_eq!(first.len(), 1);
                    assert_eq!(second.len(), 1);
                    let acted = matches!(second[0], Decision::Act { .. });
                    assert_eq!(
                        acted,
                        a2 > a1 && a2 > Action::Warn,
                        "{c1:?} {a1:?} then {c2:?} {a2:?}: {second:?}"
                    );
                    // At once: one acts (the more severe), the other is said.
                    let mut arb = Arbiter::default();
                    let d = arb.update(0, &both, true, None);
                    assert_eq!(d.len(), 2);
                    assert_eq!(arb.in_force().map(|f| f.1), expect);
                    let acts = d
                        .iter()
                        .filter(|d| matches!(d, Decision::Act { .. }))
                        .count();
                    assert_eq!(acts, usize::from(expect.is_some()), "{d:?}");
                }
            }
        }
    }
}

#[test]
fn an_action_stays_when_its_cause_clears_and_a_lesser_one_then_does_not_act() {
    let mut arb = Arbiter::default();
    arb.update(
        0,
        &one(Condition::GeofenceBreached, Action::Land),
        true,
        None,
    );
    // Back inside: the landing goes on.
    arb.update(0, &Conditions::default(), true, None);
    assert_eq!(arb.in_force().map(|f| f.1), Some(Action::Land));
    let d = arb.update(0, &one(Condition::DataLinkLost, Action::Return), true, None);
    assert!(matches!(d[0], Decision::Said { .. }));
    assert_eq!(arb.in_force().map(|f| f.1), Some(Action::Land));
}

#[test]
fn a_return_while_returning_or_landing_changes_nothing_but_is_held() {
    for flown in [Action::Return, Action::Land] {
        let mut arb = Arbiter::default();
        let d = arb.update(
            0,
            &one(Condition::DataLinkLost, Action::Return),
            true,
            Some(flown),
        );
        assert_eq!(
            d,
            vec![Decision::Said {
                started: Condition::DataLinkLost,
                in_force: Some(Action::Return)
            }]
        );
        // Held: a lesser cause after it does not act.
        let mut now = one(Condition::DataLinkLost, Action::Return);
        now.raise(Condition::GeofenceBreached, Action::Hold);
        assert!(matches!(
            arb.update(0, &now, true, Some(flown))[0],
            Decision::Said { .. }
        ));
    }
    // A landing while returning is more: it acts.
    let mut arb = Arbiter::default();
    let d = arb.update(
        0,
        &one(Condition::BatteryCritical, Action::Land),
        true,
        Some(Action::Return),
    );
    assert!(matches!(
        d[0],
        Decision::Act {
            action: Action::Land,
            ..
        }
    ));
}

#[test]
fn on_the_ground_only_a_termination_acts() {
    let mut arb = Arbiter::default();
    let d = arb.update(
        0,
        &one(Condition::DataLinkLost, Action::Return),
        false,
        None,
    );
    assert_eq!(
        d,
        vec![Decision::Said {
            started: Condition::DataLinkLost,
            in_force: None
        }]
    );
    assert_eq!(arb.in_force(), None);
    let mut arb = Arbiter::default();
    let d = arb.update(
        0,
        &one(Condition::GeofenceBreached, Action::Terminate),
        false,
        None,
    );
    assert!(matches!(
        d[0],
        Decision::Act {
            action: Action::Terminate,
            ..
        }
    ));
}

#[test]
fn a_persisting_cause_is_said_once() {
    let mut arb = Arbiter::default();
    let now = one(Condition::BatteryLow, Action::Warn);
    assert_eq!(arb.update(0, &now, true, None).len(), 1);
    for _ in 0..10 {
        assert!(arb.update(0, &now, true, None).is_empty());
    }
}

#[test]
fn user_takeover_follows_px4s_rule() {
    // A return for the link: the user may fly on; the cause does not fire again while it
    // persists, but a new, more severe one acts.
    let mut arb = Arbiter::default();
    let mut now = one(Condition::DataLinkLost, Action::Return);
    arb.update(0, &now, true, None);
    assert_eq!(arb.user_takeover(), Ok(()));
    assert_eq!(arb.in_force(), None);
    assert!(arb.update(0, &now, true, None).is_empty());
    now.raise(Condition::BatteryCritical, Action::Land);
    assert!(matches!(
        arb.update(0, &now, true, None)[0],
        Decision::Act {
            action: Action::Land,
            ..
        }
    ));
    // After a takeover, a new lesser cause is decided against the persisting ones: the
    // battery's landing, not the fence's hold.
    assert_eq!(arb.user_takeover(), Ok(()));
    now.raise(Condition::GeofenceBreached, Action::Hold);
    assert_eq!(
        arb.update(0, &now, true, None),
        vec![Decision::Act {
            started: Condition::GeofenceBreached,
            cause: Condition::BatteryCritical,
            action: Action::Land
        }]
    );
    // A termination cannot be taken over, nor a disarm.
    let mut arb = Arbiter::default();
    arb.update(0, &one(Condition::DataLinkLost, Action::Disarm), true, None);
    assert!(arb.user_takeover().is_err());
    let mut arb = Arbiter::default();
    arb.update(
        0,
        &one(Condition::AttitudeFailure, Action::Terminate),
        true,
        None,
    );
    assert!(arb.user_takeover().is_err());
    arb.disarmed();
    assert_eq!(arb.user_takeover(), Ok(()));
}

#[test]
fn critical_is_any_cause_or_action_from_hold_up() {
    let mut arb = Arbiter::default();
    arb.update(
        0,
        &one(Condition::OffboardLost, Action::Position),
        true,
        None,
    );
    assert!(!arb.critical(), "a fallback mode");
    arb.update(0, &one(Condition::DataLinkLost, Action::Return), true, None);
    assert!(arb.critical());
    arb.update(0, &Conditions::default(), true, None);
    assert!(arb.critical(), "the return is still flown");
    arb.disarmed();
    assert!(!arb.critical());
}

fn condition() -> impl Strategy<Value = (Condition, Action)> {
    (0..Condition::ALL.len(), any::<prop::sample::Index>()).prop_map(|(i, j)| {
        let c = Condition::ALL[i];
        let a = actions_of(c);
        (c, a[j.index(a.len())])
    })
}

proptest! {
    /// Random sequences of conditions starting, changing and clearing in the air, in
    /// random modes: the action in force never becomes less severe, is always at least
    /// the most severe action whose cause persists, and each start is decided once.
    #[test]
    fn never_de_escalates_and_ends_in_the_most_severe_persisting(
        steps in prop::collection::vec(
            (
                prop::collection::vec(condition(), 0..4),
                prop::option::of(prop_oneof![Just(Action::Hold), Just(Action::Return), Just(Action::Land)]),
            ),
            1..40,
        ),
    ) {
        let mut arb = Arbiter::default();
        let mut before: Option<Action> = None;
        let mut prev = Conditions::default();
        for (raised, flown) in steps {
            let mut now = Conditions::default();
            for (c, a) in raised {
                now.raise(c, a);
            }
            let started = Condition::ALL
                .iter()
                .filter(|c| now.get(**c).is_some_and(|a| prev.get(**c).is_none_or(|b| a > b)))
                .count();
            let d = arb.update(0, &now, true, flown);
            prop_assert_eq!(d.len(), started);
            let in_force = arb.in_force().map(|f| f.1);
            prop_assert!(in_force >= before, "{:?} -> {:?}", before, in_force);
            let most = now.present().map(|(_, a)| a).filter(|a| *a > Action::Warn).max();
            prop_assert!(in_force >= most, "{:?} below {:?}", in_force, most);
            before = in_force;
            prev = now;
        }
    }
}

#[test]
fn a_return_waits_com_fail_act_t_in_a_hold_and_a_mode_change_meanwhile_ends_it() {
    let lost = one(Condition::ManualControlLost, Action::Return);
    let mut arb = Arbiter::default();
    arb.set_delay_us(5_000_000);
    let d = arb.update(1_000_000, &lost, true, None);
    assert_eq!(
        d,
        [Decision::Delayed {
            started: Condition::ManualControlLost,
            cause: Condition::ManualControlLost,
            action: Action::Return,
            delay_us: 5_000_000,
        }]
    );
    assert_eq!(arb.in_force().map(|f| f.1), Some(Action::Hold));
    assert!(arb.critical());
    // Nothing more until the delay is over; then the return, the cause cleared or not.
    assert!(
        arb.update(5_999_999, &lost, true, Some(Action::Hold))
            .is_empty()
    );
    let d = arb.update(6_000_000, &Conditions::default(), true, Some(Action::Hold));
    assert_eq!(
        d,
        [Decision::Act {
            started: Condition::ManualControlLost,
            cause: Condition::ManualControlLost,
            action: Action::Return,
        }]
    );
    // A mode change during the delay: nothing follows, and the cause is not decided again
    // while it persists.
    let mut arb = Arbiter::default();
    arb.set_delay_us(5_000_000);
    arb.update(0, &lost, true, None);
    arb.user_takeover().expect("a hold may be taken over");
    for t in [1, 5, 6, 60] {
        assert!(
            arb.update(t * 1_000_000, &lost, true, None).is_empty(),
            "{t} s"
        );
    }
    assert_eq!(arb.in_force(), None);
}

#[test]
fn during_the_delay_a_worse_action_keeps_its_end_and_a_termination_is_at_once() {
    let mut arb = Arbiter::default();
    arb.set_delay_us(5_000_000);
    let link = one(Condition::DataLinkLost, Action::Return);
    arb.update(0, &link, true, None);
    let mut both = link;
    both.raise(Condition::BatteryEmergency, Action::Land);
    let d = arb.update(2_000_000, &both, true, Some(Action::Hold));
    assert!(
        matches!(
            d[..],
            [Decision::Delayed {
                action: Action::Land,
                delay_us: 3_000_000,
                ..
            }]
        ),
        "{d:?}"
    );
    let d = arb.update(5_000_000, &both, true, Some(Action::Hold));
    assert!(
        matches!(
            d[..],
            [Decision::Act {
                action: Action::Land,
                ..
            }]
        ),
        "{d:?}"
    );
    // A termination, an offboard fallback and a position loss are not delayed.
    for (c, a) in [
        (Condition::AttitudeFailure, Action::Terminate),
        (Condition::OffboardLost, Action::Position),
        (Condition::PositionLost, Action::Land),
    ] {
        let mut arb = Arbiter::default();
        arb.set_delay_us(5_000_000);
        let d = arb.update(0, &one(c, a), true, None);
        assert!(
            matches!(d[..], [Decision::Act { action, .. }] if action == a),
            "{c:?}: {d:?}"
        );
    }
}

#[test]
fn a_disarm_during_the_delay_ends_it() {
    let mut arb = Arbiter::default();
    arb.set_delay_us(5_000_000);
    let lost = one(Condition::DataLinkLost, Action::Land);
    arb.update(0, &lost, true, None);
    arb.disarmed();
    assert!(arb.update(6_000_000, &lost, false, None).is_empty());
}

#[test]
fn a_cause_said_on_the_ground_is_decided_when_the_vehicle_takes_off() {
    let lost = one(Condition::ManualControlLost, Action::Return);
    let mut arb = Arbiter::default();
    let d = arb.update(0, &lost, false, None);
    assert!(
        matches!(d[..], [Decision::Said { in_force: None, .. }]),
        "{d:?}"
    );
    assert!(arb.update(1, &lost, false, None).is_empty());
    let d = arb.update(2, &lost, true, None);
    assert!(
        matches!(
            d[..],
            [Decision::Act {
                action: Action::Return,
                ..
            }]
        ),
        "{d:?}"
    );
    assert!(arb.update(3, &lost, true, None).is_empty(), "once");
}
