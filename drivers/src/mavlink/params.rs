//! PX4's parameter protocol on the wire: PARAM_REQUEST_READ, PARAM_SET and
//! the PARAM_VALUE that answers both, for the driver and the simulated
//! vehicle alike.
//!
//! PX4 encodes bytewise (`mavlink_parameters.cpp`: `param_set(param,
//! &set.param_value)` copies the four bytes): an INT32 parameter's bits
//! sit in the float field, so 5 goes as the float with bits 0x00000005,
//! not as 5.0 (which would set 1084227584). PX4 ignores a PARAM_SET whose
//! type is not the parameter's and answers an unknown name with no
//! PARAM_VALUE: a writer learns the type from a read first.

use mavlink::dialects::common::{
    MavMessage, MavParamType, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA, PARAM_VALUE_DATA,
};

/// The two types PX4 has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    Int32,
    Real32,
}

impl ParamType {
    fn mav(self) -> MavParamType {
        match self {
            ParamType::Int32 => MavParamType::MAV_PARAM_TYPE_INT32,
            ParamType::Real32 => MavParamType::MAV_PARAM_TYPE_REAL32,
        }
    }

    fn of(t: MavParamType) -> Option<ParamType> {
        match t {
            MavParamType::MAV_PARAM_TYPE_INT32 => Some(ParamType::Int32),
            MavParamType::MAV_PARAM_TYPE_REAL32 => Some(ParamType::Real32),
            _ => None,
        }
    }
}

/// The float field for `value`; `None` if it does not fit the type (an
/// INT32 that is not a whole number in range, a non-finite value).
pub fn encode(value: f64, ty: ParamType) -> Option<f32> {
    if !value.is_finite() {
        return None;
    }
    match ty {
        ParamType::Int32 => {
            let whole = value.fract() == 0.0 && value.abs() <= f64::from(i32::MAX);
            #[allow(clippy::cast_possible_truncation)]
            let bits = (value as i32).to_ne_bytes();
            whole.then(|| f32::from_ne_bytes(bits))
        }
        #[allow(clippy::cast_possible_truncation)]
        ParamType::Real32 => Some(value as f32).filter(|v| v.is_finite()),
    }
}

/// The value a float field carries.
pub fn decode(raw: f32, ty: ParamType) -> f64 {
    match ty {
        ParamType::Int32 => f64::from(i32::from_ne_bytes(raw.to_ne_bytes())),
        ParamType::Real32 => f64::from(raw),
    }
}

/// A PARAM_VALUE in our terms.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamValue {
    pub name: String,
    pub value: f64,
    pub ty: ParamType,
    pub index: u16,
    pub count: u16,
}

/// A PARAM_VALUE's content; `None` for a type PX4 does not use (the
/// parameter hash is a UINT32) or a name that is not UTF-8.
pub fn value_of(d: &PARAM_VALUE_DATA) -> Option<ParamValue> {
    let ty = ParamType::of(d.param_type)?;
    Some(ParamValue {
        name: d.param_id.to_str().ok()?.to_owned(),
        value: decode(d.param_value, ty),
        ty,
        index: d.param_index,
        count: d.param_count,
    })
}

/// The parameter a message reports, if it is a PARAM_VALUE.
pub fn heard(m: &MavMessage) -> Option<ParamValue> {
    match m {
        MavMessage::PARAM_VALUE(d) => value_of(d),
        _ => None,
    }
}

/// PARAM_VALUE, as the vehicle sends it.
pub fn value_message(p: &ParamValue) -> Option<MavMessage> {
    Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: encode(p.value, p.ty)?,
        param_count: p.count,
        param_index: p.index,
        param_id: p.name.as_str().into(),
        param_type: p.ty.mav(),
    }))
}

/// PARAM_REQUEST_READ by name.
pub fn read_message(name: &str, target: (u8, u8)) -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: target.0,
        target_component: target.1,
        param_id: name.into(),
    })
}

/// PARAM_SET; `None` if the value does not fit the type.
pub fn set_message(name: &str, value: f64, ty: ParamType, target: (u8, u8)) -> Option<MavMessage> {
    Some(MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: encode(value, ty)?,
        target_system: target.0,
        target_component: target.1,
        param_id: name.into(),
        param_type: ty.mav(),
    }))
}

/// A PARAM_SET's name, value and type, as the vehicle reads it.
pub fn set_of(d: &PARAM_SET_DATA) -> Option<(String, f64, ParamType)> {
    let ty = ParamType::of(d.param_type)?;
    Some((
        d.param_id.to_str().ok()?.to_owned(),
        decode(d.param_value, ty),
        ty,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_integer_travels_in_the_float_fields_bits() {
        let raw = encode(5.0, ParamType::Int32).unwrap();
        assert_eq!(raw.to_bits(), 5, "bytewise, as PX4");
        assert_eq!(decode(raw, ParamType::Int32), 5.0);
        assert_eq!(decode(5.0_f32, ParamType::Int32), 1_084_227_584.0);
        assert_eq!(
            decode(encode(-1.0, ParamType::Int32).unwrap(), ParamType::Int32),
            -1.0
        );
        assert_eq!(encode(1.5, ParamType::Int32), None);
        assert_eq!(encode(f64::NAN, ParamType::Real32), None);
        assert_eq!(
            decode(encode(0.5, ParamType::Real32).unwrap(), ParamType::Real32),
            0.5
        );
    }

    #[test]
    fn a_set_and_a_value_round_trip_with_names_of_sixteen_characters() {
        let name = "ABCDEFGHIJKLMNOP";
        let m = set_message(name, 7.0, ParamType::Int32, (1, 1)).unwrap();
        let MavMessage::PARAM_SET(d) = m else {
            panic!("{m:?}");
        };
        assert_eq!(set_of(&d), Some((name.to_owned(), 7.0, ParamType::Int32)));
        let p = ParamValue {
            name: "COM_OF_LOSS_T".into(),
            value: 0.25,
            ty: ParamType::Real32,
            index: 3,
            count: 9,
        };
        let Some(MavMessage::PARAM_VALUE(d)) = value_message(&p) else {
            panic!();
        };
        assert_eq!(value_of(&d), Some(p));
    }
}
