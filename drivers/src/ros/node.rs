//! What every node shares: start-up against a master that may not be there
//! yet, typed parameters, the clock, and tracing forwarded to /rosout.

use std::path::PathBuf;
use std::time::Duration;

use config::Config;
use hal::GeodeticPosition;

/// A node start-up or parameter error; the node prints it and exits non-zero.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("parameter {name}: {why}")]
    Param { name: String, why: String },
    #[error("{0}")]
    Config(#[from] config::ConfigError),
    #[error("{0}")]
    Mission(#[from] mission::MissionError),
    #[error("ROS: {0}")]
    Ros(String),
    #[error("{0}")]
    MasterRestarted(String),
    #[error("{0}")]
    Other(String),
}

pub fn ros_err(e: impl std::fmt::Display) -> NodeError {
    NodeError::Ros(e.to_string())
}

/// Set once the node is registered. The tracing layers read this and never
/// `rosrust::is_initialized()`: rosrust logs (through the `log` bridge) while
/// holding its own lock during start-up, and asking it then deadlocks.
static ROS_UP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn ros_up() -> bool {
    ROS_UP.load(std::sync::atomic::Ordering::Acquire)
}

/// Set by SIGINT or SIGTERM. rosrust's own handler is not used: it
/// unregisters from the master inside the handler, which blocks for good
/// when the master is gone, and the node then never stops.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether the node should go on: no SIGINT or SIGTERM yet, and rosrust up.
pub fn running() -> bool {
    !STOP.load(std::sync::atomic::Ordering::Acquire) && rosrust::is_ok()
}

fn catch_stop_signals() -> Result<(), NodeError> {
    ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Release))
        .map_err(|e| NodeError::Ros(format!("cannot catch SIGINT/SIGTERM: {e}")))
}

/// Sets up tracing to stderr (RUST_LOG, default info) and, once the node is
/// up, to /rosout for warnings and errors.
pub fn init_tracing() {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::Layer as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(tracing_subscriber::filter::filter_fn(|m| {
                    // Once the node is up, rosrust's logger prints INFO and
                    // above itself (and sends them to /rosout).
                    *m.level() > tracing::Level::INFO || !ros_up()
                })),
        )
        .with(RosoutLayer)
        .try_init();
}

/// Forwards tracing events (INFO and above) to rosrust's logger, which
/// publishes them on /rosout.
struct RosoutLayer;

struct Fields(String);

impl tracing::field::Visit for Fields {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write as _;
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
    fn record_str(&mut self, field: &tracing::field::Field, value: &str) {
        use std::fmt::Write as _;
        if field.name() == "message" {
            self.0.push_str(value);
        } else {
            let _ = write!(self.0, " {}={value}", field.name());
        }
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RosoutLayer {
    fn on_event(
        &self,
        event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        if !ros_up() {
            return;
        }
        let level = match *event.metadata().level() {
            tracing::Level::ERROR => 8,
            tracing::Level::WARN => 4,
            tracing::Level::INFO => 2,
            _ => return,
        };
        let mut f = Fields(String::new());
        event.record(&mut f);
        rosrust::log(
            level,
            f.0,
            event.metadata().file().unwrap_or(""),
            event.metadata().line().unwrap_or(0),
        );
    }
}

/// A node's whole life: tracing, the master, `run`, the error logged, and
/// `rosrust::shutdown()` so the master forgets the node.
pub fn run_node(name: &str, run: impl FnOnce() -> Result<(), NodeError>) -> Result<(), NodeError> {
    init_tracing();
    raise_priority();
    init(name)?;
    let result = run();
    if let Err(e) = &result {
        tracing::error!("{name} stops: {e}");
    }
    // From here on logs go to stderr only: rosrust's shutdown drops the
    // /rosout publisher under its own lock and logs while doing so (with
    // the master gone, an error); forwarding that to /rosout would take
    // the same lock and hang the node for good.
    ROS_UP.store(false, std::sync::atomic::Ordering::Release);
    rosrust::shutdown();
    result
}

/// The control loop before other work on the computer: the highest
/// priority of the normal policy (nice -20), asked before rosrust starts
/// its threads so that they inherit it (their message delivery feeds the
/// loop). Needs root or CAP_SYS_NICE; refused, the node says so and keeps
/// the normal priority.
fn raise_priority() {
    if let Err(e) =
        thread_priority::set_current_thread_priority(thread_priority::ThreadPriority::Max)
    {
        tracing::warn!(error = ?e, "node keeps normal priority (needs CAP_SYS_NICE)");
    }
    raise_session_weight();
}

/// With autogroup scheduling (Debian's default) each session's processes
/// share one CPU weight, and nice ranks threads within a session only.
/// roslaunch and systemd start each node in a session of its own, where
/// it competes with any busy session as an equal: measured beside two
/// busy threads, usv_node's threads waited 5.5 ms a slice (0.03 ms for the
/// nodes at nice -20 in the busy session). A node leading its own session
/// raises that session's weight; one that shares a session (`rosrun` from
/// a shell) leaves the others' alone.
fn raise_session_weight() {
    let leads_session = std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| session_of_stat(&s))
        .is_some_and(|sid| sid == std::process::id());
    if !leads_session {
        return;
    }
    match std::fs::write("/proc/self/autogroup", "-20") {
        Ok(()) => tracing::debug!("session's autogroup at nice -20"),
        // No autogroup in this kernel, or no CAP_SYS_NICE.
        Err(e) => tracing::debug!(error = %e, "session's autogroup weight left as it is"),
    }
}

/// The session id in `/proc/PID/stat` (the sixth field; the command name
/// before it, in parentheses, may hold spaces and parentheses).
fn session_of_stat(stat: &str) -> Option<u32> {
    let after_name = &stat[stat.rfind(')')? + 1..];
    after_name.split_whitespace().nth(3)?.parse().ok()
}

/// The process exit code for a node's result (the error on stderr).
pub fn exit_code(name: &str, r: Result<(), NodeError>) -> std::process::ExitCode {
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Locks a mutex whose data stays consistent even if a holder panicked
/// (every update under these locks is a single assignment or push).
pub fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

/// Connects to the master, retrying (with a log line every few seconds)
/// until one answers. Bad command-line arguments (a `_param:=` that is not
/// YAML, a name that does not resolve) are an error, not a reason to wait.
pub fn init(default_name: &str) -> Result<(), NodeError> {
    let master =
        std::env::var("ROS_MASTER_URI").unwrap_or_else(|_| "http://localhost:11311/".into());
    catch_stop_signals()?;
    let mut attempt: u32 = 0;
    loop {
        if STOP.load(std::sync::atomic::Ordering::Acquire) {
            return Err(NodeError::Ros(format!(
                "stopped while waiting for the ROS master at {master}"
            )));
        }
        match rosrust::try_init_with_options(default_name, false) {
            Ok(()) => {
                ROS_UP.store(true, std::sync::atomic::Ordering::Release);
                if attempt > 0 {
                    tracing::info!(%master, attempts = attempt + 1, "ROS master answered");
                }
                return Ok(());
            }
            Err(e)
                if matches!(
                    e.kind(),
                    rosrust::error::ErrorKind::BadYamlData(_)
                        | rosrust::error::ErrorKind::CannotResolveName(_)
                        | rosrust::error::ErrorKind::Naming(_)
                        | rosrust::error::ErrorKind::MultipleInitialization
                ) =>
            {
                return Err(NodeError::Ros(format!("cannot start the node: {e}")));
            }
            Err(e) => {
                if attempt.is_multiple_of(10) {
                    tracing::warn!(%master, error = %e, "no ROS master yet; retrying every 0.5 s");
                }
                attempt = attempt.saturating_add(1);
                std::thread::sleep(Duration::from_millis(500));
            }
        }
    }
}

/// The nodes' clock (simulated ROS time is not used).
pub use crate::clock::WallClock;

fn param_raw<T: serde::de::DeserializeOwned>(name: &str) -> Result<Option<T>, NodeError> {
    let Some(p) = rosrust::param(name) else {
        return Err(NodeError::Param {
            name: name.into(),
            why: "not a valid parameter name".into(),
        });
    };
    if !p.exists().unwrap_or(false) {
        return Ok(None);
    }
    p.get::<T>().map(Some).map_err(|e| NodeError::Param {
        name: name.into(),
        why: format!("wrong type: {e}"),
    })
}

/// A float parameter within `[lo, hi]`, or `default` when unset.
pub fn param_f64(name: &str, default: f64, lo: f64, hi: f64) -> Result<f64, NodeError> {
    Ok(param_f64_opt(name, lo, hi)?.unwrap_or(default))
}

/// A float parameter within `[lo, hi]`, `None` when unset.
pub fn param_f64_opt(name: &str, lo: f64, hi: f64) -> Result<Option<f64>, NodeError> {
    // Integers are accepted where floats are expected (`_rate:=100`).
    let v = match param_raw::<f64>(name) {
        Ok(v) => v,
        Err(_) => param_raw::<i32>(name)?.map(f64::from),
    };
    match v {
        Some(v) if !(v.is_finite() && (lo..=hi).contains(&v)) => Err(NodeError::Param {
            name: name.into(),
            why: format!("{v} is outside [{lo}, {hi}]"),
        }),
        v => Ok(v),
    }
}

pub fn param_string(name: &str, default: &str) -> Result<String, NodeError> {
    Ok(param_raw::<String>(name)?.unwrap_or_else(|| default.to_owned()))
}

pub fn param_bool(name: &str, default: bool) -> Result<bool, NodeError> {
    Ok(param_raw::<bool>(name)?.unwrap_or(default))
}

/// A `[lat, lon]` or `[lat, lon, alt]` parameter, if set.
pub fn param_position(name: &str) -> Result<Option<GeodeticPosition>, NodeError> {
    match param_raw::<Vec<f64>>(name)? {
        Some(v) => position_of(name, &v).map(Some),
        None => Ok(None),
    }
}

/// `~config`: a TOML file (else the built-in defaults).
pub fn load_config() -> Result<Config, NodeError> {
    match param_raw::<String>("~config")? {
        Some(p) if !p.is_empty() => {
            let c = Config::load(&PathBuf::from(&p))?;
            tracing::info!(file = %p, "config loaded");
            Ok(c)
        }
        _ => Ok(Config::default()),
    }
}

/// The shared datum parameter every node agrees on.
pub const SHARED_DATUM: &str = "/tether_team/datum";

/// `[lat, lon]` or `[lat, lon, alt]` (degrees, m) as a position.
pub fn position_of(name: &str, v: &[f64]) -> Result<GeodeticPosition, NodeError> {
    let bad = |why: &str| NodeError::Param {
        name: name.into(),
        why: why.into(),
    };
    match v.len() {
        2 | 3 => GeodeticPosition::from_slice(v)
            .ok_or_else(|| bad("latitude must be in [-90, 90], longitude in [-180, 180]")),
        _ => Err(bad("expected [lat, lon] or [lat, lon, alt] in degrees")),
    }
}

/// `~datum`, else the shared `/tether_team/datum`, else `None` (the caller
/// takes the first fix and publishes it as the shared datum).
pub fn datum() -> Result<Option<GeodeticPosition>, NodeError> {
    for name in ["~datum", SHARED_DATUM] {
        if let Some(p) = param_position(name)? {
            return Ok(Some(p));
        }
    }
    Ok(None)
}

pub fn publish_shared_datum(p: &GeodeticPosition) {
    if let Some(param) = rosrust::param(SHARED_DATUM) {
        if let Err(e) = param.set(&vec![p.latitude_deg, p.longitude_deg, p.altitude_m]) {
            tracing::warn!(error = %e, "cannot set {SHARED_DATUM}");
        }
    }
}

/// Watches the ROS master from a thread of its own (its XML-RPC calls may
/// block while the master is down). rosrust cannot register again with a
/// master that restarted, so a node whose master no longer knows it must
/// exit and be restarted by its supervisor (roslaunch `respawn`, systemd).
/// A master that is merely unreachable is logged: the existing connections
/// still carry the data.
#[derive(Debug, Clone)]
pub struct MasterWatch {
    lost: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

/// How often the master is asked.
const MASTER_POLL: Duration = Duration::from_secs(1);

impl MasterWatch {
    pub fn start() -> MasterWatch {
        let lost = std::sync::Arc::new(std::sync::Mutex::new(None));
        let w = MasterWatch { lost: lost.clone() };
        let me = rosrust::name();
        let spawned = std::thread::Builder::new()
            .name("master-watch".into())
            .spawn(move || watch_master(&me, &lost));
        if let Err(e) = spawned {
            tracing::error!(error = %e, "cannot watch the ROS master");
        }
        w
    }

    /// Why the node must exit, once the master has forgotten it.
    pub fn restarted(&self) -> Option<String> {
        lock(&self.lost).clone()
    }
}

fn knows(state: &rosrust::api::SystemState, me: &str) -> bool {
    state
        .publishers
        .iter()
        .chain(&state.subscribers)
        .chain(&state.services)
        .any(|t| t.connections.iter().any(|c| c == me))
}

fn watch_master(me: &str, lost: &std::sync::Mutex<Option<String>>) {
    let mut unreachable_since: Option<std::time::Instant> = None;
    while running() {
        std::thread::sleep(MASTER_POLL);
        match rosrust::state() {
            Ok(s) if knows(&s, me) => {
                if unreachable_since.take().is_some() {
                    tracing::info!("ROS master reachable again");
                }
            }
            Ok(_) => {
                let why = format!(
                    "the ROS master no longer knows {me}: it restarted, and rosrust cannot register again; exiting so that the supervisor restarts the node"
                );
                tracing::error!("{why}");
                *lock(lost) = Some(why);
                return;
            }
            Err(e) => {
                if unreachable_since.is_none() {
                    tracing::warn!(error = %e, "ROS master unreachable; existing connections still carry data");
                    unreachable_since = Some(std::time::Instant::now());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::session_of_stat;

    #[test]
    fn the_session_is_read_past_a_name_with_spaces_and_parentheses() {
        let stat = "4242 (usv (node) x) S 4200 4242 4241 0 -1 4194560 112 0";
        assert_eq!(session_of_stat(stat), Some(4241));
        assert_eq!(session_of_stat("4242 (cut"), None);
        let own = std::fs::read_to_string("/proc/self/stat").expect("procfs");
        assert!(session_of_stat(&own).is_some());
    }
}
