//! The UAV's yield (`mission::uav_yield`): a hit that yanks the object away
//! from the UAV, from either side, on a line and on a turn. Seeded,
//! closed-loop, in release (scripts/test-all).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use config::Config;
use mission::{Direction, Disturbance, Event, Mission, Mode};
use runner::{run_mission, RunEvent, RunOptions};

fn with_hit(mut m: Mission, at_s: f64, force_n: f64, direction: Direction) -> Mission {
    m.disturbances.push(Disturbance {
        at_s,
        force_n,
        duration_s: 0.5,
        direction,
    });
    m
}

fn run(m: &Mission) -> runner::RunResult {
    let mut o = RunOptions::new(Mode::Team, 1);
    o.recovery = false;
    run_mission(&Config::default(), m, &o).expect("run")
}

fn yielded(r: &runner::RunResult) -> (bool, bool) {
    let has = |f: fn(&Event) -> bool| {
        r.events
            .iter()
            .any(|(_, e)| matches!(e, RunEvent::Loop(x) if f(x)))
    };
    (
        has(|e| matches!(e, Event::UavYielded(_))),
        has(|e| matches!(e, Event::UavYieldEnded)),
    )
}

/// 500 N for 0.5 s drags a UAV that keeps tracking to 0.87 m on the circle
/// and 0.91 m on the line (hits from the right); giving way keeps it
/// above its 1 m floor from either side.
#[test]
fn a_hit_from_either_side_on_a_line_or_a_turn_is_given_way_to_above_the_floor() {
    let cases = [
        ("line", Mission::paper_line(), 30.0),
        ("turn", Mission::paper_circle(), 40.0),
    ];
    for (name, m, at) in cases {
        for dir in [Direction::Left, Direction::Right] {
            let r = run(&with_hit(m.clone(), at, 500.0, dir));
            let s = &r.summary;
            let low = s.uav_min_altitude_m.expect("a UAV");
            assert!(low > 1.0, "{name} {dir:?}: the UAV down to {low} m");
            assert_eq!(
                yielded(&r),
                (true, true),
                "{name} {dir:?}: a yield, and its end"
            );
            assert!(!s.degraded_to_usv_only && !s.nan_detected, "{name} {dir:?}");
        }
    }
}

/// A calm lap never yields: the triggers are speeds no plan makes.
#[test]
fn a_calm_lap_does_not_yield() {
    let r = run(&Mission::paper_circle());
    assert_eq!(yielded(&r), (false, false));
}
