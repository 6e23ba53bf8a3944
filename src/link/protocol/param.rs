//! The parameter protocol: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET. Integers travel
//! byte-wise in the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, as PX4).

use mavlink::dialects::common::{
    MavMessage, MavParamType, MavSeverity, PARAM_SET_DATA, PARAM_VALUE_DATA,
};

use super::{Out, text};
use crate::link::frame::text_of;
use crate::params::{PARAMS, ParamKind, Params};
use crate::vehicle::{Vehicle, VehicleCommand};

/// PARAM_VALUE for parameter `index`.
#[must_use]
pub fn value(v: &Vehicle, index: usize) -> Option<MavMessage> {
    let def = PARAMS.get(index)?;
    let x = v.params().get(def.name).ok()?;
    let (param_value, param_type) = match def.kind {
        ParamKind::Float => (x as f32, MavParamType::MAV_PARAM_TYPE_REAL32),
        ParamKind::Int => (
            f32::from_bits((x as i32) as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        ),
    };
    Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value,
        param_count: PARAMS.len() as u16,
        param_index: index as u16,
        param_id: def.name.into(),
        param_type,
    }))
}

/// Handles a parameter message (others: nothing).
pub fn handle(v: &mut Vehicle, msg: &MavMessage) -> Vec<Out> {
    match msg {
        MavMessage::PARAM_REQUEST_LIST(_) => (0..PARAMS.len())
            .filter_map(|i| value(v, i))
            .map(Out::Reply)
            .collect(),
        MavMessage::PARAM_REQUEST_READ(m) => {
            let idx = if m.param_index >= 0 {
                Some(m.param_index as usize)
            } else {
                Params::index(&text_of(&m.param_id))
            };
            idx.and_then(|i| value(v, i))
                .map(Out::Reply)
                .into_iter()
                .collect()
        }
        MavMessage::PARAM_SET(m) => set(v, m),
        _ => Vec::new(),
    }
}

/// The value PARAM_SET carries, as the parameter's kind reads it.
fn decode_value(kind: ParamKind, m: &PARAM_SET_DATA) -> Option<f64> {
    use MavParamType as T;
    match (kind, m.param_type) {
        (ParamKind::Float, T::MAV_PARAM_TYPE_REAL32) => Some(f64::from(m.param_value)),
        (
            ParamKind::Int,
            T::MAV_PARAM_TYPE_INT32
            | T::MAV_PARAM_TYPE_UINT8
            | T::MAV_PARAM_TYPE_INT8
            | T::MAV_PARAM_TYPE_INT16
            | T::MAV_PARAM_TYPE_UINT16
            | T::MAV_PARAM_TYPE_UINT32,
        ) => Some(f64::from(m.param_value.to_bits() as i32)),
        _ => None,
    }
}

/// PARAM_SET: set it if valid (or say why not), then echo the value to everyone, as PX4 does.
fn set(v: &mut Vehicle, m: &PARAM_SET_DATA) -> Vec<Out> {
    let name = text_of(&m.param_id);
    let Some(index) = Params::index(&name) else {
        return vec![text(
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!("Parameter {name} not found"),
        )];
    };
    let mut out = Vec::new();
    match decode_value(PARAMS[index].kind, m) {
        None => out.push(text(
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!("Parameter {name}: wrong type {:?}", m.param_type),
        )),
        Some(x) => {
            let cmd = VehicleCommand::SetParam { name, value: x };
            if let Err(e) = v.apply(cmd) {
                out.push(text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Parameter {e}"),
                ));
            }
        }
    }
    if let Some(val) = value(v, index) {
        out.push(Out::Broadcast(val));
    }
    out
}
