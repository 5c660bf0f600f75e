//! MAVLink messages <-> `hal` types: the one place where the UAV's setpoints
//! become NED (through `hal::frame`) and PX4's modes become `hal::UavMode`.

use hal::frame::{yaw_enu_to_ned, yaw_ned_to_enu};
use hal::{EnuPoint, EnuVector, NedPoint, NedVector, UavMode, UavSetpoint};
use mavlink::dialects::common::{
    MavFrame, MavMessage, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};

/// PX4's main modes (custom_mode bits 16..24) and AUTO sub-modes (24..32).
pub mod px4 {
    pub const MAIN_MANUAL: u32 = 1;
    pub const MAIN_POSCTL: u32 = 3;
    pub const MAIN_AUTO: u32 = 4;
    pub const MAIN_OFFBOARD: u32 = 6;
    pub const SUB_AUTO_LOITER: u32 = 3;
    pub const SUB_AUTO_RTL: u32 = 5;
    pub const SUB_AUTO_LAND: u32 = 6;
    /// DO_SET_MODE param1: MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.
    pub const BASE_MODE_CUSTOM: f32 = 1.0;

    pub fn custom_mode(main: u32, sub: u32) -> u32 {
        (main << 16) | (sub << 24)
    }
}

/// The `hal` mode of a PX4 custom_mode.
pub fn px4_mode(custom_mode: u32) -> UavMode {
    let main = (custom_mode >> 16) & 0xff;
    let sub = (custom_mode >> 24) & 0xff;
    match (main, sub) {
        (px4::MAIN_OFFBOARD, _) => UavMode::Offboard,
        (px4::MAIN_AUTO, px4::SUB_AUTO_LOITER) => UavMode::Hold,
        (px4::MAIN_AUTO, px4::SUB_AUTO_LAND) => UavMode::Landing,
        _ => UavMode::Other,
    }
}

/// Where the flight controller's local NED origin sits in our ENU world.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LocalOrigin {
    pub enu: EnuPoint,
}

impl LocalOrigin {
    pub fn to_local_ned(&self, p: EnuPoint) -> NedPoint {
        (EnuPoint::origin() + (p - self.enu)).to_ned()
    }
    pub fn from_local_ned(&self, p: NedPoint) -> EnuPoint {
        self.enu + p.to_enu().coords()
    }
}

#[allow(clippy::cast_possible_truncation)]
fn f32_of(v: f64) -> f32 {
    v as f32
}

/// SET_POSITION_TARGET_LOCAL_NED for a setpoint: position, velocity and
/// acceleration when given (never force: PX4 rejects it), yaw when given,
/// yaw rate ignored. `None` for a non-finite setpoint, or one whose
/// numbers do not fit MAVLink's f32.
pub fn setpoint_message(
    sp: &UavSetpoint,
    origin: &LocalOrigin,
    time_boot_ms: u32,
    target: (u8, u8),
) -> Option<MavMessage> {
    if !sp.is_finite() {
        return None;
    }
    let p = origin.to_local_ned(sp.position);
    let mut mask = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    let v = sp.velocity.map(EnuVector::to_ned).unwrap_or_else(|| {
        mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VY_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VZ_IGNORE;
        NedVector::zero()
    });
    let a = sp.acceleration.map(EnuVector::to_ned).unwrap_or_else(|| {
        mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AZ_IGNORE;
        NedVector::zero()
    });
    let yaw = match sp.yaw_rad {
        Some(y) => yaw_enu_to_ned(y),
        None => {
            mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE;
            0.0
        }
    };
    let fields = [p.x, p.y, p.z, v.x, v.y, v.z, a.x, a.y, a.z, yaw];
    if !fields.iter().all(|f| f32_of(*f).is_finite()) {
        return None;
    }
    Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms,
            x: f32_of(p.x),
            y: f32_of(p.y),
            z: f32_of(p.z),
            vx: f32_of(v.x),
            vy: f32_of(v.y),
            vz: f32_of(v.z),
            afx: f32_of(a.x),
            afy: f32_of(a.y),
            afz: f32_of(a.z),
            yaw: f32_of(yaw),
            yaw_rate: 0.0,
            type_mask: mask,
            target_system: target.0,
            target_component: target.1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        },
    ))
}

/// LOCAL_POSITION_NED -> world ENU position and velocity; `None` if not finite.
pub fn local_position(
    m: &mavlink::dialects::common::LOCAL_POSITION_NED_DATA,
    origin: &LocalOrigin,
) -> Option<(EnuPoint, EnuVector)> {
    let p = NedPoint::new(f64::from(m.x), f64::from(m.y), f64::from(m.z));
    let v = NedVector::new(f64::from(m.vx), f64::from(m.vy), f64::from(m.vz));
    (p.is_finite() && v.is_finite()).then(|| (origin.from_local_ned(p), v.to_enu()))
}

/// A position in MAVLink's integers (degrees x 1e7, mm) as WGS-84;
/// `None` when out of range.
pub fn geodetic(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Option<hal::GeodeticPosition> {
    let p = hal::GeodeticPosition {
        latitude_deg: f64::from(lat_e7) * 1e-7,
        longitude_deg: f64::from(lon_e7) * 1e-7,
        altitude_m: f64::from(alt_mm) * 1e-3,
    };
    p.is_valid().then_some(p)
}

/// ATTITUDE's yaw (NED, from north clockwise) as ENU yaw.
pub fn attitude_yaw_enu(m: &mavlink::dialects::common::ATTITUDE_DATA) -> Option<f64> {
    let y = f64::from(m.yaw);
    y.is_finite().then(|| yaw_ned_to_enu(y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setpoint_is_ned_with_the_right_mask() {
        let origin = LocalOrigin {
            enu: EnuPoint::new(1.0, 2.0, 0.0),
        };
        let sp = UavSetpoint {
            position: EnuPoint::new(11.0, 22.0, 5.0),
            velocity: Some(EnuVector::new(1.0, 2.0, 0.5)),
            acceleration: None,
            yaw_rad: Some(0.0),
        };
        let Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) =
            setpoint_message(&sp, &origin, 7, (1, 1))
        else {
            panic!("no message");
        };
        // x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu, relative to the origin.
        assert_eq!((m.x, m.y, m.z), (20.0, 10.0, -5.0));
        assert_eq!((m.vx, m.vy, m.vz), (2.0, 1.0, -0.5));
        assert!(
            (f64::from(m.yaw) - std::f64::consts::FRAC_PI_2).abs() < 1e-6,
            "east is 90 deg in NED"
        );
        assert!(!m
            .type_mask
            .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET));
        assert!(m
            .type_mask
            .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_AX_IGNORE));
        assert!(!m
            .type_mask
            .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE));
        assert_eq!(m.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        let bad = UavSetpoint {
            position: EnuPoint::new(f64::NAN, 0.0, 0.0),
            ..sp
        };
        assert!(setpoint_message(&bad, &origin, 0, (1, 1)).is_none());
    }

    #[test]
    fn px4_modes() {
        assert_eq!(px4_mode(0x0006_0000), UavMode::Offboard);
        assert_eq!(
            px4_mode(px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_LOITER)),
            UavMode::Hold
        );
        assert_eq!(
            px4_mode(px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_LAND)),
            UavMode::Landing
        );
        assert_eq!(
            px4_mode(0x0003_0000),
            UavMode::Other,
            "POSCTL is the pilot's"
        );
        assert_eq!(px4::custom_mode(px4::MAIN_OFFBOARD, 0), 0x60000);
    }
}
