//! MAVLink messages <-> `hal` types: the one place where the UAV's setpoints
//! become NED (through `hal::frame`) and PX4's modes become `hal::UavMode`.

use hal::frame::{yaw_enu_to_ned, yaw_ned_to_enu};
use hal::{AmslPosition, EnuPoint, EnuVector, NedPoint, NedVector, UavMode, UavSetpoint};
use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavFrame, MavLandedState, MavMessage, MavModeFlag, MavResult, MavState,
    MavType, PositionTargetTypemask, COMMAND_LONG_DATA, HEARTBEAT_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};

/// PX4's main modes (custom_mode bits 16..24) and AUTO sub-modes (24..32).
pub mod px4 {
    pub const MAIN_MANUAL: u32 = 1;
    pub const MAIN_ALTCTL: u32 = 2;
    pub const MAIN_POSCTL: u32 = 3;
    pub const MAIN_AUTO: u32 = 4;
    pub const MAIN_ACRO: u32 = 5;
    pub const MAIN_OFFBOARD: u32 = 6;
    pub const MAIN_STABILIZED: u32 = 7;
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

/// A command to the flight controller (COMMAND_LONG), in our terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// MAV_CMD_DO_SET_MODE with a PX4 custom mode.
    SetMode {
        main: u32,
        sub: u32,
    },
    Arm,
    Land,
    ReturnToLaunch,
    /// MAV_CMD_REQUEST_MESSAGE for a message id.
    RequestMessage(u32),
    /// MAV_CMD_SET_MESSAGE_INTERVAL: a message id streamed every
    /// `interval_us` (-1: off, 0: the vehicle's default).
    MessageInterval {
        id: u32,
        interval_us: i32,
    },
}

/// Message ids the driver asks for.
pub const MSG_GPS_GLOBAL_ORIGIN: u32 = 49;
pub const MSG_HOME_POSITION: u32 = 242;
pub const MSG_LOCAL_POSITION_NED: u32 = 32;
pub const MSG_ATTITUDE: u32 = 30;

/// SET_MESSAGE_INTERVAL's interval for a rate, µs (at least 1 µs).
pub fn interval_us(rate_hz: f64) -> i32 {
    #[allow(clippy::cast_possible_truncation)]
    let us = (1e6 / rate_hz).round().clamp(1.0, f64::from(i32::MAX)) as i32;
    us
}

impl Command {
    pub fn offboard() -> Command {
        Command::SetMode {
            main: px4::MAIN_OFFBOARD,
            sub: 0,
        }
    }

    /// AUTO_LOITER: PX4's hold.
    pub fn hold() -> Command {
        Command::SetMode {
            main: px4::MAIN_AUTO,
            sub: px4::SUB_AUTO_LOITER,
        }
    }

    fn mav_cmd(self) -> MavCmd {
        match self {
            Command::SetMode { .. } => MavCmd::MAV_CMD_DO_SET_MODE,
            Command::Arm => MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            Command::Land => MavCmd::MAV_CMD_NAV_LAND,
            Command::ReturnToLaunch => MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            Command::RequestMessage(_) => MavCmd::MAV_CMD_REQUEST_MESSAGE,
            Command::MessageInterval { .. } => MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        }
    }

    #[allow(clippy::cast_precision_loss)]
    fn params(self) -> [f32; 7] {
        match self {
            Command::SetMode { main, sub } => [
                px4::BASE_MODE_CUSTOM,
                main as f32,
                sub as f32,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
            Command::Arm => [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            Command::Land | Command::ReturnToLaunch => [0.0; 7],
            Command::RequestMessage(id) => [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            Command::MessageInterval { id, interval_us } => {
                [id as f32, interval_us as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
            }
        }
    }

    /// Whether an acknowledgement of `command` answers this command.
    pub fn answered_by(self, ack: &Ack) -> bool {
        ack.command == self.mav_cmd() as u32
    }
}

/// COMMAND_LONG for a command, the `confirmation`-th time it is sent.
pub fn command_long(c: Command, confirmation: u8, target: (u8, u8)) -> MavMessage {
    let p = c.params();
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: c.mav_cmd(),
        target_system: target.0,
        target_component: target.1,
        confirmation,
    })
}

/// Our own heartbeat: an onboard controller, not an autopilot.
pub fn companion_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A TIMESYNC request (tc1 0) with our time in ns, to the vehicle.
pub fn timesync_request(ts1: i64, target: (u8, u8)) -> MavMessage {
    MavMessage::TIMESYNC(mavlink::dialects::common::TIMESYNC_DATA {
        tc1: 0,
        ts1,
        target_system: target.0,
        target_component: target.1,
    })
}

/// The vehicle's time since boot a message carries, ms.
pub fn boot_ms(m: &MavMessage) -> Option<u32> {
    match m {
        MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms),
        MavMessage::ATTITUDE(a) => Some(a.time_boot_ms),
        _ => None,
    }
}

/// A COMMAND_ACK in our terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ack {
    /// The MAV_CMD it answers.
    pub command: u32,
    /// ACCEPTED or IN_PROGRESS.
    pub accepted: bool,
    pub result: &'static str,
}

/// What a message from the vehicle says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Report {
    Heartbeat {
        custom_mode: u32,
        armed: bool,
        /// A vehicle's autopilot (not a ground station or a companion).
        flight_controller: bool,
        px4: bool,
    },
    /// World ENU position and velocity (through `origin`).
    Position(EnuPoint, EnuVector),
    YawEnu(f64),
    Battery(f64),
    Landed(bool),
    /// GPS_GLOBAL_ORIGIN: the EKF origin, its altitude above mean sea
    /// level, and when PX4 set it (µs since its boot: new after an origin
    /// reset or a reboot).
    GlobalOrigin {
        amsl: AmslPosition,
        set_us: u64,
    },
    /// HOME_POSITION: home (altitude above mean sea level) and where home
    /// is in the local frame (PX4 sets home where it arms, not at the EKF
    /// origin).
    Home {
        amsl: AmslPosition,
        local: NedPoint,
    },
    /// GPS_RAW_INT: whether the receiver has a 3-D fix, and the geoid's
    /// height above the ellipsoid (alt_ellipsoid - alt) when it says.
    Gnss {
        fix_3d: bool,
        geoid_height_m: Option<f64>,
    },
    Ack(Ack),
    /// TIMESYNC's answer to a request: the vehicle's boot time in tc1 (ns),
    /// the request's ts1.
    TimesyncAnswer {
        tc1: i64,
        ts1: i64,
    },
    /// STATUSTEXT: PX4 telling why (MAV_SEVERITY: 0 emergency .. 7 debug).
    StatusText {
        severity: u8,
        text: Text,
    },
    /// Nothing the driver uses, or a value out of range.
    Other,
}

/// A STATUSTEXT's text: up to 50 bytes, NUL-padded.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Text([u8; 50]);

impl Text {
    /// The text, without padding or PX4's trailing tab (its mark for a
    /// message that also goes out as an event).
    pub fn as_str(&self) -> &str {
        let end = self.0.iter().position(|b| *b == 0).unwrap_or(self.0.len());
        let bytes = self.0.get(..end).unwrap_or_default();
        std::str::from_utf8(bytes)
            .unwrap_or("(not UTF-8)")
            .trim_end()
    }
}

impl std::fmt::Debug for Text {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

fn result_name(r: MavResult) -> &'static str {
    match r {
        MavResult::MAV_RESULT_ACCEPTED => "ACCEPTED",
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED => "TEMPORARILY_REJECTED",
        MavResult::MAV_RESULT_DENIED => "DENIED",
        MavResult::MAV_RESULT_UNSUPPORTED => "UNSUPPORTED",
        MavResult::MAV_RESULT_FAILED => "FAILED",
        MavResult::MAV_RESULT_IN_PROGRESS => "IN_PROGRESS",
        _ => "OTHER",
    }
}

/// A message from the vehicle in our terms; positions through `origin`.
pub fn report(m: &MavMessage, origin: &LocalOrigin) -> Report {
    let some = |r: Option<Report>| r.unwrap_or(Report::Other);
    match m {
        MavMessage::HEARTBEAT(hb) => Report::Heartbeat {
            custom_mode: hb.custom_mode,
            armed: hb
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            flight_controller: !matches!(
                hb.mavtype,
                MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
            ) && hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID,
            px4: hb.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4,
        },
        MavMessage::LOCAL_POSITION_NED(p) => {
            some(local_position(p, origin).map(|(p, v)| Report::Position(p, v)))
        }
        MavMessage::ATTITUDE(a) => some(attitude_yaw_enu(a).map(Report::YawEnu)),
        MavMessage::SYS_STATUS(s) if s.battery_remaining >= 0 => {
            Report::Battery(f64::from(s.battery_remaining) / 100.0)
        }
        MavMessage::EXTENDED_SYS_STATE(s) => {
            Report::Landed(s.landed_state == MavLandedState::MAV_LANDED_STATE_ON_GROUND)
        }
        MavMessage::GPS_GLOBAL_ORIGIN(o) => some(amsl(o.latitude, o.longitude, o.altitude).map(
            |amsl| Report::GlobalOrigin {
                amsl,
                set_us: o.time_usec,
            },
        )),
        MavMessage::HOME_POSITION(o) => some(home(o)),
        MavMessage::GPS_RAW_INT(g) => gnss(g),
        MavMessage::STATUSTEXT(t) => Report::StatusText {
            severity: t.severity as u8,
            text: Text(*t.text.as_slice().first_chunk().unwrap_or(&[0; 50])),
        },
        MavMessage::TIMESYNC(t) if t.tc1 != 0 => Report::TimesyncAnswer {
            tc1: t.tc1,
            ts1: t.ts1,
        },
        MavMessage::COMMAND_ACK(a) => Report::Ack(Ack {
            command: a.command as u32,
            accepted: matches!(
                a.result,
                MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS
            ),
            result: result_name(a.result),
        }),
        _ => Report::Other,
    }
}

/// Whether a message we send is a setpoint (for the counters).
pub fn is_setpoint(m: &MavMessage) -> bool {
    matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_))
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

fn home(o: &mavlink::dialects::common::HOME_POSITION_DATA) -> Option<Report> {
    let local = NedPoint::new(f64::from(o.x), f64::from(o.y), f64::from(o.z));
    let amsl = amsl(o.latitude, o.longitude, o.altitude)?;
    local.is_finite().then_some(Report::Home { amsl, local })
}

/// GPS_RAW_INT. An `alt_ellipsoid` of 0 is a receiver (or a MAVLink 1
/// sender) that does not give it: no geoid then.
fn gnss(g: &mavlink::dialects::common::GPS_RAW_INT_DATA) -> Report {
    use mavlink::dialects::common::GpsFixType;
    let fix_3d = !matches!(
        g.fix_type,
        GpsFixType::GPS_FIX_TYPE_NO_GPS
            | GpsFixType::GPS_FIX_TYPE_NO_FIX
            | GpsFixType::GPS_FIX_TYPE_2D_FIX
    );
    let geoid_height_m = (fix_3d && g.alt_ellipsoid != 0)
        .then(|| f64::from(g.alt_ellipsoid - g.alt) * 1e-3)
        .filter(|n| n.abs() < 110.0);
    Report::Gnss {
        fix_3d,
        geoid_height_m,
    }
}

/// A position in MAVLink's integers (degrees x 1e7, mm above mean sea
/// level, as GPS_GLOBAL_ORIGIN and HOME_POSITION give it); `None` when out
/// of range.
pub fn amsl(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Option<AmslPosition> {
    let p = AmslPosition {
        latitude_deg: f64::from(lat_e7) * 1e-7,
        longitude_deg: f64::from(lon_e7) * 1e-7,
        altitude_amsl_m: f64::from(alt_mm) * 1e-3,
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
