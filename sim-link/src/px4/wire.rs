//! The simulated PX4's side of the wire: its telemetry as MAVLink
//! messages, the commander's setpoints as simulator targets. NED exists
//! only here and in `drivers::mavlink::wire` (the commander's side), both
//! through `hal::frame`.

use drivers::mavlink::wire::LocalOrigin;
use hal::frame::{attitude_flu_to_frd, ned_axes_to_enu, yaw_ned_to_enu};
use hal::{AmslPosition, NedPoint};
use mavlink::dialects::common::{
    GpsFixType, MavAutopilot, MavCmd, MavFrame, MavLandedState, MavMessage, MavModeFlag, MavResult,
    MavSeverity, MavState, MavSysStatusSensor, MavType, MavVtolState, PositionTargetTypemask,
    ATTITUDE_DATA, COMMAND_ACK_DATA, EXTENDED_SYS_STATE_DATA, GPS_GLOBAL_ORIGIN_DATA,
    GPS_RAW_INT_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA,
};
use sim_backend::{Target, UavEstimate};

#[allow(clippy::cast_possible_truncation)]
fn f32_of(v: f64) -> f32 {
    v as f32
}

/// Milliseconds since boot, wrapping as MAVLink's u32 does.
#[allow(clippy::cast_possible_truncation)]
pub fn boot_ms(t_ns: u64) -> u32 {
    (t_ns / 1_000_000) as u32
}

pub fn heartbeat(custom_mode: u32, armed: bool) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: base,
        system_status: if armed {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        },
        mavlink_version: 3,
    })
}

/// Battery in SYS_STATUS: the fraction as a percentage and a 4S pack's
/// voltage (3.5 V empty to 4.2 V full per cell).
pub fn sys_status(battery_fraction: f64) -> MavMessage {
    let f = battery_fraction.clamp(0.0, 1.0);
    let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let (percent, mv) = ((f * 100.0).round() as i8, ((3.5 + 0.7 * f) * 4000.0) as u16);
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: sensors,
        onboard_control_sensors_enabled: sensors,
        onboard_control_sensors_health: sensors,
        load: 300,
        voltage_battery: mv,
        current_battery: -1,
        drop_rate_comm: 0,
        errors_comm: 0,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: percent,
        ..SYS_STATUS_DATA::default()
    })
}

pub fn extended_sys_state(landed: bool) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: if landed {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        },
    })
}

/// LOCAL_POSITION_NED, stamped when the estimate was made, on the boot
/// clock that starts at the world's `boot_at_ns`.
pub fn local_position(e: &UavEstimate, origin: &LocalOrigin, boot_at_ns: u64) -> MavMessage {
    let p = origin.to_local_ned(e.position);
    let v = e.velocity.to_ned();
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: boot_ms(e.published.as_nanos().saturating_sub(boot_at_ns)),
        x: f32_of(p.x),
        y: f32_of(p.y),
        z: f32_of(p.z),
        vx: f32_of(v.x),
        vy: f32_of(v.y),
        vz: f32_of(v.z),
    })
}

/// ATTITUDE from the world's FLU roll, pitch and ENU yaw.
pub fn attitude(t_ns: u64, (roll, pitch, yaw_enu): (f64, f64, f64)) -> MavMessage {
    let (r, p, y) = attitude_flu_to_frd(roll, pitch, yaw_enu);
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: boot_ms(t_ns),
        roll: f32_of(r),
        pitch: f32_of(p),
        yaw: f32_of(y),
        rollspeed: 0.0,
        pitchspeed: 0.0,
        yawspeed: 0.0,
    })
}

#[allow(clippy::cast_possible_truncation)]
fn e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

#[allow(clippy::cast_possible_truncation)]
fn mm(m: f64) -> i32 {
    (m * 1e3).round() as i32
}

/// A position as MAVLink carries it (1e-7 degree, 1 mm).
pub fn on_grid(g: &AmslPosition) -> AmslPosition {
    AmslPosition {
        latitude_deg: f64::from(e7(g.latitude_deg)) * 1e-7,
        longitude_deg: f64::from(e7(g.longitude_deg)) * 1e-7,
        altitude_amsl_m: f64::from(mm(g.altitude_amsl_m)) * 1e-3,
    }
}

/// GPS_GLOBAL_ORIGIN: the EKF origin above mean sea level, and when it was
/// set (PX4's `ref_timestamp`, µs since boot).
pub fn gps_global_origin(amsl: &AmslPosition, set_us: u64) -> MavMessage {
    MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
        latitude: e7(amsl.latitude_deg),
        longitude: e7(amsl.longitude_deg),
        altitude: mm(amsl.altitude_amsl_m),
        time_usec: set_us,
    })
}

/// HOME_POSITION: home above mean sea level and in the local frame.
pub fn home_position(amsl: &AmslPosition, local: NedPoint, t_ns: u64) -> MavMessage {
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: e7(amsl.latitude_deg),
        longitude: e7(amsl.longitude_deg),
        altitude: mm(amsl.altitude_amsl_m),
        x: f32_of(local.x),
        y: f32_of(local.y),
        z: f32_of(local.z),
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: t_ns / 1000,
    })
}

/// GPS_RAW_INT as PX4 fills it from its receiver: altitude above mean sea
/// level and above the ellipsoid (`streams/GPS_RAW_INT.hpp`; `None`: a
/// receiver that does not give it, 0); an RTK fix, or none (`fix` false:
/// the receiver's last position, satellites 0).
pub fn gps_raw_int(
    amsl: &AmslPosition,
    geoid_height_m: Option<f64>,
    t_ns: u64,
    fix: bool,
) -> MavMessage {
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: t_ns / 1000,
        fix_type: if fix {
            GpsFixType::GPS_FIX_TYPE_RTK_FIXED
        } else {
            GpsFixType::GPS_FIX_TYPE_NO_FIX
        },
        lat: e7(amsl.latitude_deg),
        lon: e7(amsl.longitude_deg),
        alt: mm(amsl.altitude_amsl_m),
        alt_ellipsoid: geoid_height_m.map_or(0, |n| mm(amsl.above_ellipsoid(n).altitude_m)),
        eph: 70,
        epv: 120,
        vel: u16::MAX,
        cog: u16::MAX,
        satellites_visible: if fix { 24 } else { 0 },
        h_acc: 20,
        v_acc: 30,
        ..GPS_RAW_INT_DATA::default()
    })
}

/// STATUSTEXT, as PX4's `mavlink_log_*` sends it (text cut at 50 bytes).
/// TIMESYNC's answer to a request: our boot time in ns, the request's ts1,
/// addressed to its sender.
pub fn timesync_answer(ts1: i64, boot_ns: u64, to: (u8, u8)) -> MavMessage {
    MavMessage::TIMESYNC(mavlink::dialects::common::TIMESYNC_DATA {
        tc1: i64::try_from(boot_ns).unwrap_or(i64::MAX),
        ts1,
        target_system: to.0,
        target_component: to.1,
    })
}

pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut bytes = [0u8; 50];
    for (b, c) in bytes.iter_mut().zip(text.bytes()) {
        *b = c;
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: bytes.into(),
        ..STATUSTEXT_DATA::default()
    })
}

pub fn command_ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        ..COMMAND_ACK_DATA::default()
    })
}

/// Why PX4 would ignore a setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Only MAV_FRAME_LOCAL_NED is flown here.
    Frame,
    /// A force setpoint (PX4 does not fly them).
    Force,
    NotFinite,
    /// Every field ignored.
    Empty,
}

/// A SET_POSITION_TARGET_LOCAL_NED as a target, honouring its type mask.
pub fn target_of(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    origin: &LocalOrigin,
) -> Result<Target, Refused> {
    use PositionTargetTypemask as M;
    if m.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
        return Err(Refused::Frame);
    }
    if m.type_mask.contains(M::POSITION_TARGET_TYPEMASK_FORCE_SET) {
        return Err(Refused::Force);
    }
    let given = |bit: M, v: f32| (!m.type_mask.contains(bit)).then_some(f64::from(v));
    let pos = ned_axes_to_enu([
        given(M::POSITION_TARGET_TYPEMASK_X_IGNORE, m.x),
        given(M::POSITION_TARGET_TYPEMASK_Y_IGNORE, m.y),
        given(M::POSITION_TARGET_TYPEMASK_Z_IGNORE, m.z),
    ]);
    let vel = ned_axes_to_enu([
        given(M::POSITION_TARGET_TYPEMASK_VX_IGNORE, m.vx),
        given(M::POSITION_TARGET_TYPEMASK_VY_IGNORE, m.vy),
        given(M::POSITION_TARGET_TYPEMASK_VZ_IGNORE, m.vz),
    ]);
    let acc = ned_axes_to_enu([
        given(M::POSITION_TARGET_TYPEMASK_AX_IGNORE, m.afx),
        given(M::POSITION_TARGET_TYPEMASK_AY_IGNORE, m.afy),
        given(M::POSITION_TARGET_TYPEMASK_AZ_IGNORE, m.afz),
    ]);
    let o = origin.enu.to_array();
    let position = [0, 1, 2].map(|i| pos[i].map(|p| p + o[i]));
    let yaw = given(M::POSITION_TARGET_TYPEMASK_YAW_IGNORE, m.yaw).map(yaw_ned_to_enu);
    let t = Target {
        position,
        velocity: vel,
        acceleration: acc,
        yaw_rad: yaw,
    };
    if !t.is_finite() {
        return Err(Refused::NotFinite);
    }
    let any = |a: &[Option<f64>; 3]| a.iter().any(Option::is_some);
    if !(any(&t.position) || any(&t.velocity) || any(&t.acceleration)) {
        return Err(Refused::Empty);
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hal::{EnuPoint, EnuVector, UavSetpoint};

    #[test]
    fn the_commanders_setpoint_comes_back_as_it_was_meant() {
        let origin = LocalOrigin {
            enu: EnuPoint::new(3.0, -2.0, 4.0),
        };
        let sp = UavSetpoint {
            position: EnuPoint::new(10.0, 20.0, 5.0),
            velocity: Some(EnuVector::new(1.0, -0.5, 0.2)),
            acceleration: None,
            yaw_rad: Some(0.3),
        };
        let Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)) =
            drivers::mavlink::wire::setpoint_message(&sp, &origin, 0, (1, 1))
        else {
            panic!("no message");
        };
        let t = target_of(&m, &origin).unwrap();
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-5;
        assert!(
            close(t.position[0], 10.0) && close(t.position[1], 20.0) && close(t.position[2], 5.0)
        );
        assert!(
            close(t.velocity[0], 1.0) && close(t.velocity[1], -0.5) && close(t.velocity[2], 0.2)
        );
        assert_eq!(t.acceleration, [None; 3], "masked out");
        assert!(close(t.yaw_rad, 0.3));
    }

    #[test]
    fn wrong_frames_forces_and_nan_are_refused() {
        let origin = LocalOrigin::default();
        let mut m = SET_POSITION_TARGET_LOCAL_NED_DATA {
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        };
        assert!(target_of(&m, &origin).is_ok(), "all fields given: fine");
        m.type_mask = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET;
        assert_eq!(target_of(&m, &origin), Err(Refused::Force));
        m.type_mask = PositionTargetTypemask::from_bits_truncate(0b1101_1111_1000);
        assert!(target_of(&m, &origin).is_ok(), "position only (PX4's 3576)");
        m.x = f32::NAN;
        assert_eq!(target_of(&m, &origin), Err(Refused::NotFinite));
        m.x = 0.0;
        m.coordinate_frame = MavFrame::MAV_FRAME_BODY_FRD;
        assert_eq!(target_of(&m, &origin), Err(Refused::Frame));
    }
}
