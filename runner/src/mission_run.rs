//! One mission on the simulated world as a value: each [`MissionRun::step`]
//! is one 10 ms tick (faults, sensors, estimate, the team's tick, the
//! sample); [`MissionRun::finish`] makes the summary.

use config::Config;
use estimation::{Health, TeamEstimator, TeamEstimatorConfig, UsvSource};
use geodesy::LocalDatum;
use hal::{
    Clock, EnuPoint, Gnss, Imu, ObjectTracker, TeamState, Timestamp, Uav, UavParameters,
    UsvThrusters,
};
use mission::{Event, Mission, Mode, Reference, TeamLoop, TickReport};
use record::{Failure, RunLog, Sample, Summary, SummaryInfo, Topic};
use sim_backend::{Sim, SimClock, SimGnss, SimImu, SimThrusters, SimTracker};
use team_mpc::MpcStatus;

use crate::faults::FaultInjector;
use crate::run::{build_sim, team_state, truth_sample, RunError, RunOptions, RunResult};

/// Something that happened in a run; text only where it is logged.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEvent {
    FaultStarted(&'static str),
    FaultEnded(&'static str),
    /// What the estimate rests on now.
    Estimate {
        usv: UsvSource,
        object_held: bool,
    },
    /// No estimate (why, when the estimators said).
    EstimateLost(Option<String>),
    /// What the team loop did.
    Loop(Event),
    /// The world ended the run: a crash.
    Crash(sim_backend::Crash),
}

impl std::fmt::Display for RunEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunEvent::FaultStarted(n) => write!(f, "FaultStarted({n})"),
            RunEvent::FaultEnded(n) => write!(f, "FaultEnded({n})"),
            RunEvent::Estimate { usv, object_held } => {
                write!(
                    f,
                    "Estimate(usv: {usv:?}, object held by tether: {object_held})"
                )
            }
            RunEvent::EstimateLost(Some(why)) => write!(f, "EstimateLost({why})"),
            RunEvent::EstimateLost(None) => write!(f, "EstimateLost"),
            RunEvent::Loop(e) => write!(f, "{e:?}"),
            RunEvent::Crash(c) => write!(f, "Crash({c})"),
        }
    }
}

/// The estimators must have a state this soon after the start, s.
pub(crate) const START_TIMEOUT_S: f64 = 10.0;
const TICK_NS: u64 = 10_000_000;

/// Whether the run goes on after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    Continue,
    Done,
}

type Estimate = Result<(TeamState, Option<Health>), String>;

/// The simulated world's devices the loop drives.
struct Devices<U> {
    clock: SimClock,
    thrusters: SimThrusters,
    uav: Option<U>,
    gnss: SimGnss,
    imu: SimImu,
    tracker: SimTracker,
}

pub struct MissionRun<'m, U: Uav + UavParameters> {
    opts: RunOptions,
    mission: &'m Mission,
    cfg: Config,
    reference: Reference,
    sim: Sim,
    team: TeamLoop,
    dev: Devices<U>,
    log: Option<RunLog>,
    estimator: Option<TeamEstimator>,
    injector: FaultInjector,
    /// A UAV of the caller's (a real vehicle) instead of the world's.
    external_uav: bool,
    samples: Vec<Sample>,
    events: Vec<(f64, RunEvent)>,
    /// What ended the run as a failure.
    failure: Option<Failure>,
    nan: bool,
    had_state: bool,
    last_basis: Option<Option<(UsvSource, bool)>>,
    /// Sums of the estimates' squared errors (object, boat) and their count.
    est_err: (f64, f64, usize),
    mpc_period_ns: u64,
    /// Where the mission clock started, world time.
    start: Timestamp,
    limit_s: f64,
    wall: hal::Stopwatch,
}

impl<U: Uav + UavParameters> std::fmt::Debug for MissionRun<'_, U> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MissionRun")
            .field("mission", &self.mission.name)
            .finish_non_exhaustive()
    }
}

impl<'m, U: Uav + UavParameters> MissionRun<'m, U> {
    /// Sets the run up. `world_mode` decides whether the world holds a UAV;
    /// `make_uav` hands the loop its UAV device (the world's, or an
    /// external one, then `external_uav`).
    pub fn new(
        cfg: &Config,
        mission: &'m Mission,
        opts: &RunOptions,
        world_mode: Mode,
        make_uav: impl FnOnce(&Sim) -> Option<U>,
        external_uav: bool,
    ) -> Result<Self, RunError> {
        let wall = hal::Stopwatch::start();
        let (cfg, reference, sim) = build_sim(
            cfg,
            mission,
            world_mode,
            opts.seed,
            opts.disturbances,
            &opts.world,
        )?;
        if opts.ideal_state {
            // Ground truth for all: the UAV's own estimate too.
            sim.world().make_uav_estimate_exact();
        }
        let mut team = TeamLoop::new(&cfg, opts.mode, reference.clone())?;
        let clock = sim.clock();
        // Mission time is sim time: faults and disturbances are scheduled on it.
        let start = clock.now();
        team.start_clock(start);
        let mut uav = make_uav(&sim);
        if let Some(u) = uav.as_mut() {
            mission::px4_params::prepare(u, cfg.uav_link.px4_parameters)
                .map_err(|e| RunError::Uav(e.to_string()))?;
        }
        let dev = Devices {
            clock,
            thrusters: sim.thrusters(),
            uav,
            gnss: sim.gnss(),
            imu: sim.imu(),
            tracker: sim.tracker(),
        };
        let log = opts.log_path.as_deref().map(RunLog::create).transpose()?;
        // The simulated GNSS's datum is the world's origin: estimates land
        // in the world's frame and compare with ground truth directly.
        let datum = LocalDatum::from_config(&cfg.sensors.gnss.datum);
        let estimator = (!opts.ideal_state)
            .then(|| TeamEstimator::new(TeamEstimatorConfig::from_config(&cfg), Some(datum)));
        let faults = if opts.disturbances {
            &mission.faults[..]
        } else {
            &[]
        };
        Ok(MissionRun {
            injector: FaultInjector::new(faults, external_uav),
            mpc_period_ns: Timestamp::from_secs_f64(cfg.mpc.dt_s).as_nanos(),
            limit_s: reference.duration_s() + 120.0,
            start,
            opts: opts.clone(),
            mission,
            cfg,
            reference,
            sim,
            team,
            dev,
            log,
            estimator,
            external_uav,
            samples: Vec::new(),
            events: Vec::new(),
            failure: None,
            nan: false,
            had_state: false,
            last_basis: None,
            est_err: (0.0, 0.0, 0),
            wall,
        })
    }

    /// The controller's configuration (the world's is the world's own).
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// One 10 ms tick.
    pub fn step(&mut self) -> Result<Step, RunError> {
        let now = self.dev.clock.now();
        // Every line logged in the tick carries the simulated time (at
        // error level: on whatever the filter lets through).
        let t_cs = now.as_nanos() / 10_000_000;
        let _tick = tracing::error_span!("sim", t_s = t_cs as f64 / 100.0).entered();
        if self.crashed()? {
            return Ok(Step::Done);
        }
        let mut events = self.apply_faults(now);
        self.read_sensors()?;
        let truth = team_state(&self.sim.world());
        if !finite(&truth) {
            tracing::error!(t = now.as_secs_f64(), "non-finite world state: run stopped");
            self.nan = true;
            self.failure = Some(Failure {
                cause: crate::run::WORLD_NOT_FINITE.into(),
                t_s: now.as_secs_f64(),
                detail: "the world's state went non-finite".into(),
            });
            return Ok(Step::Done);
        }
        let estimate = self.estimate(now, truth, &mut events);
        let report = match &estimate {
            Ok((state, _)) => {
                self.had_state = true;
                let (t, u) = (&mut self.dev.thrusters, self.dev.uav.as_mut());
                self.team.tick(now, state, t, u)
            }
            Err(why) if !self.had_state => return self.wait_for_state(now, why),
            Err(why) => {
                let (t, u) = (&mut self.dev.thrusters, self.dev.uav.as_mut());
                self.team.stop_tick(now, why, t, u)
            }
        };
        events.extend(report.events.iter().cloned().map(RunEvent::Loop));
        self.record(now, &report, events, &estimate)?;
        if report.done || report.mission_time_s > self.limit_s {
            return Ok(Step::Done);
        }
        self.advance(now, report.mission_time_s);
        Ok(Step::Continue)
    }

    /// Whether the world has crashed: then the run ends here, the crash an
    /// event and the last sample the world at the crash.
    fn crashed(&mut self) -> Result<bool, RunError> {
        let Some((crash, at)) = self.sim.world().crash() else {
            return Ok(false);
        };
        let t_s = at.saturating_since(self.start).as_secs_f64();
        let event = RunEvent::Crash(crash);
        tracing::error!(t = at.as_secs_f64(), "{event}: run ended");
        if let Some(l) = self.log.as_mut() {
            l.event(at.as_nanos(), &event.to_string())?;
        }
        self.events.push((t_s, event));
        // The reference the loop last reported (it may wait for the object).
        let r = self
            .samples
            .last()
            .map_or(self.reference.at(0.0).position, |s| {
                hal::EnuPoint::new(s.reference[0], s.reference[1], 0.0)
            });
        let last = truth_sample(&self.sim.world(), t_s, r);
        self.samples.push(last);
        self.failure = Some(crate::run::failure_of(crash, t_s));
        Ok(true)
    }

    /// Before the first state the mission has not begun: the estimators
    /// wait for their first readings, the boat idles.
    fn wait_for_state(&mut self, now: Timestamp, why: &str) -> Result<Step, RunError> {
        if now.as_secs_f64() > START_TIMEOUT_S {
            return Err(RunError::NoState(why.to_owned()));
        }
        if let Err(e) = self.dev.thrusters.set_thrust(hal::ThrustCommand::ZERO) {
            tracing::error!(error = %e, "thrusters refused 0");
        }
        let t_ns = now.as_nanos();
        self.sim
            .world()
            .advance_to(Timestamp::from_nanos(t_ns + TICK_NS));
        Ok(Step::Continue)
    }

    fn advance(&mut self, now: Timestamp, mission_time_s: f64) {
        let t_ns = now.as_nanos();
        if let Some(p) = &self.opts.progress {
            if t_ns.is_multiple_of(1_000_000_000) {
                p((mission_time_s / self.reference.duration_s().max(1e-9)).min(1.0));
            }
        }
        self.sim
            .world()
            .advance_to(Timestamp::from_nanos(t_ns + TICK_NS));
        if self.opts.realtime {
            let due = std::time::Duration::from_nanos(t_ns + TICK_NS);
            if let Some(d) = due.checked_sub(self.wall.elapsed()) {
                std::thread::sleep(d);
            }
        }
    }

    fn apply_faults(&mut self, now: Timestamp) -> Vec<RunEvent> {
        let t = now.as_secs_f64();
        let changes = self
            .injector
            .apply(t, &mut self.sim.world(), Some(&mut self.team));
        changes
            .into_iter()
            .map(|c| {
                let verb = if c.started { "started" } else { "ended" };
                tracing::warn!(fault = c.name, t, "fault {verb}");
                if c.started {
                    RunEvent::FaultStarted(c.name)
                } else {
                    RunEvent::FaultEnded(c.name)
                }
            })
            .collect()
    }

    /// The sensors' readings into the log and the estimators, before the
    /// state is asked for.
    fn read_sensors(&mut self) -> Result<(), RunError> {
        while let Ok(Some(f)) = self.dev.gnss.poll_fix() {
            if let Some(e) = self.estimator.as_mut() {
                e.gnss(&f);
            }
            if let Some(l) = self.log.as_mut() {
                l.gnss(&f)?;
            }
        }
        while let Ok(Some(s)) = self.dev.imu.poll_sample() {
            if let Some(e) = self.estimator.as_mut() {
                e.imu(&s);
            }
            if let Some(l) = self.log.as_mut() {
                l.imu(&s)?;
            }
        }
        while let Ok(Some(f)) = self.dev.tracker.poll_fix() {
            if let Some(e) = self.estimator.as_mut() {
                e.tracker(&f);
            }
            if let Some(l) = self.log.as_mut() {
                l.tracker(&f)?;
            }
        }
        Ok(())
    }

    /// The estimators' state (or the truth), and an event each time what
    /// the estimate rests on changes.
    fn estimate(
        &mut self,
        now: Timestamp,
        truth: TeamState,
        events: &mut Vec<RunEvent>,
    ) -> Estimate {
        let Some(e) = self.estimator.as_ref() else {
            return Ok((truth, None));
        };
        let estimate = match e.state(now) {
            // The reel's encoder reads the line out as it is.
            Ok((s, h)) if finite(&s) => Ok((
                TeamState {
                    uav_line_m: truth.uav_line_m,
                    ..s
                },
                Some(h),
            )),
            Ok(_) => Err("the estimate is not finite".to_string()),
            Err(e) => Err(e.to_string()),
        };
        let basis = match &estimate {
            Ok((_, Some(h))) => Some((h.usv, h.object_constrained)),
            _ => None,
        };
        if self.last_basis != Some(basis) && (self.had_state || basis.is_some()) {
            let ev = match (basis, &estimate) {
                (Some((usv, object_held)), _) => RunEvent::Estimate { usv, object_held },
                (None, Err(e)) => RunEvent::EstimateLost(Some(e.clone())),
                (None, Ok(_)) => RunEvent::EstimateLost(None),
            };
            tracing::info!(t = now.as_secs_f64(), "{ev}");
            events.push(ev);
        }
        self.last_basis = Some(basis);
        estimate
    }

    /// The tick's events, commands and (at the MPC's rate) sample.
    fn record(
        &mut self,
        now: Timestamp,
        report: &TickReport,
        events: Vec<RunEvent>,
        estimate: &Estimate,
    ) -> Result<(), RunError> {
        let t_ns = now.as_nanos();
        for e in events {
            if let Some(l) = self.log.as_mut() {
                l.event(t_ns, &e.to_string())?;
            }
            self.events.push((report.mission_time_s, e));
        }
        if let Some(l) = self.log.as_mut() {
            l.thrust(t_ns, &report.thrust)?;
            if let Some(sp) = &report.uav_setpoint {
                l.uav_setpoint(t_ns, sp)?;
            }
        }
        let stopped = estimate.is_err();
        if report.mpc_ran || (stopped && t_ns.is_multiple_of(self.mpc_period_ns)) {
            self.sample(t_ns, report, estimate)?;
        }
        Ok(())
    }

    fn sample(
        &mut self,
        t_ns: u64,
        report: &TickReport,
        estimate: &Estimate,
    ) -> Result<(), RunError> {
        let ext_uav = if self.external_uav && report.mpc_ran {
            self.dev
                .uav
                .as_mut()
                .and_then(|u| u.state().ok())
                .map(|s| (s.position, s.velocity))
        } else {
            None
        };
        let plan = self.team.plan().filter(|_| report.mpc_ran).map(|(_, p)| p);
        let mut sample = truth_sample(
            &self.sim.world(),
            report.mission_time_s,
            report.reference.position,
        );
        if let Some(plan) = plan {
            sample.mpc_solve_us = plan.solve_time_us;
            sample.mpc_iterations = plan.iterations;
            sample.fallback = matches!(plan.status, MpcStatus::Fallback(_));
            sample.max_slack = plan.max_slack;
        }
        if self.external_uav {
            let team_mode = self.team.mode() == Mode::Team;
            sample.uav = ext_uav.filter(|_| team_mode).map(|(p, _)| p.to_array());
            sample.uav_speed_m_s = ext_uav.map(|(_, v)| v.norm());
        }
        if let (true, Ok((est, h))) = (self.estimator.is_some(), estimate) {
            self.estimate_error(t_ns, est, h.as_ref())?;
        }
        self.log_sample(t_ns, report, &sample)?;
        self.samples.push(sample);
        Ok(())
    }

    /// The estimate against the truth: into the RMS sums, and the log.
    fn estimate_error(
        &mut self,
        t_ns: u64,
        est: &TeamState,
        h: Option<&Health>,
    ) -> Result<(), RunError> {
        let (o, p) = {
            let w = self.sim.world();
            (w.object_position(), w.usv_pose())
        };
        let eo = est.object_position.horizontal_distance(o);
        let eu = est
            .usv
            .position
            .horizontal_distance(EnuPoint::new(p.x_m, p.y_m, 0.0));
        let e = &mut self.est_err;
        *e = (e.0 + eo * eo, e.1 + eu * eu, e.2 + 1);
        let (Some(l), Some(h)) = (self.log.as_mut(), h) else {
            return Ok(());
        };
        l.estimate(
            t_ns,
            &record::EstimateRecord {
                object_position: est.object_position.to_array(),
                object_velocity: est.object_velocity.to_array(),
                usv_position: est.usv.position.to_array(),
                usv_yaw_rad: est.usv.yaw_rad,
                usv_surge_m_s: est.usv.surge_m_s,
                usv_yaw_rate_rad_s: est.usv.yaw_rate_rad_s,
                usv_source: format!("{:?}", h.usv),
                object_fix_age_s: h.object_age_s,
                object_held_by_tether: h.object_constrained,
                object_error_m: eo,
                usv_error_m: eu,
            },
        )?;
        Ok(())
    }

    fn log_sample(&mut self, t_ns: u64, report: &TickReport, s: &Sample) -> Result<(), RunError> {
        let Some(l) = self.log.as_mut() else {
            return Ok(());
        };
        let (ten, p) = {
            let w = self.sim.world();
            (w.tensions(), w.usv_pose())
        };
        let r = &report.reference;
        l.pose(Topic::ObjectPose, t_ns, s.object, 0.0)?;
        l.pose(
            Topic::ObjectReference,
            t_ns,
            r.position.to_array(),
            r.heading_rad,
        )?;
        l.pose(Topic::UsvPose, t_ns, [p.x_m, p.y_m, 0.0], p.yaw_rad)?;
        if let Some(u) = s.uav {
            l.pose(Topic::UavPose, t_ns, u, 0.0)?;
        }
        l.float(Topic::Distance, t_ns, s.distance_m)?;
        let pull = |t: &sim_backend::TetherForce| record::LinePull {
            tension_n: t.tension_n,
            stretch_m: t.stretch_m,
        };
        l.tensions(t_ns, pull(&ten.usv), pull(&ten.uav))?;
        if let Some(plan) = self.team.plan().filter(|_| report.mpc_ran).map(|(_, p)| p) {
            mission::log_plan(l, t_ns, self.team.mode(), plan)?;
        }
        Ok(())
    }

    /// Closes the log and makes the summary.
    pub fn finish(self) -> Result<RunResult, RunError> {
        if let Some(l) = self.log {
            l.finish()?;
        }
        let e = self.est_err;
        let rms = |sum: f64| (e.2 > 0).then(|| (sum / e.2 as f64).sqrt());
        let count = |f: fn(&RunEvent) -> bool| self.events.iter().filter(|(_, e)| f(e)).count();
        let info = SummaryInfo {
            mission: self.mission.name.clone(),
            mode: self.opts.mode.name().into(),
            seed: self.opts.seed,
            state: if self.opts.ideal_state {
                "ideal"
            } else {
                "estimated"
            }
            .into(),
            world: self.opts.world.name(),
            degraded_to_usv_only: count(|e| {
                matches!(e, RunEvent::Loop(Event::DegradedToUsvOnly(_)))
            }) > 0,
            stops: count(|e| matches!(e, RunEvent::Loop(Event::Stopped(_)))) as u64,
            faults_injected: count(|e| matches!(e, RunEvent::FaultStarted(_))) as u64,
            object_estimate_rms_m: rms(e.0),
            usv_estimate_rms_m: rms(e.1),
            nan_detected: self.nan,
            wall_s: self.wall.elapsed().as_secs_f64(),
            uav_link: None,
            failure: self.failure,
            nominal_duration_s: self.reference.duration_s(),
            finish_time_s: self
                .events
                .iter()
                .find(|(_, e)| matches!(e, RunEvent::Loop(Event::Finished)))
                .map(|(t, _)| *t),
        };
        Ok(RunResult {
            summary: Summary::from_samples(&self.samples, info),
            samples: self.samples,
            events: self.events,
            undisturbed: None,
        })
    }
}

fn finite(s: &TeamState) -> bool {
    s.object_position.is_finite() && s.object_velocity.is_finite() && s.usv.is_finite()
}
