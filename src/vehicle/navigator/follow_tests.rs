//! The follow-target's tests: the navigator alone, flying its setpoints exactly.

use ::mission::geo::DEFAULT_HOME;

use super::super::{NavLimits, Task};
use super::*;

const DT_S: f64 = 0.004;

#[test]
fn an_old_and_a_new_report_10_ms_apart_are_not_read_as_a_velocity() {
    // MAVSDK's way: its last position re-sent each second, a new one sent at once, so an
    // old and a new report arrive 10 ms apart. 23.5 m over 10 ms was read as 2,350 m/s.
    let fix = |t_s: f64, north_m: f64| TargetFix {
        pos_ned_m: Vector3::new(north_m, 0.0, 0.0),
        vel_ned_mps: None,
        time: SimTime::from_us((t_s * 1e6) as u64),
    };
    let mut e = Estimate::first(&fix(0.0, 0.0));
    let mut fastest = 0.0f64;
    for (t, n) in [
        (1.0, 0.0),
        (1.01, 23.5),
        (2.0, 23.5),
        (2.01, 47.0),
        (3.0, 47.0),
    ] {
        e = e.update(&fix(t, n), 0.98);
        fastest = fastest.max(e.vel_ned_mps.norm());
    }
    // The target moved 47 m in 2 s: about 23.5 m/s is what the reports say, no more.
    assert!(fastest < 25.0, "{fastest} m/s");
    // Extrapolated no further than the target timeout, however long it is silent.
    let far = e.at(SimTime::from_us(1_000_000_000));
    assert!((far - e.at(SimTime::from_us(6_000_000))).norm() < 1e-9);
}

fn navigator(p: FollowParams) -> Navigator {
    Navigator::new(NavLimits {
        follow: p,
        ..super::super::tests::LIMITS
    })
}

/// Follows a target at `target(t)` (reported each `every_s` while `reporting(t)`), the
/// vehicle flying its setpoints exactly, from `here`, for `seconds`; the vehicle's track
/// (time, position, yaw setpoint).
fn fly(
    nav: &mut Navigator,
    here: Vector3<f64>,
    target: impl Fn(f64) -> Vector3<f64>,
    reporting: impl Fn(f64) -> bool,
    seconds: f64,
) -> Vec<(f64, Vector3<f64>, f64)> {
    fly_noisy(nav, here, target, reporting, |_| Vector3::zeros(), seconds)
}

/// [`fly`], the vehicle's position seen with `noise(t)` added (the estimate's error and
/// the loop's settling), its velocity that of the setpoints flown.
fn fly_noisy(
    nav: &mut Navigator,
    here: Vector3<f64>,
    target: impl Fn(f64) -> Vector3<f64>,
    reporting: impl Fn(f64) -> bool,
    noise: impl Fn(f64) -> Vector3<f64>,
    seconds: f64,
) -> Vec<(f64, Vector3<f64>, f64)> {
    nav.start(Task::Follow(Follow::NEW), &here);
    let mut here = here;
    let mut vel = Vector3::zeros();
    let mut track = Vec::new();
    let mut next_report = 0.0;
    for i in 0..(seconds / DT_S) as u64 {
        let t = (i + 1) as f64 * DT_S;
        let now = SimTime::from_us((i + 1) * 4000);
        if t >= next_report && reporting(t) {
            nav.follow_report(TargetFix {
                pos_ned_m: target(t),
                vel_ned_mps: None,
                time: now,
            });
            next_report = t + 1.0;
        }
        let inp = NavInput {
            here: here + noise(t),
            vel_ned_mps: vel,
            landed: false,
            home: Vector3::zeros(),
            origin: DEFAULT_HOME,
            now,
            dt_s: DT_S,
            yaw_rad: 0.0,
            vtol: crate::vehicle::navigator::VtolNav::default(),
        };
        let (sp, _) = nav.step(&inp);
        assert!(sp.pos_ned_m.iter().all(|v| v.is_finite()), "{sp:?}");
        vel = (sp.pos_ned_m - here) / DT_S;
        here = sp.pos_ned_m;
        track.push((t, here, sp.yaw_rad));
    }
    track
}

/// Where the track is at `s` seconds (its first point at or after).
fn position_at(track: &[(f64, Vector3<f64>, f64)], s: f64) -> Vector3<f64> {
    track
        .iter()
        .find(|(t, ..)| *t >= s)
        .expect("in the track")
        .1
}

#[test]
fn keeps_behind_a_moving_target_at_the_height_nose_to_it() {
    let mut nav = navigator(FollowParams::PX4);
    let target = |t: f64| Vector3::new(0.0, 2.0 * t, 0.0);
    let track = fly(
        &mut nav,
        Vector3::new(0.0, -8.0, -8.0),
        target,
        |_| true,
        60.0,
    );
    let (t, here, yaw) = *track.last().expect("flown");
    let behind = target(t) - Vector3::new(0.0, 8.0, 8.0);
    assert!((here - behind).norm() < 1.5, "{here} vs {behind}");
    assert!(
        (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.1,
        "nose east: {yaw}"
    );
}

#[test]
fn the_follow_angle_is_from_the_target_s_course() {
    // 90: on the target's right; going north, that is east of it.
    let mut nav = navigator(FollowParams {
        angle_rad: std::f64::consts::FRAC_PI_2,
        ..FollowParams::PX4
    });
    let target = |t: f64| Vector3::new(1.5 * t, 0.0, 0.0);
    let track = fly(
        &mut nav,
        Vector3::new(0.0, 8.0, -8.0),
        target,
        |_| true,
        60.0,
    );
    let (t, here, _) = *track.last().expect("flown");
    let right = target(t) + Vector3::new(0.0, 8.0, -8.0);
    assert!((here - right).norm() < 1.5, "{here} vs {right}");
}

#[test]
fn a_course_reversal_goes_round_the_target_not_through_it() {
    let mut nav = navigator(FollowParams::PX4);
    // East for 30 s, then west.
    let target = |t: f64| {
        let y = if t < 30.0 {
            2.0 * t
        } else {
            60.0 - 2.0 * (t - 30.0)
        };
        Vector3::new(0.0, y, 0.0)
    };
    let track = fly(
        &mut nav,
        Vector3::new(0.0, -8.0, -8.0),
        target,
        |_| true,
        70.0,
    );
    let closest = track
        .iter()
        .filter(|(t, ..)| *t > 30.0)
        .map(|(t, p, _)| (p.xy() - target(*t).xy()).norm())
        .fold(f64::INFINITY, f64::min);
    assert!(closest > 4.0, "passed {closest} m from the target");
    let (t, here, _) = *track.last().expect("flown");
    let behind = target(t) + Vector3::new(0.0, 8.0, -8.0);
    assert!(
        (here - behind).norm() < 1.5,
        "now behind going west: {here} vs {behind}"
    );
}

#[test]
fn a_silent_target_is_lost_and_the_vehicle_holds() {
    let mut nav = navigator(FollowParams::PX4);
    let target = |t: f64| Vector3::new(0.0, 2.0 * t, 0.0);
    let track = fly(
        &mut nav,
        Vector3::new(0.0, -8.0, -8.0),
        target,
        |t| t < 20.0,
        40.0,
    );
    let at = |s: f64| position_at(&track, s);
    // Reports stop at 20 s (the last one at 19-20 s), the estimate carries it on for the
    // timeout, then it holds.
    assert!((at(30.0) - at(39.0)).norm() < 1e-6, "holds");
    assert!(at(30.0).y > at(19.0).y, "went on a while");
}

#[test]
fn it_starts_round_the_target_from_where_the_vehicle_is() {
    let mut nav = navigator(FollowParams::PX4);
    // A still target, the vehicle east of it: it stays east (no course to be behind of).
    let track = fly(
        &mut nav,
        Vector3::new(0.0, 8.0, -8.0),
        |_| Vector3::zeros(),
        |_| true,
        20.0,
    );
    for (_, p, _) in &track {
        assert!((p - Vector3::new(0.0, 8.0, -8.0)).norm() < 0.5, "{p}");
    }
}

#[test]
fn a_target_below_home_is_followed_at_the_safety_altitude_not_into_the_ground() {
    // MAVSDK's follow_me example: altitude mode TARGET_GPS, the target 8 m below home's
    // ground (480 m AMSL against 488), follow height 8 m: the follow altitude would be
    // home's ground itself.
    let mut nav = navigator(FollowParams {
        above_target: true,
        ..FollowParams::PX4
    });
    let target = Vector3::new(0.0, 20.0, 8.0);
    let start = Vector3::new(0.0, 0.0, -8.0);
    let track = fly(&mut nav, start, |_| target, |_| true, 60.0);
    for (t, p, _) in &track {
        assert!(p.z <= -MIN_FOLLOW_ALT_M + 1e-9, "at {t} s {p}: below 1.5 m");
        if p.z < -MIN_FOLLOW_ALT_M - ALT_ACCEPT_M {
            assert!(
                (p.xy() - start.xy()).norm() < 1e-9,
                "at {t} s {p}: moved before the altitude"
            );
        }
    }
    let (_, here, _) = *track.last().expect("flown");
    assert!((here.z + MIN_FOLLOW_ALT_M).abs() < 1e-6, "{here}");
    assert!(((here - target).xy().norm() - 8.0).abs() < 0.1, "{here}");
}

#[test]
fn it_climbs_to_the_follow_height_before_it_moves() {
    let mut nav = navigator(FollowParams::PX4);
    let target = Vector3::new(30.0, 0.0, 0.0);
    let start = Vector3::new(0.0, 0.0, -0.5);
    let track = fly(&mut nav, start, |_| target, |_| true, 60.0);
    let first_move = track
        .iter()
        .find(|(_, p, _)| (p.xy() - start.xy()).norm() > 1e-9)
        .expect("it moves");
    assert!(
        first_move.1.z <= -8.0 + ALT_ACCEPT_M + 0.1,
        "{:?}",
        first_move
    );
    let (_, here, _) = *track.last().expect("flown");
    assert!(
        (here.z + 8.0).abs() < 1e-6 && ((here - target).xy().norm() - 8.0).abs() < 0.1,
        "{here}"
    );
}

#[test]
fn at_the_clamped_follow_altitude_noise_does_not_stop_it_in_fits() {
    // The follow altitude clamped (a target below home), the height seen with 0.25 m of
    // noise: the vehicle never dips under the safety altitude, so it goes after the
    // target steadily: every second nearer than the second before, until it is there.
    let mut nav = navigator(FollowParams {
        above_target: true,
        ..FollowParams::PX4
    });
    let target = Vector3::new(40.0, 0.0, 8.0);
    let noise = |t: f64| Vector3::new(0.0, 0.0, 0.25 * (7.0 * t).sin() * (1.3 * t).cos());
    let track = fly_noisy(
        &mut nav,
        Vector3::new(0.0, 0.0, -2.5),
        |_| target,
        |_| true,
        noise,
        30.0,
    );
    let gap = |s: f64| (target - position_at(&track, s)).xy().norm();
    for s in 1..12 {
        let s = f64::from(s);
        assert!(
            gap(s + 1.0) < gap(s) - 0.5 || gap(s + 1.0) < 8.5,
            "at {s} s: {} m then {} m",
            gap(s),
            gap(s + 1.0)
        );
    }
    let (_, here, _) = *track.last().expect("flown");
    assert!((gap(30.0) - 8.0).abs() < 0.1, "{here}");
    assert!((here.z + MIN_FOLLOW_ALT_M).abs() < 1e-6, "{here}");
}

#[test]
fn below_the_safety_altitude_it_stops_and_climbs_at_the_ascent_speed() {
    // PX4's emergency ascent: under 1 m it stops horizontally and climbs at 0.5 m/s until
    // released (1.25 m), then follows.
    let mut nav = navigator(FollowParams::PX4);
    let target = Vector3::new(30.0, 0.0, 0.0);
    let start = Vector3::new(0.0, 0.0, -0.5);
    let track = fly(&mut nav, start, |_| target, |_| true, 40.0);
    let released = -(MIN_SAFETY_ALT_M + ASCENT_RELEASE_M);
    for w in track.windows(2) {
        let ((t, a, _), (_, b, _)) = (w[0], w[1]);
        if a.z > released {
            assert!((a.xy() - start.xy()).norm() < 1e-9, "at {t} s {a}: moved");
            let climb = (a.z - b.z) / DT_S;
            assert!(
                (climb - EMERGENCY_ASCENT_MPS).abs() < 1e-6,
                "at {t} s: {climb} m/s"
            );
        }
    }
    let (_, here, _) = *track.last().expect("flown");
    assert!(((here - target).xy().norm() - 8.0).abs() < 0.1, "{here}");
}

#[test]
fn a_target_lost_at_speed_stops_ahead_not_back_at_the_last_setpoint() {
    // Reports at 1 Hz, then none from 10 s: lost at 13 s moving north at 4 m/s. It
    // brakes to a stop ahead of where it was lost, never turning back (the hold chased the
    // follow setpoint, metres behind it, and swung the vehicle back).
    let mut nav = navigator(FollowParams::PX4);
    let target = |t: f64| Vector3::new(4.0 * t, 0.0, 0.0);
    let track = fly(
        &mut nav,
        Vector3::new(-8.0, 0.0, -8.0),
        target,
        |t| t < 10.0,
        30.0,
    );
    let lost = track
        .iter()
        .find(|(t, ..)| *t > 13.0 + DT_S)
        .expect("in the track")
        .1;
    let mut north = f64::NEG_INFINITY;
    for (t, p, _) in track.iter().filter(|(t, ..)| *t > 13.0) {
        assert!(p.x >= north - 1e-9, "at {t} s {p}: back south");
        north = p.x;
    }
    let (_, here, _) = *track.last().expect("flown");
    assert!(here.x > lost.x + 1.0, "{here} vs lost at {lost}");
}

#[test]
fn an_ascent_with_no_target_ends_holding_its_height_not_going_back_down() {
    // Below the safety altitude with no target at all: it climbs to the release height and
    // holds there (the stop point taken at 0.5 m must not pull it back under 1 m).
    let mut nav = navigator(FollowParams::PX4);
    let start = Vector3::new(0.0, 0.0, -0.5);
    let track = fly(&mut nav, start, |_| Vector3::zeros(), |_| false, 20.0);
    let (_, here, _) = *track.last().expect("flown");
    assert!(
        (here.z + MIN_SAFETY_ALT_M + ASCENT_RELEASE_M).abs() < 0.01,
        "{here}"
    );
    let lowest_after = track
        .iter()
        .filter(|(t, ..)| *t > 3.0)
        .map(|(_, p, _)| -p.z)
        .fold(f64::INFINITY, f64::min);
    assert!(lowest_after >= MIN_SAFETY_ALT_M, "{lowest_after}");
}
