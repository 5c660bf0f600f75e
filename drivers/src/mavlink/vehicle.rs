//! `hal::Uav` over MAVLink 2 to a PX4 (or any MAVLink) flight controller.
//!
//! One I/O thread (a tokio current-thread runtime) owns the transport: it
//! reads and checks frames, keeps the vehicle's latest state, sends our
//! heartbeat and a TIMESYNC request at 1 Hz (`clock`: positions carry
//! when PX4 made them), the setpoints as they are given, and commands with
//! acknowledgement, time-out and retries. The `hal` calls never block: they
//! read the shared state or queue a message.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use hal::{EnuPoint, EnuVector, ErrorType, Timestamp, UavLink, UavMode, UavSetpoint, UavState};
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, SigningConfig, SigningData};
use tokio::sync::mpsc;

use super::clock::{Rebooted, VehicleClock};
use super::framing::{self, encode, Deframer, RxCounts};
use super::link::{LinkError, LinkUrl, Transport};
use super::origin::{OriginBook, Placed, Unplaced, VehicleOrigin};
use super::params::{self, ParamType};
use super::wire::{self, px4, Ack, Command, LocalOrigin, Report};

pub use config::ReleaseAction;

#[derive(Debug, Clone)]
pub struct MavlinkConfig {
    /// The `[uav_link]` settings (URL, ids, time-outs, battery floor...).
    pub link: config::UavLinkConfig,
    /// Where the vehicle's local origin is at start (see
    /// [`MavlinkUav::set_origin`] to place it once it is known).
    pub origin: LocalOrigin,
    /// Signing: key, link id, and whether unsigned frames are refused.
    pub signing: Option<([u8; 32], u8, bool)>,
    /// Every byte read from and written to the link, recorded raw.
    pub tap: Option<record::Recorder>,
}

impl MavlinkConfig {
    /// The defaults of `[uav_link]` with another URL.
    pub fn new(url: LinkUrl) -> Self {
        Self::from_settings(&config::UavLinkConfig {
            url,
            ..config::UavLinkConfig::default()
        })
    }

    /// From the `[uav_link]` section (the key file is read by
    /// [`load_key`]; the origin is set once known).
    pub fn from_settings(s: &config::UavLinkConfig) -> Self {
        MavlinkConfig {
            link: s.clone(),
            origin: LocalOrigin::default(),
            signing: None,
            tap: None,
        }
    }
}

/// Reads a 32-byte signing key from a file (raw 32 bytes or 64 hex digits).
pub fn load_key(path: &std::path::Path) -> Result<[u8; 32], MavlinkError> {
    let bytes =
        std::fs::read(path).map_err(|e| MavlinkError::Key(format!("{}: {e}", path.display())))?;
    let text = String::from_utf8_lossy(&bytes);
    let hex = text.trim();
    let mut key = [0u8; 32];
    if bytes.len() == 32 {
        key.copy_from_slice(&bytes);
        return Ok(key);
    }
    if hex.len() == 64 && hex.chars().all(|c| c.is_ascii_hexdigit()) {
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
                .map_err(|e| MavlinkError::Key(e.to_string()))?;
        }
        return Ok(key);
    }
    Err(MavlinkError::Key(format!(
        "{}: expected 32 raw bytes or 64 hex digits",
        path.display()
    )))
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum MavlinkError {
    #[error("no heartbeat from the flight controller yet")]
    NotReady,
    #[error("flight controller silent for {0:.2} s")]
    LinkLost(f64),
    #[error("no LOCAL_POSITION_NED for {0:.2} s")]
    PositionLost(f64),
    #[error("the UAV's GNSS has had no 3-D fix for {0:.1} s (PX4's GPS_RAW_INT): its position is dead reckoning")]
    GnssLost(f64),
    #[error("vehicle released: {0}")]
    Released(String),
    #[error("setpoint not finite")]
    BadSetpoint,
    #[error("I/O thread gone")]
    Closed,
    #[error("signing key: {0}")]
    Key(String),
    #[error("{0}")]
    Link(String),
    #[error("parameter {name}: {why}")]
    Parameter { name: String, why: String },
    #[error("PX4's origin not placed within {wait_s} s: {why}")]
    Origin { wait_s: f64, why: Unplaced },
}

impl hal::Error for MavlinkError {
    fn kind(&self) -> hal::ErrorKind {
        match self {
            MavlinkError::NotReady | MavlinkError::GnssLost(_) => hal::ErrorKind::NotReady,
            MavlinkError::LinkLost(_)
            | MavlinkError::PositionLost(_)
            | MavlinkError::Closed
            | MavlinkError::Link(_) => hal::ErrorKind::LinkLost,
            MavlinkError::Released(_) => hal::ErrorKind::Released,
            MavlinkError::BadSetpoint => hal::ErrorKind::OutOfRange,
            MavlinkError::Key(_) | MavlinkError::Parameter { .. } | MavlinkError::Origin { .. } => {
                hal::ErrorKind::Other
            }
        }
    }
}

/// The latest of everything the flight controller said.
#[derive(Debug, Clone, Default)]
struct Vehicle {
    target: Option<(u8, u8)>,
    last_heartbeat: Option<Timestamp>,
    custom_mode: u32,
    armed: bool,
    /// Armed at some heartbeat since the vehicle last booted.
    armed_since_boot: bool,
    position: Option<(EnuPoint, EnuVector)>,
    yaw_rad: f64,
    battery: Option<f64>,
    landed: bool,
    /// OFFBOARD was seen after we asked for it.
    offboard_confirmed: bool,
    /// We asked for a mode other than OFFBOARD (hold, land): not a takeover.
    left_offboard_on_request: bool,
    /// The vehicle's mode when we first asked for OFFBOARD, until it is
    /// confirmed: another mode meanwhile is someone else's switch.
    asked_offboard_from: Option<u32>,
    released: Option<String>,
    last_ack: Option<Ack>,
    /// When the latest LOCAL_POSITION_NED came, on the driver's clock.
    position_at: Option<Timestamp>,
    /// When PX4 made it, on the driver's clock (TIMESYNC; its arrival
    /// until the offset is known).
    position_measured: Option<Timestamp>,
    /// The longest gap between positions since the last heartbeat, s.
    position_gap_s: f64,
    /// Positions come at our rate (see [`Vehicle::position_limit_s`]).
    position_stream: PositionStream,
    /// Since when the vehicle has reported OFFBOARD, and the time in
    /// OFFBOARD before that, s.
    offboard_since: Option<Timestamp>,
    offboard_s: f64,
    /// The latest warning or worse PX4 said (STATUSTEXT), and when.
    status_text: Option<(Timestamp, u8, wire::Text)>,
    /// The latest refused OFFBOARD request: when, and PX4's result.
    offboard_refused: Option<(Timestamp, &'static str)>,
    /// Since when GPS_RAW_INT has said no 3-D fix, after one was had.
    gnss_lost_since: Option<Timestamp>,
    gnss_fixed_once: bool,
}

/// Whether LOCAL_POSITION_NED streams at the rate we asked for. Until it
/// does, the vehicle may still send its own default: PX4 in normal mode
/// (a telemetry radio's) streams it at 1 Hz until our
/// MAV_CMD_SET_MESSAGE_INTERVAL lands (mavlink_main.cpp,
/// `streams_mode_normal`), and the 0.5 s watchdog would call that a loss.
#[derive(Debug, Clone, Copy, Default)]
struct PositionStream {
    /// When the vehicle accepted our interval, or when the stream itself
    /// first showed our rate ([`AT_RATE_AFTER`] quick positions in a row).
    at_rate_since: Option<Timestamp>,
    quick_in_a_row: u32,
}

/// Quick positions in a row that show the stream at rate without an ack
/// (a vehicle that ignores SET_MESSAGE_INTERVAL but streams fast).
const AT_RATE_AFTER: u32 = 5;
/// The position watchdog before the stream is at rate, s: two and a half
/// periods of PX4's slowest default (1 Hz), as for heartbeats.
const DEFAULT_RATE_POSITION_TIMEOUT_S: f64 = 2.5;

impl Vehicle {
    /// How long without a position is a loss, and since when to count: the
    /// configured time-out once positions come at our rate, counted from no
    /// earlier than when they did.
    fn position_limit_s(&self, cfg: &config::UavLinkConfig) -> (f64, Option<Timestamp>) {
        let last = self.position_at;
        match self.position_stream.at_rate_since {
            Some(t) => (cfg.position_timeout_s, last.map(|p| p.max(t))),
            None => (DEFAULT_RATE_POSITION_TIMEOUT_S, last),
        }
    }

    fn note_position_gap(&mut self, now: Timestamp, gap_s: f64, cfg: &config::UavLinkConfig) {
        let s = &mut self.position_stream;
        if s.at_rate_since.is_some() {
            return;
        }
        s.quick_in_a_row = if gap_s < 0.5 * cfg.position_timeout_s {
            s.quick_in_a_row.saturating_add(1)
        } else {
            0
        };
        if s.quick_in_a_row >= AT_RATE_AFTER {
            s.at_rate_since = Some(now);
        }
    }
}

/// Counters, for logs and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkStats {
    pub rx: RxCounts,
    /// Datagrams from a sender that is not our flight controller.
    pub stray_datagrams: u64,
    pub setpoints_sent: u64,
    pub send_errors: u64,
    /// Commands with no COMMAND_ACK after every retry.
    pub commands_failed: u64,
    pub commands_acknowledged: u64,
    pub commands_refused: u64,
    pub heartbeats: u64,
    /// Messages from another system than our flight controller's.
    pub foreign_messages: u64,
    /// Time the vehicle reported OFFBOARD, s (up to its latest heartbeat).
    pub offboard_s: f64,
    /// Bytes on the link each way (frames sent; bytes read, junk too).
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Times PX4's EKF origin moved under the placed one (a reset, a reboot).
    pub origin_changes: u64,
    /// Reboots seen (the vehicle's boot time fell behind, `clock`).
    pub reboots: u64,
    /// The quickest TIMESYNC round trip kept, s (0: none yet).
    pub round_trip_s: f64,
    /// Positions stamped on arrival: no clock offset yet, or unbelievable.
    pub positions_on_arrival: u64,
}

/// The latest PARAM_VALUE of each parameter heard, numbered in the order
/// they came (so a caller can wait for an answer newer than its request).
#[derive(Debug, Default)]
struct ParamBook {
    heard: std::collections::BTreeMap<String, (f64, ParamType, u64)>,
    count: u64,
}

#[derive(Debug, Default)]
struct Shared {
    vehicle: Vehicle,
    params: ParamBook,
    stats: LinkStats,
    link_error: Option<String>,
    /// Where the vehicle's local NED origin sits in our ENU world.
    origin: LocalOrigin,
    globe: OriginBook,
    boot: VehicleClock,
}

enum Out {
    Message(Box<MavMessage>),
    Command(Command),
}

/// The clock the driver stamps states with.
pub type SharedClock = Arc<dyn hal::Clock + Send + Sync>;

pub struct MavlinkUav {
    cfg: MavlinkConfig,
    shared: Arc<Mutex<Shared>>,
    tx: mpsc::UnboundedSender<Out>,
    clock: SharedClock,
    /// MAVLink's time_boot_ms counts from here.
    started: Timestamp,
    _thread: std::thread::JoinHandle<()>,
}

impl std::fmt::Debug for MavlinkUav {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MavlinkUav")
            .field("url", &self.cfg.link.url)
            .finish_non_exhaustive()
    }
}

fn lock(m: &Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

impl MavlinkUav {
    /// Opens the link and starts the I/O thread; states are stamped on the
    /// wall clock (ROS's time base).
    pub fn connect(cfg: MavlinkConfig) -> Result<MavlinkUav, MavlinkError> {
        Self::connect_with_clock(cfg, Arc::new(crate::clock::WallClock))
    }

    /// As [`MavlinkUav::connect`], stamping states with `clock`.
    pub fn connect_with_clock(
        cfg: MavlinkConfig,
        clock: SharedClock,
    ) -> Result<MavlinkUav, MavlinkError> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| MavlinkError::Link(e.to_string()))?;
        let transport = rt
            .block_on(Transport::open(&cfg.link.url))
            .map_err(|e| MavlinkError::Link(e.to_string()))?;
        let shared = Arc::new(Mutex::new(Shared {
            origin: cfg.origin,
            ..Shared::default()
        }));
        let (tx, rx) = mpsc::unbounded_channel();
        let io = Io {
            cfg: cfg.clone(),
            shared: shared.clone(),
            signing: cfg.signing.map(|(key, link, require)| {
                SigningData::from_config(SigningConfig::new(key, link, true, !require))
            }),
            seq: 0,
            arm_requested: false,
            streams_due: false,
            clock: clock.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("mavlink-io".into())
            .spawn(move || {
                // The control thread's MPC must not delay the setpoints: ask
                // for real-time priority (needs root or CAP_SYS_NICE; logged
                // and carried on without when refused).
                if let Err(e) = thread_priority::set_current_thread_priority(
                    thread_priority::ThreadPriority::Max,
                ) {
                    tracing::warn!(error = ?e, "MAVLink I/O thread keeps normal priority");
                }
                rt.block_on(io.run(transport, rx))
            })
            .map_err(|e| MavlinkError::Link(e.to_string()))?;
        tracing::info!(url = ?cfg.link.url, "MAVLink link open; waiting for the flight controller");
        Ok(MavlinkUav {
            cfg,
            shared,
            tx,
            started: clock.now(),
            clock,
            _thread: thread,
        })
    }

    pub fn stats(&self) -> LinkStats {
        lock(&self.shared).stats
    }

    /// The last COMMAND_ACK heard.
    pub fn last_ack(&self) -> Option<Ack> {
        lock(&self.shared).vehicle.last_ack
    }

    /// The URL the link was opened on.
    pub fn url(&self) -> &LinkUrl {
        &self.cfg.link.url
    }

    /// Whether a flight controller's heartbeat has been heard.
    pub fn heard(&self) -> bool {
        lock(&self.shared).vehicle.last_heartbeat.is_some()
    }

    /// The origin the vehicle reported, if it has.
    pub fn vehicle_origin(&self) -> Option<VehicleOrigin> {
        lock(&self.shared).globe.heard()
    }

    /// Places PX4's local origin against `datum` (see [`super::origin`]):
    /// `given` (the operator's, above mean sea level) or the vehicle's,
    /// asked for and waited on up to `wait_s`. From then on a new EKF
    /// origin from PX4 moves it (counted in `origin_changes`).
    pub fn place_origin(
        &self,
        datum: geodesy::LocalDatum,
        given: Option<hal::AmslPosition>,
        wait_s: f64,
    ) -> Result<Placed, MavlinkError> {
        let start = std::time::Instant::now();
        let deadline = start + Duration::from_secs_f64(wait_s.max(0.0));
        let mut asked: Option<std::time::Instant> = None;
        loop {
            // Asked once heard (a command needs its target), again each
            // second (a request or its answer lost on the radio).
            let due = asked.is_none_or(|t| t.elapsed() > Duration::from_secs(1));
            if given.is_none() && due && self.heard() {
                self.request_origin()?;
                asked = Some(std::time::Instant::now());
            }
            let mut g = lock(&self.shared);
            let configured = self.cfg.link.geoid_height_m;
            match g.globe.place(datum, given, configured) {
                Ok(p) => {
                    g.origin = p.origin;
                    g.vehicle.position = None;
                    return Ok(p);
                }
                Err(why) if std::time::Instant::now() >= deadline => {
                    return Err(MavlinkError::Origin { wait_s, why });
                }
                Err(_) => {}
            }
            drop(g);
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Asks the vehicle for GPS_GLOBAL_ORIGIN and HOME_POSITION.
    pub fn request_origin(&self) -> Result<(), MavlinkError> {
        for id in [wire::MSG_GPS_GLOBAL_ORIGIN, wire::MSG_HOME_POSITION] {
            self.queue(Out::Command(Command::RequestMessage(id)))?;
        }
        Ok(())
    }

    /// Where the vehicle's local NED origin is in our ENU world, from now on.
    pub fn set_origin(&self, origin: LocalOrigin) {
        let mut g = lock(&self.shared);
        g.origin = origin;
        g.vehicle.position = None;
    }

    fn check(&self) -> Result<Vehicle, MavlinkError> {
        let g = lock(&self.shared);
        if let Some(e) = &g.link_error {
            return Err(MavlinkError::Link(e.clone()));
        }
        let v = &g.vehicle;
        if let Some(r) = &v.released {
            return Err(MavlinkError::Released(r.clone()));
        }
        let Some(hb) = v.last_heartbeat else {
            return Err(MavlinkError::NotReady);
        };
        let now = self.clock.now();
        let age = now.saturating_since(hb).as_secs_f64();
        if age > self.cfg.link.heartbeat_timeout_s {
            return Err(MavlinkError::LinkLost(age));
        }
        let (limit, last) = v.position_limit_s(&self.cfg.link);
        // Without GNSS PX4 stops its positions by itself: no link loss.
        if let (Some(p), None) = (last, v.gnss_lost_since) {
            let age = now.saturating_since(p).as_secs_f64();
            if age > limit {
                return Err(MavlinkError::PositionLost(age));
            }
        }
        Ok(v.clone())
    }

    fn queue(&self, out: Out) -> Result<(), MavlinkError> {
        self.tx.send(out).map_err(|_| MavlinkError::Closed)
    }

    fn leave_offboard(&self) {
        let v = &mut lock(&self.shared).vehicle;
        v.left_offboard_on_request = true;
        v.asked_offboard_from = None;
    }
}

impl MavlinkUav {
    /// Sends `m` until a PARAM_VALUE for `name` newer than the first send
    /// comes: the parameter protocol's own retry (it has no ack).
    fn param_round_trip(
        &self,
        name: &str,
        m: &MavMessage,
    ) -> Result<(f64, ParamType), MavlinkError> {
        let err = |why: String| MavlinkError::Parameter {
            name: name.into(),
            why,
        };
        let since = lock(&self.shared).params.count;
        let wait = Duration::from_secs_f64(self.cfg.link.command_timeout_s.max(0.05));
        let tries = u32::from(self.cfg.link.command_retries) + 1;
        for _ in 0..tries {
            self.check()?;
            self.queue(Out::Message(Box::new(m.clone())))?;
            let deadline = std::time::Instant::now() + wait;
            while std::time::Instant::now() < deadline {
                let g = lock(&self.shared);
                if let Some((v, ty, _)) = g.params.heard.get(name).filter(|p| p.2 > since) {
                    return Ok((*v, *ty));
                }
                drop(g);
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        Err(err(format!(
            "no PARAM_VALUE after {tries} tries of {:.2} s (unknown to the vehicle, or a type it refuses)",
            wait.as_secs_f64()
        )))
    }

    fn target(&self) -> Result<(u8, u8), MavlinkError> {
        self.check()?.target.ok_or(MavlinkError::NotReady)
    }
}

impl hal::UavParameters for MavlinkUav {
    fn parameter(&mut self, name: &str) -> Result<f64, MavlinkError> {
        let m = params::read_message(name, self.target()?);
        self.param_round_trip(name, &m).map(|(v, _)| v)
    }

    /// Sets a parameter in the type the vehicle gave it (read first when
    /// not heard yet: PX4 ignores a set of another type).
    fn set_parameter(&mut self, name: &str, value: f64) -> Result<f64, MavlinkError> {
        let known = lock(&self.shared).params.heard.get(name).map(|p| p.1);
        let ty = match known {
            Some(ty) => ty,
            None => {
                let m = params::read_message(name, self.target()?);
                self.param_round_trip(name, &m)?.1
            }
        };
        let m = params::set_message(name, value, ty, self.target()?).ok_or_else(|| {
            MavlinkError::Parameter {
                name: name.into(),
                why: format!("{value} is not a {ty:?}"),
            }
        })?;
        self.param_round_trip(name, &m).map(|(v, _)| v)
    }
}

impl ErrorType for MavlinkUav {
    type Error = MavlinkError;
}

impl hal::Uav for MavlinkUav {
    fn state(&mut self) -> Result<UavState, MavlinkError> {
        let v = self.check()?;
        if let Some(t) = v.gnss_lost_since {
            let s = self.clock.now().saturating_since(t).as_secs_f64();
            return Err(MavlinkError::GnssLost(s));
        }
        let (position, velocity) = v.position.ok_or(MavlinkError::NotReady)?;
        Ok(UavState {
            stamp: v.position_measured.unwrap_or_default(),
            position,
            velocity,
            yaw_rad: v.yaw_rad,
            armed: v.armed,
            mode: wire::px4_mode(v.custom_mode),
            link: UavLink::Up,
            landed: v.landed,
            battery_fraction: v.battery,
        })
    }

    fn arm(&mut self) -> Result<(), MavlinkError> {
        self.check()?;
        self.queue(Out::Command(Command::Arm))
    }

    fn request_offboard(&mut self) -> Result<(), MavlinkError> {
        self.check()?;
        let v = &mut lock(&self.shared).vehicle;
        v.left_offboard_on_request = false;
        v.asked_offboard_from.get_or_insert(v.custom_mode);
        self.queue(Out::Command(Command::offboard()))
    }

    fn send_setpoint(&mut self, sp: &UavSetpoint) -> Result<(), MavlinkError> {
        let v = self.check()?;
        let target = v.target.ok_or(MavlinkError::NotReady)?;
        #[allow(clippy::cast_possible_truncation)]
        let ms = self.clock.now().saturating_since(self.started).as_millis() as u32;
        let origin = lock(&self.shared).origin;
        let m = wire::setpoint_message(sp, &origin, ms, target).ok_or(MavlinkError::BadSetpoint)?;
        self.queue(Out::Message(Box::new(m)))
    }

    fn hold(&mut self) -> Result<(), MavlinkError> {
        self.check()?;
        self.leave_offboard();
        self.queue(Out::Command(Command::hold()))
    }

    fn land(&mut self) -> Result<(), MavlinkError> {
        self.check()?;
        self.leave_offboard();
        self.queue(Out::Command(Command::Land))
    }

    /// Half the quickest TIMESYNC round trip kept (the two ways taken as
    /// equal); 0 before the vehicle has answered.
    fn uplink_delay_s(&mut self) -> f64 {
        0.5 * lock(&self.shared).boot.round_trip_s().unwrap_or_default()
    }

    /// The refused OFFBOARD's result, with what PX4 said (a warning or
    /// worse) within 2 s of it: PX4 sends its reason as a STATUSTEXT
    /// around the COMMAND_ACK (`Commander::printRejectMode`).
    fn last_refusal(&mut self) -> Option<String> {
        let g = lock(&self.shared);
        let v = &g.vehicle;
        let (at, result) = v.offboard_refused?;
        let said = v.status_text.filter(|(t, _, _)| {
            let (a, b) = (t.as_nanos(), at.as_nanos());
            a.abs_diff(b) < 2_000_000_000
        });
        Some(match said {
            Some((_, _, text)) => format!("{result}: {}", text.as_str()),
            None => result.into(),
        })
    }
}

struct Io {
    cfg: MavlinkConfig,
    shared: Arc<Mutex<Shared>>,
    signing: Option<SigningData>,
    seq: u8,
    /// OFFBOARD was accepted and arming is configured: arm next.
    arm_requested: bool,
    /// The flight controller was just found: ask for our stream rates.
    streams_due: bool,
    clock: SharedClock,
}

struct Pending {
    cmd: Command,
    confirmation: u8,
    deadline: tokio::time::Instant,
}

impl Io {
    fn header(&mut self) -> MavHeader {
        self.seq = self.seq.wrapping_add(1);
        MavHeader {
            system_id: u32::from(self.cfg.link.system_id),
            component_id: self.cfg.link.component_id,
            sequence: self.seq,
        }
    }

    async fn send(&mut self, t: &mut Transport, m: &MavMessage) {
        let h = self.header();
        let bytes = encode(h, m, self.signing.as_ref());
        if let Some(tap) = &self.cfg.tap {
            framing::record(tap, framing::OUT_TOPIC, self.clock.now(), &bytes);
        }
        match t.send(&bytes).await {
            Ok(()) => {
                let mut g = lock(&self.shared);
                g.stats.bytes_sent += bytes.len() as u64;
                if wire::is_setpoint(m) {
                    g.stats.setpoints_sent += 1;
                }
            }
            Err(LinkError::NoPeer) => lock(&self.shared).stats.send_errors += 1,
            Err(e) => {
                let mut g = lock(&self.shared);
                g.stats.send_errors += 1;
                if g.stats.send_errors.is_power_of_two() {
                    tracing::warn!(error = %e, errors = g.stats.send_errors, "MAVLink send failed");
                }
            }
        }
    }

    fn command_message(&self, p: &Pending) -> Option<MavMessage> {
        let target = lock(&self.shared).vehicle.target?;
        Some(wire::command_long(p.cmd, p.confirmation, target))
    }

    async fn run(mut self, mut t: Transport, mut rx: mpsc::UnboundedReceiver<Out>) {
        let mut heartbeat = tokio::time::interval(Duration::from_secs(1));
        let mut timesync = tokio::time::interval(Duration::from_secs(1));
        let mut watchdog = tokio::time::interval(Duration::from_millis(100));
        let mut queue: std::collections::VecDeque<Pending> = Default::default();
        let mut pending: Option<Pending> = None;
        let mut deframer = Deframer::default();
        let mut buf = vec![0u8; 4096];
        let timeout = Duration::from_secs_f64(self.cfg.link.command_timeout_s.max(0.05));
        loop {
            let deadline = pending.as_ref().map(|p| p.deadline);
            tokio::select! {
                _ = heartbeat.tick() => self.send(&mut t, &wire::companion_heartbeat()).await,
                _ = timesync.tick() => {
                    let target = lock(&self.shared).vehicle.target;
                    if let Some(target) = target {
                        let ts1 = VehicleClock::request(self.clock.now());
                        self.send(&mut t, &wire::timesync_request(ts1, target)).await;
                    }
                }
                _ = watchdog.tick() => self.failsafes(&mut queue),
                out = rx.recv() => match out {
                    Some(Out::Message(m)) => self.send(&mut t, &m).await,
                    Some(Out::Command(cmd)) => queue.push_back(Pending {
                        cmd, confirmation: 0, deadline: tokio::time::Instant::now(),
                    }),
                    None => return, // the MavlinkUav was dropped
                },
                r = t.recv(&mut buf) => match r {
                    Ok((n, from, from_peer)) => {
                        let bytes = buf.get(..n).unwrap_or(&[]);
                        if let Some(tap) = &self.cfg.tap {
                            framing::record(tap, framing::IN_TOPIC, self.clock.now(), bytes);
                        }
                        lock(&self.shared).stats.bytes_received += bytes.len() as u64;
                        if let (Some(addr), false) = (from, from_peer) {
                            if !self.lock_to(&mut t, addr, bytes) {
                                continue;
                            }
                        }
                        deframer.push(bytes);
                        while let Some((h, m)) = deframer.next(self.signing.as_ref()) {
                            if self.on_message(&h, &m, pending.as_ref()) {
                                pending = None;
                            }
                        }
                        lock(&self.shared).stats.rx = deframer.counts;
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "MAVLink link failed");
                        lock(&self.shared).link_error = Some(e.to_string());
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                },
                _ = async { if let Some(d) = deadline { tokio::time::sleep_until(d).await } else { std::future::pending::<()>().await } } => {
                    if let Some(mut p) = pending.take() {
                        if p.confirmation >= self.cfg.link.command_retries {
                            tracing::warn!(command = ?p.cmd, "no COMMAND_ACK after retries");
                            lock(&self.shared).stats.commands_failed += 1;
                        } else {
                            p.confirmation += 1;
                            p.deadline = tokio::time::Instant::now() + timeout;
                            if let Some(m) = self.command_message(&p) { self.send(&mut t, &m).await; }
                            pending = Some(p);
                        }
                    }
                }
            }
            if pending.is_none() {
                if let Some(mut p) = queue.pop_front() {
                    p.deadline = tokio::time::Instant::now() + timeout;
                    if let Some(m) = self.command_message(&p) {
                        self.send(&mut t, &m).await;
                        pending = Some(p);
                    } else {
                        tracing::warn!(command = ?p.cmd, "no flight controller to command yet");
                    }
                }
            }
        }
    }

    /// udpin before the lock: only a flight controller's heartbeat locks the
    /// socket to its sender. Before the lock, frames ahead of the first
    /// heartbeat are only unheard; after it, another sender's are strays.
    fn lock_to(&mut self, t: &mut Transport, addr: std::net::SocketAddr, bytes: &[u8]) -> bool {
        let mut probe = Deframer::default();
        probe.push(bytes);
        let mut is_fc = false;
        while let Some((_, m)) = probe.next(self.signing.as_ref()) {
            is_fc |= self.is_flight_controller(&m);
        }
        if is_fc && t.lock_peer(addr) {
            tracing::info!(%addr, "locked to the flight controller");
            return true;
        }
        if t.peer().is_some() {
            lock(&self.shared).stats.stray_datagrams += 1;
        }
        false
    }

    fn is_flight_controller(&self, m: &MavMessage) -> bool {
        match wire::report(m, &LocalOrigin::default()) {
            Report::Heartbeat {
                flight_controller,
                px4,
                ..
            } => flight_controller && (!self.cfg.link.require_px4 || px4),
            _ => false,
        }
    }

    /// Updates the vehicle from one message; `true` when it acknowledged
    /// the pending command.
    fn on_message(&mut self, h: &MavHeader, m: &MavMessage, pending: Option<&Pending>) -> bool {
        let report = wire::report(m, &lock(&self.shared).origin);
        let now = self.clock.now();
        let is_fc = matches!(report, Report::Heartbeat { flight_controller: true, px4, .. }
            if px4 || !self.cfg.link.require_px4);
        let mut guard = lock(&self.shared);
        let g: &mut Shared = &mut guard;
        let sys = u8::try_from(h.system_id).unwrap_or(0);
        if g.vehicle.target.is_none() && is_fc {
            g.vehicle.target = Some((sys, h.component_id));
            self.streams_due = true;
            tracing::info!(
                system = sys,
                component = h.component_id,
                "flight controller found"
            );
        }
        match g.vehicle.target {
            None => return false,
            Some((target, _)) if target != sys => {
                g.stats.foreign_messages += 1;
                if g.stats.foreign_messages.is_power_of_two() {
                    tracing::warn!(
                        system = sys,
                        count = g.stats.foreign_messages,
                        "MAVLink from another system ignored"
                    );
                }
                return false;
            }
            Some(_) => {}
        }
        if let Some(p) = params::heard(m) {
            let b = &mut g.params;
            b.count += 1;
            b.heard.insert(p.name, (p.value, p.ty, b.count));
        }
        let boot_ms = wire::boot_ms(m);
        if let Some(r) = boot_ms.and_then(|b| g.boot.note_boot_ms(b, now)) {
            on_reboot(g, r);
            self.streams_due = true;
        }
        match report {
            Report::Heartbeat {
                custom_mode, armed, ..
            } if is_fc => {
                if self.on_heartbeat(&mut g.vehicle, custom_mode, armed) {
                    // Back after a silence, perhaps rebooted: a PX4 that
                    // restarted streams at its defaults until asked again.
                    tracing::info!("flight controller heard again: asking for our stream rates");
                    g.vehicle.position_stream = PositionStream::default();
                    self.streams_due = true;
                }
                let v = &g.vehicle;
                g.stats.heartbeats += 1;
                let now = self.clock.now();
                g.stats.offboard_s = v.offboard_s
                    + v.offboard_since
                        .map_or(0.0, |t| now.saturating_since(t).as_secs_f64());
            }
            Report::TimesyncAnswer { tc1, ts1 } => {
                if g.boot.answer(tc1, ts1, now) {
                    g.stats.round_trip_s = g.boot.round_trip_s().unwrap_or_default();
                }
            }
            Report::Ack(a) => {
                let (answered, arm) = self.on_ack(g, a, pending);
                drop(guard);
                self.arm_requested |= arm;
                return answered;
            }
            r @ (Report::GlobalOrigin { .. } | Report::Home { .. } | Report::Gnss { .. }) => {
                if let Report::Gnss { fix_3d, .. } = r {
                    note_gnss(&mut g.vehicle, fix_3d, now);
                }
                if let Some(o) = g.globe.note(&r) {
                    g.origin = o;
                    g.vehicle.position = None;
                    g.stats.origin_changes = g.globe.changes;
                }
            }
            r @ Report::Position(..) => {
                let measured = boot_ms.map_or(now, |b| g.boot.measured_at(b, now));
                if measured == now {
                    g.stats.positions_on_arrival += 1;
                }
                g.vehicle.position_measured = Some(measured);
                self.note(&mut g.vehicle, r, now);
            }
            r => self.note(&mut g.vehicle, r, now),
        }
        false
    }

    /// A report that only updates the vehicle's state.
    fn note(&self, v: &mut Vehicle, r: Report, now: Timestamp) {
        match r {
            Report::Position(p, vel) => {
                let gap = v
                    .position_at
                    .map_or(0.0, |t| now.saturating_since(t).as_secs_f64());
                if v.position_at.is_some() {
                    v.note_position_gap(now, gap, &self.cfg.link);
                }
                v.position_gap_s = v.position_gap_s.max(gap);
                v.position = Some((p, vel));
                v.position_at = Some(now);
            }
            Report::YawEnu(y) => v.yaw_rad = y,
            Report::Battery(b) => v.battery = Some(b),
            Report::Landed(l) => v.landed = l,
            Report::StatusText { severity, text } => {
                // MAV_SEVERITY_WARNING is 4; lower is worse.
                if severity <= 4 {
                    tracing::warn!(severity, text = text.as_str(), "PX4 says");
                    v.status_text = Some((now, severity, text));
                } else {
                    tracing::info!(severity, text = text.as_str(), "PX4 says");
                }
            }
            _ => {}
        }
    }

    /// A COMMAND_ACK: whether it answers the pending command, and whether
    /// to arm now (OFFBOARD accepted, arming configured).
    fn on_ack(&self, g: &mut Shared, a: Ack, pending: Option<&Pending>) -> (bool, bool) {
        g.vehicle.last_ack = Some(a);
        let Some(p) = pending.filter(|p| p.cmd.answered_by(&a)) else {
            return (false, false);
        };
        if !a.accepted {
            tracing::warn!(command = ?p.cmd, result = a.result, "command refused");
            g.stats.commands_refused += 1;
            if p.cmd == Command::offboard() {
                g.vehicle.offboard_refused = Some((self.clock.now(), a.result));
            }
            return (true, false);
        }
        g.stats.commands_acknowledged += 1;
        if matches!(p.cmd, Command::MessageInterval { id, .. } if id == wire::MSG_LOCAL_POSITION_NED)
        {
            let s = &mut g.vehicle.position_stream;
            s.at_rate_since = s.at_rate_since.or(Some(self.clock.now()));
        }
        let arm = matches!(
            p.cmd,
            Command::SetMode {
                main: px4::MAIN_OFFBOARD,
                ..
            }
        ) && self.cfg.link.arm
            && !g.vehicle.armed;
        if arm {
            tracing::info!("OFFBOARD accepted; arming as configured");
        }
        (true, arm)
    }

    /// A heartbeat from our flight controller: mode, arming, and whether
    /// OFFBOARD was left (by PX4's own failsafe across a silence, or by
    /// someone else: then the vehicle is released). `true` when it comes
    /// after a silence longer than the heartbeat time-out.
    fn on_heartbeat(&self, v: &mut Vehicle, custom_mode: u32, armed: bool) -> bool {
        let now = self.clock.now();
        let since = |t: Timestamp| now.saturating_since(t).as_secs_f64();
        let gap_s = v.last_heartbeat.map(since);
        v.last_heartbeat = Some(now);
        let was_offboard = wire::px4_mode(v.custom_mode) == UavMode::Offboard;
        let was_armed = v.armed;
        v.custom_mode = custom_mode;
        v.armed = armed;
        v.armed_since_boot |= armed;
        if was_armed
            && !armed
            && v.offboard_confirmed
            && v.released.is_none()
            && !v.left_offboard_on_request
        {
            // Not ours: a kill switch, a crash, PX4's land detector.
            let why = "disarmed while in OFFBOARD (a kill switch, a crash or a landing)".to_owned();
            tracing::error!("UAV released: {why}");
            v.released = Some(why);
        }
        let now_offboard = wire::px4_mode(custom_mode) == UavMode::Offboard;
        switched_before_offboard(v, custom_mode, now_offboard);
        if now_offboard && !was_offboard {
            v.offboard_confirmed = true;
            v.offboard_since = Some(now);
            tracing::info!(armed = v.armed, "flight controller in OFFBOARD");
        }
        if !now_offboard {
            if let Some(t) = v.offboard_since.take() {
                v.offboard_s += since(t);
            }
        }
        let left = v.offboard_confirmed
            && !now_offboard
            && !v.left_offboard_on_request
            && v.released.is_none();
        let (limit, counted_from) = v.position_limit_s(&self.cfg.link);
        let positions_stale = counted_from.is_some_and(|t| since(t) > limit);
        let silent = gap_s.is_some_and(|g| g > self.cfg.link.heartbeat_timeout_s)
            || std::mem::take(&mut v.position_gap_s) > limit
            || positions_stale;
        if left && silent {
            // Out of OFFBOARD across a silence: we could not stream, so
            // PX4's own setpoint-loss failsafe (COM_OF_LOSS_T) did it. Not
            // a pilot: the vehicle may be taken back.
            tracing::warn!(
                gap_s,
                custom_mode,
                "OFFBOARD ended during a link loss (the vehicle's failsafe)"
            );
            v.offboard_confirmed = false;
        } else if left && v.gnss_lost_since.is_some() {
            // PX4's position failsafe (Descend: Return and Land need a
            // position too); it returns to OFFBOARD when the fix is back.
            tracing::warn!(
                custom_mode,
                "OFFBOARD ended with the UAV's GNSS lost (PX4's failsafe)"
            );
            v.offboard_confirmed = false;
        } else if left && wire::px4_mode(custom_mode) == UavMode::Hold {
            // Hold is where PX4's offboard-loss failsafe goes with the
            // parameters `px4_params` sets (NAV_RCL_ACT 1): our uplink lost
            // while we still hear it, or an operator's Hold. Not released:
            // the loop never asks OFFBOARD back, PX4 main returns by itself
            // when our setpoints reach it, an operator's Hold stays.
            tracing::warn!(
                "OFFBOARD ended in Hold without our request (PX4's failsafe or its operator)"
            );
            v.offboard_confirmed = false;
        } else if left {
            let why = format!("left OFFBOARD without our request (custom_mode {custom_mode:#x})");
            tracing::warn!("UAV released: {why}");
            v.released = Some(why);
        }
        gap_s.is_some_and(|g| g > self.cfg.link.heartbeat_timeout_s)
    }

    fn failsafes(&mut self, queue: &mut std::collections::VecDeque<Pending>) {
        let now = tokio::time::Instant::now();
        let mut push = |cmd| {
            queue.push_back(Pending {
                cmd,
                confirmation: 0,
                deadline: now,
            })
        };
        if std::mem::take(&mut self.arm_requested) {
            push(Command::Arm);
        }
        if std::mem::take(&mut self.streams_due) {
            let l = &self.cfg.link;
            tracing::info!(
                position_hz = l.position_rate_hz,
                attitude_hz = l.attitude_rate_hz,
                "asking the flight controller for its stream rates"
            );
            for (id, hz) in [
                (wire::MSG_LOCAL_POSITION_NED, l.position_rate_hz),
                (wire::MSG_ATTITUDE, l.attitude_rate_hz),
            ] {
                push(Command::MessageInterval {
                    id,
                    interval_us: wire::interval_us(hz),
                });
            }
            // A rebooted PX4 has a new EKF origin, sent in normal mode only
            // on its 0.1 Hz slot: ask at once.
            push(Command::RequestMessage(wire::MSG_GPS_GLOBAL_ORIGIN));
        }
        let mut g = lock(&self.shared);
        let v = &mut g.vehicle;
        let floor = self.cfg.link.battery_min_fraction;
        let Some(b) = v.battery.filter(|b| *b < floor && v.released.is_none()) else {
            return;
        };
        let why = format!("battery {:.0} % under {:.0} %", 100.0 * b, 100.0 * floor);
        tracing::warn!(action = ?self.cfg.link.on_release, "UAV released: {why}");
        v.released = Some(why);
        v.left_offboard_on_request = true;
        match self.cfg.link.on_release {
            ReleaseAction::Nothing => {}
            ReleaseAction::Hold => push(Command::hold()),
            ReleaseAction::Land => push(Command::Land),
            ReleaseAction::ReturnToLaunch => push(Command::ReturnToLaunch),
        }
    }
}

/// The vehicle's boot time fell behind (`clock`): it rebooted. One that had been armed
/// or ours may have fallen (PX4 boots disarmed): released for good, a
/// person decides. One never armed starts over: streams and origin are
/// asked for again.
fn on_reboot(g: &mut Shared, r: Rebooted) {
    g.stats.reboots = g.boot.reboots;
    let v = &mut g.vehicle;
    let why = format!(
        "the flight controller rebooted (its time since boot went from {:.1} s to {:.1} s)",
        f64::from(r.before_ms) * 1e-3,
        f64::from(r.now_ms) * 1e-3
    );
    v.position = None;
    v.position_stream = PositionStream::default();
    let flown = std::mem::take(&mut v.armed_since_boot) || v.offboard_confirmed;
    v.offboard_confirmed = false;
    if flown && v.released.is_none() {
        tracing::error!("UAV released: {why}");
        v.released = Some(why);
    } else {
        tracing::warn!("{why}");
    }
}

/// GPS_RAW_INT's fix: lost when a vehicle that had a 3-D fix reports none
/// (PX4 keeps streaming GPS_RAW_INT without one; its EKF dead reckons for
/// EKF2_NOAID_TOUT, then stops LOCAL_POSITION_NED).
fn note_gnss(v: &mut Vehicle, fix_3d: bool, now: Timestamp) {
    if fix_3d {
        if v.gnss_lost_since.take().is_some() {
            tracing::info!("the UAV's GNSS has a 3-D fix again");
        }
        v.gnss_fixed_once = true;
    } else if v.gnss_fixed_once && v.gnss_lost_since.is_none() {
        tracing::warn!("the UAV's GNSS lost its fix (PX4's GPS_RAW_INT)");
        v.gnss_lost_since = Some(now);
    }
}

/// Asked for OFFBOARD and not yet in it, the vehicle in another mode than
/// the one it was asked from: someone switched it (a pilot, a ground
/// station). It is theirs: released, never asked again.
fn switched_before_offboard(v: &mut Vehicle, custom_mode: u32, now_offboard: bool) {
    if now_offboard {
        v.asked_offboard_from = None;
        return;
    }
    let Some(from) = v.asked_offboard_from.filter(|m| *m != custom_mode) else {
        return;
    };
    v.asked_offboard_from = None;
    if v.released.is_none() {
        let why = format!(
            "switched from custom_mode {from:#x} to {custom_mode:#x} by someone else before OFFBOARD was confirmed"
        );
        tracing::warn!("UAV released: {why}");
        v.released = Some(why);
    }
}
