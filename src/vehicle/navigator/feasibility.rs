//! PX4's mission feasibility checks: what an uploaded mission may not ask for (an item below
//! home or outside the fence, a first waypoint far from the vehicle, missing take-off or
//! landing items), said as a reason for the refusal.

use ::mission::geo::Geo;
use ::mission::items::Item;
use nalgebra::Vector3;

use super::mission::target_ned;

/// What PX4's mission feasibility checks refuse, said: a navigation item below home or
/// outside the fence (`inside`), a first waypoint farther than `first_wp_max_m` (MIS_DIST_1WP,
/// 0: no limit) from where the vehicle is (a mission left over from another take-off site).
pub fn feasible(
    items: &[Item],
    home: &Geo,
    here: &Vector3<f64>,
    inside: &dyn Fn(&Vector3<f64>) -> bool,
    first_wp_max_m: f64,
) -> Result<(), String> {
    let mut first = true;
    for (seq, item) in items.iter().enumerate() {
        let target = match item {
            Item::Takeoff { target }
            | Item::Waypoint { target, .. }
            | Item::LoiterTime { target, .. }
            | Item::LoiterTurns { target, .. }
            | Item::LoiterUnlim { target } => target,
            _ => continue,
        };
        let t = target_ned(target, home, 0.0, here);
        if t.z > 0.0 {
            return Err(format!("item {seq}: {:.1} m below home", t.z));
        }
        if !inside(&t) {
            return Err(format!("item {seq}: outside the geofence"));
        }
        let far = (t - here).xy().norm();
        if first && first_wp_max_m > 0.0 && target.lat_lon_deg.is_some() && far > first_wp_max_m {
            return Err(format!(
                "item {seq}: first waypoint {far:.0} m away (MIS_DIST_1WP {first_wp_max_m:.0} m)"
            ));
        }
        first = false;
    }
    Ok(())
}

/// MIS_TKO_LAND_REQ (`req`) over `items` (`landed`: the vehicle is on the ground): what a
/// mission lacks, said as PX4's feasibility check says it. An empty mission (a clear) is
/// always let through.
pub fn takeoff_land_required(items: &[Item], req: u8, landed: bool) -> Result<(), String> {
    if items.is_empty() {
        return Ok(());
    }
    let takeoff = items
        .iter()
        .any(|i| matches!(i, Item::Takeoff { .. } | Item::VtolTakeoff { .. }));
    let landing = items
        .iter()
        .any(|i| matches!(i, Item::Land { .. } | Item::VtolLand { .. }));
    let (need_takeoff, need_landing) = match req {
        1 => (true, false),
        2 => (false, true),
        3 => (true, true),
        4 => (takeoff || landing, takeoff || landing),
        5 if landed => (takeoff || landing, takeoff || landing),
        5 => (false, true),
        _ => (false, false),
    };
    match (need_takeoff && !takeoff, need_landing && !landing) {
        (true, true) => Err(format!(
            "MIS_TKO_LAND_REQ {req}: no take-off and no landing item"
        )),
        (true, false) => Err(format!("MIS_TKO_LAND_REQ {req}: no take-off item")),
        (false, true) => Err(format!("MIS_TKO_LAND_REQ {req}: no landing item")),
        (false, false) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use ::mission::geo::DEFAULT_HOME;
    use ::mission::items::{AltRef, Target};

    use super::*;
    use crate::vehicle::navigator::feasibility;

    #[test]
    fn mission_feasibility_refuses_below_home_outside_the_fence_and_a_far_first_waypoint() {
        let home = DEFAULT_HOME;
        let here = Vector3::zeros();
        let at = |north_m: f64, alt_m: f64| {
            let g = home.offset(&Vector3::new(north_m, 0.0, 0.0));
            Item::Waypoint {
                target: Target {
                    lat_lon_deg: Some((g.lat_deg, g.lon_deg)),
                    alt_m,
                    alt_ref: AltRef::Home,
                },
                hold_s: 0.0,
                accept_m: None,
            }
        };
        let anywhere = |_: &Vector3<f64>| true;
        assert_eq!(
            feasibility::feasible(&[at(10.0, 20.0)], &home, &here, &anywhere, 900.0),
            Ok(())
        );
        let below = feasibility::feasible(&[at(10.0, -5.0)], &home, &here, &anywhere, 900.0);
        assert!(below.is_err_and(|e| e.contains("below home")));
        let near = |t: &Vector3<f64>| t.norm() < 50.0;
        let out = feasibility::feasible(
            &[at(10.0, 20.0), at(100.0, 20.0)],
            &home,
            &here,
            &near,
            900.0,
        );
        assert!(out.is_err_and(|e| e.starts_with("item 1: outside")));
        let far = feasibility::feasible(&[at(2000.0, 20.0)], &home, &here, &anywhere, 900.0);
        assert!(far.is_err_and(|e| e.contains("MIS_DIST_1WP")));
        assert_eq!(
            feasibility::feasible(&[at(2000.0, 20.0)], &home, &here, &anywhere, 0.0),
            Ok(())
        );
    }

    #[test]
    fn mis_tko_land_req_asks_for_the_items_px4_asks_for() {
        let t = Target {
            lat_lon_deg: None,
            alt_m: 10.0,
            alt_ref: AltRef::Home,
        };
        let takeoff = Item::Takeoff { target: t };
        let wp = Item::Waypoint {
            target: t,
            hold_s: 0.0,
            accept_m: None,
        };
        let land = Item::Land { target: t };
        let req = |items: &[Item], r: u8, landed: bool| {
            feasibility::takeoff_land_required(items, r, landed)
        };
        assert_eq!(req(std::slice::from_ref(&wp), 0, true), Ok(()));
        assert!(
            req(std::slice::from_ref(&wp), 1, true).is_err_and(|e| e.ends_with("no take-off item"))
        );
        assert!(
            req(&[takeoff.clone(), wp.clone()], 2, true)
                .is_err_and(|e| e.ends_with("no landing item"))
        );
        assert!(
            req(std::slice::from_ref(&wp), 3, true)
                .is_err_and(|e| e.contains("no take-off and no landing"))
        );
        assert_eq!(
            req(&[takeoff.clone(), wp.clone(), land.clone()], 3, true),
            Ok(())
        );
        assert_eq!(req(std::slice::from_ref(&wp), 4, true), Ok(()), "neither");
        assert!(
            req(&[takeoff.clone(), wp.clone()], 4, true).is_err(),
            "only one"
        );
        assert_eq!(
            req(&[wp.clone(), land.clone()], 5, false),
            Ok(()),
            "in the air: a landing"
        );
        assert!(
            req(&[wp.clone(), land], 5, true).is_err(),
            "on the ground: both or neither"
        );
        assert_eq!(req(&[], 3, true), Ok(()), "a clear");
    }
}
