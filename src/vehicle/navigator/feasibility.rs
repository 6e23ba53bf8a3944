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
        let t = target_ned(target, home, here);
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
