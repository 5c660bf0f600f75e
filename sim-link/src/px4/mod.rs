//! A simulated PX4 behind a real MAVLink 2 endpoint: the world's UAV (its
//! tether pulling, its estimate as the autopilot reports it) speaking to
//! the commander as PX4 does.
//!
//! - HEARTBEAT with PX4's custom modes at 1 Hz; SYS_STATUS (the battery
//!   draining with the thrust), EXTENDED_SYS_STATE, LOCAL_POSITION_NED
//!   (the latest estimate, made at 50 Hz) and ATTITUDE at the MAVLink
//!   mode's rates, changed by MAV_CMD_SET_MESSAGE_INTERVAL (`streams`);
//!   HOME_POSITION at 0.5 Hz and GPS_RAW_INT (altitudes above mean sea
//!   level and above the ellipsoid, the geoid `geoid_height_m` apart);
//!   GPS_GLOBAL_ORIGIN once, again when the origin resets, and on request
//!   (`streams/GPS_GLOBAL_ORIGIN.hpp`: sent when `ref_timestamp` changes).
//! - PX4's commander as `sim_backend::autopilot` has it: OFFBOARD armed
//!   only with a setpoint within COM_OF_LOSS_T (COMMAND_ACK
//!   TEMPORARILY_REJECTED otherwise); on offboard loss the failsafe's mode
//!   (PX4's defaults without RC: Return, which climbs), back to OFFBOARD
//!   with the next setpoint.
//! - The parameter protocol (PARAM_REQUEST_READ by name or index,
//!   PARAM_REQUEST_LIST, PARAM_SET answered by PARAM_VALUE, bytewise as
//!   PX4; a set of the wrong type or an unknown name goes unanswered).
//! - SET_POSITION_TARGET_LOCAL_NED by its type mask; force setpoints,
//!   other frames and non-finite values ignored and counted.
//! - Arming refused when not ready, disarming refused in the air.
//! - Signing when given a key: outgoing signed, unsigned refused.
//!
//! Ports as PX4 SITL's offboard link: the vehicle sends from 14580 to 14540,
//! so a command that drives this vehicle drives PX4 SITL unchanged.

mod io;
pub mod streams;
pub mod wire;

use std::time::{Instant, SystemTime};

use drivers::mavlink::link::{LinkError, LinkUrl};
use drivers::mavlink::params::{self, ParamType, ParamValue};
use drivers::mavlink::wire::{px4, LocalOrigin};
use geodesy::LocalDatum;
use hal::{AmslPosition, EnuPoint, GeodeticPosition, NedPoint, Timestamp};
use mavlink::dialects::common::{MavCmd, MavMessage, MavResult, MavSeverity, COMMAND_LONG_DATA};
use serde::Serialize;
use sim_backend::{NavState, ParamKind, World};

use io::{Endpoint, Inbound, Outbound};
use streams::{MavlinkMode, Stream, Streams};

/// PX4 SITL's vehicle-side port for the offboard link.
pub const SITL_VEHICLE_BIND: &str = "0.0.0.0:14580";
/// PX4 SITL's offboard API port, where the vehicle sends.
pub const SITL_OFFBOARD_PORT: u16 = 14540;

/// MAVLink message ids the vehicle answers MAV_CMD_REQUEST_MESSAGE for.
const MSG_GPS_GLOBAL_ORIGIN: f32 = 49.0;
const MSG_HOME_POSITION: f32 = 242.0;
/// MAV_CMD_COMPONENT_ARM_DISARM's param2 that forces a disarm in the air.
const FORCE_DISARM: f32 = 21196.0;

#[derive(Debug, Clone)]
pub struct VehicleConfig {
    /// Where it sends (`udpout:HOST:14540`), or `udpin:`/`serial:`.
    pub url: LinkUrl,
    /// The local address for `udpout` (PX4 SITL: 0.0.0.0:14580).
    pub bind: Option<String>,
    pub system_id: u8,
    pub component_id: u8,
    pub signing_key: Option<[u8; 32]>,
    /// The world's datum: where the EKF origin is on the globe.
    pub datum: GeodeticPosition,
    /// Bad input from the vehicle side, for tests: junk bursts per second,
    /// and a second vehicle's heartbeat and positions on the same link.
    pub junk_hz: f64,
    pub second_vehicle: bool,
    /// The link's MAVLink mode: onboard on UDP (PX4 SITL's offboard
    /// port), normal on a serial radio (TELEM1's MAV_0_MODE default).
    pub mavlink_mode: MavlinkMode,
    /// The geoid's height above the datum's ellipsoid, m (the world's
    /// `[uav.autopilot] geoid_height_m`): PX4's altitudes are that lower.
    pub geoid_height_m: f64,
    /// GPS_RAW_INT carries `alt_ellipsoid` (a receiver that gives it).
    pub reports_ellipsoid: bool,
    /// OFFBOARD refused whatever the stream, as PX4 refuses a mode whose
    /// requirements fail (a test's vehicle: "OFFBOARD refused at the start").
    pub refuse_offboard: bool,
    /// The radio's latency each way, s (0: the link's own).
    pub radio_latency_s: f64,
}

impl VehicleConfig {
    /// PX4 SITL's defaults: system 1, autopilot component 1, sending from
    /// 14580 when the URL is `udpout`.
    pub fn new(url: LinkUrl, datum: GeodeticPosition) -> Self {
        let bind = matches!(url, LinkUrl::UdpOut(_)).then(|| SITL_VEHICLE_BIND.to_owned());
        let mavlink_mode = match url {
            LinkUrl::Serial { .. } => MavlinkMode::Normal,
            _ => MavlinkMode::Onboard,
        };
        VehicleConfig {
            mavlink_mode,
            url,
            bind,
            system_id: 1,
            component_id: 1,
            signing_key: None,
            datum,
            junk_hz: 0.0,
            second_vehicle: false,
            geoid_height_m: config::AutopilotConfig::default().geoid_height_m,
            reports_ellipsoid: true,
            refuse_offboard: false,
            radio_latency_s: 0.0,
        }
    }
}

/// A mode change seen at the vehicle.
#[derive(Debug, Clone, Serialize)]
pub struct ModeRecord {
    /// Simulated time, s.
    pub t_s: f64,
    /// Wall time, s since the Unix epoch (to compare across processes).
    pub wall_s: f64,
    pub mode: String,
    /// The command that changed it, or "failsafe".
    pub cause: String,
    /// For OFFBOARD: how long setpoints had streamed, s.
    pub stream_s: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CommandRecord {
    pub t_s: f64,
    pub wall_s: f64,
    pub command: String,
    pub result: String,
}

/// Setpoints PX4 would ignore, by reason.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Refusals {
    pub frame: u64,
    pub force: u64,
    pub not_finite: u64,
    pub empty: u64,
    /// Addressed to another system.
    pub other_target: u64,
}

/// Percentiles of the setpoint stream as it arrived, ms.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StreamTiming {
    pub setpoints: usize,
    pub period_ms_p50: f64,
    pub period_ms_p99: f64,
    /// |period - median period|.
    pub jitter_ms_p50: f64,
    pub jitter_ms_p99: f64,
    pub jitter_ms_max: f64,
}

/// Everything the vehicle saw, for the run's record.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VehicleReport {
    pub frames: u64,
    pub garbage: u64,
    pub unsigned_rejected: u64,
    pub bad_signature: u64,
    pub unparsed: u64,
    pub stray_datagrams: u64,
    pub send_errors: u64,
    pub gcs_heartbeats: u64,
    pub setpoints: u64,
    pub setpoints_refused: Refusals,
    pub commands: Vec<CommandRecord>,
    pub modes: Vec<ModeRecord>,
    /// EKF origin resets (`SimPx4::reset_origin`), reboots included.
    pub origin_resets: u64,
    pub reboots: u64,
    /// Parameters set over the link, in order: (name, value held after).
    pub params_set: Vec<(String, f64)>,
    pub positions_sent: u64,
    /// Frames that came while the vehicle was silent (a link fault).
    pub dropped_while_silent: u64,
    pub silent_s: f64,
    pub stream: StreamTiming,
}

pub struct SimPx4 {
    cfg: VehicleConfig,
    io: Endpoint,
    globe: Globe,
    origin: LocalOrigin,
    origin_amsl: AmslPosition,
    /// PX4's `ref_timestamp`: when the origin was set, µs since boot.
    origin_set_us: u64,
    origin_announced: bool,
    /// The downlink lost: nothing sent (answers included).
    mute: bool,
    /// Where its boot clock starts on the world's, ns, and until when it is
    /// booting again (a reboot).
    boot_at_ns: u64,
    booting_until_ns: Option<u64>,
    home_amsl: AmslPosition,
    home_local: NedPoint,
    mode: NavState,
    next_heartbeat_ns: u64,
    streams: Streams,
    next_junk_ns: u64,
    estimates_sent: u64,
    was_silent_at: Option<u64>,
    arrivals: Vec<Instant>,
    junk_state: u64,
    report: VehicleReport,
}

impl std::fmt::Debug for SimPx4 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimPx4")
            .field("url", &self.cfg.url)
            .finish_non_exhaustive()
    }
}

fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn mode_name(custom_mode: u32) -> String {
    match ((custom_mode >> 16) & 0xff, (custom_mode >> 24) & 0xff) {
        (px4::MAIN_OFFBOARD, _) => "OFFBOARD".into(),
        (px4::MAIN_AUTO, px4::SUB_AUTO_LOITER) => "AUTO_LOITER".into(),
        (px4::MAIN_AUTO, px4::SUB_AUTO_LAND) => "AUTO_LAND".into(),
        (px4::MAIN_AUTO, px4::SUB_AUTO_RTL) => "AUTO_RTL".into(),
        (px4::MAIN_POSCTL, _) => "POSCTL".into(),
        (px4::MAIN_ALTCTL, _) => "ALTCTL".into(),
        (px4::MAIN_STABILIZED, _) => "STABILIZED".into(),
        (px4::MAIN_MANUAL, _) => "MANUAL".into(),
        (main, sub) => format!("main {main} sub {sub}"),
    }
}

/// PX4's custom_mode for a navigation state (`get_px4_custom_mode`;
/// Termination reports MANUAL).
fn custom_mode(mode: NavState) -> u32 {
    let (main, sub) = match mode {
        NavState::Offboard => (px4::MAIN_OFFBOARD, 0),
        NavState::Loiter => (px4::MAIN_AUTO, px4::SUB_AUTO_LOITER),
        // Descend reports as AUTO_LAND (`get_px4_custom_mode`).
        NavState::Land | NavState::Descend => (px4::MAIN_AUTO, px4::SUB_AUTO_LAND),
        NavState::Return => (px4::MAIN_AUTO, px4::SUB_AUTO_RTL),
        NavState::Position => (px4::MAIN_POSCTL, 0),
        NavState::Altitude => (px4::MAIN_ALTCTL, 0),
        NavState::Stabilized => (px4::MAIN_STABILIZED, 0),
        NavState::Termination => (px4::MAIN_MANUAL, 0),
    };
    px4::custom_mode(main, sub)
}

/// The navigation state DO_SET_MODE(main, sub) asks for; `None` for a
/// mode this vehicle does not fly. AUTO's other sub-modes (mission,
/// take-off, follow) have nothing to fly here and hold, as PX4 does with
/// no mission.
fn requested_mode(main: u32, sub: u32) -> Option<NavState> {
    Some(match (main, sub) {
        (px4::MAIN_OFFBOARD, _) => NavState::Offboard,
        (px4::MAIN_AUTO, px4::SUB_AUTO_LAND) => NavState::Land,
        (px4::MAIN_AUTO, px4::SUB_AUTO_RTL) => NavState::Return,
        (px4::MAIN_AUTO, _) => NavState::Loiter,
        (px4::MAIN_POSCTL, _) => NavState::Position,
        (px4::MAIN_ALTCTL, _) => NavState::Altitude,
        (px4::MAIN_MANUAL | px4::MAIN_STABILIZED | px4::MAIN_ACRO, _) => NavState::Stabilized,
        _ => return None,
    })
}

/// PX4's name of a navigation state (`mode_util::nav_state_names`).
fn nav_state_name(mode: NavState) -> &'static str {
    match mode {
        NavState::Offboard => "Offboard",
        NavState::Loiter => "Hold",
        NavState::Land => "Land",
        NavState::Return => "Return",
        NavState::Position => "Position",
        NavState::Altitude => "Altitude",
        NavState::Stabilized => "Stabilized",
        NavState::Termination => "Termination",
        NavState::Descend => "Descend",
    }
}

fn param_type(kind: ParamKind) -> ParamType {
    match kind {
        ParamKind::Int32 => ParamType::Int32,
        ParamKind::Float => ParamType::Real32,
    }
}

impl SimPx4 {
    /// Opens the endpoint. PX4's estimator set its origin where it booted,
    /// on the deck under the UAV's start (the water surface), and home
    /// where it armed, the start; both on MAVLink's 1e-7 degree and
    /// millimetre grid as a GNSS fix is.
    pub fn start(cfg: VehicleConfig, world: &World) -> Result<SimPx4, LinkError> {
        let latency =
            std::time::Duration::try_from_secs_f64(cfg.radio_latency_s).unwrap_or_default();
        let io = Endpoint::open(&cfg.url, cfg.bind.as_deref(), cfg.signing_key, latency)?;
        let globe = Globe {
            datum: LocalDatum::new(cfg.datum),
            fallback: cfg.datum,
            geoid_height_m: cfg.geoid_height_m,
        };
        let start = world.uav_position();
        let (origin, origin_amsl) = globe.origin_at(EnuPoint::new(start.x, start.y, 0.0));
        let home_amsl = globe.amsl(start);
        let home_local = origin.to_local_ned(globe.world(&home_amsl).unwrap_or(start));
        tracing::info!(url = ?cfg.url, bind = ?cfg.bind, "simulated PX4 up");
        Ok(SimPx4 {
            io,
            globe,
            origin,
            origin_amsl,
            origin_set_us: world.time().as_nanos() / 1000,
            origin_announced: false,
            mute: false,
            boot_at_ns: 0,
            booting_until_ns: None,
            home_amsl,
            home_local,
            mode: world.uav_nav_state(),
            next_heartbeat_ns: 0,
            streams: Streams::new(cfg.mavlink_mode),
            next_junk_ns: 0,
            estimates_sent: world.uav_estimates_made(),
            was_silent_at: None,
            arrivals: Vec::new(),
            junk_state: 0x2545_F491_4F6C_DD1D,
            report: VehicleReport::default(),
            cfg,
        })
    }

    /// Where the vehicle's local NED origin is in the world.
    pub fn origin(&self) -> LocalOrigin {
        self.origin
    }

    /// An EKF origin reset (as after a reboot in the air: EKF2 starts its
    /// origin where the UAV is): a new `ref_timestamp`, announced at once.
    pub fn reset_origin(&mut self, w: &World) {
        (self.origin, self.origin_amsl) = self.globe.origin_at(w.uav_position());
        self.origin_set_us = self.boot_ns(w) / 1000;
        self.origin_announced = false;
        self.report.origin_resets += 1;
        tracing::warn!(enu = ?self.origin.enu.to_array(), "simulated PX4: EKF origin reset");
    }

    /// A reboot (a watchdog, a power glitch): disarmed at once (in the air
    /// the UAV falls), its time since boot from 0 (the clock restarts with
    /// the processor), silent and deaf for `boot_s`, then streams at their
    /// defaults and a new EKF origin where the UAV is, announced.
    pub fn reboot(&mut self, w: &mut World, boot_s: f64) {
        // A forced disarm cannot be refused.
        let _ = w.uav_disarm(true);
        let boot_ns = Timestamp::from_secs_f64(boot_s.max(0.0)).as_nanos();
        self.boot_at_ns = w.time().as_nanos();
        self.booting_until_ns = Some(self.boot_at_ns + boot_ns);
        self.report.reboots += 1;
        tracing::warn!(boot_s, "simulated PX4: rebooting");
    }

    /// Time since its boot, ns (the time_boot_ms and TIMESYNC clock).
    fn boot_ns(&self, w: &World) -> u64 {
        w.time().as_nanos().saturating_sub(self.boot_at_ns)
    }

    /// While booting: nothing heard, nothing said; `true` when booted.
    fn booted(&mut self, w: &mut World) -> bool {
        let Some(until) = self.booting_until_ns else {
            return true;
        };
        while self.io.rx.try_recv().is_ok() {
            self.report.dropped_while_silent += 1;
        }
        if w.time().as_nanos() < until {
            self.mute = true;
            return false;
        }
        self.booting_until_ns = None;
        self.mute = false;
        self.streams = Streams::new(self.cfg.mavlink_mode);
        self.next_heartbeat_ns = 0;
        self.reset_origin(w);
        tracing::info!("simulated PX4: booted");
        true
    }

    /// Takes what arrived and sends what is due; call every few ms.
    pub fn service(&mut self, w: &mut World) {
        self.note_mode(w, "failsafe", None);
        if !self.booted(w) {
            return;
        }
        let now = w.time().as_nanos();
        // A lost uplink: what the commander sends never arrives; a lost
        // downlink: the vehicle hears but is not heard.
        let (deaf, silent) = (!w.uav_uplink_up(), !w.uav_downlink_up());
        self.mute = silent;
        self.note_silence(deaf || silent, now);
        while let Ok(m) = self.io.rx.try_recv() {
            if deaf {
                self.report.dropped_while_silent += 1;
            } else {
                self.handle(m, w);
            }
        }
        if !silent {
            self.telemetry(w);
        }
    }

    fn note_silence(&mut self, silent: bool, now: u64) {
        match (silent, self.was_silent_at) {
            (true, None) => {
                tracing::warn!("simulated PX4: link fault, silent");
                self.was_silent_at = Some(now);
            }
            (false, Some(t)) => {
                tracing::info!("simulated PX4: talking again");
                self.report.silent_s += now.saturating_sub(t) as f64 * 1e-9;
                self.was_silent_at = None;
            }
            _ => {}
        }
    }

    fn note_mode(&mut self, w: &World, cause: &str, stream_s: Option<f64>) {
        let mode = w.uav_nav_state();
        if mode == self.mode {
            return;
        }
        self.mode = mode;
        let name = mode_name(custom_mode(mode));
        tracing::info!(mode = %name, cause, "simulated PX4: mode");
        self.report.modes.push(ModeRecord {
            t_s: w.time().as_secs_f64(),
            wall_s: wall_s(),
            mode: name,
            cause: cause.into(),
            stream_s: stream_s.filter(|_| mode == NavState::Offboard),
        });
    }

    fn send(&self, m: MavMessage) {
        self.send_as(self.cfg.system_id, m);
    }

    fn send_as(&self, system: u8, m: MavMessage) {
        if self.mute {
            return;
        }
        self.io.send(Outbound::Message(
            system,
            self.cfg.component_id,
            Box::new(m),
        ));
    }

    fn handle(&mut self, m: Inbound, w: &mut World) {
        let sys = self.cfg.system_id;
        let ours = |target: u8| target == 0 || target == sys;
        match &m.message {
            MavMessage::HEARTBEAT(_) => self.report.gcs_heartbeats += 1,
            // A request (tc1 0) is answered with the boot time in ns and
            // the request's own ts1 (mavlink_timesync.cpp).
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                self.send(wire::timesync_answer(t.ts1, self.boot_ns(w), m.from));
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) if !ours(sp.target_system) => {
                self.report.setpoints_refused.other_target += 1;
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                match wire::target_of(sp, &self.origin) {
                    Ok(t) => {
                        w.uav_target(t);
                        self.report.setpoints += 1;
                        self.arrivals.push(m.at);
                    }
                    Err(why) => self.refuse_setpoint(why),
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) if ours(r.target_system) => {
                let index = usize::try_from(r.param_index).ok();
                let name = r.param_id.to_str().unwrap_or_default();
                self.send_param(w, index.or_else(|| w.uav_params().index_of(name)));
            }
            MavMessage::PARAM_REQUEST_LIST(r) if ours(r.target_system) => {
                for i in 0..w.uav_params().len() {
                    self.send_param(w, Some(i));
                }
            }
            MavMessage::PARAM_SET(d) if ours(d.target_system) => self.set_param(d, w),
            MavMessage::COMMAND_LONG(c) if ours(c.target_system) => {
                let result = self.command(c, w);
                self.report.commands.push(CommandRecord {
                    t_s: w.time().as_secs_f64(),
                    wall_s: wall_s(),
                    command: format!("{:?}", c.command),
                    result: format!("{result:?}"),
                });
                self.send(wire::command_ack(c.command, result));
            }
            _ => {}
        }
    }

    fn refuse_setpoint(&mut self, why: wire::Refused) {
        let r = &mut self.report.setpoints_refused;
        let n = match why {
            wire::Refused::Frame => &mut r.frame,
            wire::Refused::Force => &mut r.force,
            wire::Refused::NotFinite => &mut r.not_finite,
            wire::Refused::Empty => &mut r.empty,
        };
        *n += 1;
        if n.is_power_of_two() {
            tracing::warn!(reason = ?why, count = *n, "simulated PX4: setpoint ignored");
        }
    }

    fn command(&mut self, c: &COMMAND_LONG_DATA, w: &mut World) -> MavResult {
        let cause = format!("{:?}", c.command);
        let result = match c.command {
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(c, w),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let done = if c.param1 > 0.5 {
                    w.uav_arm()
                } else {
                    w.uav_disarm(c.param2 == FORCE_DISARM)
                };
                match done {
                    Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
                    Err(e) => {
                        tracing::warn!(error = %e, "simulated PX4: arming command refused");
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    }
                }
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                w.uav_land();
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                w.force_mode(NavState::Return);
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                if self.streams.set_interval(c.param1, c.param2) {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE if c.param1 == MSG_GPS_GLOBAL_ORIGIN => {
                self.send(wire::gps_global_origin(
                    &self.origin_amsl,
                    self.origin_set_us,
                ));
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE if c.param1 == MSG_HOME_POSITION => {
                self.send(self.home(self.boot_ns(w)));
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        let stream = w.uav_setpoint_stream_s();
        self.note_mode(w, &cause, stream);
        result
    }

    /// DO_SET_MODE(1, main, sub), PX4's custom modes.
    fn set_mode(&mut self, c: &COMMAND_LONG_DATA, w: &mut World) -> MavResult {
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let (main, sub) = (c.param2.round() as u32, c.param3.round() as u32);
        let Some(mode) = requested_mode(main, sub) else {
            return MavResult::MAV_RESULT_DENIED;
        };
        let done = if mode == NavState::Offboard && self.cfg.refuse_offboard {
            Err("a mode requirement fails (test vehicle)".to_owned())
        } else {
            w.uav_request_mode(mode).map_err(|e| e.to_string())
        };
        match done {
            Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
            Err(e) => {
                tracing::warn!(error = %e, ?mode, "simulated PX4: mode refused");
                // Commander::printRejectMode, with mode_util's names.
                let text = format!(
                    "Switching to {} is currently not available\t",
                    nav_state_name(mode)
                );
                self.send(wire::statustext(MavSeverity::MAV_SEVERITY_CRITICAL, &text));
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            }
        }
    }

    /// PARAM_VALUE for the parameter at `index` (none: PX4 answers an
    /// unknown name or index with no value).
    fn send_param(&self, w: &World, index: Option<usize>) {
        let p = w.uav_params();
        let Some((def, value)) = index.and_then(|i| p.at(i)) else {
            tracing::warn!(?index, "simulated PX4: no such parameter");
            return;
        };
        let v = ParamValue {
            name: def.name.into(),
            value,
            ty: param_type(def.kind),
            index: u16::try_from(index.unwrap_or_default()).unwrap_or(u16::MAX),
            count: u16::try_from(p.len()).unwrap_or(u16::MAX),
        };
        if let Some(m) = params::value_message(&v) {
            self.send(m);
        }
    }

    /// PARAM_SET: as PX4, only with the parameter's own type; answered
    /// with the value now held.
    fn set_param(&mut self, d: &mavlink::dialects::common::PARAM_SET_DATA, w: &mut World) {
        let Some((name, value, ty)) = params::set_of(d) else {
            tracing::warn!(param = ?d.param_id.to_str(), "simulated PX4: PARAM_SET of an unknown type");
            return;
        };
        let Some(index) = w.uav_params().index_of(&name) else {
            tracing::warn!(name, "simulated PX4: unknown param");
            return;
        };
        let kind = w
            .uav_params()
            .at(index)
            .map(|(def, _)| param_type(def.kind));
        if kind != Some(ty) {
            tracing::warn!(name, ?ty, "simulated PX4: param types mismatch");
            return;
        }
        match w.uav_set_param(&name, value) {
            Ok(v) => {
                tracing::info!(name, value = v, "simulated PX4: parameter set");
                self.report.params_set.push((name, v));
            }
            Err(e) => tracing::warn!(error = %e, "simulated PX4: parameter not set"),
        }
        self.send_param(w, Some(index));
    }

    fn telemetry(&mut self, w: &World) {
        let now = w.time().as_nanos();
        if now >= self.next_heartbeat_ns {
            self.next_heartbeat_ns = now + 1_000_000_000;
            self.send(wire::heartbeat(
                custom_mode(w.uav_nav_state()),
                w.uav_armed(),
            ));
            if self.cfg.second_vehicle {
                self.send_as(
                    self.cfg.system_id.wrapping_add(1),
                    wire::heartbeat(px4::custom_mode(px4::MAIN_POSCTL, 0), true),
                );
            }
        }
        if self.streams.due(Stream::SysStatus, now) {
            self.send(wire::sys_status(w.uav_battery_fraction()));
        }
        if self.streams.due(Stream::ExtendedSysState, now) {
            self.send(wire::extended_sys_state(w.uav_landed()));
        }
        if !std::mem::replace(&mut self.origin_announced, true) {
            self.send(wire::gps_global_origin(
                &self.origin_amsl,
                self.origin_set_us,
            ));
        }
        let boot = self.boot_ns(w);
        if self.streams.due(Stream::HomePosition, now) {
            self.send(self.home(boot));
        }
        if self.streams.due(Stream::GpsRawInt, now) {
            let amsl = self.globe.amsl(w.uav_estimate().position);
            let n = self
                .cfg
                .reports_ellipsoid
                .then_some(self.cfg.geoid_height_m);
            self.send(wire::gps_raw_int(&amsl, n, boot, w.uav_gnss_fix()));
        }
        if self.streams.due(Stream::Attitude, now) {
            self.send(wire::attitude(boot, w.uav_attitude_rad()));
        }
        // The latest estimate, once: PX4 sends a stream only when its
        // topic has been updated, and this one only while the position is
        // valid (`streams/LOCAL_POSITION_NED.hpp`: xy_valid and v_xy_valid).
        let fresh = w.uav_estimates_made() != self.estimates_sent && w.uav_position_valid();
        if fresh && self.streams.due(Stream::LocalPositionNed, now) {
            self.estimates_sent = w.uav_estimates_made();
            let e = w.uav_estimate();
            self.send(wire::local_position(&e, &self.origin, self.boot_at_ns));
            self.report.positions_sent += 1;
            if self.cfg.second_vehicle && self.report.positions_sent.is_multiple_of(5) {
                let mut far = e;
                far.position.x += 100.0;
                self.send_as(
                    self.cfg.system_id.wrapping_add(1),
                    wire::local_position(&far, &self.origin, self.boot_at_ns),
                );
            }
        }
        self.junk(now);
    }

    /// Bad bytes on the link (tests of the commander's receive side): a
    /// random burst and a frame with a broken CRC.
    fn junk(&mut self, now: u64) {
        if self.cfg.junk_hz <= 0.0 || now < self.next_junk_ns {
            return;
        }
        let period = Timestamp::from_secs_f64(1.0 / self.cfg.junk_hz).as_nanos();
        self.next_junk_ns = now + period.max(1);
        let mut bytes: Vec<u8> = (0..40).map(|_| self.next_random()).collect();
        let mut frame = drivers::mavlink::framing::encode(
            mavlink::MavHeader {
                system_id: u32::from(self.cfg.system_id),
                component_id: self.cfg.component_id,
                sequence: 0,
            },
            &wire::heartbeat(0, false),
            None,
        );
        if let Some(b) = frame.last_mut() {
            *b ^= 0xff;
        }
        bytes.extend_from_slice(&frame);
        self.io.send(Outbound::Raw(bytes));
    }

    fn next_random(&mut self) -> u8 {
        let mut x = self.junk_state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.junk_state = x;
        x.to_le_bytes()[0]
    }

    fn home(&self, t_ns: u64) -> MavMessage {
        wire::home_position(&self.home_amsl, self.home_local, t_ns)
    }

    /// The record so far.
    pub fn report(&self) -> VehicleReport {
        let c = self.io.counts();
        let mut r = self.report.clone();
        r.frames = c.rx.frames;
        r.garbage = c.rx.garbage;
        r.unsigned_rejected = c.rx.unsigned_rejected;
        r.bad_signature = c.rx.bad_signature;
        r.unparsed = c.rx.unparsed;
        r.stray_datagrams = c.stray_datagrams;
        r.send_errors = c.send_errors;
        r.stream = stream_timing(&self.arrivals);
        r
    }
}

/// The stream's timing, leaving out gaps over 250 ms (link faults, stops)
/// and the first 2 s (the link coming up).
fn stream_timing(arrivals: &[Instant]) -> StreamTiming {
    let Some(first) = arrivals.first() else {
        return StreamTiming::default();
    };
    let mut periods: Vec<f64> = arrivals
        .windows(2)
        .filter(|p| p[0].duration_since(*first).as_secs_f64() > 2.0)
        .map(|p| p[1].duration_since(p[0]).as_secs_f64() * 1e3)
        .filter(|ms| *ms < 250.0)
        .collect();
    let p50 = record::percentile(&mut periods, 500);
    let mut jitter: Vec<f64> = periods.iter().map(|p| (p - p50).abs()).collect();
    StreamTiming {
        setpoints: arrivals.len(),
        period_ms_p50: p50,
        period_ms_p99: record::percentile(&mut periods, 990),
        jitter_ms_p50: record::percentile(&mut jitter, 500),
        jitter_ms_p99: record::percentile(&mut jitter, 990),
        jitter_ms_max: jitter.iter().copied().fold(0.0, f64::max),
    }
}

/// The world's globe as PX4's receiver gives it: the datum's heights above
/// the ellipsoid less the geoid's.
#[derive(Debug, Clone, Copy)]
struct Globe {
    datum: Option<LocalDatum>,
    /// Where everything is when the datum is not a valid position.
    fallback: GeodeticPosition,
    geoid_height_m: f64,
}

impl Globe {
    /// A world point as PX4 reports it, on MAVLink's grid.
    fn amsl(&self, p: EnuPoint) -> AmslPosition {
        let g = self.datum.map_or(self.fallback, |d| d.to_geodetic(p));
        wire::on_grid(&g.above_mean_sea_level(self.geoid_height_m))
    }

    /// Where a point PX4 reports is in the world.
    fn world(&self, amsl: &AmslPosition) -> Option<EnuPoint> {
        self.datum?
            .to_enu(&amsl.above_ellipsoid(self.geoid_height_m))
    }

    /// An EKF origin at `p` (on MAVLink's grid), and as PX4 reports it.
    fn origin_at(&self, p: EnuPoint) -> (LocalOrigin, AmslPosition) {
        let amsl = self.amsl(p);
        let enu = self.world(&amsl).unwrap_or(p);
        (LocalOrigin { enu }, amsl)
    }
}
