//! One mission on the simulated world.

use std::path::PathBuf;
use std::time::Instant;

use config::Config;
use estimation::{TeamEstimator, TeamEstimatorConfig, UsvSource};
use geodesy::LocalDatum;
use hal::{Clock, EnuPoint, EnuVector, Gnss, Imu, ObjectTracker, Timestamp, Uav, UsvThrusters};
use hal::{TeamState, UsvState};
use mission::{Direction, Event, Mission, Mode, Reference, TeamLoop};
use serde_json::json;
use sim_backend::{ForcePulse, InitialState, Presence, Sim, World};
use team_mpc::MpcStatus;

use crate::faults::FaultInjector;
use record::{recovery_time_s, RunLog, Sample, Summary, SummaryInfo, Topic};

/// Called with the fraction of the mission done, about once a simulated second.
pub type Progress = std::sync::Arc<dyn Fn(f64) + Send + Sync>;

#[derive(Clone)]
pub struct RunOptions {
    pub progress: Option<Progress>,
    pub mode: Mode,
    pub seed: u64,
    /// Write the MCAP log here.
    pub log_path: Option<PathBuf>,
    /// Apply the mission's disturbances.
    pub disturbances: bool,
    /// With disturbances: also run the undisturbed twin to measure recovery.
    pub recovery: bool,
    /// Pace the loop to the wall clock (with a real vehicle in the loop).
    pub realtime: bool,
    /// Control on ground truth instead of the estimators (for comparison).
    pub ideal_state: bool,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("mode", &self.mode)
            .field("seed", &self.seed)
            .field("log_path", &self.log_path)
            .field("disturbances", &self.disturbances)
            .field("recovery", &self.recovery)
            .field("ideal_state", &self.ideal_state)
            .finish_non_exhaustive()
    }
}

impl RunOptions {
    pub fn new(mode: Mode, seed: u64) -> Self {
        RunOptions {
            progress: None,
            mode,
            seed,
            log_path: None,
            disturbances: true,
            recovery: true,
            realtime: false,
            ideal_state: false,
        }
    }
}

#[derive(Debug, Clone)]
pub struct RunResult {
    pub summary: Summary,
    pub samples: Vec<Sample>,
    pub events: Vec<(f64, String)>,
    /// The undisturbed twin's summary, when one was run for the recovery.
    pub undisturbed: Option<Box<Summary>>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("simulator: {0}")]
    Sim(#[from] sim_backend::SimError),
    #[error("team loop: {0}")]
    Loop(#[from] mission::LoopError),
    #[error("log: {0}")]
    Log(#[from] record::LogError),
    #[error("UAV: {0}")]
    Uav(String),
    #[error("no state from the estimators in {START_TIMEOUT_S} s: {0}")]
    NoState(String),
}

/// The estimators must have a state this soon after the start, s.
const START_TIMEOUT_S: f64 = 10.0;

const TICK_NS: u64 = 10_000_000;

/// The team's true state (the UAV part left out: the loop takes it from the
/// UAV's own estimate).
pub fn team_state(w: &World) -> TeamState {
    let p = w.usv_pose();
    TeamState {
        object_position: w.object_position(),
        object_velocity: w.object_velocity(),
        usv: UsvState {
            position: EnuPoint::new(p.x_m, p.y_m, 0.0),
            yaw_rad: p.yaw_rad,
            surge_m_s: p.u_m_s,
            sway_m_s: p.v_m_s,
            yaw_rate_rad_s: p.r_rad_s,
        },
        uav: None,
    }
}

fn finite(s: &TeamState) -> bool {
    s.object_position.is_finite() && s.object_velocity.is_finite() && s.usv.is_finite()
}

/// Runs `mission` to its end (the end of the path) and measures it.
pub fn run_mission(
    cfg: &Config,
    mission: &Mission,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    let mut result = run_once(cfg, mission, opts)?;
    if opts.disturbances && opts.recovery {
        if let Some(first) = mission.disturbances.first() {
            let twin_opts = RunOptions {
                progress: None,
                log_path: None,
                disturbances: false,
                recovery: false,
                ..opts.clone()
            };
            let twin = run_once(cfg, mission, &twin_opts)?;
            result.summary.recovery_time_s =
                recovery_time_s(&result.samples, first.at_s, twin.summary.mean_distance_m);
            result.undisturbed = Some(Box::new(twin.summary));
        }
    }
    Ok(result)
}

/// The simulated world for a mission: the mission's environment applied to
/// the config, vehicles in a towing posture at the start, the mission's
/// disturbances scheduled (when asked). Returns the config used, the
/// object's reference and the world.
pub fn build_sim(
    cfg: &Config,
    mission: &Mission,
    mode: Mode,
    seed: u64,
    disturbances: bool,
) -> Result<(Config, Reference, Sim), RunError> {
    let mut cfg = cfg.clone();
    cfg.sim.seed = seed;
    if let Some(env) = mission.environment {
        cfg.environment.current_m_s = env.current_m_s;
        cfg.environment.wind_m_s = env.wind_m_s;
        if let Some(g) = env.gust_std_m_s {
            cfg.environment.gust_std_m_s = g;
        }
    }
    let reference = Reference {
        path: mission.path.clone(),
        speed_m_s: mission.speed_m_s,
    };
    let r0 = reference.at(0.0);
    let object = mission
        .object_start
        .map_or(r0.position, |o| EnuPoint::new(o[0], o[1], 0.0));
    let heading = mission.usv_heading_rad.unwrap_or(r0.heading_rad);
    let (lo, hi) = team_mpc::altitude_band(&cfg);
    // The UAV starts in the middle of its band above this. Not the rest
    // height (0.1647 m here, against 0.165): that 0.3 mm turns two of
    // `experiment faults`' survived faults (thruster, gust) into failures,
    // a fragility the fault suite should be judged over seeds for.
    let object_z = cfg.object.radius_m * 0.66;
    let init = InitialState::towing(&cfg, object, heading, object_z + 0.5 * (lo + hi), 0.05);
    let presence = Presence {
        object: true,
        usv: true,
        uav: mode == Mode::Team,
    };
    let sim = Sim::new(World::new(&cfg, presence, &init)?);
    if disturbances {
        schedule_disturbances(&mut sim.world(), mission, &reference, 0.0);
    }
    Ok((cfg, reference, sim))
}

/// A sample of the world's truth against the reference point `r` (the
/// solver's figures left for the caller: NaN, 0).
pub fn truth_sample(w: &World, t_s: f64, r: EnuPoint) -> Sample {
    let o = w.object_position();
    let p = w.usv_pose();
    let ten = w.tensions();
    let uav = w.presence().uav;
    Sample {
        t_s,
        distance_m: o.horizontal_distance(r),
        reference: [r.x, r.y],
        object: o.to_array(),
        usv: [p.x_m, p.y_m, p.yaw_rad],
        uav: uav.then(|| w.uav_position().to_array()),
        object_speed_m_s: w.object_velocity().horizontal_norm(),
        usv_speed_m_s: w.usv_velocity().horizontal_norm(),
        usv_surge_m_s: p.u_m_s,
        uav_speed_m_s: uav.then(|| w.uav_velocity().norm()),
        usv_tension_n: ten.usv.tension_n,
        uav_tension_n: ten.uav.tension_n,
        mpc_solve_us: f64::NAN,
        mpc_iterations: 0,
        fallback: false,
        max_slack: 0.0,
    }
}

/// The mission's pushes on the object, at their mission times after
/// `offset_s` of world time (where the mission's clock started).
pub fn schedule_disturbances(
    w: &mut World,
    mission: &Mission,
    reference: &Reference,
    offset_s: f64,
) {
    for d in &mission.disturbances {
        let h = reference.at(d.at_s).heading_rad;
        let dir = match d.direction {
            Direction::Left => h + std::f64::consts::FRAC_PI_2,
            Direction::Right => h - std::f64::consts::FRAC_PI_2,
            Direction::Enu(a) => a,
        };
        let at = offset_s + d.at_s;
        w.add_object_force_pulse(ForcePulse {
            start: Timestamp::from_secs_f64(at),
            end: Timestamp::from_secs_f64(at + d.duration_s),
            force_n: EnuVector::new(d.force_n * dir.cos(), d.force_n * dir.sin(), 0.0),
        });
    }
}

fn run_once(cfg: &Config, mission: &Mission, opts: &RunOptions) -> Result<RunResult, RunError> {
    let with_uav = opts.mode == Mode::Team;
    run_loop(
        cfg,
        mission,
        opts,
        opts.mode,
        |sim: &Sim| with_uav.then(|| sim.uav()),
        false,
    )
}

/// Runs `mission` in team mode with the simulated USV and object and a real
/// UAV (a MAVLink vehicle: PX4 SITL, or hardware) in place of the simulated
/// one, paced to the wall clock. The tethers' pull is not applied to that
/// vehicle (it flies free), and the world has no UAV tether: the object is
/// pulled by the USV alone, whatever the MPC plans for the UAV.
pub fn run_mission_with_uav<U: Uav>(
    cfg: &Config,
    mission: &Mission,
    opts: &RunOptions,
    uav: &mut U,
) -> Result<RunResult, RunError>
where
    U::Error: std::fmt::Display,
{
    // The vehicle must be heard from before the mission starts; a UAV that
    // never answers is an error, not a silent USV-only run.
    let t = Instant::now();
    let mut last = String::new();
    loop {
        match uav.state() {
            Ok(_) => break,
            Err(e) if t.elapsed() > std::time::Duration::from_secs(15) => {
                return Err(RunError::Uav(format!("no state from the UAV in 15 s: {e}")));
            }
            Err(e) => {
                let now = e.to_string();
                if now != last {
                    tracing::info!(status = %now, "waiting for the UAV");
                    last = now;
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        }
    }
    let opts = RunOptions {
        realtime: true,
        recovery: false,
        mode: Mode::Team,
        ..opts.clone()
    };
    run_loop(
        cfg,
        mission,
        &opts,
        Mode::UsvOnly,
        move |_: &Sim| Some(uav),
        true,
    )
}

/// The loop. `world_mode` decides whether the world holds a UAV; `make_uav`
/// hands the loop its UAV device (the world's, or an external one).
fn run_loop<U: Uav>(
    cfg: &Config,
    mission: &Mission,
    opts: &RunOptions,
    world_mode: Mode,
    make_uav: impl FnOnce(&Sim) -> Option<U>,
    external_uav: bool,
) -> Result<RunResult, RunError> {
    let wall = Instant::now();
    // Ground truth for all: the UAV's own estimate too.
    let mut cfg = cfg.clone();
    if opts.ideal_state {
        cfg.sensors.uav_estimate = config::UavEstimateConfig::exact();
    }
    let (cfg, reference, sim) = build_sim(&cfg, mission, world_mode, opts.seed, opts.disturbances)?;
    let mut team = TeamLoop::new(&cfg, opts.mode, reference.clone())?;
    let clock = sim.clock();
    // Mission time is sim time: faults and disturbances are scheduled on it,
    // whenever the estimators first have a state.
    team.start_clock(clock.now());
    let mut thrusters = sim.thrusters();
    let mut uav: Option<U> = make_uav(&sim);
    let (mut gnss, mut imu, mut tracker) = (sim.gnss(), sim.imu(), sim.tracker());
    let mut log = match &opts.log_path {
        Some(p) => Some(RunLog::create(p)?),
        None => None,
    };
    // The simulated GNSS's datum is the world's origin: estimates land in the
    // world's frame, so they compare with ground truth directly.
    let datum = LocalDatum::from_config(&cfg.sensors.gnss.datum);
    let mut estimator = (!opts.ideal_state)
        .then(|| TeamEstimator::new(TeamEstimatorConfig::from_config(&cfg), Some(datum)));
    let mut injector = FaultInjector::new(
        if opts.disturbances {
            &mission.faults
        } else {
            &[]
        },
        external_uav,
    );

    let mut samples = Vec::new();
    let mut events = Vec::new();
    let mut nan = false;
    let mut degraded = false;
    let mut stops = 0u64;
    let mut had_state = false;
    let mut last_basis: Option<Option<(UsvSource, bool)>> = None;
    let mut est_err = (0.0, 0.0, 0usize);
    let mpc_period_ns = Timestamp::from_secs_f64(cfg.mpc.dt_s).as_nanos();
    let limit_s = reference.duration_s() + 120.0;
    loop {
        let now = clock.now();
        let t_ns = now.as_nanos();
        let mut tick_events: Vec<String> = Vec::new();
        for c in injector.apply(now.as_secs_f64(), &mut sim.world(), Some(&mut team)) {
            let verb = if c.started { "started" } else { "ended" };
            tracing::warn!(fault = c.name, t = now.as_secs_f64(), "fault {verb}");
            tick_events.push(format!(
                "Fault{}({})",
                if c.started { "Started" } else { "Ended" },
                c.name
            ));
        }
        // Sensors: into the log and the estimators, before the state is asked for.
        while let Ok(Some(f)) = gnss.poll_fix() {
            if let Some(e) = estimator.as_mut() {
                e.gnss(&f);
            }
            if let Some(l) = log.as_mut() {
                l.json(Topic::Gnss, f.stamp.as_nanos(), &json!({
                    "latitude": f.position.latitude_deg, "longitude": f.position.longitude_deg,
                    "altitude": f.position.altitude_m, "position_covariance": f.covariance_enu_m2,
                }))?;
            }
        }
        while let Ok(Some(s)) = imu.poll_sample() {
            if let Some(e) = estimator.as_mut() {
                e.imu(&s);
            }
            if let Some(l) = log.as_mut() {
                let q = s.orientation;
                l.json(
                    Topic::Imu,
                    s.stamp.as_nanos(),
                    &json!({
                        "orientation": [q.x, q.y, q.z, q.w],
                        "angular_velocity": s.angular_velocity_rad_s,
                        "linear_acceleration": s.linear_acceleration_m_s2,
                    }),
                )?;
            }
        }
        while let Ok(Some(f)) = tracker.poll_fix() {
            if let Some(e) = estimator.as_mut() {
                e.tracker(&f);
            }
            if let Some(l) = log.as_mut() {
                l.json(
                    Topic::Tracker,
                    f.stamp.as_nanos(),
                    &json!({
                        "position": f.position.to_array(), "covariance": f.covariance_m2,
                    }),
                )?;
            }
        }
        let truth = team_state(&sim.world());
        if !finite(&truth) {
            tracing::error!(t = now.as_secs_f64(), "non-finite world state: run stopped");
            nan = true;
            break;
        }
        let estimate = match estimator.as_ref() {
            None => Ok((truth, None)),
            Some(e) => match e.state(now) {
                Ok((s, h)) if finite(&s) => Ok((s, Some(h))),
                Ok(_) => Err("the estimate is not finite".to_string()),
                Err(e) => Err(e.to_string()),
            },
        };
        if estimator.is_some() {
            // What the estimate rests on: an event each time that changes.
            let basis = match &estimate {
                Ok((_, Some(h))) => Some((h.usv, h.object_constrained)),
                _ => None,
            };
            if last_basis != Some(basis) && (had_state || basis.is_some()) {
                let text = match (basis, &estimate) {
                    (Some((usv, held)), _) => {
                        format!("Estimate(usv: {usv:?}, object held by tether: {held})")
                    }
                    (None, Err(e)) => format!("EstimateLost({e})"),
                    (None, Ok(_)) => "EstimateLost".to_string(),
                };
                tracing::info!(t = now.as_secs_f64(), "{text}");
                tick_events.push(text);
            }
            last_basis = Some(basis);
        }
        let report = match &estimate {
            Ok((state, _)) => {
                had_state = true;
                team.tick(now, state, &mut thrusters, uav.as_mut())
            }
            Err(why) if !had_state => {
                // Before the first state the mission has not begun: the
                // estimators wait for their first readings, the boat idles.
                if now.as_secs_f64() > START_TIMEOUT_S {
                    return Err(RunError::NoState(why.clone()));
                }
                if let Err(e) = thrusters.set_thrust(hal::ThrustCommand::ZERO) {
                    tracing::error!(error = %e, "thrusters refused 0");
                }
                sim.world()
                    .advance_to(Timestamp::from_nanos(t_ns + TICK_NS));
                continue;
            }
            Err(why) => team.stop_tick(now, why, &mut thrusters, uav.as_mut()),
        };
        let stopped = estimate.is_err();
        let ext_uav = if external_uav && report.mpc_ran {
            uav.as_mut()
                .and_then(|u| u.state().ok())
                .map(|s| (s.position, s.velocity))
        } else {
            None
        };
        for e in &report.events {
            match e {
                Event::DegradedToUsvOnly(_) => degraded = true,
                Event::Stopped(_) => stops += 1,
                _ => {}
            }
            tick_events.push(format!("{e:?}"));
        }
        for e in tick_events {
            if let Some(l) = log.as_mut() {
                l.json(Topic::Events, t_ns, &json!({ "event": e }))?;
            }
            events.push((report.mission_time_s, e));
        }
        if let Some(l) = log.as_mut() {
            l.json(
                Topic::Thrust,
                t_ns,
                &json!({"port_n": report.thrust.port_n, "starboard_n": report.thrust.starboard_n}),
            )?;
            if let Some(sp) = report.uav_setpoint {
                let (v, a) = (
                    sp.velocity.map(|v| v.to_array()),
                    sp.acceleration.map(|a| a.to_array()),
                );
                l.uav_setpoint(t_ns, sp.position.to_array(), v, a)?;
            }
        }
        let sample_tick = report.mpc_ran || (stopped && t_ns.is_multiple_of(mpc_period_ns));
        if sample_tick {
            let plan = team.plan().filter(|_| report.mpc_ran).map(|(_, p)| p);
            let w = sim.world();
            let mut sample = truth_sample(&w, report.mission_time_s, report.reference.position);
            if let Some(plan) = plan {
                sample.mpc_solve_us = plan.solve_time_us;
                sample.mpc_iterations = plan.iterations;
                sample.fallback = matches!(plan.status, MpcStatus::Fallback(_));
                sample.max_slack = plan.max_slack;
            }
            if external_uav {
                let team_mode = team.mode() == Mode::Team;
                sample.uav = ext_uav.filter(|_| team_mode).map(|(p, _)| p.to_array());
                sample.uav_speed_m_s = ext_uav.map(|(_, v)| v.norm());
            }
            let (o, p, ten) = (w.object_position(), w.usv_pose(), w.tensions());
            if let (Some(_), Ok((est, h))) = (estimator.as_ref(), &estimate) {
                let eo = est.object_position.horizontal_distance(o);
                let eu = est
                    .usv
                    .position
                    .horizontal_distance(EnuPoint::new(p.x_m, p.y_m, 0.0));
                est_err = (est_err.0 + eo * eo, est_err.1 + eu * eu, est_err.2 + 1);
                if let (Some(l), Some(h)) = (log.as_mut(), h) {
                    l.json(
                        Topic::Estimate,
                        t_ns,
                        &json!({
                            "object_position": est.object_position.to_array(),
                            "object_velocity": est.object_velocity.to_array(),
                            "usv_position": est.usv.position.to_array(),
                            "usv_yaw_rad": est.usv.yaw_rad,
                            "usv_surge_m_s": est.usv.surge_m_s,
                            "usv_yaw_rate_rad_s": est.usv.yaw_rate_rad_s,
                            "usv_source": format!("{:?}", h.usv),
                            "object_fix_age_s": h.object_age_s,
                            "object_held_by_tether": h.object_constrained,
                            "object_error_m": eo, "usv_error_m": eu,
                        }),
                    )?;
                }
            }
            if let Some(l) = log.as_mut() {
                l.pose(Topic::ObjectPose, t_ns, o.to_array(), 0.0)?;
                l.pose(
                    Topic::ObjectReference,
                    t_ns,
                    report.reference.position.to_array(),
                    report.reference.heading_rad,
                )?;
                l.pose(Topic::UsvPose, t_ns, [p.x_m, p.y_m, 0.0], p.yaw_rad)?;
                if let Some(u) = sample.uav {
                    l.pose(Topic::UavPose, t_ns, u, 0.0)?;
                }
                l.float(Topic::Distance, t_ns, sample.distance_m)?;
                l.json(
                    Topic::Tensions,
                    t_ns,
                    &json!({
                        "usv_n": ten.usv.tension_n, "uav_n": ten.uav.tension_n,
                        "usv_stretch_m": ten.usv.stretch_m, "uav_stretch_m": ten.uav.stretch_m,
                    }),
                )?;
                if let Some(status) = plan {
                    l.json(
                        Topic::MpcStatus,
                        t_ns,
                        &json!({
                            "mode": team.mode().name(), "status": format!("{:?}", status.status),
                            "solver_status": status.solver_status, "iterations": status.iterations,
                            "solve_time_us": status.solve_time_us, "max_slack": status.max_slack,
                        }),
                    )?;
                    let plan = status.usv_trajectory.iter().map(|w| {
                        // Waypoint times are seconds after the tick.
                        let at = t_ns.saturating_add(Timestamp::from_secs_f64(w.t_s).as_nanos());
                        (at, [w.position.x, w.position.y, w.position.z], w.yaw_rad)
                    });
                    l.path(Topic::UsvPlan, t_ns, plan)?;
                }
            }
            samples.push(sample);
        }
        if report.done || report.mission_time_s > limit_s {
            break;
        }
        if let Some(p) = &opts.progress {
            if t_ns.is_multiple_of(1_000_000_000) {
                p((report.mission_time_s / reference.duration_s().max(1e-9)).min(1.0));
            }
        }
        sim.world()
            .advance_to(Timestamp::from_nanos(t_ns + TICK_NS));
        if opts.realtime {
            let due = wall + std::time::Duration::from_nanos(t_ns + TICK_NS);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
    }
    if let Some(l) = log {
        l.finish()?;
    }
    let rms = |sum: f64| (est_err.2 > 0).then(|| (sum / est_err.2 as f64).sqrt());
    let info = SummaryInfo {
        mission: mission.name.clone(),
        mode: opts.mode.name().into(),
        seed: opts.seed,
        state: if opts.ideal_state {
            "ideal"
        } else {
            "estimated"
        }
        .into(),
        degraded_to_usv_only: degraded,
        stops,
        faults_injected: events
            .iter()
            .filter(|(_, e)| e.starts_with("FaultStarted"))
            .count() as u64,
        object_estimate_rms_m: rms(est_err.0),
        usv_estimate_rms_m: rms(est_err.1),
        nan_detected: nan,
        wall_s: wall.elapsed().as_secs_f64(),
        uav_link: None,
    };
    let summary = Summary::from_samples(&samples, info);
    Ok(RunResult {
        summary,
        samples,
        events,
        undisturbed: None,
    })
}
