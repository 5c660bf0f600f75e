//! The simulated loop on estimated state and under a field team's faults.
//! Seeded; they assert behaviour, not timing. Run in release.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use config::Config;
use mission::{Event, Fault, FaultKind, Mission, Mode};
use record::Topic;
use runner::{fault_suite, run_fault, run_mission, RunEvent, RunOptions, WorldKind};

fn circle(ideal: bool) -> runner::RunResult {
    let mut o = RunOptions::new(Mode::Team, 0);
    o.ideal_state = ideal;
    run_mission(&Config::default(), &Mission::paper_circle(), &o).expect("run")
}

#[test]
fn the_circle_on_estimated_state_is_within_10_cm_of_ground_truth() {
    let est = circle(false);
    let ideal = circle(true);
    let (e, i) = (est.summary.mean_distance_m, ideal.summary.mean_distance_m);
    assert_eq!(est.summary.state, "estimated");
    assert!(e - i <= 0.1, "estimated {e} m vs ideal {i} m");
    // The estimators did work: their error is measured and small, not zero.
    let rms = est.summary.object_estimate_rms_m.expect("measured");
    assert!(rms > 0.0 && rms < 0.2, "object estimate RMS {rms} m");
    let rms = est.summary.usv_estimate_rms_m.expect("measured");
    assert!(rms > 0.0 && rms < 0.5, "USV estimate RMS {rms} m");
    assert_eq!(est.summary.stops, 0);
    // The UAV's own estimate is 30 ms late (the RTK preset); the firm
    // heading (docs/tuning.md) leaves the lines slack 9.5 % of the lap.
    assert!(est.summary.slack_fraction < 0.12, "{:?}", est.summary);
}

/// Each fault on ten test seeds of the calm world: survived at least 8
/// times in 10 (the link loss is the weak one: 17 of 20 on test seeds,
/// 15 on training, `experiment faults --seeds 20 [--seed-set training]`;
/// docs/experiments.md), the UAV above 1 m in every run (lowest 1.37 m
/// over those 360 runs).
#[test]
fn every_fault_is_survived_at_its_rate_over_seeds() {
    let seeds: Vec<u64> = runner::missions::test_seeds(10).expect("seeds").collect();
    let reports = runner::fault_runs(
        &Config::default(),
        &seeds,
        WorldKind::Nominal,
        runner::FAULT_AT_S,
        2,
    );
    let rates = runner::rates(&reports);
    assert_eq!(rates.len(), fault_suite(runner::FAULT_AT_S).len());
    for r in &rates {
        assert_eq!(r.runs, 10, "{r:#?}");
        assert!(r.survival_rate >= 0.8, "{r:#?}");
        assert!(r.uav_lowest_m.is_some_and(|z| z >= 1.0), "{r:#?}");
        assert!(r.failures.keys().all(|c| c != "uav in water"), "{r:#?}");
    }
}

/// Each fault's defined response, on one seed (the rates above are the
/// verdict on survival).
#[test]
fn every_fault_on_the_circle_shows_its_defined_response() {
    let cfg = Config::default();
    let m = Mission::paper_circle();
    let base = circle(false).summary.mean_distance_m;
    let suite = fault_suite(40.0);
    // Two at a time: the CI machine has two cores.
    let reports: Vec<_> = suite
        .chunks(2)
        .flat_map(|pair| {
            std::thread::scope(|s| {
                let hs: Vec<_> = pair
                    .iter()
                    .map(|(f, v)| {
                        let (cfg, m) = (&cfg, &m);
                        s.spawn(move || {
                            run_fault(cfg, m, *f, v.clone(), &RunOptions::new(Mode::Team, 0), base)
                                .expect("run")
                        })
                    })
                    .collect();
                hs.into_iter()
                    .map(|h| h.join().expect("no panic"))
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    for (rep, run) in &reports {
        assert!(!run.summary.nan_detected);
        assert_eq!(run.summary.failure, None, "{rep:#?}");
        // Never a refused (NaN or out of range) thrust command.
        assert!(
            !run.events
                .iter()
                .any(|(_, e)| matches!(e, RunEvent::Loop(Event::ThrustRefused(_)))),
            "{}: {:?}",
            rep.fault,
            run.events
        );
        assert!(
            rep.events.iter().any(|e| e.contains("FaultStarted")),
            "{rep:#?}"
        );
    }
    let by = |name: &str| {
        reports
            .iter()
            .find(|(r, _)| r.fault == name)
            .expect("in the suite")
    };
    // UAV lost: the mission goes on as USV-only to its end.
    let (rep, run) = by("uav_lost");
    assert!(rep.response.contains("degraded to usv-only"), "{rep:#?}");
    // Its link came back after 10 s: the UAV is flown again.
    assert!(rep.response.contains("rejoined"), "{rep:#?}");
    assert!(run.summary.degraded_to_usv_only);
    assert!(run
        .events
        .iter()
        .any(|(_, e)| *e == RunEvent::Loop(Event::Finished)));
    // GNSS out for 5 s: dead reckoning keeps the object within 2.5 m
    // (measured 2.0 m; 1.8 m on the UAV's exact state).
    let (rep, _) = by("gnss_dropout");
    assert!(rep.response.contains("dead reckoning"), "{rep:#?}");
    assert!(rep.peak_distance_m <= 2.5, "{rep:#?}");
    // IMU NaN or frozen: the heading comes from the course meanwhile.
    for (rep, _) in reports.iter().filter(|(r, _)| r.fault == "imu_invalid") {
        assert!(rep.response.contains("course"), "{rep:#?}");
    }
}

#[test]
fn faults_and_responses_are_in_the_mcap_log() {
    let dir = std::env::temp_dir().join(format!("tether-team-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("run.mcap");
    let text = "[path]\nspeed = 1.0\nsegments = [{ line = { length = 25.0 } }]\n\
        [[fault]]\nkind = \"gnss_dropout\"\nat_s = 12.0\nduration_s = 3.0\n";
    let m = Mission::from_toml_str(text, "gnss.toml", "gnss").expect("mission");
    assert_eq!(
        m.faults,
        vec![Fault {
            at_s: 12.0,
            duration_s: 3.0,
            kind: FaultKind::GnssDropout
        }]
    );
    let mut o = RunOptions::new(Mode::Team, 2);
    o.log_path = Some(path.clone());
    run_mission(&Config::default(), &m, &o).expect("run");
    let bytes = std::fs::read(&path).expect("read back");
    let mut events = Vec::new();
    let mut estimates = 0;
    for msg in mcap::MessageStream::new(&bytes).expect("mcap") {
        let msg = msg.expect("valid");
        if msg.channel.topic == Topic::Events.name() {
            events.push(String::from_utf8_lossy(&msg.data).into_owned());
        }
        if msg.channel.topic == Topic::Estimate.name() {
            estimates += 1;
        }
    }
    let has = |s: &str| events.iter().any(|e| e.contains(s));
    assert!(has("FaultStarted(gnss_dropout)"), "{events:?}");
    assert!(has("DeadReckoning"), "{events:?}");
    assert!(has("FaultEnded(gnss_dropout)"), "{events:?}");
    assert!(estimates > 200, "{estimates} estimate messages");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The simulated PX4 is flashed with PX4's defaults (on offboard loss
/// without RC: Return, which climbs on the line). `check` refuses to
/// start, naming the parameter; flashed with the tethered value it starts.
/// (`set`, the default, writes it: every other run here.)
#[test]
fn px4s_defaults_are_refused_before_the_team_flies() {
    let mut cfg = Config::default();
    cfg.uav_link.px4_parameters = config::Px4ParamPolicy::Check;
    let o = RunOptions::new(Mode::Team, 0);
    let m = Mission::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../missions/line.toml"
    )))
    .expect("mission");
    let e = run_mission(&cfg, &m, &o).expect_err("PX4's defaults pass the check");
    assert!(e.to_string().contains("NAV_RCL_ACT = 2"), "{e}");
    cfg.uav
        .autopilot
        .parameters
        .insert("NAV_RCL_ACT".into(), 1.0);
    let r = run_mission(&cfg, &m, &o).expect("the tethered value passes");
    assert!(r.summary.failure.is_none(), "{:?}", r.summary.failure);
}

/// A mission file's text run in team mode on seed 2, in process, and the
/// loop's events.
fn team_run_on_seed_2(text: &str) -> (runner::RunResult, Vec<Event>) {
    let m = Mission::from_toml_str(text, "faults.toml", "faults").expect("mission");
    let r = run_mission(&Config::default(), &m, &RunOptions::new(Mode::Team, 2)).expect("run");
    let events = r
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            RunEvent::Loop(l) => Some(l.clone()),
            _ => None,
        })
        .collect();
    (r, events)
}

/// One way at a time (in process): with the uplink lost the vehicle is
/// still heard, PX4's failsafe takes it to Hold, the boat goes on alone
/// ("left OFFBOARD"), and the team is whole again once PX4 is back in
/// OFFBOARD by itself; with the downlink lost it is a silence. Neither
/// releases the UAV for good, neither asks OFFBOARD again, and the UAV
/// stays above 1 m.
#[test]
fn a_link_lost_one_way_degrades_and_rejoins_without_asking_offboard_again() {
    for (lost, said) in [("uplink", "left OFFBOARD"), ("downlink", "link lost")] {
        let text = format!(
            "[path]\nspeed = 1.0\nsegments = [{{ line = {{ length = 60.0 }} }}]\n\
             [[fault]]\nkind = \"uav_lost\"\nlost = \"{lost}\"\nat_s = 20.0\nduration_s = 3.0\n"
        );
        let (r, loop_events) = team_run_on_seed_2(&text);
        let degraded = loop_events
            .iter()
            .position(|e| matches!(e, Event::DegradedToUsvOnly(w) if w.contains(said)));
        let rejoined = loop_events.iter().position(|e| *e == Event::Rejoined);
        assert!(
            degraded.is_some() && rejoined > degraded,
            "{lost}: {loop_events:?}"
        );
        let asked = loop_events
            .iter()
            .filter(|e| **e == Event::OffboardRequested)
            .count();
        assert_eq!(asked, 1, "{lost}: {loop_events:?}");
        assert!(
            r.summary.failure.is_none(),
            "{lost}: {:?}",
            r.summary.failure
        );
        assert!(
            r.summary.uav_min_altitude_m.is_some_and(|z| z > 1.0),
            "{lost}: {:?}",
            r.summary
        );
    }
}

/// The UAV's own GNSS lost mid-mission (in process), 3 s and 8 s: the
/// vehicle is still heard, so it is no link loss. The boat goes on alone at
/// once saying why; the short loss is dead reckoned by PX4 (its Hold
/// while nobody streams), the long one outlasts EKF2_NOAID_TOUT (5 s) and
/// PX4 descends, as it does with no position to hold. Both rejoin when the
/// fix is back and PX4 returns to OFFBOARD by itself; neither asks OFFBOARD
/// again.
#[test]
fn the_uavs_gnss_lost_is_told_from_a_link_loss_and_rejoined_after() {
    for secs in [3.0, 8.0] {
        let text = format!(
            "[path]\nspeed = 1.0\nsegments = [{{ line = {{ length = 60.0 }} }}]\n\
             [[fault]]\nkind = \"uav_gnss_lost\"\nat_s = 20.0\nduration_s = {secs}\n"
        );
        let (r, loop_events) = team_run_on_seed_2(&text);
        let degraded = loop_events.iter().position(
            |e| matches!(e, Event::DegradedToUsvOnly(w) if w.contains("GNSS has no fix")),
        );
        let rejoined = loop_events.iter().position(|e| *e == Event::Rejoined);
        assert!(
            degraded.is_some() && rejoined > degraded,
            "{secs} s: {loop_events:?}"
        );
        let asked = loop_events
            .iter()
            .filter(|e| **e == Event::OffboardRequested)
            .count();
        assert_eq!(asked, 1, "{secs} s: {loop_events:?}");
        assert!(
            r.summary.failure.is_none(),
            "{secs} s: {:?}",
            r.summary.failure
        );
        // Dead reckoned, the UAV keeps its height; in PX4's Descend it
        // does not (measured: 1.45 m and 0.72 m lowest).
        let lowest = r.summary.uav_min_altitude_m.unwrap_or_default();
        let descended = lowest < 1.0;
        assert_eq!(descended, secs > 5.0, "{secs} s: lowest {lowest:.2} m");
    }
}
