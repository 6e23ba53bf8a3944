//! DO_REPOSITION through the vehicle: with the change-mode flag, and without it.

use mission::items::AltRef;
use nalgebra::Vector3;

use super::navigator::Task;
use super::tests::{flying_at, hold_at, vehicle};
use super::*;

#[test]
fn a_reposition_takes_its_heading_in_radians_and_holds_there() {
    let mut v = vehicle();
    let t = flying_at(&mut v, Vector3::new(0.0, 0.0, -10.0));
    v.apply(VehicleCommand::Reposition {
        lat_lon_deg: None,
        alt: Some((12.0, AltRef::Home)),
        speed_mps: Some(1.0),
        yaw_rad: Some(4.0),
    })
    .expect("flying");
    assert_eq!(v.snapshot().mode, Mode::Hold);
    assert!(
        (v.nav.heading() - (4.0 - std::f64::consts::TAU)).abs() < 1e-12,
        "wrapped"
    );
    let Task::Hold { target } = v.nav.task() else {
        panic!("hold")
    };
    assert_eq!(target, Vector3::new(0.0, 0.0, -12.0));
    hold_at(&mut v, t, 0.1, Vector3::new(0.0, 0.0, -10.0));
    assert_eq!(v.snapshot().mode, Mode::Hold);
}

/// DO_REPOSITION without the change-mode flag, as PX4's navigator takes it: in HOLD the hold
/// point moves and the mode stays; in another mode nothing happens.
#[test]
fn a_reposition_without_the_mode_change_moves_a_hold_only() {
    let mut v = vehicle();
    let air = Vector3::new(0.0, 0.0, -10.0);
    let t = flying_at(&mut v, air);
    v.apply(VehicleCommand::SetMode(Mode::Hold)).expect("hold");
    let north = v.home().offset(&Vector3::new(10.0, 0.0, 0.0));
    let move_to = VehicleCommand::MoveHold {
        lat_lon_deg: Some((north.lat_deg, north.lon_deg)),
        alt: None,
        speed_mps: None,
        yaw_rad: None,
    };
    v.apply(move_to.clone()).expect("moved");
    hold_at(&mut v, t, 0.1, air);
    let Task::Hold { target } = v.nav.task() else {
        panic!("holding: {:?}", v.nav.task())
    };
    assert!(
        (target - Vector3::new(10.0, 0.0, -10.0)).norm() < 1e-6,
        "{target:?}"
    );
    assert_eq!(v.snapshot().mode, Mode::Hold);
    // In RTL it is not the user's hold: nothing moves.
    v.apply(VehicleCommand::ReturnToLaunch).expect("rtl");
    v.apply(move_to).expect("ignored");
    assert_eq!(v.snapshot().mode, Mode::Rtl);
    assert!(matches!(v.nav.task(), Task::Rtl { .. }));
}

/// PX4's commander: a multicopter repositioned to a point flies it in GOTO (AUTO sub-mode
/// 21), a reposition without a point (a hold here, a height alone) is HOLD.
#[test]
fn a_reposition_to_a_point_is_goto_and_one_without_is_hold() {
    let mut v = vehicle();
    let air = Vector3::new(0.0, 0.0, -10.0);
    let t = flying_at(&mut v, air);
    let north = v.home().offset(&Vector3::new(30.0, 0.0, 0.0));
    let to = |lat_lon_deg| VehicleCommand::Reposition {
        lat_lon_deg,
        alt: None,
        speed_mps: None,
        yaw_rad: None,
    };
    v.apply(to(Some((north.lat_deg, north.lon_deg))))
        .expect("goto");
    assert_eq!(v.snapshot().mode, Mode::Goto);
    assert_eq!(Mode::Goto.custom_mode(), (4 << 16) | (21 << 24));
    hold_at(&mut v, t, 0.1, air);
    assert_eq!(v.snapshot().mode, Mode::Goto, "GOTO holds its point");
    v.apply(to(None)).expect("hold here");
    assert_eq!(v.snapshot().mode, Mode::Hold);
    let Task::Hold { target } = v.nav.task() else {
        panic!("hold")
    };
    assert!((target - air).norm() < 1e-6, "where it is: {target:?}");
}

/// DO_FIGURE_EIGHT is a fixed wing's: a vehicle without one answers UNSUPPORTED (PX4's
/// multicopter), a VTOL hovering TEMPORARILY_REJECTED.
#[test]
fn a_figure_eight_needs_the_wing() {
    let cmd = VehicleCommand::FigureEight {
        major_m: None,
        minor_m: None,
        orientation_rad: None,
        lat_lon_deg: None,
        alt: None,
    };
    let mut v = vehicle();
    flying_at(&mut v, Vector3::new(0.0, 0.0, -30.0));
    assert!(matches!(v.apply(cmd.clone()), Err(Refusal::NotNow(_))));
    let mut p = crate::params::Params::default();
    p.set("VT_TYPE", 0.0).expect("VT_TYPE");
    let mut quad = Vehicle::new(p).expect("vehicle");
    flying_at(&mut quad, Vector3::new(0.0, 0.0, -30.0));
    assert!(matches!(quad.apply(cmd), Err(Refusal::Unsupported(_))));
}
