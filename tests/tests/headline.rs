//! The README's headline figures, guarded: a reduced `experiment paper`
//! (the paper's line, circle and hit as the table has them, and the first
//! test-seed random missions) in the nominal world, each figure held within
//! about 25 % of what the README reports, so a regression fails CI.
//! The runs are the experiment's own (same missions, seeds and options).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use config::Config;
use mission::{Mission, Mode};
use runner::missions::{circle_hit, random_mission, TEST_SEED_BASE};
use runner::{run_mission, RunOptions, Summary};

/// The first random missions of the test set (the table has 60).
const RANDOM: u64 = 4;

struct Figures {
    line_m: f64,
    circle_m: f64,
    recovery_s: Option<f64>,
    random_m: f64,
    slack: f64,
}

fn run(m: &Mission, mode: Mode, seed: u64) -> runner::RunResult {
    run_mission(&Config::default(), m, &RunOptions::new(mode, seed)).expect("run")
}

fn figures(mode: Mode) -> Figures {
    let line = run(&Mission::paper_line(), mode, 0).summary;
    let hit = run(&circle_hit(), mode, 0);
    let circle: Summary = *hit.undisturbed.expect("the hit's undisturbed twin");
    let random: Vec<Summary> = (0..RANDOM)
        .map(|k| {
            run(
                &random_mission(TEST_SEED_BASE + k),
                mode,
                TEST_SEED_BASE + k,
            )
            .summary
        })
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let random_m = mean(&random.iter().map(|s| s.mean_distance_m).collect::<Vec<_>>());
    let slack = mean(&random.iter().map(|s| s.slack_fraction).collect::<Vec<_>>());
    let f = Figures {
        line_m: line.mean_distance_m,
        circle_m: circle.mean_distance_m,
        recovery_s: hit.summary.recovery_time_s,
        random_m,
        slack,
    };
    eprintln!(
        "{mode:?}: line {:.4} m, circle {:.4} m, recovery {:?} s, random {:.4} m, slack {:.4}",
        f.line_m, f.circle_m, f.recovery_s, f.random_m, f.slack
    );
    f
}

/// What the README's table reports for these runs (line, circle, recovery
/// as there; the random missions' figures are these four's), team then
/// boat alone.
const TEAM: Figures = Figures {
    line_m: 0.0640,
    circle_m: 0.0842,
    recovery_s: Some(26.5),
    random_m: 0.0854,
    slack: 0.1178,
};
const ALONE: Figures = Figures {
    line_m: 0.0680,
    circle_m: 0.7688,
    recovery_s: Some(15.2),
    random_m: 0.1759,
    slack: 0.0195,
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

#[test]
fn the_readmes_figures_hold() {
    let team = figures(Mode::Team);
    at_most("team line", team.line_m, TEAM.line_m);
    at_most("team circle", team.circle_m, TEAM.circle_m);
    let rec = team.recovery_s.expect("the team recovers from the hit");
    at_most("team recovery", rec, TEAM.recovery_s.unwrap_or(f64::NAN));
    at_most("team random", team.random_m, TEAM.random_m);
    at_most("team slack", team.slack, TEAM.slack);
    let alone = figures(Mode::UsvOnly);
    within("alone line", alone.line_m, ALONE.line_m);
    within("alone circle", alone.circle_m, ALONE.circle_m);
    let rec = alone
        .recovery_s
        .expect("the boat alone recovers from the hit");
    within("alone recovery", rec, ALONE.recovery_s.unwrap_or(f64::NAN));
    within("alone random", alone.random_m, ALONE.random_m);
    // Its slack is small: 25 % of it is noise; held within 1 point.
    assert!(
        alone.slack < ALONE.slack + 0.01,
        "alone slack {}",
        alone.slack
    );
}
