//! The README's headline figures, guarded: a reduced `experiment paper`
//! and `experiment field` (the paper's line, circle and hit as the tables
//! have them, and the first test-seed random missions), each figure held
//! within about 25 % of what the README reports, so a regression fails CI;
//! also the outcomes: failed runs by cause, the UAV's lowest, the boat's
//! astern share, fallback ticks, and the team closer than the boat alone.
//! The runs are the experiments' own (same missions, seeds and options).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use config::Config;
use mission::{Mission, Mode};
use runner::missions::{circle_hit, random_mission, TEST_SEED_BASE};
use runner::{run_mission, RunOptions, Summary, WorldKind};

/// The first random missions of the test set (the table has 60).
const RANDOM: u64 = 4;

struct Figures {
    line_m: f64,
    circle_m: f64,
    recovery_s: Option<f64>,
    random_m: f64,
    slack: f64,
    /// The UAV's lowest clearance over the water in the runs that did not
    /// fail, m (None: no UAV).
    uav_lowest_m: Option<f64>,
    /// The largest fraction of a run the boat spent going astern.
    astern: f64,
    /// MPC ticks that fell back to the previous plan, over all runs.
    fallbacks: u64,
    /// The runs that failed ("line", "hit", "random N") and their causes.
    failed: &'static [(&'static str, &'static str)],
}

/// The runs of `figures` that failed, as `Figures::failed` names them.
#[derive(Debug, PartialEq)]
struct Failed(Vec<(String, String)>);

/// The configuration each table is measured with: the shipped defaults
/// (tuned in the harbour) there, the same tuner's output for the other
/// worlds in theirs (docs/tuning.md).
fn config(world: WorldKind) -> Config {
    match world {
        WorldKind::Field | WorldKind::Only { .. } | WorldKind::FieldWithout { .. } => {
            Config::default()
        }
        WorldKind::FieldRough => tests::repo_config("field-rough-tuned.toml"),
        WorldKind::Nominal => tests::repo_config("nominal-tuned.toml"),
    }
}

fn figures(mode: Mode, world: WorldKind) -> (Figures, Failed) {
    let cfg = config(world);
    let run = |m: &Mission, seed: u64| {
        let mut o = RunOptions::new(mode, seed);
        o.world = world;
        run_mission(&cfg, m, &o).expect("run")
    };
    let line = run(&Mission::paper_line(), 0).summary;
    let hit = run(&circle_hit(), 0);
    let circle: Summary = *hit.undisturbed.expect("the hit's undisturbed twin");
    let random: Vec<Summary> = (0..RANDOM)
        .map(|k| run(&random_mission(TEST_SEED_BASE + k), TEST_SEED_BASE + k).summary)
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let random_m = mean(&random.iter().map(|s| s.mean_distance_m).collect::<Vec<_>>());
    let slack = mean(&random.iter().map(|s| s.slack_fraction).collect::<Vec<_>>());
    let named: Vec<(String, &Summary)> = [
        ("line".to_string(), &line),
        ("hit".to_string(), &hit.summary),
    ]
    .into_iter()
    .chain((0..).map(|k| format!("random {k}")).zip(&random))
    .collect();
    let failed = Failed(
        named
            .iter()
            .filter_map(|(n, s)| s.failure.as_ref().map(|f| (n.clone(), f.cause.clone())))
            .collect(),
    );
    let runs = || named.iter().map(|(_, s)| *s);
    let uav_lowest_m = runs()
        .filter(|s| s.failure.is_none())
        .filter_map(|s| s.uav_min_altitude_m)
        .reduce(f64::min);
    let f = Figures {
        line_m: line.mean_distance_m,
        circle_m: circle.mean_distance_m,
        recovery_s: hit.summary.recovery_time_s,
        random_m,
        slack,
        uav_lowest_m,
        astern: runs().map(|s| s.usv_astern_fraction).fold(0.0, f64::max),
        fallbacks: runs().map(|s| s.fallbacks).sum(),
        failed: &[],
    };
    eprintln!(
        "{mode:?}, {world:?}: line {:.4} m, circle {:.4} m, recovery {:?} s, random {:.4} m, slack {:.4}, \
         UAV lowest {:?} m, astern {:.4}, fallbacks {}, failed {failed:?}",
        f.line_m, f.circle_m, f.recovery_s, f.random_m, f.slack, f.uav_lowest_m, f.astern, f.fallbacks
    );
    (f, failed)
}

/// The failed runs as reported, to compare with [`Failed`].
fn reported_failures(f: &Figures) -> Failed {
    Failed(
        f.failed
            .iter()
            .map(|&(n, c)| (n.to_string(), c.to_string()))
            .collect(),
    )
}

/// UAV lowest, astern and fallbacks are these runs' own (the line, the
/// hit and four random missions; the README's tables give them over 60),
/// measured again when the simulated UAV began to fly on its estimate
/// (docs/experiments.md, "Three worlds").
///
/// What the README's nominal table reports for these runs (with
/// `configs/nominal-tuned.toml`; line, circle, recovery as there; the
/// random missions' figures are these four's), team then boat alone.
const TEAM: Figures = Figures {
    line_m: 0.0519,
    circle_m: 0.0631,
    recovery_s: Some(17.9),
    random_m: 0.0519,
    slack: 0.0088,
    uav_lowest_m: Some(0.90),
    astern: 0.0119,
    fallbacks: 0,
    failed: &[],
};
const ALONE: Figures = Figures {
    line_m: 0.1035,
    circle_m: 0.2216,
    recovery_s: Some(23.3),
    random_m: 0.1663,
    slack: 0.0226,
    uav_lowest_m: None,
    astern: 0.0,
    fallbacks: 0,
    failed: &[],
};
/// The same runs in the rough field world (`experiment field --world
/// field-rough --config configs/field-rough-tuned.toml`'s table: open
/// water, plain receivers, with the settings tuned on it).
const FIELD_TEAM: Figures = Figures {
    line_m: 1.3185,
    circle_m: 1.0067,
    recovery_s: Some(7.0),
    random_m: 1.2842,
    slack: 0.1564,
    uav_lowest_m: Some(0.42),
    astern: 0.0455,
    fallbacks: 0,
    failed: &[],
};
const FIELD_ALONE: Figures = Figures {
    line_m: 2.8558,
    circle_m: 2.0670,
    recovery_s: Some(7.9),
    random_m: 3.5562,
    slack: 0.5798,
    uav_lowest_m: None,
    astern: 0.1282,
    fallbacks: 0,
    failed: &[],
};

/// The same runs in the field world's default harbour preset (`experiment
/// field`'s table), with the shipped defaults (tuned in this world).
const HARBOUR_TEAM: Figures = Figures {
    line_m: 0.6719,
    circle_m: 0.4396,
    recovery_s: Some(9.9),
    random_m: 0.4070,
    slack: 0.3075,
    uav_lowest_m: Some(0.75),
    astern: 0.0212,
    fallbacks: 0,
    failed: &[],
};
const HARBOUR_ALONE: Figures = Figures {
    line_m: 3.0582,
    circle_m: 1.6618,
    recovery_s: Some(7.5),
    random_m: 2.4593,
    slack: 0.7084,
    uav_lowest_m: None,
    astern: 0.0,
    fallbacks: 0,
    failed: &[],
};

/// The team no more than 25 % worse than reported (a better figure passes:
/// update the README and this table).
fn at_most(name: &str, got: f64, reported: f64) {
    assert!(
        got <= 1.25 * reported,
        "{name}: {got} against {reported} reported"
    );
}

/// The boat alone within 25 % either way: a baseline made worse would
/// flatter the team's ratio.
fn within(name: &str, got: f64, reported: f64) {
    assert!(
        (got - reported).abs() <= 0.25 * reported,
        "{name}: {got} against {reported} reported"
    );
}

/// What the runs must not do beyond what is reported: the UAV no lower
/// (by 25 % or 0.1 m, whichever is more), the boat no more astern (25 %
/// or 1 point), no more fallback ticks.
fn outcomes(who: &str, got: &Figures, reported: &Figures) {
    match (got.uav_lowest_m, reported.uav_lowest_m) {
        (Some(g), Some(r)) => assert!(
            g >= r - (0.25 * r).max(0.1),
            "{who} UAV lowest {g} m against {r} m reported"
        ),
        (g, r) => assert_eq!(
            g.is_some(),
            r.is_some(),
            "{who} UAV lowest {g:?} against {r:?}"
        ),
    }
    let astern = (1.25 * reported.astern).max(reported.astern + 0.01);
    assert!(
        got.astern <= astern,
        "{who} astern {} against {}",
        got.astern,
        reported.astern
    );
    assert!(
        got.fallbacks <= reported.fallbacks,
        "{who} fallback ticks {} against {}",
        got.fallbacks,
        reported.fallbacks
    );
}

#[test]
fn the_readmes_figures_hold() {
    check(WorldKind::Nominal, &TEAM, &ALONE);
}

#[test]
fn the_readmes_field_figures_hold() {
    check(WorldKind::FieldRough, &FIELD_TEAM, &FIELD_ALONE);
}

#[test]
fn the_readmes_harbour_figures_hold() {
    check(WorldKind::Field, &HARBOUR_TEAM, &HARBOUR_ALONE);
}

fn check(world: WorldKind, reported_team: &Figures, reported_alone: &Figures) {
    let (team, team_failed) = figures(Mode::Team, world);
    assert_eq!(
        team_failed,
        reported_failures(reported_team),
        "team's failed runs"
    );
    at_most("team line", team.line_m, reported_team.line_m);
    at_most("team circle", team.circle_m, reported_team.circle_m);
    match reported_team.recovery_s {
        Some(reported) => {
            let rec = team.recovery_s.expect("the team recovers from the hit");
            at_most("team recovery", rec, reported);
        }
        None => assert_eq!(team.recovery_s, None, "a recovery where none is reported"),
    }
    at_most("team random", team.random_m, reported_team.random_m);
    at_most("team slack", team.slack, reported_team.slack);
    outcomes("team", &team, reported_team);
    let (alone, alone_failed) = figures(Mode::UsvOnly, world);
    outcomes("alone", &alone, reported_alone);
    // The README's claim in every world: the team holds the circle and the
    // random missions closer than the boat alone.
    assert!(
        team.circle_m < alone.circle_m,
        "circle: team {} alone {}",
        team.circle_m,
        alone.circle_m
    );
    assert!(
        team.random_m < alone.random_m,
        "random: team {} alone {}",
        team.random_m,
        alone.random_m
    );
    assert_eq!(
        alone_failed,
        reported_failures(reported_alone),
        "boat alone's failed runs"
    );
    within("alone line", alone.line_m, reported_alone.line_m);
    within("alone circle", alone.circle_m, reported_alone.circle_m);
    let rec = alone
        .recovery_s
        .expect("the boat alone recovers from the hit");
    let reported = reported_alone.recovery_s.unwrap_or(f64::NAN);
    within("alone recovery", rec, reported);
    within("alone random", alone.random_m, reported_alone.random_m);
    // A small slack is mostly noise: held within 25 % or 1 point.
    let bound = (1.25 * reported_alone.slack).max(reported_alone.slack + 0.01);
    assert!(alone.slack < bound, "alone slack {}", alone.slack);
}
