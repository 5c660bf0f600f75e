//! `tether-team tune`: Nelder-Mead (argmin) over one mode's hand-set
//! control knobs (its MPC weights, line-of-sight look-ahead and, for the
//! team's taut-tether model, its tension floors) on training
//! missions disjoint from the ones `experiment` reports, then the best and
//! the start both scored on held-out test missions.
//!
//! Every evaluation is kept in `<state>/evals.jsonl`; the search is
//! deterministic, so a run started again with the same settings replays
//! the kept evaluations and goes on where it stopped.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use clap::Args;
use config::{Config, StateWeights};
use mission::{Mission, Mode};
use runner::{run_mission, RunOptions, Summary};
use serde::{Deserialize, Serialize};

use crate::sim::{ModeArg, WorldArg};
use runner::missions::{
    random_mission, test_seeds, training_seeds, TEST_SEED_BASE, TRAIN_SEED_BASE,
};

/// A failed run scores this, m (as a run that lost the object).
const FAILED_M: f64 = 50.0;
/// Price of a fault run not survived (the object not back within 3 m of its
/// path 20 s after the UAV's link is back), m on top of its own score: ten
/// harbour missions' worth. A crash is still the worst, [`FAILED_M`].
const NOT_SURVIVED_M: f64 = 5.0;
/// Price of the tethers' slack: metres per unit of slack fraction.
const SLACK_M: f64 = 1.0;
/// Price of the UAV under its 1 m floor: metres per metre under.
const FLOOR_M_PER_M: f64 = 10.0;
/// A knob moves at most this factor either way from its start.
const MAX_FACTOR: f64 = 1000.0;
/// The first simplex steps each knob by this factor: the weights matter by
/// orders of magnitude (the heading's scan in docs/tuning.md).
const FIRST_STEP: f64 = 10.0;

#[derive(Debug, Args)]
pub struct TuneArgs {
    #[arg(long, value_enum, default_value_t = ModeArg::Team)]
    pub mode: ModeArg,
    #[arg(long, value_enum, default_value_t = WorldArg::Field)]
    pub world: WorldArg,
    /// Evaluations of the objective (each runs every training mission).
    #[arg(long, default_value_t = 60)]
    pub budget: usize,
    /// Training missions: random missions of seeds 2000, 2001, ...
    #[arg(long, default_value_t = 8)]
    pub missions: usize,
    /// Held-out test missions scored at the end: seeds 1000, 1001, ...
    /// (the experiments' own).
    #[arg(long, default_value_t = 8)]
    pub test_missions: usize,
    /// The team's UAV link lost for 10 s on the paper's circle (the fault
    /// suite's first), on this many training seeds per evaluation and as
    /// many test seeds at the end: each run scores as a mission does, one
    /// not survived costs [`NOT_SURVIVED_M`] more. The boat alone has no
    /// link to lose (none run). A tuner blind to faults once chose a heading
    /// weight that lost the team after a link loss (docs/tuning.md).
    #[arg(long, default_value_t = 4)]
    pub fault_seeds: usize,
    /// Parallel runs.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// The tuned configuration (the whole of it, TOML).
    #[arg(long, default_value = "out/tune/tuned.toml")]
    pub out: PathBuf,
    /// Where the evaluations are kept (resumable); `<out>.state` when absent.
    #[arg(long)]
    pub state: Option<PathBuf>,
}

/// One knob: its name, where it lives in the mode's settings, and the
/// most the configuration allows it.
struct Knob {
    name: &'static str,
    at: fn(&mut Config, Mode) -> &mut f64,
    max: f64,
}

fn weights(cfg: &mut Config, mode: Mode) -> &mut StateWeights {
    match mode {
        Mode::Team => &mut cfg.mpc.weights,
        Mode::UsvOnly => &mut cfg.mpc.usv_only.weights,
    }
}

/// The knobs of a mode. The object's position weight stays: it sets the
/// cost's scale, which the solution does not depend on.
fn knobs(mode: Mode) -> Vec<Knob> {
    let mut k = vec![
        Knob {
            name: "object_velocity",
            at: |c, m| &mut weights(c, m).object_velocity,
            max: f64::INFINITY,
        },
        Knob {
            name: "usv_position",
            at: |c, m| &mut weights(c, m).usv_position,
            max: f64::INFINITY,
        },
        Knob {
            name: "usv_heading",
            at: |c, m| &mut weights(c, m).usv_heading,
            max: f64::INFINITY,
        },
        Knob {
            name: "usv_velocity",
            at: |c, m| &mut weights(c, m).usv_velocity,
            max: f64::INFINITY,
        },
        Knob {
            name: "usv_yaw_rate",
            at: |c, m| &mut weights(c, m).usv_yaw_rate,
            max: f64::INFINITY,
        },
        Knob {
            name: "los_lookahead_m",
            at: |c, m| match m {
                Mode::Team => &mut c.mpc.los_lookahead_m,
                Mode::UsvOnly => &mut c.mpc.usv_only.los_lookahead_m,
            },
            max: config::MAX_LOS_LOOKAHEAD_M,
        },
    ];
    if mode == Mode::Team {
        k.extend([
            Knob {
                name: "uav_position",
                at: |c, m| &mut weights(c, m).uav_position,
                max: f64::INFINITY,
            },
            Knob {
                name: "uav_altitude",
                at: |c, m| &mut weights(c, m).uav_altitude,
                max: f64::INFINITY,
            },
            Knob {
                name: "uav_velocity",
                at: |c, m| &mut weights(c, m).uav_velocity,
                max: f64::INFINITY,
            },
            // The taut-tether model's tension floors (the boat alone's
            // model has no tension to keep).
            Knob {
                name: "tether_min_tension_n",
                at: |c, _| &mut c.mpc.tether_min_tension_n,
                max: config::MAX_TENSION_FLOOR_N,
            },
            Knob {
                name: "tether_uav_min_tension_n",
                at: |c, _| &mut c.mpc.tether_uav_min_tension_n,
                max: config::MAX_TENSION_FLOOR_N,
            },
        ]);
    }
    k
}

/// `base` with each knob scaled by `exp(x_i)` (`x` clamped to the range).
fn apply(base: &Config, mode: Mode, x: &[f64]) -> Config {
    let mut cfg = base.clone();
    let lim = MAX_FACTOR.ln();
    for (k, xi) in knobs(mode).iter().zip(x) {
        let v = (k.at)(&mut cfg, mode);
        *v = (*v * xi.clamp(-lim, lim).exp()).min(k.max);
    }
    cfg
}

/// One run's score, m: its mean distance, the tethers' slack and the UAV
/// under its floor priced in metres; a run that erred or crashed (the UAV
/// in the water, a line parted...) scores [`FAILED_M`], the worst.
pub fn run_score(s: Option<&Summary>) -> f64 {
    let Some(s) = s.filter(|s| s.failure.is_none()) else {
        return FAILED_M;
    };
    let floor = s
        .uav_min_altitude_m
        .map_or(0.0, |z| FLOOR_M_PER_M * (1.0 - z).max(0.0));
    let score = s.mean_distance_m.min(FAILED_M) + SLACK_M * s.slack_fraction + floor;
    if score.is_finite() {
        score
    } else {
        FAILED_M
    }
}

/// The settings an evaluation depends on: a kept evaluation is replayed only
/// under the same ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Settings {
    mode: String,
    world: String,
    missions: usize,
    #[serde(default)]
    fault_seeds: usize,
    base: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Eval {
    x: Vec<f64>,
    score: f64,
}

/// The objective: the mean score over the missions of seeds `seeds` and
/// the link-loss runs of seeds `fault_seeds`.
struct Objective<'a> {
    base: &'a Config,
    mode: Mode,
    world: runner::WorldKind,
    seeds: Vec<u64>,
    fault_seeds: Vec<u64>,
    jobs: usize,
}

impl Objective<'_> {
    fn score(&self, cfg: &Config) -> f64 {
        if let Err(problems) = cfg.validate() {
            tracing::warn!(
                ?problems,
                "a tuned point the configuration refuses: scored as failed"
            );
            return FAILED_M;
        }
        let runs = runner::parallel::map(&self.seeds, self.jobs, |&seed| {
            let mut o = RunOptions::new(self.mode, seed);
            o.world = self.world;
            let r = run_mission(cfg, &random_mission(seed), &o)
                .map_err(|e| tracing::error!(seed, error = %e, "tuning run failed"))
                .ok();
            run_score(r.as_ref().map(|r| &r.summary))
        });
        let faults = runner::parallel::map(&self.fault_seeds, self.jobs, |&seed| {
            self.link_loss_score(cfg, seed)
        });
        let all = runs.len() + faults.len();
        (runs.iter().sum::<f64>() + faults.iter().sum::<f64>()) / all.max(1) as f64
    }

    /// The UAV's link lost on the paper's circle, scored as a mission plus
    /// [`NOT_SURVIVED_M`] when the team did not survive it.
    fn link_loss_score(&self, cfg: &Config, seed: u64) -> f64 {
        let Some((fault, variant)) = link_loss() else {
            return 0.0;
        };
        let mut o = RunOptions::new(self.mode, seed);
        o.world = self.world;
        // The baseline only sets the recovery time, which is not scored.
        match runner::run_fault(cfg, &Mission::paper_circle(), fault, variant, &o, f64::NAN) {
            Ok((report, r)) => {
                let lost = if report.survived { 0.0 } else { NOT_SURVIVED_M };
                (run_score(Some(&r.summary)) + lost).min(FAILED_M)
            }
            Err(e) => {
                tracing::error!(seed, error = %e, "tuning fault run failed");
                FAILED_M
            }
        }
    }
}

/// The fault suite's UAV link loss.
fn link_loss() -> Option<(mission::Fault, String)> {
    runner::fault_suite(runner::FAULT_AT_S)
        .into_iter()
        .find(|(f, _)| matches!(f.kind, mission::FaultKind::UavLost(_)))
}

/// The link-loss seeds: none for the boat alone.
fn fault_seeds(mode: Mode, seeds: std::ops::Range<u64>) -> Vec<u64> {
    match mode {
        Mode::Team => seeds.collect(),
        Mode::UsvOnly => Vec::new(),
    }
}

/// The search's cost: kept evaluations first, then new ones (kept), up to
/// the budget.
struct Search<'a> {
    objective: Objective<'a>,
    log: std::sync::Mutex<Log>,
    budget: usize,
    bar: indicatif::ProgressBar,
}

struct Log {
    /// Evaluations kept by an earlier run, replayed while the search asks
    /// for the same points.
    kept: Vec<Eval>,
    file: std::fs::File,
    path: PathBuf,
    done: Vec<Eval>,
}

impl Log {
    /// The score of `x` if it is the next kept evaluation. A search that
    /// asks for another point (the code changed) drops what is left.
    fn replay(&mut self, x: &[f64]) -> anyhow::Result<Option<f64>> {
        let i = self.done.len();
        match self.kept.get(i) {
            Some(e) if e.x == x => Ok(Some(e.score)),
            Some(_) => {
                tracing::warn!(
                    kept = self.kept.len(),
                    replayed = i,
                    "the search left its kept path: evaluating afresh"
                );
                self.kept.clear();
                let lines: String = self
                    .done
                    .iter()
                    .map(|e| serde_json::to_string(e).map(|l| l + "\n"))
                    .collect::<Result<_, _>>()?;
                std::fs::write(&self.path, lines)?;
                self.file = std::fs::OpenOptions::new().append(true).open(&self.path)?;
                Ok(None)
            }
            None => Ok(None),
        }
    }
}

/// argmin's view of the search (it takes its problem by value).
struct Cost<'s, 'a>(&'s Search<'a>);

impl CostFunction for Cost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let search = self.0;
        let mut log = search
            .log
            .lock()
            .map_err(|_| argmin::core::Error::msg("the evaluation log was poisoned"))?;
        if log.done.len() >= search.budget {
            return Err(argmin::core::Error::msg("budget spent"));
        }
        let score = match log.replay(x)? {
            Some(s) => s,
            None => {
                let cfg = apply(search.objective.base, search.objective.mode, x);
                let s = search.objective.score(&cfg);
                let e = Eval {
                    x: x.clone(),
                    score: s,
                };
                writeln!(log.file, "{}", serde_json::to_string(&e)?)?;
                s
            }
        };
        log.done.push(Eval {
            x: x.clone(),
            score,
        });
        let best = log
            .done
            .iter()
            .map(|e| e.score)
            .fold(f64::INFINITY, f64::min);
        search.bar.set_message(format!("best {best:.3} m"));
        search.bar.inc(1);
        Ok(score)
    }
}

#[derive(Debug, Serialize)]
struct TuneReport {
    mode: String,
    world: String,
    budget: usize,
    evaluations: usize,
    training_seeds: [u64; 2],
    test_seeds: [u64; 2],
    /// Link-loss runs per evaluation (the team's; none for the boat alone).
    fault_runs: usize,
    knobs: Vec<(String, f64, f64)>,
    train_start: f64,
    train_best: f64,
    test_start: f64,
    test_best: f64,
    wall_s: f64,
    out: String,
}

/// Kept evaluations under `settings` (none, and the log restarted, if the
/// settings differ).
fn open_state(dir: &Path, settings: &Settings) -> anyhow::Result<Log> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let settings_path = dir.join("settings.json");
    let evals_path = dir.join("evals.jsonl");
    let same = std::fs::read_to_string(&settings_path)
        .ok()
        .and_then(|t| serde_json::from_str::<Settings>(&t).ok())
        .is_some_and(|s| s == *settings);
    let kept: Vec<Eval> = if same {
        std::fs::read_to_string(&evals_path)
            .unwrap_or_default()
            .lines()
            .map_while(|l| serde_json::from_str(l).ok())
            .collect()
    } else {
        std::fs::write(&settings_path, serde_json::to_string_pretty(settings)?)?;
        std::fs::write(&evals_path, "")?;
        Vec::new()
    };
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(&evals_path)
        .with_context(|| format!("opening {}", evals_path.display()))?;
    Ok(Log {
        kept,
        file,
        path: evals_path,
        done: Vec::new(),
    })
}

fn first_simplex(n: usize) -> Vec<Vec<f64>> {
    let mut s = vec![vec![0.0; n]];
    for i in 0..n {
        let mut v = vec![0.0; n];
        v[i] = FIRST_STEP.ln();
        s.push(v);
    }
    s
}

pub fn run(base: &Config, a: &TuneArgs) -> anyhow::Result<()> {
    let wall = std::time::Instant::now();
    // Refused before any evaluation: held-out missions must stay held out.
    let test_set = test_seeds(a.test_missions)?;
    let test_faults = test_seeds(a.fault_seeds)?;
    let mode = Mode::from(a.mode);
    let train_faults = fault_seeds(mode, training_seeds(a.fault_seeds));
    let world = runner::WorldKind::from(a.world);
    let state = a
        .state
        .clone()
        .unwrap_or_else(|| a.out.with_extension("state"));
    let settings = Settings {
        mode: mode.name().into(),
        world: world.name(),
        missions: a.missions,
        fault_seeds: train_faults.len(),
        base: base.to_toml(),
    };
    let log = open_state(&state, &settings)?;
    let n = knobs(mode).len();
    let bar = indicatif::ProgressBar::new(a.budget as u64);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("tune {msg} [{bar:40}] {pos}/{len} ({elapsed})")
    {
        bar.set_style(style);
    }
    let search = Search {
        objective: Objective {
            base,
            mode,
            world,
            seeds: training_seeds(a.missions).collect(),
            fault_seeds: train_faults,
            jobs: a.jobs,
        },
        log: std::sync::Mutex::new(log),
        budget: a.budget.max(n + 1),
        bar,
    };
    let solver = NelderMead::new(first_simplex(n)).with_sd_tolerance(1e-4)?;
    // Stopping on the budget is an error to argmin; the log has the best.
    if let Err(e) = Executor::new(Cost(&search), solver)
        .configure(|s| s.max_iters(a.budget as u64))
        .run()
    {
        tracing::info!(reason = %e, "tuning stopped");
    }
    search.bar.finish();
    let done = search.log.into_inner().map(|l| l.done).unwrap_or_default();
    let start = done.first().map_or(f64::NAN, |e| e.score);
    let best = done
        .iter()
        .min_by(|p, q| p.score.total_cmp(&q.score))
        .cloned()
        .context("no evaluation was made")?;
    let tuned = apply(base, mode, &best.x);
    write_config(&a.out, &tuned, a, &best)?;
    let fault_runs = search.objective.fault_seeds.len();
    let test = Objective {
        seeds: test_set.collect(),
        fault_seeds: fault_seeds(mode, test_faults),
        ..search.objective
    };
    let mut probe = base.clone();
    let knob_values = knobs(mode)
        .iter()
        .map(|k| {
            let from = *(k.at)(&mut probe, mode);
            let mut t = tuned.clone();
            (k.name.to_string(), from, *(k.at)(&mut t, mode))
        })
        .collect();
    let report = TuneReport {
        mode: mode.name().into(),
        world: world.name(),
        budget: a.budget,
        evaluations: done.len(),
        training_seeds: [TRAIN_SEED_BASE, TRAIN_SEED_BASE + a.missions as u64 - 1],
        test_seeds: [TEST_SEED_BASE, TEST_SEED_BASE + a.test_missions as u64 - 1],
        fault_runs,
        knobs: knob_values,
        train_start: start,
        train_best: best.score,
        test_start: test.score(base),
        test_best: test.score(&tuned),
        wall_s: wall.elapsed().as_secs_f64(),
        out: a.out.display().to_string(),
    };
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(state.join("report.json"), &json)?;
    println!("{json}");
    Ok(())
}

/// The whole tuned configuration, with how it was made as a header.
fn write_config(path: &Path, cfg: &Config, a: &TuneArgs, best: &Eval) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let header = format!(
        "# Made by `tether-team tune --mode {} --world {} --budget {} --missions {}`\n\
         # (training seeds from {TRAIN_SEED_BASE}); training score {:.4} m.\n",
        Mode::from(a.mode).name(),
        runner::WorldKind::from(a.world).name(),
        a.budget,
        a.missions,
        best.score
    );
    std::fs::write(path, header + &cfg.to_toml())
        .with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_knobs_scale_only_their_mode() {
        let base = Config::default();
        let team = knobs(Mode::Team);
        let x: Vec<f64> = (0..team.len()).map(|i| 0.1 * (i as f64 + 1.0)).collect();
        let t = apply(&base, Mode::Team, &x);
        assert_eq!(t.mpc.usv_only, base.mpc.usv_only);
        let h = t.mpc.weights.usv_heading / base.mpc.weights.usv_heading;
        assert!((h - 0.3_f64.exp()).abs() < 1e-12, "{h}");
        assert_eq!(
            t.mpc.weights.object_position,
            base.mpc.weights.object_position
        );
        let alone = knobs(Mode::UsvOnly);
        assert!(alone.len() < team.len());
        let u = apply(&base, Mode::UsvOnly, &vec![1.0; alone.len()]);
        assert_eq!(u.mpc.weights, base.mpc.weights);
        assert_eq!(u.mpc.tether_min_tension_n, base.mpc.tether_min_tension_n);
        let l = u.mpc.usv_only.los_lookahead_m / base.mpc.usv_only.los_lookahead_m;
        assert!((l - 1.0_f64.exp()).abs() < 1e-12);
        // Clamped to the range and to what the configuration allows: the
        // result still valid.
        let far = apply(&base, Mode::Team, &vec![50.0; team.len()]);
        let f = far.mpc.weights.usv_heading / base.mpc.weights.usv_heading;
        assert!((f - MAX_FACTOR).abs() < 1e-9, "{f}");
        assert_eq!(far.mpc.los_lookahead_m, config::MAX_LOS_LOOKAHEAD_M);
        assert_eq!(
            far.mpc.tether_uav_min_tension_n,
            config::MAX_TENSION_FLOOR_N
        );
        assert_eq!(far.validate(), Ok(()));
    }

    fn summary(distance_m: f64, tension_n: f64, uav_z: f64) -> Summary {
        let sample = |t_s: f64| record::Sample {
            t_s,
            distance_m,
            reference: [0.0; 2],
            object: [0.0; 3],
            usv: [0.0; 3],
            uav: Some([0.0, 0.0, uav_z]),
            uav_clearance_m: Some(uav_z),
            object_speed_m_s: 0.0,
            usv_speed_m_s: 0.0,
            usv_surge_m_s: 1.0,
            uav_speed_m_s: Some(0.0),
            usv_tension_n: tension_n,
            uav_tension_n: tension_n,
            mpc_solve_us: 1.0,
            mpc_iterations: 1,
            fallback: false,
            max_slack: 0.0,
        };
        let samples: Vec<_> = (0..10).map(|i| sample(0.1 * i as f64)).collect();
        Summary::from_samples(&samples, record::SummaryInfo::default())
    }

    #[test]
    fn the_team_is_scored_on_the_suites_link_loss_and_the_boat_alone_is_not() {
        let (f, _) = link_loss().expect("the suite has a link loss");
        assert!(matches!(f.kind, mission::FaultKind::UavLost(_)));
        assert_eq!(f.at_s, runner::FAULT_AT_S);
        assert_eq!(
            fault_seeds(Mode::Team, 2000..2004),
            vec![2000, 2001, 2002, 2003]
        );
        assert!(fault_seeds(Mode::UsvOnly, 2000..2004).is_empty());
    }

    #[test]
    fn a_run_scores_its_distance_and_pays_for_slack_and_a_low_uav() {
        let good = run_score(Some(&summary(0.2, 50.0, 3.0)));
        assert!((good - 0.2).abs() < 1e-12, "{good}");
        let slack = run_score(Some(&summary(0.2, 0.0, 3.0)));
        assert!((slack - (0.2 + SLACK_M)).abs() < 1e-12, "{slack}");
        let low = run_score(Some(&summary(0.2, 50.0, 0.5)));
        assert!((low - (0.2 + 0.5 * FLOOR_M_PER_M)).abs() < 1e-9, "{low}");
        assert_eq!(run_score(None), FAILED_M);
        assert_eq!(run_score(Some(&summary(f64::NAN, 50.0, 3.0))), FAILED_M);
        // A crash is the worst, whatever the distance before it.
        let mut drowned = summary(0.1, 50.0, 3.0);
        drowned.failure = Some(record::Failure {
            cause: "uav in water".into(),
            t_s: 5.0,
            detail: "uav in water: 0.01 m under".into(),
        });
        assert_eq!(run_score(Some(&drowned)), FAILED_M);
    }

    #[test]
    fn a_stopped_search_resumes_on_its_kept_evaluations() {
        let dir = tempfile::tempdir().expect("tempdir");
        let s = Settings {
            mode: "team".into(),
            world: "field".into(),
            missions: 2,
            fault_seeds: 0,
            base: "x".into(),
        };
        let log = open_state(dir.path(), &s).expect("open");
        assert!(log.kept.is_empty());
        let mut f = log.file;
        let e = Eval {
            x: vec![0.1, 1.0 / 3.0],
            score: 0.25,
        };
        writeln!(f, "{}", serde_json::to_string(&e).expect("json")).expect("write");
        drop(f);
        let mut log = open_state(dir.path(), &s).expect("reopen");
        assert_eq!(log.kept.len(), 1);
        assert_eq!(
            log.replay(&e.x).expect("replay"),
            Some(0.25),
            "the point must come back bit for bit"
        );
        // A search that asks for another point evaluates it afresh.
        assert_eq!(log.replay(&[0.0, 0.0]).expect("replay"), None);
        assert!(log.kept.is_empty());
        // Other settings: nothing is replayed.
        let other = Settings { missions: 3, ..s };
        assert!(open_state(dir.path(), &other)
            .expect("other")
            .kept
            .is_empty());
    }
}
