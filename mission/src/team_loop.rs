//! The team loop on the `hal` traits: MPC at 10 Hz, UAV setpoints at 20 Hz
//! ([`Commander`]), the USV reference controller at 100 Hz ([`UsvFollower`]).
//! In one process [`TeamLoop`] runs both; on the vessel they are two ROS
//! nodes joined by the USV plan. Call `tick` every 10 ms with the injected
//! clock's time; nothing here sleeps or panics.

use config::{BoatStation, Config};
use hal::{EnuPoint, TeamState, UavKinematics, UavState};
use hal::{
    Error as _, ErrorKind, ThrustCommand, Timestamp, Uav, UavMode, UavSetpoint, UsvThrusters,
};
use team_mpc::{MpcOutput, ReferencePoint, TeamMpc};

use crate::path::{Reference, ReferenceSample};
use crate::path_integral::{PathIntegral, PathIntegralSettings};
use crate::progress::{Phase, Progress};
use crate::usv_control::{sample_plan, UsvControlGains, UsvController};
use team_mpc::UsvWaypoint;

/// Which robots pull the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Team,
    /// The paper's single-robot baseline: the USV tows alone.
    UsvOnly,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Team => "team",
            Mode::UsvOnly => "usv-only",
        }
    }

    /// The inverse of [`Mode::name`].
    pub fn from_name(name: &str) -> Option<Mode> {
        [Mode::Team, Mode::UsvOnly]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// Something the loop did that the log should show.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    OffboardRequested,
    /// The vehicle reports OFFBOARD (its heartbeat): the UAV flies the plan.
    OffboardConfirmed,
    OffboardRefused(String),
    /// The UAV was lost or released; the team goes on as USV-only.
    DegradedToUsvOnly(String),
    /// The UAV's link came back and stayed up: the team is whole again.
    Rejoined,
    MpcRefused(String),
    ThrustRefused(String),
    /// No state to control on: thrust 0, the UAV told to hold.
    Stopped(String),
    /// A state again after a stop: the mission goes on.
    Resumed,
    /// The UAV's line dragged it: it gives way (towards the object, up)
    /// instead of tracking the plan (`uav_yield`).
    UavYielded(String),
    /// The line calm again: the UAV back on the plan.
    UavYieldEnded,
    /// The object brought to its path: the reference at full speed.
    Captured,
    Finished,
}

/// What one commander tick did.
#[derive(Debug, Clone)]
pub struct CommanderReport {
    pub mission_time_s: f64,
    /// Where along the path the reference is, s at the path's speed.
    pub reference_time_s: f64,
    pub phase: Phase,
    pub reference: ReferenceSample,
    /// Set on the ticks where the MPC ran.
    pub mpc_ran: bool,
    pub uav_setpoint: Option<UavSetpoint>,
    pub mode: Mode,
    pub events: Vec<Event>,
    pub done: bool,
    /// The state the commander used (with the UAV's own estimate).
    pub state: TeamState,
}

/// Writes a tick's plan to the run's log: the MPC's status and the boat's
/// planned track (waypoint times are seconds after the tick).
pub fn log_plan(
    log: &mut record::RunLog,
    t_ns: u64,
    mode: Mode,
    plan: &MpcOutput,
) -> Result<(), record::LogError> {
    let status = record::MpcRecord {
        mode: mode.name(),
        status: format!("{:?}", plan.status),
        solver_status: plan.solver_status,
        iterations: plan.iterations,
        solve_time_us: plan.solve_time_us,
        max_slack: plan.max_slack,
    };
    let track = plan.usv_trajectory.iter().map(|w| {
        let at = t_ns.saturating_add(Timestamp::from_secs_f64(w.t_s).as_nanos());
        (at, [w.position.x, w.position.y, w.position.z], w.yaw_rad)
    });
    log.mpc(t_ns, &status, track)
}

/// What one tick of the whole loop did.
#[derive(Debug, Clone)]
pub struct TickReport {
    pub mission_time_s: f64,
    pub reference: ReferenceSample,
    /// Set on the ticks where the MPC ran.
    pub mpc_ran: bool,
    pub thrust: ThrustCommand,
    pub uav_setpoint: Option<UavSetpoint>,
    pub mode: Mode,
    pub events: Vec<Event>,
    pub done: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum UavPhase {
    /// Streaming hold setpoints before asking for OFFBOARD (PX4 needs > 1 s).
    Streaming {
        since: Timestamp,
        hold: hal::EnuPoint,
    },
    /// OFFBOARD asked for at `asked` (the `tries`-th time), not yet in the
    /// vehicle's heartbeat; the plan streams meanwhile.
    Entering {
        asked: Timestamp,
        tries: u8,
    },
    Offboard,
    Gone,
}

const UAV_PERIOD_NS: u64 = 50_000_000;
const STREAM_BEFORE_OFFBOARD_NS: u64 = 1_500_000_000;
/// How long OFFBOARD may take to show in the vehicle's 1 Hz heartbeat
/// before it is asked again: two heartbeats and a half, as the link's
/// heartbeat time-out.
const CONFIRM_OFFBOARD_NS: u128 = 2_500_000_000;
/// OFFBOARD asked for this many times, then the boat goes on alone.
const OFFBOARD_TRIES: u8 = 3;

/// The MPC and the UAV: plans for both robots, setpoints to the UAV.
pub struct Commander {
    cfg: Config,
    mode: Mode,
    mpc: TeamMpc,
    reference: Reference,
    progress: Progress,
    path_integral: PathIntegral,
    plan: Option<(Timestamp, MpcOutput)>,
    /// The last setpoint sent was held at the UAV's floor.
    uav_at_floor: bool,
    uav_yield: crate::uav_yield::UavYield,
    start: Option<Timestamp>,
    next_mpc: Timestamp,
    /// The MPC's period (`mpc.dt_s`), ns.
    mpc_period_ns: u64,
    next_uav: Timestamp,
    uav_phase: Option<UavPhase>,
    refs: Vec<ReferencePoint>,
    finished: bool,
    stopped: bool,
    /// Degraded by a lost link (not a pilot or a battery): the UAV may rejoin.
    may_rejoin: bool,
    /// The last OFFBOARD refusal the request itself gave (the vehicle's
    /// own word, `Uav::last_refusal`, is preferred).
    refusal: Option<String>,
    /// Since when the lost UAV has answered without a break, and the hold
    /// streamed to it meanwhile.
    answering: Option<(Timestamp, EnuPoint)>,
    /// Since when it has been back in OFFBOARD by itself.
    back_since: Option<Timestamp>,
    /// We put the UAV in Hold (a stop): OFFBOARD is asked back only while
    /// it is still in that Hold, never from whoever took it since.
    asked_hold: bool,
}

/// A tick this much before a task's time still runs it: half the 10 ms
/// tick, so that a wall-clock loop's jitter does not push a 50 ms stream
/// to 60 ms.
const EARLY_NS: u64 = 5_000_000;

/// Whether a periodic task is due at `now`; its next time stays on its
/// grid (`next + period`) unless the loop fell a whole period behind.
fn due(next: &mut Timestamp, now: Timestamp, period_ns: u64) -> bool {
    let (t, n) = (now.as_nanos(), next.as_nanos());
    if t.saturating_add(EARLY_NS) < n {
        return false;
    }
    let grid = n.saturating_add(period_ns);
    *next = Timestamp::from_nanos(if grid > t {
        grid
    } else {
        t.saturating_add(period_ns)
    });
    true
}

/// A lost UAV must answer this long before it is flown again.
const REJOIN_AFTER_NS: u128 = 2_000_000_000;

impl std::fmt::Debug for Commander {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Commander")
            .field("mode", &self.mode)
            .field("mpc", &self.mpc)
            .finish_non_exhaustive()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("MPC set-up: {0}")]
    Mpc(#[from] team_mpc::MpcError),
}

impl Commander {
    pub fn new(cfg: &Config, mode: Mode, reference: Reference) -> Result<Commander, LoopError> {
        let mpc = TeamMpc::new(cfg, mode == Mode::Team)?;
        let band = mpc.altitude_band_m();
        Ok(Commander {
            uav_yield: crate::uav_yield::UavYield::new(
                crate::uav_yield::YieldSettings::from_config(cfg, band),
            ),
            cfg: cfg.clone(),
            mode,
            refs: Vec::with_capacity(mpc.horizon()),
            mpc,
            progress: Progress::new(&cfg.mpc.capture),
            path_integral: PathIntegral::new(PathIntegralSettings::from_config(&cfg.mpc)),
            reference,
            plan: None,
            uav_at_floor: false,
            start: None,
            next_mpc: Timestamp::ZERO,
            mpc_period_ns: Timestamp::from_secs_f64(cfg.mpc.dt_s).as_nanos(),
            next_uav: Timestamp::ZERO,
            uav_phase: None,
            finished: false,
            stopped: false,
            may_rejoin: false,
            refusal: None,
            answering: None,
            back_since: None,
            asked_hold: false,
        })
    }

    /// Starts the mission clock at `t` (else at the first tick).
    pub fn start_clock(&mut self, t: Timestamp) {
        self.start.get_or_insert(t);
    }

    /// A tick without a state to control on (the estimators have none): no
    /// plan, so the boat's thrust goes to 0, and the UAV is told to hold once.
    /// The mission clock runs on; the next [`Commander::tick`] resumes, and
    /// the UAV streams and asks for OFFBOARD again before it is flown.
    pub fn stop_tick<U: Uav>(
        &mut self,
        now: Timestamp,
        why: &str,
        uav: Option<&mut U>,
    ) -> CommanderReport {
        let mut events = Vec::new();
        let start = *self.start.get_or_insert(now);
        let t = now.saturating_since(start).as_secs_f64();
        if !self.stopped {
            self.stopped = true;
            tracing::error!(reason = why, t, "no state: thrust 0, UAV holding");
            events.push(Event::Stopped(why.to_string()));
            self.plan = None;
            if self.mode == Mode::Team {
                if let Some(u) = uav {
                    match u.hold() {
                        Ok(()) => self.asked_hold = true,
                        Err(e) => tracing::warn!(error = %e, "UAV hold refused"),
                    }
                }
                if self.uav_phase != Some(UavPhase::Gone) {
                    self.uav_phase = None;
                }
            }
        }
        self.advance_reference(t, None, &mut events);
        self.report(t, false, None, events, TeamState::default())
    }

    /// The reference's progress to mission time `t`, with the object where
    /// the state puts it (`None`: unknown, the reference waits).
    fn advance_reference(
        &mut self,
        t: f64,
        object: Option<hal::EnuPoint>,
        events: &mut Vec<Event>,
    ) {
        if let Some(Phase::Tracking) = self.progress.update(t, object, &self.reference) {
            tracing::info!(t, "object on its path: the reference at full speed");
            events.push(Event::Captured);
        }
    }

    /// The tick's report; says `Finished` once, at the end of the path.
    fn report(
        &mut self,
        t: f64,
        mpc_ran: bool,
        uav_setpoint: Option<UavSetpoint>,
        mut events: Vec<Event>,
        state: TeamState,
    ) -> CommanderReport {
        let tau = self.progress.tau();
        let done = tau >= self.reference.duration_s();
        if done && !self.finished {
            self.finished = true;
            events.push(Event::Finished);
        }
        CommanderReport {
            mission_time_s: t,
            reference_time_s: tau,
            phase: self.progress.phase(),
            reference: self.progress.now(&self.reference),
            mpc_ran,
            uav_setpoint,
            mode: self.mode,
            events,
            done,
            state,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn mpc(&self) -> &TeamMpc {
        &self.mpc
    }
    /// The latest plan and when it was made.
    pub fn plan(&self) -> Option<&(Timestamp, MpcOutput)> {
        self.plan.as_ref()
    }
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// `rejoin`: the cause was the link alone, so the UAV may come back when
    /// it answers again. A pilot's takeover or a low battery is final.
    fn degrade(&mut self, why: String, rejoin: bool, events: &mut Vec<Event>) {
        if self.mode == Mode::UsvOnly {
            return;
        }
        tracing::warn!(reason = %why, rejoin, "UAV lost: the team goes on as USV-only");
        match TeamMpc::new(&self.cfg, false) {
            Ok(m) => {
                self.mpc = m;
                self.mode = Mode::UsvOnly;
                self.plan = None;
                self.uav_phase = Some(UavPhase::Gone);
                self.may_rejoin = rejoin;
                self.answering = None;
                self.back_since = None;
                events.push(Event::DegradedToUsvOnly(why));
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot build the USV-only MPC; keeping the team MPC")
            }
        }
    }

    /// After a lost link, or the vehicle out of OFFBOARD by itself: while
    /// the UAV answers, armed and flying, a hold where it was when it
    /// answered streams, so that PX4 ends its offboard-loss failsafe on its
    /// own (PX4 main: back to OFFBOARD when the signal is). OFFBOARD is never
    /// asked for here: a vehicle that does not come back by itself is its
    /// operator's. Back in OFFBOARD for [`REJOIN_AFTER_NS`], the team MPC
    /// comes back; returns the UAV's state then.
    fn try_rejoin<U: Uav>(
        &mut self,
        now: Timestamp,
        uav: Option<&mut U>,
        events: &mut Vec<Event>,
    ) -> Option<UavKinematics> {
        let u = uav?;
        match u.state() {
            Ok(s) if s.armed && !s.landed => {
                let (_, hold) = *self.answering.get_or_insert((now, s.position));
                match u.send_setpoint(&UavSetpoint::hold_at(hold)) {
                    Ok(()) => {}
                    Err(e) if e.kind() == ErrorKind::LinkLost => self.answering = None,
                    Err(e) => {
                        tracing::warn!(error = %e, "the lost UAV refuses setpoints: it stays out");
                        self.may_rejoin = false;
                    }
                }
                if s.mode != UavMode::Offboard {
                    self.back_since = None;
                    return None;
                }
                let since = *self.back_since.get_or_insert(now);
                if now.saturating_since(since).as_nanos() < REJOIN_AFTER_NS {
                    return None;
                }
                self.rejoin(now, &s, events)
            }
            Ok(_) => {
                self.answering = None;
                self.back_since = None;
                None
            }
            Err(e) if matches!(e.kind(), ErrorKind::LinkLost | ErrorKind::NotReady) => {
                self.answering = None;
                self.back_since = None;
                None
            }
            Err(e) => {
                tracing::warn!(error = %e, "the lost UAV answers with an error: it stays out");
                self.may_rejoin = false;
                None
            }
        }
    }

    /// The team whole again, the UAV already in OFFBOARD.
    fn rejoin(
        &mut self,
        now: Timestamp,
        s: &UavState,
        events: &mut Vec<Event>,
    ) -> Option<UavKinematics> {
        match TeamMpc::new(&self.cfg, true) {
            Ok(m) => {
                tracing::info!("UAV back in OFFBOARD by itself: the team is whole");
                self.mpc = m;
                self.mode = Mode::Team;
                self.plan = None;
                self.uav_phase = Some(UavPhase::Offboard);
                self.may_rejoin = false;
                self.next_mpc = now;
                events.push(Event::Rejoined);
                Some(self.uav_now(s, now))
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot rebuild the team MPC; staying USV-only");
                self.may_rejoin = false;
                None
            }
        }
    }

    /// The UAV's kinematics at `now`: its state moved on at its velocity
    /// over its age and the link's latency (`estimation.uav_latency_s`), as
    /// the estimators predict the boat and the object to now.
    fn uav_now(&self, s: &UavState, now: Timestamp) -> UavKinematics {
        let age = now.saturating_since(s.stamp).as_secs_f64() + self.cfg.estimation.uav_latency_s;
        let v = s.velocity;
        UavKinematics {
            position: EnuPoint::new(
                s.position.x + v.x * age,
                s.position.y + v.y * age,
                s.position.z + v.z * age,
            ),
            velocity: v,
        }
    }

    /// The USV part of the latest plan, with when it was made.
    pub fn usv_plan(&self) -> Option<(Timestamp, &[UsvWaypoint])> {
        self.plan
            .as_ref()
            .map(|(at, p)| (*at, p.usv_trajectory.as_slice()))
    }

    /// One tick (every 10 ms, or at least every 50 ms for the UAV stream).
    /// `state` is the team's state with the USV and the object (its `uav`
    /// part is replaced by the UAV's own estimate).
    pub fn tick<U: Uav>(
        &mut self,
        now: Timestamp,
        state: &TeamState,
        mut uav: Option<&mut U>,
    ) -> CommanderReport {
        let mut events = Vec::new();
        let start = *self.start.get_or_insert(now);
        let t = now.saturating_since(start).as_secs_f64();
        self.advance_reference(t, Some(state.object_position), &mut events);
        let mut st = *state;
        if self.stopped {
            self.stopped = false;
            tracing::info!(t, "state back: resuming");
            events.push(Event::Resumed);
            self.next_mpc = now;
        }
        st.uav = self.uav_estimate(now, uav.as_deref_mut(), &mut events);
        // UAV, 20 Hz, before the MPC: the setpoint stream keeps its period
        // whatever the solve takes (the plan it samples is at most 0.1 s old).
        let mut uav_setpoint = None;
        if self.mode == Mode::Team && due(&mut self.next_uav, now, UAV_PERIOD_NS) {
            if let Some(u) = &mut uav {
                uav_setpoint = self.stream_uav(now, &st, &mut **u, &mut events);
            }
        }
        let mpc_ran =
            due(&mut self.next_mpc, now, self.mpc_period_ns) && self.run_mpc(now, &st, &mut events);
        self.report(t, mpc_ran, uav_setpoint, events, st)
    }

    /// The UAV's own estimate (`None` in usv-only), and the link's health:
    /// a failing UAV degrades the team, a lost one that answers again may rejoin.
    fn uav_estimate<U: Uav>(
        &mut self,
        now: Timestamp,
        uav: Option<&mut U>,
        events: &mut Vec<Event>,
    ) -> Option<UavKinematics> {
        let mut estimate = None;
        if self.mode == Mode::Team {
            match uav.map(|u| u.state()) {
                Some(Ok(s))
                    if self.uav_phase == Some(UavPhase::Offboard)
                        && s.mode != UavMode::Offboard =>
                {
                    // Not a pilot (the driver releases for those): PX4's
                    // failsafe, or an operator's Hold. Back only by itself.
                    let why = format!("the UAV left OFFBOARD for {:?} without our asking", s.mode);
                    self.degrade(why, true, events);
                }
                Some(Ok(s)) => estimate = Some(self.uav_now(&s, now)),
                Some(Err(e)) => {
                    // Lost, or without a position (its GNSS): it may come back.
                    let why = format!("UAV state: {e} ({})", e.kind());
                    let back = matches!(e.kind(), ErrorKind::LinkLost | ErrorKind::NotReady);
                    self.degrade(why, back, events);
                }
                None => self.degrade("no UAV given".into(), false, events),
            }
        } else if self.may_rejoin && due(&mut self.next_uav, now, UAV_PERIOD_NS) {
            estimate = self.try_rejoin(now, uav, events);
        }
        estimate.filter(|_| self.mode == Mode::Team)
    }

    /// One setpoint to the UAV (a hold while streaming before OFFBOARD,
    /// then the plan's point), and OFFBOARD asked for once streaming is long
    /// enough. Returns the setpoint sent.
    fn stream_uav<U: Uav>(
        &mut self,
        now: Timestamp,
        st: &TeamState,
        u: &mut U,
        events: &mut Vec<Event>,
    ) -> Option<UavSetpoint> {
        let phase = *self.uav_phase.get_or_insert(UavPhase::Streaming {
            since: now,
            hold: st.uav.map_or(hal::EnuPoint::origin(), |k| k.position),
        });
        // The plan's point for when the setpoint reaches the vehicle.
        let lands = now.saturating_add(std::time::Duration::from_secs_f64(
            u.uplink_delay_s().clamp(0.0, MAX_UPLINK_LEAD_S),
        ));
        let sp = match phase {
            UavPhase::Streaming { hold, .. } => Some(UavSetpoint::hold_at(hold)),
            UavPhase::Entering { .. } | UavPhase::Offboard => self
                .uav_setpoint_now(lands)
                .map(|sp| self.give_way(now, sp, st, events))
                .map(|sp| self.above_floor(sp)),
            UavPhase::Gone => None,
        };
        let mut sent = None;
        if let Some(sp) = sp {
            match u.send_setpoint(&sp) {
                Ok(()) => sent = Some(sp),
                Err(e) => {
                    let why = format!("UAV setpoint: {e} ({})", e.kind());
                    self.degrade(why, e.kind() == ErrorKind::LinkLost, events);
                }
            }
        }
        match phase {
            UavPhase::Streaming { since, .. }
                if now.saturating_since(since).as_nanos()
                    >= u128::from(STREAM_BEFORE_OFFBOARD_NS) =>
            {
                if std::mem::take(&mut self.asked_hold)
                    && u.state().is_ok_and(|s| s.mode != UavMode::Hold)
                {
                    let why =
                        "the UAV is no longer in the Hold we asked for: its operator has it".into();
                    self.degrade(why, false, events);
                } else {
                    self.ask_offboard(now, 1, u, events);
                }
            }
            UavPhase::Entering { asked, tries } => {
                self.confirm_offboard(now, asked, tries, u, events)
            }
            _ => {}
        }
        sent
    }

    /// Asks for OFFBOARD (the `tries`-th time). A refusal in the answer is
    /// handled as one in the heartbeat: asked again, then given up.
    fn ask_offboard<U: Uav>(
        &mut self,
        now: Timestamp,
        tries: u8,
        u: &mut U,
        events: &mut Vec<Event>,
    ) {
        match u.request_offboard() {
            Ok(()) => events.push(Event::OffboardRequested),
            Err(e) if matches!(e.kind(), ErrorKind::LinkLost | ErrorKind::Released) => {
                let why = format!("offboard: {e}");
                self.degrade(why, e.kind() == ErrorKind::LinkLost, events);
                return;
            }
            Err(e) => {
                tracing::warn!(error = %e, tries, "OFFBOARD refused");
                self.refusal = Some(e.to_string());
            }
        }
        self.uav_phase = Some(UavPhase::Entering { asked: now, tries });
    }

    /// OFFBOARD confirmed by the vehicle's own report, or asked again, or
    /// after [`OFFBOARD_TRIES`] given up: the boat goes on alone and the
    /// UAV stays with whoever has it (no rejoin).
    fn confirm_offboard<U: Uav>(
        &mut self,
        now: Timestamp,
        asked: Timestamp,
        tries: u8,
        u: &mut U,
        events: &mut Vec<Event>,
    ) {
        if u.state().is_ok_and(|s| s.mode == UavMode::Offboard) {
            self.uav_phase = Some(UavPhase::Offboard);
            self.refusal = None;
            events.push(Event::OffboardConfirmed);
            return;
        }
        if now.saturating_since(asked).as_nanos() < CONFIRM_OFFBOARD_NS {
            return;
        }
        if tries < OFFBOARD_TRIES {
            self.ask_offboard(now, tries + 1, u, events);
            return;
        }
        let reason = u
            .last_refusal()
            .or_else(|| self.refusal.take())
            .unwrap_or_else(|| "no OFFBOARD in its heartbeat".into());
        events.push(Event::OffboardRefused(reason.clone()));
        let why =
            format!("the UAV refused OFFBOARD {tries} times ({reason}): the boat goes on alone");
        self.degrade(why, false, events);
    }

    /// The MPC on the reference sampled at its stages; `true` if it ran.
    fn run_mpc(&mut self, now: Timestamp, st: &TeamState, events: &mut Vec<Event>) -> bool {
        self.refs.clear();
        let station = match self.mode {
            Mode::Team => self.cfg.mpc.station,
            Mode::UsvOnly => self.cfg.mpc.usv_only.station,
        };
        let now_ref = self.progress.now(&self.reference);
        let period = self.cfg.mpc.dt_s;
        self.path_integral
            .update(period, st.object_position, &now_ref);
        for &dt in self.mpc.stage_times() {
            let r = self.progress.ahead(&self.reference, dt);
            let (tau, rate) = self.progress.stage(dt);
            let aim = self.path_integral.shift(&r);
            let (boat, boat_v) = self.boat_station(station, tau);
            self.refs.push(ReferencePoint {
                position: r.position + aim,
                velocity: r.velocity,
                ahead: Some((boat + aim, boat_v * rate)),
            });
        }
        match self.mpc.solve(st, &self.refs) {
            Ok(out) => {
                match &mut self.plan {
                    Some((at, p)) => {
                        *at = now;
                        p.clone_from(out);
                    }
                    None => self.plan = Some((now, out.clone())),
                }
                true
            }
            Err(e) => {
                tracing::error!(error = %e, "MPC refused the tick; holding");
                events.push(Event::MpcRefused(e.to_string()));
                self.plan = None;
                false
            }
        }
    }

    /// The plan's setpoint, or the yield's while the line drags the UAV;
    /// each start and end logged and recorded.
    fn give_way(
        &mut self,
        now: Timestamp,
        sp: UavSetpoint,
        st: &TeamState,
        events: &mut Vec<Event>,
    ) -> UavSetpoint {
        use crate::uav_yield::YieldChange;
        let (sp, change) = self.uav_yield.apply(now, sp, st);
        match change {
            Some(YieldChange::Started(cause)) => {
                tracing::warn!(
                    ?cause,
                    "UAV dragged by its line: giving way towards the object, up"
                );
                events.push(Event::UavYielded(format!("{cause:?}")));
            }
            Some(YieldChange::Ended { lasted_s }) => {
                tracing::info!(lasted_s, "UAV's line calm: back on the plan");
                events.push(Event::UavYieldEnded);
            }
            None => {}
        }
        sp
    }

    /// The boat's place and velocity at reference time `t` (the reference
    /// at its path's speed).
    fn boat_station(&self, station: BoatStation, t: f64) -> (hal::EnuPoint, hal::EnuVector) {
        let l = self.cfg.tethers.usv.length_m - self.cfg.usv.tether_attach_x_m;
        let v = self.reference.speed_m_s.max(1e-3);
        match station {
            BoatStation::PathAhead => {
                let a = self.reference.at_extended(t + l / v);
                (a.position, a.velocity)
            }
            BoatStation::Tangent => {
                let at = |t: f64| {
                    let r = self.reference.at_extended(t);
                    let (s, c) = r.heading_rad.sin_cos();
                    r.position + hal::EnuVector::new(l * c, l * s, 0.0)
                };
                // Its velocity by central difference: on an arc the station
                // runs a wider circle, a little faster and turned out.
                let h = 0.05;
                let p = at(t);
                let d = at(t + h) - at((t - h).max(0.0));
                let span = t + h - (t - h).max(0.0);
                (p, d * (1.0 / span))
            }
        }
    }

    /// The setpoint raised to the UAV's floor when the plan goes under it:
    /// the MPC's altitude bound is soft, the water is not.
    fn above_floor(&mut self, mut sp: UavSetpoint) -> UavSetpoint {
        let floor = self.cfg.mpc.uav_floor_m;
        let under = sp.position.z < floor;
        // Logged once per spell: the plan leaves it only 0.2 m above.
        let spell = if self.uav_at_floor {
            sp.position.z < floor + FLOOR_HYSTERESIS_M
        } else {
            under
        };
        if spell != self.uav_at_floor {
            self.uav_at_floor = spell;
            if spell {
                tracing::warn!(
                    planned_z = sp.position.z,
                    floor,
                    "UAV setpoint under the floor: held at it"
                );
            } else {
                tracing::info!("UAV setpoint back above the floor");
            }
        }
        if under {
            sp.position.z = floor;
            sp.velocity = sp
                .velocity
                .map(|v| hal::EnuVector::new(v.x, v.y, v.z.max(0.0)));
            sp.acceleration = sp
                .acceleration
                .map(|a| hal::EnuVector::new(a.x, a.y, a.z.max(0.0)));
        }
        sp
    }

    /// The plan's UAV point for now: position, velocity and acceleration.
    fn uav_setpoint_now(&self, now: Timestamp) -> Option<UavSetpoint> {
        let (at, p) = self.plan.as_ref()?;
        let age = now.saturating_since(*at).as_secs_f64();
        let traj = &p.uav_trajectory;
        let first = traj.first()?;
        let (a, b, f) = if age <= first.t_s {
            // Between now-at-plan-time and the first waypoint: that waypoint.
            (first, first, 0.0)
        } else {
            match traj.iter().position(|w| w.t_s >= age) {
                Some(i) => {
                    let (a, b) = (&traj[i - 1], &traj[i]);
                    (
                        a,
                        b,
                        ((age - a.t_s) / (b.t_s - a.t_s).max(1e-9)).clamp(0.0, 1.0),
                    )
                }
                None => {
                    let l = traj.last()?;
                    (l, l, 0.0)
                }
            }
        };
        let lerp_p = |x: hal::EnuPoint, y: hal::EnuPoint| x + (y - x) * f;
        let lerp_v = |x: hal::EnuVector, y: hal::EnuVector| x + (y - x) * f;
        Some(UavSetpoint {
            position: lerp_p(a.position, b.position),
            velocity: Some(lerp_v(a.velocity, b.velocity)),
            acceleration: Some(b.acceleration),
            yaw_rad: None,
        })
    }
}

/// The longest lead given to a setpoint for its way to the vehicle, s (a
/// radio slower than this is a fault, not a delay to plan over).
const MAX_UPLINK_LEAD_S: f64 = 0.5;

/// How far above the UAV's floor a plan must come to end a spell at it, m.
const FLOOR_HYSTERESIS_M: f64 = 0.2;

/// The USV reference controller on a plan: the 100 Hz half of the loop.
#[derive(Debug, Clone)]
pub struct UsvFollower {
    usv: UsvController,
}

impl UsvFollower {
    pub fn new(cfg: &Config, gains: UsvControlGains) -> Self {
        UsvFollower {
            usv: UsvController::new(&cfg.usv, gains),
        }
    }

    /// Thrust at `now` for a plan made at `plan.0`; zero without a plan.
    pub fn command(
        &self,
        now: Timestamp,
        plan: Option<(Timestamp, &[UsvWaypoint])>,
        state: &hal::UsvState,
        limits: hal::ThrustLimits,
    ) -> ThrustCommand {
        let Some((at, p)) = plan else {
            return ThrustCommand::ZERO;
        };
        let age = now.saturating_since(at).as_secs_f64();
        sample_plan(p, age).map_or(ThrustCommand::ZERO, |sp| {
            self.usv.command(&sp, state, limits)
        })
    }
}

/// Commander and follower in one process (simulation, or one computer).
#[derive(Debug)]
pub struct TeamLoop {
    commander: Commander,
    follower: UsvFollower,
    /// Plans in flight to the follower when the link is slowed
    /// ([`TeamLoop::set_plan_delay`]): (made at, USV trajectory).
    in_flight: std::collections::VecDeque<(Timestamp, Vec<UsvWaypoint>)>,
    delivered: Option<(Timestamp, Vec<UsvWaypoint>)>,
    plan_delay: core::time::Duration,
}

impl TeamLoop {
    pub fn new(cfg: &Config, mode: Mode, reference: Reference) -> Result<TeamLoop, LoopError> {
        Ok(TeamLoop {
            commander: Commander::new(cfg, mode, reference)?,
            follower: UsvFollower::new(cfg, UsvControlGains::default()),
            in_flight: std::collections::VecDeque::new(),
            delivered: None,
            plan_delay: core::time::Duration::ZERO,
        })
    }

    /// Delivers each plan to the USV controller `delay` after it was made,
    /// as a slow link between commander and vessel would (fault injection and
    /// tests). The controller samples a plan at its true age, so a late plan
    /// is older, not wrong; one older than its horizon stops the boat.
    pub fn set_plan_delay(&mut self, delay: core::time::Duration) {
        if delay.is_zero() && !self.plan_delay.is_zero() {
            self.in_flight.clear();
            self.delivered = None;
        }
        self.plan_delay = delay;
    }

    /// Moves delayed plans along; call once per tick.
    fn deliver(&mut self, now: Timestamp, mpc_ran: bool) {
        if self.plan_delay.is_zero() {
            return;
        }
        if mpc_ran {
            if let Some((at, p)) = self.commander.usv_plan() {
                self.in_flight.push_back((at, p.to_vec()));
            }
        }
        while let Some((at, _)) = self.in_flight.front() {
            if now < at.saturating_add(self.plan_delay) {
                break;
            }
            self.delivered = self.in_flight.pop_front();
        }
    }

    pub fn commander(&self) -> &Commander {
        &self.commander
    }
    pub fn mode(&self) -> Mode {
        self.commander.mode()
    }
    pub fn mpc(&self) -> &TeamMpc {
        self.commander.mpc()
    }
    pub fn plan(&self) -> Option<&(Timestamp, MpcOutput)> {
        self.commander.plan()
    }
    pub fn reference(&self) -> &Reference {
        self.commander.reference()
    }

    /// Starts the mission clock at `t` (else at the first tick).
    pub fn start_clock(&mut self, t: Timestamp) {
        self.commander.start_clock(t);
    }

    /// A 10 ms tick without a state: see [`Commander::stop_tick`].
    pub fn stop_tick<T: UsvThrusters, U: Uav>(
        &mut self,
        now: Timestamp,
        why: &str,
        thrusters: &mut T,
        uav: Option<&mut U>,
    ) -> TickReport {
        let c = self.commander.stop_tick(now, why, uav);
        self.in_flight.clear();
        self.delivered = None;
        apply(c, ThrustCommand::ZERO, thrusters)
    }

    /// One 10 ms tick.
    pub fn tick<T: UsvThrusters, U: Uav>(
        &mut self,
        now: Timestamp,
        state: &TeamState,
        thrusters: &mut T,
        uav: Option<&mut U>,
    ) -> TickReport {
        let c = self.commander.tick(now, state, uav);
        self.deliver(now, c.mpc_ran);
        let plan = if self.plan_delay.is_zero() {
            self.commander.usv_plan()
        } else {
            self.delivered.as_ref().map(|(at, p)| (*at, p.as_slice()))
        };
        let thrust = self
            .follower
            .command(now, plan, &c.state.usv, thrusters.limits());
        apply(c, thrust, thrusters)
    }
}

/// Sends `thrust` and reports the tick; a refusal is logged and an event.
fn apply<T: UsvThrusters>(
    c: CommanderReport,
    thrust: ThrustCommand,
    thrusters: &mut T,
) -> TickReport {
    let mut events = c.events;
    if let Err(e) = thrusters.set_thrust(thrust) {
        tracing::error!(error = %e, "thrusters refused the command");
        events.push(Event::ThrustRefused(e.to_string()));
    }
    TickReport {
        mission_time_s: c.mission_time_s,
        reference: c.reference,
        mpc_ran: c.mpc_ran,
        thrust,
        uav_setpoint: c.uav_setpoint,
        mode: c.mode,
        events,
        done: c.done,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(t: u64) -> Timestamp {
        Timestamp::from_nanos(t * 1_000_000)
    }

    #[test]
    fn a_jittered_tick_keeps_the_stream_on_its_grid() {
        let mut next = Timestamp::ZERO;
        let mut fired = Vec::new();
        // A 10 ms loop whose ticks come up to 0.4 ms early or late.
        let jitter_us: [i64; 7] = [0, 300, -400, 400, -200, 100, -350];
        for k in 1..200i64 {
            let us = k * 10_000 + jitter_us[usize::try_from(k % 7).unwrap()];
            let t = Timestamp::from_nanos(u64::try_from(us * 1000).unwrap());
            if due(&mut next, t, 50_000_000) {
                fired.push(t.as_nanos() / 1_000_000);
            }
        }
        let periods: Vec<u64> = fired.windows(2).map(|w| w[1] - w[0]).collect();
        // The first fire comes at the first tick, then on the grid.
        assert!(
            periods.iter().skip(1).all(|p| (49..=51).contains(p)),
            "{periods:?}"
        );
        // Exact ticks fire exactly on the period; a stall resynchronises.
        let mut next = Timestamp::ZERO;
        assert!(due(&mut next, ms(0), 50_000_000));
        assert!(!due(&mut next, ms(40), 50_000_000));
        assert!(due(&mut next, ms(50), 50_000_000));
        assert!(due(&mut next, ms(500), 50_000_000));
        assert_eq!(next, ms(550), "no burst after a stall");
    }

    #[test]
    fn the_tangent_station_runs_the_tows_wider_circle() {
        let cfg = Config::default();
        let reference = Reference {
            path: crate::Mission::paper_circle().path,
            speed_m_s: 1.0,
        };
        let c = Commander::new(&cfg, Mode::UsvOnly, reference.clone()).unwrap();
        let l = cfg.tethers.usv.length_m - cfg.usv.tether_attach_x_m;
        let centre = hal::EnuPoint::new(0.0, 0.0, 0.0);
        let r = 20.0_f64;
        for t in [10.0, 40.0, 90.0] {
            let (p, v) = c.boat_station(BoatStation::Tangent, t);
            let radius = p.horizontal_distance(centre);
            assert!((radius - r.hypot(l)).abs() < 1e-6, "{radius}");
            // Its velocity: along its own circle, faster by its radius.
            let radial = (p - centre) * (1.0 / radius);
            assert!(v.dot(radial).abs() < 1e-3, "{v:?}");
            assert!((v.horizontal_norm() - r.hypot(l) / r).abs() < 1e-3, "{v:?}");
            // The path's own point is on the circle, a chord inside.
            let (a, _) = c.boat_station(BoatStation::PathAhead, t);
            assert!((a.horizontal_distance(centre) - r).abs() < 1e-6);
        }
    }

    /// A vehicle whose mode the test sets; OFFBOARD requests counted and
    /// flown only when `accepts`.
    struct Scripted {
        mode: UavMode,
        accepts: bool,
        asked: u32,
        setpoints: u32,
    }

    impl Scripted {
        fn new(mode: UavMode, accepts: bool) -> Self {
            Scripted {
                mode,
                accepts,
                asked: 0,
                setpoints: 0,
            }
        }
    }

    impl hal::ErrorType for Scripted {
        type Error = ErrorKind;
    }

    impl Uav for Scripted {
        fn state(&mut self) -> Result<UavState, ErrorKind> {
            Ok(UavState {
                stamp: Timestamp::ZERO,
                position: EnuPoint::new(-3.0, 0.0, 3.0),
                velocity: hal::EnuVector::new(0.0, 0.0, 0.0),
                yaw_rad: 0.0,
                armed: true,
                mode: self.mode,
                link: hal::UavLink::Up,
                landed: false,
                battery_fraction: None,
            })
        }
        fn arm(&mut self) -> Result<(), ErrorKind> {
            Ok(())
        }
        fn request_offboard(&mut self) -> Result<(), ErrorKind> {
            self.asked += 1;
            if self.accepts {
                self.mode = UavMode::Offboard;
            }
            Ok(())
        }
        fn send_setpoint(&mut self, _: &UavSetpoint) -> Result<(), ErrorKind> {
            self.setpoints += 1;
            Ok(())
        }
        fn hold(&mut self) -> Result<(), ErrorKind> {
            self.mode = UavMode::Hold;
            Ok(())
        }
        fn land(&mut self) -> Result<(), ErrorKind> {
            Ok(())
        }
        fn last_refusal(&mut self) -> Option<String> {
            (!self.accepts).then(|| {
                "TEMPORARILY_REJECTED: Switching to Offboard is currently not available".into()
            })
        }
    }

    fn team_on_a_line() -> (Commander, TeamState) {
        let cfg = Config::default();
        let reference = Reference {
            path: crate::Mission::paper_line().path,
            speed_m_s: 1.0,
        };
        let c = Commander::new(&cfg, Mode::Team, reference).unwrap();
        let st = TeamState {
            object_position: EnuPoint::new(0.0, 0.0, 0.0),
            object_velocity: hal::EnuVector::new(0.0, 0.0, 0.0),
            usv: hal::UsvState {
                position: EnuPoint::new(6.0, 0.0, 0.0),
                yaw_rad: 0.0,
                surge_m_s: 0.0,
                sway_m_s: 0.0,
                yaw_rate_rad_s: 0.0,
            },
            uav: Some(UavKinematics {
                position: EnuPoint::new(-3.0, 0.0, 3.0),
                velocity: hal::EnuVector::new(0.0, 0.0, 0.0),
            }),
            uav_line_m: None,
        };
        (c, st)
    }

    /// The loop's UAV side for `ticks` of 50 ms from `from_ms`: the state
    /// read (and a rejoin tried), then a setpoint when in team mode.
    fn fly(
        c: &mut Commander,
        st: &TeamState,
        u: &mut Scripted,
        from_ms: u64,
        ticks: u64,
    ) -> Vec<Event> {
        let mut events = Vec::new();
        for k in 0..ticks {
            let now = ms(from_ms + 50 * k);
            c.uav_estimate(now, Some(&mut *u), &mut events);
            if c.mode == Mode::Team {
                c.stream_uav(now, st, u, &mut events);
            }
        }
        events
    }

    #[test]
    fn an_offboard_never_in_the_heartbeat_is_asked_again_then_given_up() {
        let (mut c, st) = team_on_a_line();
        let mut u = Scripted::new(UavMode::Other, false);
        let events = fly(&mut c, &st, &mut u, 0, 300);
        // Asked after 1.5 s of stream, again after 2.5 s each: three times
        // by 6.5 s, given up at 9 s; nothing streamed after.
        assert_eq!(u.asked, 3);
        assert_eq!(c.mode, Mode::UsvOnly);
        let refused: Vec<_> = events
            .iter()
            .filter_map(|e| match e {
                Event::OffboardRefused(r) => Some(r.clone()),
                _ => None,
            })
            .collect();
        assert_eq!(refused.len(), 1, "{events:?}");
        assert!(
            refused[0].contains("currently not available"),
            "{refused:?}"
        );
        assert!(events.iter().any(
            |e| matches!(e, Event::DegradedToUsvOnly(w) if w.contains("refused OFFBOARD 3 times"))
        ));
        assert!(!c.may_rejoin, "a refusing UAV is not taken back");
        let sent = u.setpoints;
        fly(&mut c, &st, &mut u, 20_000, 40);
        assert_eq!(u.setpoints, sent, "nothing sent to it after");
    }

    /// Out of OFFBOARD into Hold by itself (PX4's failsafe on our lost
    /// uplink, or its operator): the boat goes on alone, a hold streams,
    /// and the team is whole again only once the vehicle is back in
    /// OFFBOARD by itself; OFFBOARD is never asked for again.
    #[test]
    fn a_uav_out_of_offboard_is_never_asked_back_and_rejoins_only_by_itself() {
        let (mut c, st) = team_on_a_line();
        let mut u = Scripted::new(UavMode::Other, true);
        fly(&mut c, &st, &mut u, 0, 60);
        assert_eq!((u.asked, c.mode), (1, Mode::Team));
        u.mode = UavMode::Hold;
        let events = fly(&mut c, &st, &mut u, 3_000, 200);
        assert_eq!(c.mode, Mode::UsvOnly, "{events:?}");
        assert!(events
            .iter()
            .any(|e| matches!(e, Event::DegradedToUsvOnly(w) if w.contains("left OFFBOARD"))));
        assert_eq!(u.asked, 1, "never asked back");
        let streamed = u.setpoints;
        // The vehicle back in OFFBOARD (PX4 main: with our setpoints): the
        // team again after 2 s of it, still without a request.
        u.mode = UavMode::Offboard;
        let events = fly(&mut c, &st, &mut u, 13_000, 60);
        assert!(u.setpoints > streamed);
        assert!(events.contains(&Event::Rejoined), "{events:?}");
        assert_eq!((u.asked, c.mode), (1, Mode::Team));
    }

    /// Stopped (the UAV put in Hold by us), then a person switched it to a
    /// manual mode: on resuming the loop does not take it back.
    #[test]
    fn after_our_hold_a_uav_someone_else_took_is_left_to_them() {
        let (mut c, st) = team_on_a_line();
        let mut u = Scripted::new(UavMode::Other, true);
        fly(&mut c, &st, &mut u, 0, 60);
        assert_eq!(u.asked, 1);
        c.stop_tick(ms(3_000), "vessel odometry lost", Some(&mut u));
        assert_eq!(u.mode, UavMode::Hold);
        u.mode = UavMode::Other;
        c.stopped = false;
        let events = fly(&mut c, &st, &mut u, 4_000, 100);
        assert_eq!(u.asked, 1, "{events:?}");
        assert_eq!(c.mode, Mode::UsvOnly);
        assert!(!c.may_rejoin);
    }

    #[test]
    fn a_setpoint_under_the_floor_is_held_at_it() {
        let cfg = Config::default();
        let reference = Reference {
            path: crate::Mission::paper_line().path,
            speed_m_s: 1.0,
        };
        let mut c = Commander::new(&cfg, Mode::Team, reference).unwrap();
        let down = UavSetpoint {
            position: hal::EnuPoint::new(1.0, 2.0, 0.4),
            velocity: Some(hal::EnuVector::new(0.5, 0.0, -1.0)),
            acceleration: Some(hal::EnuVector::new(0.0, 0.2, -2.0)),
            yaw_rad: None,
        };
        let sp = c.above_floor(down);
        assert_eq!(
            sp.position,
            hal::EnuPoint::new(1.0, 2.0, cfg.mpc.uav_floor_m)
        );
        assert_eq!(sp.velocity, Some(hal::EnuVector::new(0.5, 0.0, 0.0)));
        assert_eq!(sp.acceleration, Some(hal::EnuVector::new(0.0, 0.2, 0.0)));
        // Above it, untouched.
        let up = UavSetpoint {
            position: hal::EnuPoint::new(1.0, 2.0, 2.5),
            ..down
        };
        assert_eq!(c.above_floor(up), up);
    }
}
