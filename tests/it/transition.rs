//! Forward flight through the vehicle core against the plant (direct calls, the truth): the
//! front and back transitions complete in PX4-like times losing under 5 m, with both payloads
//! on and after a release; a forced time-out quad-chutes; cruise settles into the trim the
//! aerodynamic model's solver finds.

use nalgebra::Vector3;
use sitl::aero::trim::{TrimKind, trim};
use sitl::{Plant, Vehicle};
use vtol_sitl::control::ControllerKind;
use vtol_sitl::plant_link::step_direct;
use vtol_sitl::sim::params_for_vehicle;
use vtol_sitl::vehicle::{Event, Mode, Vehicle as Autopilot, VehicleCommand as C};

const STEP_US: u64 = 4000;

struct Flight {
    ap: Autopilot,
    plant: Plant,
    texts: Vec<String>,
    min_alt_m: f64,
}

impl Flight {
    fn new(params: &[(&str, f64)]) -> Flight {
        let v = Vehicle::paper();
        let mut p = params_for_vehicle(&v, ControllerKind::Cascade).expect("params");
        p.set("EST_MODE", 0.0).expect("truth");
        for (n, x) in params {
            p.set(n, *x).expect("param");
        }
        let ap = Autopilot::new(p).expect("autopilot");
        Flight {
            ap,
            plant: Plant::new(v),
            texts: Vec::new(),
            min_alt_m: f64::MAX,
        }
    }

    fn run(&mut self, secs: f64) {
        for _ in 0..(secs * 1e6 / STEP_US as f64) as usize {
            step_direct(&mut self.ap, &mut self.plant, STEP_US);
            for e in self.ap.take_events() {
                if let Event::Text(_, t) = e {
                    self.texts.push(t);
                }
            }
            self.min_alt_m = self.min_alt_m.min(-self.plant.state().pos_ned_m.z);
        }
    }

    /// Runs until `done` or `limit_s`; the time it took.
    fn until(&mut self, limit_s: f64, done: impl Fn(&Flight) -> bool) -> Option<f64> {
        let mut t = 0.0;
        while t < limit_s {
            if done(self) {
                return Some(t);
            }
            self.run(0.1);
            t += 0.1;
        }
        None
    }

    fn alt(&self) -> f64 {
        -self.plant.state().pos_ned_m.z
    }

    /// DO_REPOSITION (with the mode change) to `north_m`, `east_m` of home, at the height flown.
    fn goto(&mut self, north_m: f64, east_m: f64) {
        let to = mission::geo::DEFAULT_HOME.offset(&Vector3::new(north_m, east_m, 0.0));
        self.ap
            .apply(C::Reposition {
                lat_lon_deg: Some((to.lat_deg, to.lon_deg)),
                alt: None,
                speed_mps: None,
                yaw_rad: None,
            })
            .expect("reposition");
    }

    fn vtol(&self) -> u8 {
        self.ap.snapshot().vtol_state
    }

    /// At 60 m in forward flight, flying straight north to a point `ahead_m` away.
    fn cruising(params: &[(&str, f64)], ahead_m: f64) -> Flight {
        let mut f = Flight::airborne_at(params, 60.0);
        f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
            to_fixed_wing: true,
        }))
        .expect("transition");
        f.until(30.0, |f| f.vtol() == 4).expect("fw");
        f.goto(ahead_m, 0.0);
        f
    }

    fn airborne_at(params: &[(&str, f64)], alt: f64) -> Flight {
        let mut f = Flight::new(params);
        f.run(0.5);
        f.ap.apply(C::SetParam {
            name: "MIS_TAKEOFF_ALT".into(),
            value: alt,
        })
        .expect("alt");
        f.ap.apply(C::Arm { force: false }).expect("arm");
        f.ap.apply(C::SetMode(Mode::Takeoff)).expect("takeoff");
        assert!(
            f.until(60.0, |f| f.ap.snapshot().mode == Mode::Hold
                && (f.alt() - alt).abs() < 0.5)
                .is_some()
        );
        f.run(3.0);
        f.min_alt_m = f.alt();
        f
    }
}

fn front_and_back(params: &[(&str, f64)], release: bool) {
    let mut f = Flight::airborne_at(params, 60.0);
    if release {
        f.ap.apply(C::Do(mission::items::DoCommand::Gripper {
            instance: 1,
            release: true,
        }))
        .expect("release");
        f.run(10.0);
    }
    let start_alt = f.alt();
    f.min_alt_m = start_alt;
    f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
        to_fixed_wing: true,
    }))
    .expect("transition");
    let front = f
        .until(30.0, |f| f.vtol() == 4)
        .expect("front transition completes");
    // PX4's standard VTOL: a few seconds to 15 at most (VT_TRANS_TIMEOUT).
    assert!(
        (2.0..15.0).contains(&front),
        "front transition took {front} s"
    );
    f.run(20.0);
    assert!(
        start_alt - f.min_alt_m < 5.0,
        "lost {} m in the front transition",
        start_alt - f.min_alt_m
    );
    let air = f.plant.state().air_frd_mps.norm();
    assert!((air - 24.0).abs() < 1.5, "cruise airspeed {air}");
    let cruise_alt = f.alt();
    f.min_alt_m = cruise_alt;
    f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
        to_fixed_wing: false,
    }))
    .expect("back");
    let back = f
        .until(40.0, |f| f.vtol() == 3)
        .expect("back transition completes");
    eprintln!(
        "front {front:.1} s, back {back:.1} s, lost so far {:.2} m",
        cruise_alt - f.min_alt_m
    );
    // From 24 m/s at VT_B_DEC_MSS 2 m/s²: about 12 s.
    assert!(back < 20.0, "back transition took {back} s");
    f.run(20.0);
    assert!(
        cruise_alt - f.min_alt_m < 5.0,
        "lost {} m in the back transition",
        cruise_alt - f.min_alt_m
    );
    let s = f.plant.state();
    assert!(
        s.vel_ned_mps.norm() < 1.0,
        "holds as a multicopter: {:?} {:?} {:?}",
        s.vel_ned_mps,
        s.pos_ned_m,
        f.ap.snapshot().mode
    );
    assert!(
        f.texts
            .iter()
            .any(|t| t.contains("Transition to fixed-wing complete")),
        "{:?}",
        f.texts
    );
}

#[test]
fn front_and_back_transitions_with_both_payloads_on() {
    front_and_back(&[], false);
}

#[test]
fn front_and_back_transitions_after_a_release() {
    front_and_back(&[], true);
}

#[test]
fn a_transition_that_times_out_quad_chutes() {
    // A pusher too weak to reach the transition airspeed: the time-out fires.
    let mut f = Flight::airborne_at(&[("VT_F_TRANS_THR", 0.15), ("VT_TRANS_TIMEOUT", 8.0)], 40.0);
    f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
        to_fixed_wing: true,
    }))
    .expect("transition");
    f.run(12.0);
    assert_eq!(f.vtol(), 3, "back in multicopter");
    assert!(
        f.texts.iter().any(|t| t.contains("Quad-chute")),
        "{:?}",
        f.texts
    );
    assert_eq!(f.ap.snapshot().mode, Mode::Hold);
    f.run(15.0);
    assert!(f.plant.state().vel_ned_mps.norm() < 1.0);
}

#[test]
fn a_transition_on_the_ground_is_denied() {
    let mut f = Flight::new(&[]);
    f.run(0.5);
    assert!(
        f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
            to_fixed_wing: true
        }))
        .is_err()
    );
}

#[test]
fn cruise_settles_into_the_solvers_trim() {
    let mut f = Flight::cruising(&[], 5000.0);
    f.run(90.0);
    let v = f.plant.vehicle().clone();
    let a = v.aero.expect("wing");
    let props = v.mass_properties(v.all_stations());
    let body = v.aero_body(v.all_stations()).expect("wing");
    let s = f.plant.state();
    let va = s.air_frd_mps.norm();
    let t = trim(&body, props.mass_kg, v.gravity_mps2, va, TrimKind::Level).expect("trim");
    let alpha = s.air_frd_mps.z.atan2(s.air_frd_mps.x);
    assert!(
        (alpha - t.alpha_rad).abs() < 0.5f64.to_radians(),
        "alpha {} vs trim {}",
        alpha.to_degrees(),
        t.alpha_rad.to_degrees()
    );
    assert!(
        (s.aero.surfaces_rad.y - t.elevator_rad).abs() < 1f64.to_radians(),
        "elevator {} vs {}",
        s.aero.surfaces_rad.y.to_degrees(),
        t.elevator_rad.to_degrees()
    );
    assert!(
        (s.aero.pusher_speed_radps / a.pusher.speed_max_radps - t.throttle).abs() < 0.03,
        "throttle"
    );
}

#[test]
#[ignore = "prints a transition's time series"]
fn print_transitions() {
    let ctl: f64 = std::env::var("CTL_TYPE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    let mut f = Flight::airborne_at(&[("CTL_TYPE", ctl)], 60.0);
    f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
        to_fixed_wing: true,
    }))
    .expect("transition");
    for i in 0..120 {
        if i == 60 {
            f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
                to_fixed_wing: false,
            }))
            .expect("back");
        }
        f.run(0.5);
        let s = f.plant.state();
        let (r, p, y) = s.attitude.euler_angles();
        let o = f.ap.snapshot();
        println!(
            "t {:5.1} vt {} alt {:6.2} vz {:5.2} air {:5.2} gs {:5.2} rpy {:6.1} {:6.1} {:6.1} alpha {:5.1} rot {:5.2} {:5.2} pusher {:5.0} elev {:5.1} ail {:5.1} thrust {:6.1}",
            i as f64 * 0.5,
            o.vtol_state,
            -s.pos_ned_m.z,
            s.vel_ned_mps.z,
            s.air_frd_mps.norm(),
            s.vel_ned_mps.xy().norm(),
            r.to_degrees(),
            p.to_degrees(),
            y.to_degrees(),
            s.air_frd_mps.z.atan2(s.air_frd_mps.x).to_degrees(),
            s.rotor_speed_radps[0],
            s.rotor_speed_radps[2],
            s.aero.pusher_speed_radps,
            s.aero.surfaces_rad.y.to_degrees(),
            s.aero.surfaces_rad.x.to_degrees(),
            s.thrust_n
        );
    }
}

/// Cruise straight north, release the right payload, and return the largest bank change (deg)
/// and lateral drift (m) over the next 20 s.
fn cruise_release(params: &[(&str, f64)]) -> (f64, f64) {
    let mut f = Flight::cruising(params, 20_000.0);
    f.run(60.0);
    let s0 = f.plant.state();
    let roll0 = s0.attitude.euler_angles().0;
    let east0 = s0.pos_ned_m.y;
    f.ap.apply(C::Do(mission::items::DoCommand::Gripper {
        instance: 1,
        release: true,
    }))
    .expect("release");
    let (mut bank, mut drift) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        f.run(0.1);
        let s = f.plant.state();
        bank = bank.max((s.attitude.euler_angles().0 - roll0).abs().to_degrees());
        drift = drift.max((s.pos_ned_m.y - east0).abs());
    }
    assert_eq!(f.plant.state().attached.len(), 1);
    (bank, drift)
}

#[test]
fn the_release_feed_forward_holds_the_wings_level_in_cruise() {
    let (bank_ff, drift_ff) = cruise_release(&[]);
    let (bank, drift) = cruise_release(&[("PLD_FF_EN", 0.0)]);
    eprintln!(
        "cruise release: with {bank_ff:.2}° {drift_ff:.2} m, without {bank:.2}° {drift:.2} m"
    );
    assert!(bank_ff < 0.5 * bank, "bank {bank_ff} with, {bank} without");
    assert!(drift_ff < drift, "drift {drift_ff} with, {drift} without");
}

#[test]
fn a_cruise_scenario_flies_in_process_and_the_feed_forward_shows() {
    use vtol_sitl::sim::{self, SimOptions};
    let s = mission::Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/mission/scenarios/cruise-staggered.toml"
    ))
    .expect("scenario");
    let v = Vehicle::paper();
    let fly = |params: &[(&str, f64)]| {
        let mut o = SimOptions::for_scenario(&s);
        o.band_m = 1.0;
        o.params = params.iter().map(|(n, x)| (n.to_string(), *x)).collect();
        sim::fly(&s, &v, &o).expect("flies").summary
    };
    let on = fly(&[]);
    let off = fly(&[("PLD_FF_EN", 0.0)]);
    assert_eq!(on.events.len(), 2);
    assert!(!on.crashed);
    for (a, b) in on.events.iter().zip(&off.events) {
        // Cruise at 60 m holds its height within decimetres and its line within a metre or so.
        assert!(a.max_altitude_error_m < 0.5, "{a:?}");
        assert!(a.max_position_error_m < 2.0, "{a:?}");
        assert!(
            a.max_position_error_m < b.max_position_error_m,
            "{a:?} vs {b:?}"
        );
    }
    // The same flight to the bit, again.
    assert_eq!(fly(&[]).events, on.events);
}

/// The paper's controller takes the vehicle back from the wing: after a back transition
/// without releases, and after two releases in cruise when it is told of them (`PAP_REL_FF`
/// 1), it holds the hover. Not told (`PAP_REL_FF` 0, the paper's controller as printed) it
/// believes the take-off CG and loses the physical vehicle, as it does after a release in
/// hover on `paper.toml` (the README says so); that case is not asserted here.
#[test]
fn the_papers_controller_takes_over_after_the_back_transition() {
    for (ff, release) in [(0.0, false), (1.0, true)] {
        let mut f = Flight::cruising(&[("CTL_TYPE", 1.0), ("PAP_REL_FF", ff)], 20_000.0);
        f.run(20.0);
        if release {
            for instance in [1, 2] {
                f.ap.apply(C::Do(mission::items::DoCommand::Gripper {
                    instance,
                    release: true,
                }))
                .expect("release");
                f.run(10.0);
            }
            assert!(f.plant.state().attached.is_empty());
        }
        f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
            to_fixed_wing: false,
        }))
        .expect("back transition");
        let mut worst_deg = 0.0f64;
        for _ in 0..60 {
            f.run(0.5);
            let (r, p, _) = f.plant.state().attitude.euler_angles();
            worst_deg = worst_deg.max(r.abs().max(p.abs()).to_degrees());
        }
        let o = f.ap.snapshot();
        eprintln!("PAP_REL_FF {ff}, released {release}: largest tilt {worst_deg:.1} deg");
        assert!(o.armed, "PAP_REL_FF {ff}, released {release}: disarmed");
        assert_eq!(o.vtol_state, 3, "multicopter again");
        assert!(
            worst_deg < 35.0,
            "PAP_REL_FF {ff}, released {release}: {worst_deg:.1} deg"
        );
    }
}

/// A plain NAV_LAND (21, not NAV_VTOL_LAND) reached in forward flight, as PX4 flies it: on the
/// wing to the point until the back transition's distance, the back transition, then down as a
/// multicopter: landed upright within 5 m of the point, disarmed. (It orbited the point on the
/// wing, descending, into the ground.)
#[test]
fn a_plain_land_item_in_forward_flight_transitions_and_lands_on_its_point() {
    use mission::items::{AltRef, Item, Target};
    let mut f = Flight::cruising(&[], 2000.0);
    let land = mission::geo::DEFAULT_HOME.offset(&Vector3::new(600.0, 0.0, 0.0));
    let items = vec![Item::Land {
        target: Target {
            lat_lon_deg: Some((land.lat_deg, land.lon_deg)),
            alt_m: 0.0,
            alt_ref: AltRef::Home,
        },
    }];
    f.ap.apply(C::SetMission { items, plan_id: 1 })
        .expect("upload");
    f.ap.apply(C::StartMission { first: None })
        .expect("mission");
    let landed = f.until(240.0, |f| {
        assert!(f.plant.state().crash.is_none(), "crashed: {:?}", f.texts);
        !f.ap.snapshot().armed
    });
    let s = f.ap.snapshot();
    assert!(
        landed.is_some(),
        "still flying: {:?} {:?} alt {:.1} at {:?} task {:?}",
        f.texts,
        s.mode,
        f.alt(),
        f.plant.state().pos_ned_m,
        s.mission_current
    );
    assert!(
        f.texts
            .iter()
            .any(|t| t == "Transition to multicopter complete")
    );
    let at = f.plant.state().pos_ned_m;
    let target = mission::geo::DEFAULT_HOME.ned_to(&land);
    assert!(
        (at - target).xy().norm() < 5.0,
        "landed at {at:?}, the point {target:?}"
    );
}

/// RTL on the wing, as PX4 flies a VTOL's return: home at the return altitude on the wing,
/// the back transition near home, and the landing there (within 5 m), upright. Commanded far
/// from home, and while passing within the wing's acceptance distance of it (where it used to
/// transition at once, brake out to 250 m and descend while flying back: touchdown 90 m short).
#[test]
fn rtl_on_the_wing_lands_at_home() {
    for passing in [false, true] {
        let mut f = Flight::cruising(&[], 2000.0);
        f.run(30.0);
        if passing {
            // Back south, over home and on.
            f.goto(-2000.0, 0.0);
            f.until(120.0, |f| f.plant.state().pos_ned_m.xy().norm() < 60.0)
                .expect("passes home");
        }
        let out = f.plant.state().pos_ned_m;
        let return_alt_m = f.alt();
        f.ap.apply(C::ReturnToLaunch).expect("rtl");
        // The lowest it flew while more than 20 m from home: the descent waits for home.
        let low_far = std::cell::Cell::new(f64::MAX);
        let landed = f.until(400.0, |f| {
            let s = f.plant.state();
            assert!(s.crash.is_none(), "crashed: {:?}", f.texts);
            if s.pos_ned_m.xy().norm() > 20.0 {
                low_far.set(low_far.get().min(-s.pos_ned_m.z));
            }
            !f.ap.snapshot().armed
        });
        let at = f.plant.state().pos_ned_m;
        assert!(landed.is_some(), "still flying at {at:?}: {:?}", f.texts);
        assert!(at.xy().norm() < 5.0, "from {out:?}: landed at {at:?}");
        assert!(
            low_far.get() > return_alt_m - 6.0,
            "from {out:?}: down to {:.1} m while far from home",
            low_far.get()
        );
    }
}

/// A 150 m goto as a multicopter at 20 m: (lowest pitch after the first second, deg; the
/// pusher's largest throttle; the time to within 1 m, s; the distance left at the end, m).
fn goto_150m(params: &[(&str, f64)]) -> (f64, f64, Option<f64>, f64) {
    let mut f = Flight::airborne_at(params, 20.0);
    let goal = Vector3::new(150.0, 0.0, -20.0);
    f.goto(goal.x, goal.y);
    let pusher = vtol_sitl::control::fixedwing::PUSHER_OUTPUT;
    let (mut min_pitch, mut max_throttle, mut reached) = (f64::MAX, 0.0f64, None);
    for i in 0..(60.0e6 / STEP_US as f64) as usize {
        let out = step_direct(&mut f.ap, &mut f.plant, STEP_US);
        let s = f.plant.state();
        assert!(s.crash.is_none(), "crash: {:?}", s.crash);
        let t = i as f64 * STEP_US as f64 * 1e-6;
        if t > 1.0 {
            min_pitch = min_pitch.min(s.attitude.euler_angles().1.to_degrees());
        }
        if let Some(pwm) = out.servo_pwm_us[usize::from(pusher) - 1] {
            max_throttle = max_throttle.max((f64::from(pwm) - 1000.0) / 1000.0);
        }
        if reached.is_none() && (s.pos_ned_m - goal).norm() < 1.0 {
            reached = Some(t);
        }
    }
    let left = (f.plant.state().pos_ned_m - goal).norm();
    (min_pitch, max_throttle, reached, left)
}

/// PX4's pusher assist (VT_FWD_THRUST_EN): a multicopter goto flies nose-level on the pusher
/// instead of pitching down, and arrives; off (PX4's default), the pusher stays off.
#[test]
fn the_pusher_assist_flies_a_goto_level() {
    let (pitch_off, throttle_off, reached_off, left_off) = goto_150m(&[]);
    let (pitch_on, throttle_on, reached_on, left_on) = goto_150m(&[("VT_FWD_THRUST_EN", 4.0)]);
    println!(
        "off: pitch {pitch_off:.1} deg, pusher {throttle_off:.2}, reached {reached_off:?} s; \
         on: pitch {pitch_on:.1} deg, pusher {throttle_on:.2}, reached {reached_on:?} s"
    );
    assert!(
        pitch_off < -8.0,
        "without the assist it pitches down: {pitch_off:.1}"
    );
    assert_eq!(
        throttle_off, 0.0,
        "the pusher is not driven without the assist"
    );
    assert!(pitch_on > -7.0, "VT_PITCH_MIN -5 deg held: {pitch_on:.1}");
    assert!(
        throttle_on > 0.3,
        "the pusher gives the acceleration: {throttle_on:.2}"
    );
    assert!(
        left_off < 0.5 && left_on < 0.5,
        "both arrive: {left_off:.2} {left_on:.2} m"
    );
    let (t_off, t_on) = (reached_off.expect("off"), reached_on.expect("on"));
    assert!(
        t_on < t_off + 10.0,
        "about as fast: {t_on:.1} vs {t_off:.1} s"
    );
}

/// The checkpoints of PX4's figure-eight test (its order, a 10 m square about each), met
/// along the flown track; how many were met in order.
fn checkpoints_met(
    major_m: f64,
    minor_m: f64,
    orientation_rad: f64,
    track: &[Vector3<f64>],
) -> usize {
    let (c, s) = (orientation_rad.cos(), orientation_rad.sin());
    let (big, r) = (major_m.abs(), minor_m);
    let m = major_m.signum();
    let pt = |x: f64, y: f64| {
        let y = m * y;
        Vector3::new(200.0 + c * x - s * y, s * x + c * y, 0.0)
    };
    let d = big - r;
    let pts = [
        pt(0.0, 0.0),
        pt(d, -r),
        pt(big, 0.0),
        pt(d, r),
        pt(0.0, 0.0),
        pt(-d, -r),
        pt(-big, 0.0),
        pt(-d, r),
        pt(0.0, 0.0),
    ];
    let mut next = 0;
    for p in track {
        if next < pts.len() && (p.x - pts[next].x).abs() < 10.0 && (p.y - pts[next].y).abs() < 10.0
        {
            next += 1;
        }
    }
    next
}

/// DO_FIGURE_EIGHT on the wing, as PX4's figure-eight test flies it (centre 200 m north of
/// home at the flight's height, both directions): the pattern's seven points are met in its
/// order within 10 m, in HOLD; the same command as a multicopter is TEMPORARILY_REJECTED.
#[test]
fn a_figure_eight_on_the_wing_passes_its_points_in_order() {
    for (major, minor, orientation) in [(300.0, 100.0, 0.0), (-300.0, 100.0, 30f64.to_radians())] {
        let mut f = Flight::airborne_at(&[], 60.0);
        let centre = mission::geo::DEFAULT_HOME.offset(&Vector3::new(200.0, 0.0, 0.0));
        let cmd = C::FigureEight {
            major_m: Some(major),
            minor_m: Some(minor),
            orientation_rad: Some(orientation),
            lat_lon_deg: Some((centre.lat_deg, centre.lon_deg)),
            alt: None,
        };
        assert!(
            matches!(
                f.ap.apply(cmd.clone()),
                Err(vtol_sitl::vehicle::Refusal::NotNow(_))
            ),
            "a multicopter's is rejected for now"
        );
        f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
            to_fixed_wing: true,
        }))
        .expect("transition");
        f.until(30.0, |f| f.vtol() == 4).expect("fw");
        f.ap.apply(cmd).expect("figure eight");
        assert_eq!(f.ap.snapshot().mode, Mode::Hold);
        let mut track = Vec::new();
        for _ in 0..1500 {
            f.run(0.1);
            track.push(f.plant.state().pos_ned_m);
        }
        let met = checkpoints_met(major, minor, orientation, &track);
        assert_eq!(
            met, 9,
            "major {major}: {met} of the 9 checkpoints met in order"
        );
        assert!(f.min_alt_m > 50.0, "held its height: {:.1} m", f.min_alt_m);
        assert_eq!(f.vtol(), 4, "still on the wing");
    }
}

/// DO_ORBIT on the wing flies the circle itself (PX4's fixed-wing orbit): at 120 m radius,
/// once on it, within 30 m of it (PX4's loiter test's band).
#[test]
fn an_orbit_on_the_wing_flies_its_circle() {
    let mut f = Flight::cruising(&[], 300.0);
    f.run(5.0);
    let centre = mission::geo::DEFAULT_HOME.offset(&Vector3::new(250.0, 0.0, 0.0));
    f.ap.apply(C::Orbit {
        radius_m: Some(120.0),
        speed_mps: None,
        yaw_behaviour: None,
        lat_lon_deg: Some((centre.lat_deg, centre.lon_deg)),
        alt: None,
    })
    .expect("orbit");
    let c = Vector3::new(250.0, 0.0, 0.0);
    let off = |f: &Flight| ((f.plant.state().pos_ned_m - c).xy().norm() - 120.0).abs();
    f.until(120.0, |f| off(f) < 30.0).expect("on the circle");
    f.run(12.0);
    let mut worst = 0.0f64;
    for _ in 0..400 {
        f.run(0.1);
        worst = worst.max(off(&f));
    }
    assert!(worst < 30.0, "off the 120 m circle by {worst:.1} m");
}

/// PX4's own figure-eight geometry (major 150 m, minor 50 m): tighter than this wing turns at
/// its trim airspeed and bank limit (24 m/s at 35 deg: an 84 m radius), so not asserted.
#[test]
#[ignore = "prints how PX4's figure-eight geometry is flown"]
fn print_px4s_figure_eight() {
    for (major, minor, orientation) in [(150.0, 50.0, 0.0), (-150.0, 50.0, 30f64.to_radians())] {
        let mut f = Flight::airborne_at(&[], 20.0);
        f.ap.apply(C::Do(mission::items::DoCommand::VtolTransition {
            to_fixed_wing: true,
        }))
        .expect("transition");
        f.until(30.0, |f| f.vtol() == 4).expect("fw");
        let centre = mission::geo::DEFAULT_HOME.offset(&Vector3::new(200.0, 0.0, 0.0));
        f.ap.apply(C::FigureEight {
            major_m: Some(major),
            minor_m: Some(minor),
            orientation_rad: Some(orientation),
            lat_lon_deg: Some((centre.lat_deg, centre.lon_deg)),
            alt: None,
        })
        .expect("figure eight");
        let mut track = Vec::new();
        for _ in 0..1200 {
            f.run(0.1);
            track.push(f.plant.state().pos_ned_m);
        }
        let met = checkpoints_met(major, minor, orientation, &track);
        println!(
            "major {major}: {met} of 9 in order in 120 s, lowest {:.1} m",
            f.min_alt_m
        );
    }
}

/// The airspeed validator, as PX4's flies it (its `vtol_airspeed_fail` test: 10 s into
/// forward flight a WRONG pitot, down to 30 % over a second): a clean cruise is never judged
/// failed; the wrong one is dropped within 10 s, said once, and the wing flies on without it,
/// holding its height.
#[test]
fn a_wrong_pitot_is_dropped_and_the_wing_flies_on() {
    use vtol_sitl::vehicle::failure::{Injection, Kind, Unit};
    let mut f = Flight::cruising(&[], 3000.0);
    f.run(40.0);
    assert!(!f.ap.snapshot().airspeed_failed, "a clean cruise passes");
    let alt = f.alt();
    f.ap.apply(C::InjectFailure(Injection {
        unit: Unit::Airspeed,
        kind: Kind::Wrong,
        instance: 0,
        duration_s: 0.0,
    }))
    .expect("injected");
    let t = f.until(10.0, |f| f.ap.snapshot().airspeed_failed);
    assert!(t.is_some(), "dropped within 10 s");
    let said = "Airspeed sensor failure detected";
    assert_eq!(
        f.texts.iter().filter(|t| t.contains(said)).count(),
        1,
        "{:?}",
        f.texts
    );
    f.min_alt_m = f.alt();
    f.run(60.0);
    assert_eq!(f.vtol(), 4, "still on the wing");
    assert!(
        (f.min_alt_m - alt).abs() < 15.0,
        "held its height: {:.1} -> {:.1} m",
        alt,
        f.min_alt_m
    );
    let s = f.ap.snapshot().state.expect("state");
    assert_eq!(s.airspeed_mps, None, "no airspeed is flown on");
}

/// A VTOL return with PX4's approach loiters (a rally point on home, two NAV_LOITER_TO_ALT
/// approaches 400 m north and south, 30 m up, 150 m radius: this wing turns no tighter than
/// about 84 m at trim), as PX4's VTOL RTL test checks it: the descent from the return altitude down to RTL_DESCEND_ALT + 3 m is flown on the
/// approach circle (within 5 m of it; the one nearer, north, with no wind known), then the
/// back transition, and the landing within 5 m of home.
#[test]
fn a_vtol_return_loiters_down_its_approach_and_lands_home() {
    use vtol_sitl::vehicle::navigator::approach::{Approach, RallyPoint};
    let mut f = Flight::cruising(&[("RTL_APPR_FORCE", 1.0)], 3000.0);
    f.run(30.0);
    let geo = |n: f64, up: f64| mission::geo::DEFAULT_HOME.offset(&Vector3::new(n, 0.0, -up));
    let approach = |n: f64| Approach {
        at: geo(n, 30.0),
        radius_m: Some(150.0),
    };
    f.ap.apply(C::SetRally(vec![RallyPoint {
        at: geo(0.0, 0.0),
        approaches: vec![approach(400.0), approach(-400.0)],
    }]))
    .expect("rally");
    f.ap.apply(C::ReturnToLaunch).expect("rtl");
    let (ret, descend) = (60.0, 30.0);
    let worst_off = std::cell::Cell::new(0.0f64);
    let last_alt = std::cell::Cell::new(f.alt());
    let landed = f.until(500.0, |f| {
        let s = f.plant.state();
        assert!(s.crash.is_none(), "crashed: {:?}", f.texts);
        let alt = -s.pos_ned_m.z;
        let descending = alt < last_alt.get() - 0.005;
        last_alt.set(alt);
        if alt < ret - 3.0 && alt > descend + 3.0 && descending && f.vtol() == 4 {
            let off =
                ((s.pos_ned_m.xy() - nalgebra::Vector2::new(400.0, 0.0)).norm() - 150.0).abs();
            worst_off.set(worst_off.get().max(off));
        }
        !f.ap.snapshot().armed
    });
    let at = f.plant.state().pos_ned_m;
    assert!(landed.is_some(), "still flying at {at:?}: {:?}", f.texts);
    assert!(at.xy().norm() < 5.0, "landed at {at:?}");
    assert!(
        worst_off.get() < 5.0,
        "off the approach circle by {:.1} m in the descent",
        worst_off.get()
    );
}
