//! One mission on the simulated world.

use std::path::PathBuf;

use config::Config;
use hal::{EnuPoint, EnuVector, Timestamp, Uav};
use hal::{TeamState, UsvState};
use mission::{Direction, Mission, Mode, Reference};
use sim_backend::{ForcePulse, InitialState, Presence, Sim, World};

use crate::mission_run::{MissionRun, RunEvent, Step, START_TIMEOUT_S};
use crate::world::WorldKind;
use record::{recovery_time_s, Sample, Summary};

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
    /// The world the run meets.
    pub world: WorldKind,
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
            .field("world", &self.world)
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
            world: WorldKind::Nominal,
        }
    }
}

#[derive(Debug, Clone)]
pub struct RunResult {
    pub summary: Summary,
    pub samples: Vec<Sample>,
    pub events: Vec<(f64, RunEvent)>,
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
        uav_line_m: w.uav_line_m(),
    }
}

/// Runs `mission` to its end (the end of the path) and measures it.
pub fn run_mission(
    cfg: &Config,
    mission: &Mission,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    let mut result = run_once(cfg, mission, opts)?;
    if let Some(first) = mission.disturbances.first().filter(|_| opts.disturbances) {
        result.summary.recovery_to_level_s =
            recovery_time_s(&result.samples, first.at_s, record::RECOVERY_LEVEL_M);
    }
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

/// The simulated world for a mission: `world` drawn for `seed` from the
/// controller's `cfg`, the mission's environment applied to it, the
/// vehicles at rest in a towing posture at the start (off the path when the
/// world says so), the mission's disturbances scheduled (when asked).
/// Returns the controller's config, the object's reference and the world;
/// the world's own config is `sim.world().config()`.
pub fn build_sim(
    cfg: &Config,
    mission: &Mission,
    mode: Mode,
    seed: u64,
    disturbances: bool,
    world: &WorldKind,
) -> Result<(Config, Reference, Sim), RunError> {
    let mut cfg = cfg.clone();
    cfg.sim.seed = seed;
    let drawn = world.draw(&cfg, seed);
    let mut wcfg = drawn.cfg;
    if let Some(env) = mission.environment {
        wcfg.environment.current_m_s = env.current_m_s;
        wcfg.environment.wind_m_s = env.wind_m_s;
        if let Some(g) = env.gust_std_m_s {
            wcfg.environment.gust_std_m_s = g;
        }
    }
    let reference = Reference {
        path: mission.path.clone(),
        speed_m_s: mission.speed_m_s,
    };
    let r0 = reference.at(0.0);
    let off = drawn.start.unwrap_or_default();
    let object = mission.object_start.map_or(
        EnuPoint::new(
            r0.position.x + off.object_m[0],
            r0.position.y + off.object_m[1],
            0.0,
        ),
        |o| EnuPoint::new(o[0], o[1], 0.0),
    );
    let heading = mission
        .usv_heading_rad
        .unwrap_or(r0.heading_rad + off.heading_rad);
    let (lo, hi) = team_mpc::altitude_band(&cfg);
    // The UAV starts in the middle of its band above this. Not the rest
    // height (0.1647 m here, against 0.165): that 0.3 mm turns two of
    // `experiment faults`' survived faults (thruster, gust) into failures,
    // a fragility the fault suite should be judged over seeds for.
    let object_z = cfg.object.radius_m * 0.66;
    let init = InitialState::towing(&wcfg, object, heading, object_z + 0.5 * (lo + hi), 0.05);
    let presence = Presence {
        object: true,
        usv: true,
        uav: mode == Mode::Team,
    };
    let sim = Sim::new(World::new(&wcfg, presence, &init)?);
    if disturbances {
        schedule_disturbances(&mut sim.world(), mission, &reference, 0.0);
    }
    Ok((cfg, reference, sim))
}

/// A sample of the world's truth against the reference point `r` (the
/// solver's figures left for the caller: NaN, 0).
/// A run whose world went non-finite (a failure of the simulation itself).
pub const WORLD_NOT_FINITE: &str = "world not finite";

/// A crash as a run's failure, at mission time `t_s`.
pub fn failure_of(crash: sim_backend::Crash, t_s: f64) -> record::Failure {
    record::Failure {
        cause: crash.cause().into(),
        t_s,
        detail: crash.to_string(),
    }
}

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
        uav_clearance_m: uav.then(|| {
            let u = w.uav_position();
            u.z - w.wave_elevation_m(u.x, u.y)
        }),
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
pub fn run_mission_with_uav<U: Uav + hal::UavParameters>(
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
    let t = hal::Stopwatch::start();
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

/// The loop: a [`MissionRun`] stepped to its end. `world_mode` decides
/// whether the world holds a UAV; `make_uav` hands the loop its UAV device
/// (the world's, or an external one).
fn run_loop<U: Uav + hal::UavParameters>(
    cfg: &Config,
    mission: &Mission,
    opts: &RunOptions,
    world_mode: Mode,
    make_uav: impl FnOnce(&Sim) -> Option<U>,
    external_uav: bool,
) -> Result<RunResult, RunError> {
    let mut run = MissionRun::new(cfg, mission, opts, world_mode, make_uav, external_uav)?;
    while run.step()? == Step::Continue {}
    run.finish()
}
