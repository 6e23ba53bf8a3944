//! The failsafes over the real link, as a ground station sees them: a data-link loss in a
//! mission with NAV_DLL_ACT = RTL returns and lands at home; a mission leg through an exclusion
//! fence triggers GF_ACTION (hold), shown in HEARTBEAT and SYS_STATUS, and arming outside an
//! inclusion fence is refused; a battery drained to BAT_CRIT_THR with COM_LOW_BAT_ACT = land
//! lands, after which arming is refused. And PX4's navigation as its users fly it (issue
//! 29): the RTL types, GOTO, DO_SET_HOME, a return round an exclusion zone, baro and mag
//! failures, fly-through waypoints, the figure eight, offboard half turn and attitude at high
//! thrust. Each test has its own vehicle on free ports (or its own instance).

#![allow(deprecated)]

use std::time::{Duration, Instant};

use crate::common::*;
use mavlink::dialects::common::*;
use mission::geo::DEFAULT_HOME;
use nalgebra::Vector3;

/// (lat, lon) ×1e7 of a point `north_m`, `east_m` from home.
fn at(north_m: f64, east_m: f64) -> (i32, i32) {
    let (lat, lon, _) = DEFAULT_HOME
        .offset(&Vector3::new(north_m, east_m, 0.0))
        .to_int();
    (lat, lon)
}

/// Metres north and east of home of a position.
fn ne_of(p: &GLOBAL_POSITION_INT_DATA) -> (f64, f64) {
    let here = mission::geo::Geo::from_int(p.lat, p.lon, p.alt);
    let v = DEFAULT_HOME.ned_to(&here);
    (v.x, v.y)
}

/// Take off to `alt_m`, fly to `north_m`, land.
fn out_and_land(alt_m: f32, north_m: f64) -> Vec<MISSION_ITEM_INT_DATA> {
    let rel = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
    let (lat, lon) = at(north_m, 0.0);
    vec![
        item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, rel, [0.0; 4], 0, 0, alt_m),
        item(
            1,
            MavCmd::MAV_CMD_NAV_WAYPOINT,
            rel,
            [0.0; 4],
            lat,
            lon,
            alt_m,
        ),
        item(2, MavCmd::MAV_CMD_NAV_LAND, rel, [0.0; 4], lat, lon, 0.0),
    ]
}

fn fence_item(seq: u16, command: MavCmd, p1: f32, north_m: f64) -> MISSION_ITEM_INT_DATA {
    let (lat, lon) = at(north_m, 0.0);
    let mut it = item(
        seq,
        command,
        MavFrame::MAV_FRAME_GLOBAL_INT,
        [p1, 0.0, 0.0, 0.0],
        lat,
        lon,
        0.0,
    );
    it.mission_type = MavMissionType::MAV_MISSION_TYPE_FENCE;
    it
}

fn start_mission(g: &mut Gcs) {
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED,
        "{:?}",
        g.texts
    );
    assert_eq!(
        g.command(300, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED,
        "MISSION_START"
    );
}

/// Waits (wall, at most `secs`) until the vehicle reports itself disarmed.
/// Waits (wall clock, the link kept alive) until the vehicle has landed and disarmed.
fn landed_within(g: &mut Gcs, secs: f64) {
    let t0 = Instant::now();
    while !until_disarmed(g, 1.0) {
        g.heartbeat();
        assert!(t0.elapsed().as_secs_f64() < secs, "landed and disarmed");
    }
}

fn until_disarmed(g: &mut Gcs, secs: f64) -> bool {
    g.wait(secs, |m| match m {
        MavMessage::HEARTBEAT(h)
            if !h
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
        {
            Some(())
        }
        _ => None,
    })
    .is_some()
}

const SYS_GEOFENCE: u32 = 0x10_0000;
const SYS_BATTERY: u32 = 0x200_0000;

#[test]
fn data_link_loss_in_a_mission_with_nav_dll_act_rtl_returns_and_lands_at_home() {
    let mut g = start_paper(20.0, 600.0);
    g.heartbeat();
    assert_eq!(g.set_param("NAV_DLL_ACT", 2.0, true), 2.0);
    assert_eq!(g.set_param("COM_DL_LOSS_T", 5.0, false), 5.0);
    assert_eq!(
        g.upload(&out_and_land(12.0, 150.0)),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    g.heartbeat();
    start_mission(&mut g);
    // Heartbeats until 30 m out, then silence.
    let t0 = Instant::now();
    loop {
        g.heartbeat();
        let p = g.position();
        if ne_of(&p).0 > 30.0 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "never got 30 m out");
    }
    said_after_the_delay(&mut g, "Data link lost", "returning to launch");
    let hb = g.vehicle_heartbeat();
    assert_eq!(hb.custom_mode, (4 << 16) | (5 << 24), "AUTO.RTL");
    assert_eq!(hb.system_status, MavState::MAV_STATE_CRITICAL);
    assert!(until_disarmed(&mut g, 90.0), "landed and disarmed");
    let (n, e) = ne_of(&g.position());
    assert!(n.hypot(e) < 3.0, "landed {n:.1} m N, {e:.1} m E of home");
}

#[test]
fn a_leg_through_an_exclusion_fence_holds_and_arming_outside_an_inclusion_fence_is_refused() {
    let mut g = start_paper(20.0, 600.0);
    let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
    // Home is outside a 5 m inclusion circle 100 m north: no arming.
    let incl = [fence_item(
        0,
        MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        5.0,
        100.0,
    )];
    assert_eq!(
        g.upload_of(&incl, fence),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_DENIED
    );
    assert!(
        g.text_containing(2.0, "outside geofence").is_some(),
        "{:?}",
        g.texts
    );
    // A 10 m exclusion circle 50 m north, on the way to a waypoint 100 m north.
    let excl = [fence_item(
        0,
        MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        10.0,
        50.0,
    )];
    assert_eq!(
        g.upload_of(&excl, fence),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    // A waypoint inside it is refused at upload (PX4's mission feasibility check).
    assert_eq!(
        g.upload(&out_and_land(10.0, 50.0)),
        MavMissionResult::MAV_MISSION_DENIED
    );
    assert_eq!(
        g.upload(&out_and_land(10.0, 100.0)),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    let status = g.sys_status();
    assert!(status.onboard_control_sensors_present.bits() & SYS_GEOFENCE != 0);
    assert!(status.onboard_control_sensors_health.bits() & SYS_GEOFENCE != 0);
    start_mission(&mut g);
    let said = g.text_containing(60.0, "Geofence breached");
    assert_eq!(said.as_deref(), Some("Geofence breached: holding"));
    let hb = g.vehicle_heartbeat();
    assert_eq!(hb.custom_mode, (4 << 16) | (3 << 24), "AUTO.LOITER");
    assert_eq!(hb.system_status, MavState::MAV_STATE_CRITICAL);
    let status = g.sys_status();
    assert_eq!(
        status.onboard_control_sensors_health.bits() & SYS_GEOFENCE,
        0,
        "breached: unhealthy"
    );
    // It holds at the fence, short of the waypoint.
    g.wait(2.0, |_| None::<()>);
    let (n, _) = ne_of(&g.position());
    assert!((38.0..45.0).contains(&n), "holding {n:.1} m north");
}

#[test]
fn a_battery_drained_to_bat_crit_thr_lands_and_then_refuses_to_arm() {
    let mut g = start_paper(20.0, 600.0);
    assert_eq!(g.set_param("COM_LOW_BAT_ACT", 2.0, true), 2.0);
    g.take_off(10.0, 9000);
    // A pack at 8 %: hovering (about 100 A from 12 cells) takes it to 7 % in about 15 s.
    g.set_param("SIM_BAT_CHARGE", 0.08, false);
    said_after_the_delay(&mut g, "Critical battery level", "landing");
    let b = g
        .wait(5.0, |m| match m {
            MavMessage::BATTERY_STATUS(b) => Some(b.clone()),
            _ => None,
        })
        .expect("BATTERY_STATUS");
    assert_eq!(
        b.charge_state,
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL
    );
    assert!(b.battery_remaining <= 7, "{}", b.battery_remaining);
    assert!(b.current_battery > 5_000, "{} cA", b.current_battery);
    let hb = g.vehicle_heartbeat();
    assert_eq!(hb.custom_mode, (4 << 16) | (6 << 24), "AUTO.LAND");
    assert_eq!(hb.system_status, MavState::MAV_STATE_CRITICAL);
    let status = g.sys_status();
    assert_eq!(
        status.onboard_control_sensors_health.bits() & SYS_BATTERY,
        0
    );
    assert!(until_disarmed(&mut g, 60.0), "landed and disarmed");
    assert!(g.relative_alt_mm() < 500);
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_DENIED
    );
    assert!(g.text_containing(2.0, "battery critically low").is_some());
}

/// A ground station's heartbeats from a thread of their own, every 100 ms of wall time, until
/// stopped: the data link, however slowly the test's own loop runs on a loaded machine.
struct Heartbeats {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Heartbeats {
    fn start(g: &Gcs) -> Heartbeats {
        let sock = g.sock.try_clone().expect("clone the ground socket");
        let to = g.vehicle.expect("heard the vehicle");
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::spawn(move || {
            let hb = gcs_heartbeat();
            let mut seq = 0u8;
            while !stopped.load(std::sync::atomic::Ordering::Relaxed) {
                let f = vtol_sitl::link::frame::frame(255, 191, seq, &hb);
                seq = seq.wrapping_add(1);
                let _ = sock.send_to(&f, to);
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        Heartbeats {
            stop,
            thread: Some(thread),
        }
    }

    /// The ground station goes quiet.
    fn stop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Heartbeats {
    fn drop(&mut self) {
        self.stop();
    }
}

const AUTO_RTL: u32 = (4 << 16) | (5 << 24);
const AUTO_LAND: u32 = (4 << 16) | (6 << 24);
const AUTO_LOITER: u32 = (4 << 16) | (3 << 24);

/// Flies the mission out north until `north_m` from home (wall time at most 120 s).
fn until_north(g: &mut Gcs, north_m: f64) {
    let t0 = Instant::now();
    while ne_of(&g.position()).0 < north_m {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "never got {north_m} m out"
        );
    }
}

/// A vehicle (free ports, 10x) with NAV_DLL_ACT 2 (COM_DL_LOSS_T 10 s) and
/// COM_LOW_BAT_ACT 2, flying a mission north at 30 m, `north_m` out; the ground station's
/// heartbeats going.
fn flying_north(north_m: f64) -> (Gcs, Heartbeats) {
    let mut g = start_paper(10.0, 900.0);
    let beats = Heartbeats::start(&g);
    assert_eq!(g.set_param("NAV_DLL_ACT", 2.0, true), 2.0);
    assert_eq!(g.set_param("COM_DL_LOSS_T", 10.0, false), 10.0);
    assert_eq!(g.set_param("COM_LOW_BAT_ACT", 2.0, true), 2.0);
    assert_eq!(
        g.upload(&out_and_land(30.0, 300.0)),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    start_mission(&mut g);
    until_north(&mut g, north_m);
    (g, beats)
}

/// The failsafe arbiter over the real link: a landing for a critical battery is not turned into
/// a return when the ground station then goes quiet (NAV_DLL_ACT 2): it lands where it is.
#[test]
fn a_critical_battery_landing_stays_a_landing_when_the_data_link_is_then_lost() {
    let (mut g, mut beats) = flying_north(40.0);
    // Just above BAT_CRIT_THR (7 %): critical within a few seconds of flight.
    g.set_param("SIM_BAT_CHARGE", 0.0705, false);
    said_after_the_delay(&mut g, "Critical battery level", "landing");
    assert_eq!(g.vehicle_heartbeat().custom_mode, AUTO_LAND);
    let (n_land, _) = ne_of(&g.position());
    // The ground station goes quiet: the data link is lost 10 s (vehicle time) later.
    beats.stop();
    let said = g.text_containing(60.0, "Data link lost");
    assert_eq!(said.as_deref(), Some("Data link lost: already landing"));
    let hb = g.vehicle_heartbeat();
    assert_eq!(hb.custom_mode, AUTO_LAND, "still landing, not returning");
    assert_eq!(hb.system_status, MavState::MAV_STATE_CRITICAL);
    assert!(until_disarmed(&mut g, 120.0), "landed and disarmed");
    let (n, e) = ne_of(&g.position());
    assert!(
        (n - n_land).hypot(e) < 15.0,
        "landed {n:.1} m N, {e:.1} m E; the landing began {n_land:.1} m N"
    );
    assert!(
        g.texts.iter().all(|t| !t.contains("returning")),
        "{:?}",
        g.texts
    );
}

/// The failsafe arbiter over the real link: a return for a lost data link escalates to a
/// landing where it is when the battery then reaches critical (COM_LOW_BAT_ACT 2).
#[test]
fn a_data_link_return_escalates_to_a_landing_when_the_battery_reaches_critical() {
    let (mut g, mut beats) = flying_north(60.0);
    beats.stop();
    said_after_the_delay(&mut g, "Data link lost", "returning to launch");
    assert_eq!(g.vehicle_heartbeat().custom_mode, AUTO_RTL);
    // (A PARAM_SET is not a heartbeat: the link stays lost.)
    g.set_param("SIM_BAT_CHARGE", 0.0702, false);
    // Already returning: the worse action at once, no second delay (PX4 clears its delay in
    // a failsafe).
    let said = g.text_containing(60.0, "Critical battery level");
    assert_eq!(said.as_deref(), Some("Critical battery level: landing"));
    let (n_land, _) = ne_of(&g.position());
    assert_eq!(g.vehicle_heartbeat().custom_mode, AUTO_LAND, "escalated");
    assert!(until_disarmed(&mut g, 120.0), "landed and disarmed");
    let (n, e) = ne_of(&g.position());
    assert!(
        n > 20.0 && (n - n_land).hypot(e) < 15.0,
        "landed {n:.1} m N, {e:.1} m E; the landing began {n_land:.1} m N (home is 0)"
    );
}

/// RTL_TYPE 2 over the link: an RTL in the middle of a mission with a DO_LAND_START flies on
/// through the rest of the mission (no hold at its waypoints) and lands on the mission's
/// landing point, not at home; the heartbeat says AUTO.RTL all along.
#[test]
fn rtl_type_2_lands_on_the_mission_landing() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 20.0, 600.0);
    g.heartbeat();
    assert_eq!(g.set_param("RTL_TYPE", 2.0, true), 2.0);
    let rel = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
    let wp = |seq: u16, n: f64, e: f64, hold: f32| {
        let (lat, lon) = at(n, e);
        item(
            seq,
            MavCmd::MAV_CMD_NAV_WAYPOINT,
            rel,
            [hold, 0.0, 0.0, 0.0],
            lat,
            lon,
            12.0,
        )
    };
    let (lat, lon) = at(20.0, 40.0);
    let items = vec![
        item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, rel, [0.0; 4], 0, 0, 12.0),
        wp(1, 50.0, 0.0, 0.0),
        wp(2, 50.0, 40.0, 60.0),
        item(
            3,
            MavCmd::MAV_CMD_DO_LAND_START,
            rel,
            [0.0; 4],
            lat,
            lon,
            0.0,
        ),
        wp(4, 40.0, 40.0, 60.0),
        item(5, MavCmd::MAV_CMD_NAV_LAND, rel, [0.0; 4], lat, lon, 0.0),
    ];
    assert_eq!(g.upload(&items), MavMissionResult::MAV_MISSION_ACCEPTED);
    start_mission(&mut g);
    let t0 = Instant::now();
    while ne_of(&g.position()).0 < 25.0 {
        g.heartbeat();
        assert!(t0.elapsed() < Duration::from_secs(90), "never got 25 m out");
    }
    assert_eq!(
        g.command(20, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED,
        "NAV_RETURN_TO_LAUNCH"
    );
    let hb = g.vehicle_heartbeat();
    assert_eq!(hb.custom_mode, (4 << 16) | (5 << 24), "AUTO.RTL");
    assert!(until_disarmed(&mut g, 120.0), "landed and disarmed");
    let (n, e) = ne_of(&g.position());
    assert!(
        (n - 20.0).hypot(e - 40.0) < 3.0,
        "landed {n:.1} m N, {e:.1} m E of home"
    );
}

/// PX4's GOTO (its multicopter-only navigation state, AUTO sub-mode 21), as PX4's own
/// integration tests fly it: a DO_REPOSITION to a point is flown in GOTO and held there; a
/// "hold here" (INT32_MAX position) mid-way is HOLD where it was; DO_CHANGE_SPEED in GOTO slows
/// it and leaves it in GOTO. Time is the vehicle's (GLOBAL_POSITION_INT's time_boot_ms).
#[test]
fn a_reposition_is_flown_in_goto_and_a_hold_here_stops_it() {
    const GOTO: u32 = (4 << 16) | (21 << 24);
    const LOITER: u32 = (4 << 16) | (3 << 24);
    let mut g = start_vehicle(sitl::Vehicle::paper(), 10.0, 900.0);
    g.take_off(10.0, 9_500);
    let home_amsl = DEFAULT_HOME.alt_m as f32;
    let reposition = |g: &mut Gcs, north_m: f64| {
        let (lat, lon) = at(north_m, 0.0);
        g.command_int(192, [-1.0, 1.0, 0.0, f32::NAN], lat, lon, home_amsl + 10.0)
    };
    let mode_is = |g: &mut Gcs, want: u32| {
        (0..20).any(|_| {
            g.heartbeat();
            g.vehicle_heartbeat().custom_mode == want
        })
    };
    // Samples positions for `secs` of vehicle time: (north, east, ground speed) each.
    let sample = |g: &mut Gcs, secs: f64| {
        let t0 = g.position().time_boot_ms;
        let mut out = Vec::new();
        loop {
            g.heartbeat();
            let p = g.position();
            let (n, e) = ne_of(&p);
            out.push((n, e, f64::from(p.vx).hypot(f64::from(p.vy)) / 100.0));
            if f64::from(p.time_boot_ms - t0) > secs * 1000.0 {
                return out;
            }
        }
    };
    assert_eq!(reposition(&mut g, 50.0), MavResult::MAV_RESULT_ACCEPTED);
    assert!(mode_is(&mut g, GOTO), "GOTO after a reposition");
    let flown = sample(&mut g, 60.0);
    let first = flown
        .iter()
        .position(|(n, e, _)| (n - 50.0).hypot(*e) < 2.0)
        .expect("within 2 m of the point in 60 s");
    let held = sample(&mut g, 10.0);
    let worst = held
        .iter()
        .map(|(n, e, _)| (n - 50.0).hypot(*e))
        .fold(0.0, f64::max);
    assert!(
        worst < 2.0,
        "held within {worst:.2} m (reached at sample {first})"
    );
    // Mid-way to a far point, a hold here.
    assert_eq!(reposition(&mut g, 250.0), MavResult::MAV_RESULT_ACCEPTED);
    assert!(mode_is(&mut g, GOTO));
    sample(&mut g, 3.0);
    let (n0, _) = ne_of(&g.position());
    assert_eq!(
        g.command_int(
            192,
            [-1.0, 1.0, 0.0, f32::NAN],
            i32::MAX,
            i32::MAX,
            f32::NAN
        ),
        MavResult::MAV_RESULT_ACCEPTED,
        "hold here"
    );
    assert!(mode_is(&mut g, LOITER), "HOLD after a hold here");
    let after = sample(&mut g, 10.0);
    let worst = after
        .iter()
        .map(|(n, e, _)| (n - n0).hypot(*e))
        .fold(0.0, f64::max);
    assert!(
        worst < 15.0,
        "held within {worst:.1} m of where it was asked"
    );
    let back = after.iter().map(|(n, _, _)| *n).fold(f64::MAX, f64::min);
    assert!(
        back > 48.0,
        "never flew back towards the last point: {back:.1} m N"
    );
    // DO_CHANGE_SPEED in GOTO.
    assert_eq!(reposition(&mut g, 250.0), MavResult::MAV_RESULT_ACCEPTED);
    assert!(mode_is(&mut g, GOTO));
    sample(&mut g, 5.0);
    assert_eq!(
        g.command(178, [1.0, 2.0, -1.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED,
        "DO_CHANGE_SPEED"
    );
    sample(&mut g, 4.0);
    let fastest = sample(&mut g, 5.0).iter().map(|s| s.2).fold(0.0, f64::max);
    assert!(fastest <= 2.5, "slowed to 2 m/s: {fastest:.2} m/s");
    assert!(mode_is(&mut g, GOTO), "still GOTO after the speed change");
}

/// DO_SET_HOME, as PX4 takes it: a point without its coordinates is DENIED; a point given
/// moves home (HOME_POSITION says so, GLOBAL_POSITION_INT's relative altitude counts from
/// it), and the next RTL lands there, not where the vehicle took off.
#[test]
fn do_set_home_moves_where_the_return_lands() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 20.0, 600.0);
    assert_eq!(
        g.command(179, [0.0, 0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN]),
        MavResult::MAV_RESULT_DENIED,
        "no position"
    );
    g.take_off(12.0, 11_500);
    // 40 m north, 30 m east, 5 m above the take-off point.
    let home = DEFAULT_HOME.offset(&Vector3::new(40.0, 30.0, -5.0));
    assert_eq!(
        g.command(
            179,
            [
                0.0,
                0.0,
                0.0,
                0.0,
                home.lat_deg as f32,
                home.lon_deg as f32,
                home.alt_m as f32
            ]
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let hp = g
        .wait(5.0, |m| match m {
            MavMessage::HOME_POSITION(h) => Some(h.clone()),
            _ => None,
        })
        .expect("HOME_POSITION");
    // COMMAND_LONG carries degrees in a float: half a metre of resolution here.
    let at = DEFAULT_HOME.ned_to(&mission::geo::Geo::from_int(
        hp.latitude,
        hp.longitude,
        hp.altitude,
    ));
    assert!(
        (at.x - 40.0).abs() < 1.0 && (at.y - 30.0).abs() < 1.0,
        "{hp:?}"
    );
    assert!((f64::from(hp.x) - at.x).abs() < 0.01 && (f64::from(hp.y) - at.y).abs() < 0.01);
    assert!(
        (hp.altitude - (home.alt_m * 1000.0) as i32).abs() < 50,
        "{hp:?}"
    );
    let p = g.position();
    assert!(
        (f64::from(p.relative_alt) * 1e-3 - 7.0).abs() < 1.0,
        "12 m up is 7 m above the new home: {}",
        p.relative_alt
    );
    assert_eq!(
        g.command(20, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED,
        "RTL"
    );
    landed_within(&mut g, 120.0);
    let (n, e) = ne_of(&g.position());
    assert!(
        (n - 40.0).hypot(e - 30.0) < 5.0,
        "landed {n:.1} m N, {e:.1} m E"
    );
}

/// A return round an uploaded exclusion zone (PX4's geofence-aware RTL): out 300 m north at
/// 20 m, a 100 m square exclusion polygon between the vehicle and home; the RTL flies round it
/// (never inside it, no geofence breach said) and lands at home.
#[test]
fn an_rtl_flies_round_an_exclusion_zone_and_lands_home() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 20.0, 900.0);
    let square = [(100.0, -50.0), (100.0, 50.0), (200.0, 50.0), (200.0, -50.0)];
    let items: Vec<_> = square
        .iter()
        .enumerate()
        .map(|(k, &(n, e))| {
            let (lat, lon) = at(n, e);
            let mut it = item(
                k as u16,
                MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                MavFrame::MAV_FRAME_GLOBAL_INT,
                [4.0, 0.0, 0.0, 0.0],
                lat,
                lon,
                0.0,
            );
            it.mission_type = MavMissionType::MAV_MISSION_TYPE_FENCE;
            it
        })
        .collect();
    assert_eq!(
        g.upload_of(&items, MavMissionType::MAV_MISSION_TYPE_FENCE),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    g.take_off(20.0, 19_000);
    // Out round the zone's side, as a user flies there.
    let home_amsl = DEFAULT_HOME.alt_m as f32;
    for (n, e) in [(150.0, 120.0), (300.0, 0.0)] {
        let (lat, lon) = at(n, e);
        g.command_int(192, [-1.0, 1.0, 0.0, f32::NAN], lat, lon, home_amsl + 20.0);
        let t0 = Instant::now();
        loop {
            g.heartbeat();
            let (pn, pe) = ne_of(&g.position());
            if (pn - n).hypot(pe - e) < 3.0 {
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "never got to {n}, {e}"
            );
        }
    }
    assert_eq!(
        g.command(20, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED,
        "RTL"
    );
    let inside = |n: f64, e: f64| (100.0..=200.0).contains(&n) && (-50.0..=50.0).contains(&e);
    let t0 = Instant::now();
    loop {
        g.heartbeat();
        let p = g.position();
        let (n, e) = ne_of(&p);
        assert!(!inside(n, e), "inside the exclusion zone at {n:.1}, {e:.1}");
        if until_disarmed(&mut g, 0.05) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "landed and disarmed"
        );
    }
    let (n, e) = ne_of(&g.position());
    assert!(n.hypot(e) < 5.0, "landed {n:.1} m N, {e:.1} m E");
    assert!(
        !g.texts
            .iter()
            .any(|t| t.to_lowercase().contains("geofence")),
        "{:?}",
        g.texts
    );
}

/// Barometer and magnetometer failures over the link, as PX4's failsafe tests inject them
/// (SYS_FAILURE_EN is 1 from boot, as PX4 SITL's): hovering on the estimator with the baro as
/// its height reference (EKF2_HGT_REF 0), the baro off (the height falls back to the GNSS
/// altitude) and then the magnetometer off (the heading
/// dead-reckons) for 30 s each: no failsafe (HOLD throughout), the height within 2 m, then a
/// landing.
#[test]
fn baro_and_mag_off_in_a_hover_are_flown_through() {
    const LOITER: u32 = (4 << 16) | (3 << 24);
    let mut v = sitl::Vehicle::paper();
    v.sensors = sitl::sensors::SensorParams::DEFAULT;
    v.sensors.estimator = true;
    let mut g = start_vehicle(v, 20.0, 900.0);
    // The baro as the height reference: its loss is then the estimator's to ride out.
    assert_eq!(g.set_param("EKF2_HGT_REF", 0.0, true), 0.0);
    let est = g.param_value("EST_MODE");
    assert_eq!(
        est.param_value.to_bits() as i32,
        1,
        "on the estimator: {est:?}"
    );
    g.take_off(15.0, 14_500);
    for unit in [3.0, 2.0] {
        assert_eq!(
            g.command(420, [unit, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            MavResult::MAV_RESULT_ACCEPTED,
            "unit {unit} off"
        );
        let t0 = g.position().time_boot_ms;
        loop {
            g.heartbeat();
            let p = g.position();
            let alt = f64::from(p.relative_alt) * 1e-3;
            assert!((alt - 15.0).abs() < 2.0, "unit {unit}: at {alt:.2} m");
            if p.time_boot_ms - t0 > 30_000 {
                break;
            }
        }
        assert_eq!(
            g.vehicle_heartbeat().custom_mode,
            LOITER,
            "unit {unit}: no failsafe"
        );
    }
    assert_eq!(
        g.command(21, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED,
        "LAND"
    );
    landed_within(&mut g, 120.0);
}

/// Waypoints flown through at PX4's cruise speed (MPC_XY_CRUISE 5 m/s), over the link: a
/// mission of four waypoints 80 m apart on a line, no hold; the vehicle passes the middle
/// two faster than 4 m/s (PX4's fly-through), stops at the last and lands there.
#[test]
fn a_mission_flies_through_its_waypoints_at_cruise_speed() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 20.0, 900.0);
    let rel = MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT;
    let wp = |seq: u16, n: f64| {
        let (lat, lon) = at(n, 0.0);
        item(
            seq,
            MavCmd::MAV_CMD_NAV_WAYPOINT,
            rel,
            [0.0; 4],
            lat,
            lon,
            15.0,
        )
    };
    let (lat, lon) = at(320.0, 0.0);
    let items = vec![
        item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, rel, [0.0; 4], 0, 0, 15.0),
        wp(1, 80.0),
        wp(2, 160.0),
        wp(3, 240.0),
        wp(4, 320.0),
        item(5, MavCmd::MAV_CMD_NAV_LAND, rel, [0.0; 4], lat, lon, 0.0),
    ];
    assert_eq!(g.upload(&items), MavMissionResult::MAV_MISSION_ACCEPTED);
    start_mission(&mut g);
    let mut slowest_through = f64::MAX;
    let t0 = Instant::now();
    loop {
        g.heartbeat();
        let p = g.position();
        let (n, _) = ne_of(&p);
        let speed = f64::from(p.vx).hypot(f64::from(p.vy)) / 100.0;
        if [160.0, 240.0].iter().any(|w| (n - w).abs() < 3.0) {
            slowest_through = slowest_through.min(speed);
        }
        if until_disarmed(&mut g, 0.02) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "landed and disarmed"
        );
    }
    assert!(
        slowest_through > 4.0,
        "through its waypoints at {slowest_through:.2} m/s"
    );
    let (n, e) = ne_of(&g.position());
    assert!((n - 320.0).hypot(e) < 5.0, "landed {n:.1} m N, {e:.1} m E");
}

/// DO_FIGURE_EIGHT over the link on the wing (COMMAND_INT, as PX4's figure-eight test sends
/// it): TEMPORARILY_REJECTED as a multicopter; in forward flight ACCEPTED, HOLD, and the
/// pattern's seven points (300/100 m, centre 400 m north) met in order within 10 m.
#[test]
fn a_figure_eight_over_the_link_passes_its_points_in_order() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 20.0, 900.0);
    g.take_off(60.0, 59_000);
    let (lat, lon) = at(400.0, 0.0);
    let z = DEFAULT_HOME.alt_m as f32 + 60.0;
    let eight = [300.0, 100.0, f32::NAN, 0.0];
    assert_eq!(
        g.command_int(35, eight, lat, lon, z),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "a multicopter's"
    );
    assert_eq!(
        g.command(3000, [4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let t0 = Instant::now();
    while g
        .wait(1.0, |m| match m {
            MavMessage::EXTENDED_SYS_STATE(s)
                if s.vtol_state == MavVtolState::MAV_VTOL_STATE_FW =>
            {
                Some(())
            }
            _ => None,
        })
        .is_none()
    {
        g.heartbeat();
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "never in forward flight"
        );
    }
    assert_eq!(
        g.command_int(35, eight, lat, lon, z),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.vehicle_heartbeat().custom_mode,
        (4 << 16) | (3 << 24),
        "HOLD"
    );
    let (big, r) = (300.0, 100.0);
    let pts = [
        (0.0, 0.0),
        (big - r, -r),
        (big, 0.0),
        (big - r, r),
        (0.0, 0.0),
        (-(big - r), -r),
        (-big, 0.0),
        (-(big - r), r),
        (0.0, 0.0),
    ];
    let mut next = 0;
    let t0 = Instant::now();
    while next < pts.len() {
        g.heartbeat();
        let (n, e) = ne_of(&g.position());
        let (pn, pe) = (400.0 + pts[next].0, pts[next].1);
        if (n - pn).abs() < 10.0 && (e - pe).abs() < 10.0 {
            next += 1;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "{next} of 9 points in order"
        );
    }
}

/// The vehicle's next ATTITUDE: (roll, pitch) in degrees.
fn roll_pitch_deg(g: &mut Gcs) -> (f64, f64) {
    g.wait(5.0, |m| match m {
        MavMessage::ATTITUDE(a) => Some((
            f64::from(a.roll).to_degrees(),
            f64::from(a.pitch).to_degrees(),
        )),
        _ => None,
    })
    .expect("ATTITUDE")
}

/// Offboard as PX4 users fly it, over the link: position setpoints at 2 m, a half turn in
/// place stays within 5 deg of level and 0.2 m, then 5 m east with the heading back stays under
/// MPC_TILTMAX_AIR and arrives within 0.3 m; then an attitude setpoint, level at thrust 0.8
/// (the rotors near saturation, the wing's nose-up moment in the climb), held within 5 deg.
#[test]
fn offboard_half_turn_goto_and_attitude_at_high_thrust_over_the_link() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 5.0, 600.0);
    let position = |g: &mut Gcs, n: f32, e: f32, yaw: f32| {
        g.send(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            SET_POSITION_TARGET_LOCAL_NED_DATA {
                x: n,
                y: e,
                z: -2.0,
                yaw,
                type_mask: PositionTargetTypemask::from_bits_truncate(2552),
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                target_system: 1,
                target_component: 1,
                ..Default::default()
            },
        ));
    };
    // Holds a setpoint for `secs` of vehicle time: the largest tilt, deg.
    let hold = |g: &mut Gcs, secs: f64, send: &dyn Fn(&mut Gcs)| {
        let t0 = g.position().time_boot_ms;
        let mut worst = 0.0f64;
        loop {
            g.heartbeat();
            send(g);
            let (r, p) = roll_pitch_deg(g);
            worst = worst.max(r.abs()).max(p.abs());
            if f64::from(g.position().time_boot_ms - t0) > secs * 1000.0 {
                return worst;
            }
        }
    };
    for _ in 0..10 {
        position(&mut g, 0.0, 0.0, 0.0);
    }
    assert_eq!(
        g.command(400, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(176, [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MavResult::MAV_RESULT_ACCEPTED,
        "OFFBOARD"
    );
    hold(&mut g, 10.0, &|g| position(g, 0.0, 0.0, 0.0));
    let start = ne_of(&g.position());
    let worst = hold(&mut g, 10.0, &|g| {
        position(g, 0.0, 0.0, std::f32::consts::PI)
    });
    let here = ne_of(&g.position());
    assert!(worst < 5.0, "tilted {worst:.1} deg in the half turn");
    assert!(
        (here.0 - start.0).hypot(here.1 - start.1) < 0.2,
        "moved in the half turn: {start:?} -> {here:?}"
    );
    let worst = hold(&mut g, 10.0, &|g| position(g, 0.0, 5.0, 0.0));
    let (n, e) = ne_of(&g.position());
    assert!(
        worst < 35.0,
        "tilted {worst:.1} deg in the goto (MPC_TILTMAX_AIR 35)"
    );
    assert!(n.hypot(e - 5.0) < 0.3, "arrived at {n:.2}, {e:.2}");
    let level = |g: &mut Gcs| {
        g.send(&MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
            q: [1.0, 0.0, 0.0, 0.0],
            thrust: 0.8,
            type_mask: AttitudeTargetTypemask::from_bits_truncate(7),
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }));
    };
    let worst = hold(&mut g, 2.5, &level);
    assert!(
        worst < 5.0,
        "level at thrust 0.8 held within {worst:.1} deg"
    );
    assert_eq!(
        g.command(21, [0.0; 7]),
        MavResult::MAV_RESULT_ACCEPTED,
        "LAND"
    );
}

/// The ground hold and the time base (issue 30's first part): held on the ground for 3 s of
/// wall time at 10x, then armed and flown, sim time goes on at about 10x from the hold's end
/// (it ran as fast as it could until it had caught up the wall time spent waiting: 30
/// simulated seconds in a blink) and no "Data link lost" is said.
#[test]
fn after_a_30_s_ground_hold_sim_time_goes_on_at_the_speed_up_without_a_burst() {
    let mut g = start_vehicle_held(sitl::Vehicle::paper(), 10.0, 600.0, true);
    let held_at_ms = g.position().time_boot_ms;
    // Held for 30 wall s: the heartbeat goes on (wall-paced, 1 Hz) and the vehicle answers
    // (a mission upload), as a client that connects and sets up before arming needs.
    let t0 = Instant::now();
    let (mut beats, mut uploaded) = (0, false);
    while t0.elapsed() < Duration::from_secs(30) {
        g.heartbeat();
        if !uploaded && t0.elapsed() > Duration::from_secs(5) {
            assert_eq!(
                g.upload(&out_and_land(10.0, 20.0)),
                MavMissionResult::MAV_MISSION_ACCEPTED
            );
            uploaded = true;
        }
        let _ = g.wait(0.1, |m| {
            if matches!(m, MavMessage::HEARTBEAT(h) if h.mavtype != MavType::MAV_TYPE_GCS) {
                beats += 1;
            }
            None::<()>
        });
    }
    assert!(beats >= 25, "{beats} heartbeats in 30 wall s of hold");
    let still_ms = g.position().time_boot_ms;
    assert!(
        still_ms - held_at_ms < 1_000,
        "held: {held_at_ms} -> {still_ms} ms"
    );
    g.take_off(10.0, 1_000);
    // From the take-off on, sim time runs at 10x: over 3 wall s, no more than 10 x the wall
    // time between any two samples plus 5 s (half a wall second of this client being late
    // to read). Without the pacer's re-anchoring, the clock ran flat out to catch up the 30 s
    // (about 300 simulated s). The pacer's own per-step bound is its unit test.
    let mut samples = vec![(Instant::now(), g.position().time_boot_ms)];
    while samples[0].0.elapsed() < Duration::from_secs(3) {
        g.heartbeat();
        samples.push((Instant::now(), g.position().time_boot_ms));
    }
    let (w0, s0) = samples[0];
    for (w, s) in &samples {
        let sim_s = f64::from(s - s0) * 1e-3;
        let wall_s = w.duration_since(w0).as_secs_f64();
        assert!(
            sim_s <= 10.0 * wall_s + 5.0,
            "{sim_s:.1} simulated s in {wall_s:.2} wall s after the hold"
        );
    }
    let (wl, sl) = samples[samples.len() - 1];
    let rate = f64::from(sl - s0) * 1e-3 / wl.duration_since(w0).as_secs_f64();
    assert!(rate < 13.0, "{rate:.1}x after the hold");
    let _ = g.wait(0.5, |_| None::<()>);
    let alarms: Vec<_> = g
        .texts
        .iter()
        .filter(|t| t.contains("lost") || t.to_lowercase().contains("failsafe"))
        .collect();
    assert!(alarms.is_empty(), "{:?}", g.texts);
}

/// A fence circle of radius 0 is stored, as PX4 stores it (MAVSDK's geofence example uploads
/// one); a negative radius is refused.
#[test]
fn a_fence_circle_of_radius_zero_is_stored() {
    let mut g = start_vehicle(sitl::Vehicle::paper(), 10.0, 120.0);
    let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
    let circle = |r: f32| {
        [fence_item(
            0,
            MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
            r,
            100.0,
        )]
    };
    assert_eq!(
        g.upload_of(&circle(0.0), fence),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_ne!(
        g.upload_of(&circle(-1.0), fence),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
}

/// `why` said first as a hold for COM_FAIL_ACT_T (5 s, PX4's default) with the vehicle in
/// AUTO.LOITER, then as `action` once the delay is over.
fn said_after_the_delay(g: &mut Gcs, why: &str, action: &str) {
    let said = g.text_containing(120.0, why);
    assert_eq!(said, Some(format!("{why}: {action} in 5 s")));
    assert_eq!(g.vehicle_heartbeat().custom_mode, AUTO_LOITER, "held first");
    assert!(
        g.text_exactly(60.0, &format!("{why}: {action}")),
        "then {action}"
    );
}
