//! The commands that name a point: DO_REPOSITION, DO_ORBIT, DO_FIGURE_EIGHT, DO_SET_HOME.

use super::*;

/// The point of DO_REPOSITION and DO_ORBIT (COMMAND_INT: degE7 and a frame; COMMAND_LONG:
/// degrees, AMSL). NaN or 0 keeps the coordinate (`None`), as does COMMAND_INT's INT32_MAX
/// (MAVLink's "not set", what PX4's own tests send for a hold here).
type GlobalPoint = (Option<(f64, f64)>, Option<(f64, AltRef)>);

/// DO_REPOSITION as PX4 takes it: only with param2 exactly MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
/// (else UNSUPPORTED, as PX4's commander answers); param1 a ground speed (> 0; else the cruise
/// speed), param4 the heading in radians (PX4 and MAVSDK; NaN keeps it).
pub(super) fn decode_reposition(c: &Command) -> Decoded {
    let (lat_lon_deg, alt) = match global_point(c) {
        Ok(p) => p,
        Err(d) => return d,
    };
    let (speed_mps, yaw_rad) = (c.p(1).filter(|s| *s > 0.0), c.p(4));
    if c.p(2) != Some(1.0) {
        // PX4: UNSUPPORTED, yet already in HOLD its navigator flies to the point.
        return Decoded::Besides(
            VehicleCommand::MoveHold {
                lat_lon_deg,
                alt,
                speed_mps,
                yaw_rad,
            },
            MavResult::MAV_RESULT_UNSUPPORTED,
            Some("param2 must be 1 (change mode), as PX4".into()),
        );
    }
    Decoded::Vehicle(VehicleCommand::Reposition {
        lat_lon_deg,
        alt,
        speed_mps,
        yaw_rad,
    })
}

/// DO_FIGURE_EIGHT (param1-2 the radii, param4 the orientation) and DO_SET_HOME (param1 1:
/// here; else param5-7, AMSL or as the frame says), about their point.
pub(super) fn decode_at_point(c: &Command) -> Decoded {
    let (lat_lon_deg, alt) = match global_point(c) {
        Ok(p) => p,
        Err(d) => return d,
    };
    Decoded::Vehicle(if c.command == MavCmd::MAV_CMD_DO_SET_HOME {
        VehicleCommand::SetHome {
            current: c.p(1) == Some(1.0),
            lat_lon_deg,
            alt,
        }
    } else {
        VehicleCommand::FigureEight {
            major_m: c.p(1),
            minor_m: c.p(2),
            orientation_rad: c.p(4),
            lat_lon_deg,
            alt,
        }
    })
}

/// DO_ORBIT. PX4 reads its altitude as AMSL whatever the frame (MAVSDK sends AMSL in a
/// relative-altitude COMMAND_INT).
pub(super) fn decode_orbit(c: &Command) -> Decoded {
    match global_point(c) {
        Ok((lat_lon_deg, alt)) => Decoded::Vehicle(VehicleCommand::Orbit {
            radius_m: c.p(1),
            speed_mps: c.p(2),
            yaw_behaviour: c.p(3),
            lat_lon_deg,
            alt: alt.map(|(a, _)| (a, AltRef::Amsl)),
        }),
        Err(d) => d,
    }
}

pub(super) fn global_point(c: &Command) -> Result<GlobalPoint, Decoded> {
    let (lat, lon, relative) = match c.int_xy {
        Some((x, y, f)) => {
            let unset = x == i32::MAX || y == i32::MAX;
            let deg = |v: i32| if unset { 0.0 } else { f64::from(v) * 1e-7 };
            (
                deg(x),
                deg(y),
                matches!(
                    f,
                    MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
                        | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                ),
            )
        }
        None => (c.p(5).unwrap_or(0.0), c.p(6).unwrap_or(0.0), false),
    };
    let lat_lon_deg = if lat != 0.0 || lon != 0.0 {
        if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
            return Err(refused("position out of range"));
        }
        Some((lat, lon))
    } else {
        None
    };
    let alt = c
        .p(7)
        .map(|a| (a, if relative { AltRef::Home } else { AltRef::Amsl }));
    Ok((lat_lon_deg, alt))
}
