//! Closed-loop missions on the simulated team. Seeded; they
//! assert behaviour, not timing. Run in release (see scripts/test-all).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use config::Config;
use mission::{Mission, Mode};
use record::Topic;
use runner::{run_mission, RunOptions};

fn run(mission: &Mission, mode: Mode) -> runner::RunResult {
    run_with(&Config::default(), mission, mode)
}

fn run_with(cfg: &Config, mission: &Mission, mode: Mode) -> runner::RunResult {
    let mut o = RunOptions::new(mode, 1);
    o.recovery = false;
    run_mission(cfg, mission, &o).expect("run")
}

#[test]
fn team_beats_usv_only_on_the_papers_circle() {
    let m = Mission::paper_circle();
    let team = run(&m, Mode::Team);
    let alone = run(&m, Mode::UsvOnly);
    let (t, a) = (team.summary.mean_distance_m, alone.summary.mean_distance_m);
    // Around what the shipped defaults reach here (seed 1): team 0.077 m,
    // the boat alone 0.33 m (its defaults are the harbour's), 3.5 % slack,
    // the UAV at 1.64 m at its lowest; a quarter to a third of room.
    assert!(t < 0.1, "team mean distance {t} m");
    assert!((0.24..0.44).contains(&a), "the boat alone {a} m");
    assert!(t * 4.0 < a, "team {t} m vs USV-only {a} m");
    assert!(team.summary.uav_min_altitude_m.is_some_and(|z| z > 1.25));
    assert!(
        team.summary.slack_fraction < 0.11,
        "slack {}",
        team.summary.slack_fraction
    );
    assert_eq!(team.summary.fallbacks, 0);
    assert!(!team.summary.degraded_to_usv_only);
    // The whole lap was flown.
    assert!(team.summary.duration_s > 125.0);
}

/// In the calm world, on the calm world's tuning (the shipped boat alone's,
/// tuned in the harbour, leaves it 0.25 m behind here, 16 % slack).
#[test]
fn the_line_is_tracked_within_15_cm() {
    let m = Mission::paper_line();
    let cfg = tests::repo_config("nominal-tuned.toml");
    for mode in [Mode::Team, Mode::UsvOnly] {
        let r = run_with(&cfg, &m, mode);
        assert!(
            r.summary.mean_distance_m < 0.15,
            "{mode:?}: {}",
            r.summary.mean_distance_m
        );
        assert!(r.summary.duration_s > 59.0);
    }
}

#[test]
fn no_nan_anywhere_in_a_run() {
    let r = run(&Mission::paper_line(), Mode::Team);
    assert!(!r.summary.nan_detected);
    for s in &r.samples {
        let all = [
            s.t_s,
            s.distance_m,
            s.object[0],
            s.object[1],
            s.object[2],
            s.usv[0],
            s.usv[1],
            s.usv[2],
        ];
        assert!(all.iter().all(|v| v.is_finite()), "{s:?}");
        assert!(s.uav.is_some_and(|u| u.iter().all(|v| v.is_finite())));
        assert!(s.usv_tension_n.is_finite() && s.uav_tension_n.is_finite());
    }
}

#[test]
fn mission_file_errors_name_file_line_and_key() {
    let dir = std::env::temp_dir().join(format!("tether-team-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let f = dir.join("bad.toml");
    std::fs::write(
        &f,
        "[path]\nspeed = 1.0\nsegments = [\n  { arc = { radius = 0.2, angle_deg = 90.0 } },\n]\n",
    )
    .expect("write");
    let e = Mission::load(&f).expect_err("must fail").to_string();
    assert!(
        e.contains("bad.toml") && e.contains("line 4") && e.contains("segments[0].arc.radius"),
        "{e}"
    );
    let missing = Mission::load(&dir.join("nope.toml"))
        .expect_err("must fail")
        .to_string();
    assert!(
        missing.contains("nope.toml") && missing.contains("cannot read"),
        "{missing}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mcap_log_reopens_and_holds_every_channel() {
    let dir = std::env::temp_dir().join(format!("tether-team-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("run.mcap");
    let text = "[path]\nspeed = 1.0\nsegments = [{ line = { length = 10.0 } }]\n";
    let m = Mission::from_toml_str(text, "short.toml", "short").expect("mission");
    let mut o = RunOptions::new(Mode::Team, 3);
    o.log_path = Some(path.clone());
    let r = run_mission(&Config::default(), &m, &o).expect("run");
    assert!(r.samples.len() > 90);
    let bytes = std::fs::read(&path).expect("read back");
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for msg in mcap::MessageStream::new(&bytes).expect("mcap header") {
        let msg = msg.expect("a valid message");
        *seen.entry(msg.channel.topic.clone()).or_default() += 1;
        if msg.channel.topic == Topic::Distance.name() {
            assert_eq!(msg.channel.message_encoding, "ros1");
            assert_eq!(msg.data.len(), 8);
        }
        if msg.channel.topic == Topic::UsvPlan.name() {
            // nav_msgs/Path in "map": a 19-byte header, the pose count, then
            // one 75-byte PoseStamped per stage of the horizon.
            assert_eq!(msg.channel.message_encoding, "ros1");
            let schema = msg.channel.schema.as_ref().expect("schema");
            assert_eq!(schema.name, "nav_msgs/Path");
            let n = u32::from_le_bytes(msg.data[19..23].try_into().expect("4 bytes"));
            assert_eq!(n as usize, Config::default().mpc.horizon);
            assert_eq!(msg.data.len(), 23 + n as usize * 75);
        }
    }
    for t in Topic::ALL {
        // Events only appear when something happens; the run has OffboardRequested at least.
        assert!(
            seen.get(t.name()).copied().unwrap_or(0) > 0,
            "no messages on {}",
            t.name()
        );
    }
    for topic in layout_topics() {
        assert!(
            seen.contains_key(&topic),
            "the Foxglove layout shows {topic}, not in run.mcap"
        );
    }
    every_channel_decodes_independently(&path);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The official mcap reader with its ROS 1 decoder reads every message of
/// `path`; only the types no ROS message holds are JSON, with a schema.
fn every_channel_decodes_independently(path: &std::path::Path) {
    let root = tests::ros::repo_root();
    let out = std::process::Command::new(root.join(".venv-peers/bin/python"))
        .arg(root.join("tests/peers/mcap_decode.py"))
        .arg(path)
        .output()
        .expect("the mcap peer (scripts/test-all installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let json_ok = [Topic::MpcStatus.name(), Topic::Estimate.name()];
    for (topic, c) in d["channels"].as_object().expect("channels") {
        assert_eq!(c["decoded"], c["count"], "{topic}: {c}");
        if json_ok.contains(&topic.as_str()) {
            assert_eq!(c["schema_encoding"], "jsonschema", "{topic}: {c}");
        } else {
            assert_eq!(c["encoding"], "ros1", "{topic}: {c}");
        }
    }
}

/// The channels the Foxglove layout for `run.mcap` shows.
fn layout_topics() -> Vec<String> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../ros/tether_team/foxglove/run-layout.json"
    );
    let text = std::fs::read_to_string(path).expect("the layout");
    let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let mut topics = Vec::new();
    for (_, panel) in v["configById"].as_object().expect("panels") {
        if let Some(t) = panel["topics"].as_object() {
            topics.extend(t.keys().cloned());
        }
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().expect("a path");
            topics.push(path.split('.').next().unwrap_or(path).to_owned());
        }
        if let Some(t) = panel["topicPath"].as_str() {
            topics.push(t.to_owned());
        }
    }
    assert!(topics.len() >= 8, "{topics:?}");
    topics
}

fn circle_hit() -> Mission {
    Mission::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../missions/circle-hit.toml"
    )))
    .expect("circle-hit.toml")
}

/// The paper's 1 kN hit. By the paper's definition (back on each one's own
/// undisturbed mean) the boat alone, whose mean is 0.77 m, is back sooner
/// (15.2 s against 26.5 s, seed 0, estimated state); to a fixed 0.32 m the
/// team is back in 11.8 s and the boat alone never is.
#[test]
fn after_the_hit_the_team_is_back_within_32_cm_and_the_boat_alone_is_not() {
    let hit = circle_hit();
    let cfg = Config::default();
    let team = run_mission(&cfg, &hit, &RunOptions::new(Mode::Team, 0))
        .expect("run")
        .summary;
    let alone = run_mission(&cfg, &hit, &RunOptions::new(Mode::UsvOnly, 0))
        .expect("run")
        .summary;
    let t = team
        .recovery_to_level_s
        .expect("the team gets back within 0.32 m");
    assert!(t < 20.0, "team back within 0.32 m after {t} s");
    assert!(
        alone.recovery_to_level_s.is_none_or(|a| t < a),
        "team {t} s vs USV-only {:?} s",
        alone.recovery_to_level_s
    );
    let paper = team
        .recovery_time_s
        .expect("the team recovers (paper's definition)");
    assert!(paper < 35.0, "team recovery {paper} s");
    assert!(team.mean_distance_m < alone.mean_distance_m);
    assert_eq!(team.fallbacks, 0);
    assert!(!team.nan_detected);
}

/// `experiment paper` takes its circle from the hit's undisturbed twin:
/// that twin must be exactly the run of the mission without its hit.
#[test]
fn the_hits_undisturbed_twin_is_the_run_without_the_hit() {
    let hit = circle_hit();
    let cfg = Config::default();
    let o = RunOptions::new(Mode::Team, 2);
    let r = run_mission(&cfg, &hit, &o).expect("run");
    let twin = r.undisturbed.expect("a twin for the recovery time");
    let mut calm = hit.clone();
    calm.disturbances.clear();
    let c = run_mission(&cfg, &calm, &o).expect("run").summary;
    assert_eq!(twin.mean_distance_m, c.mean_distance_m);
    assert_eq!(twin.slack_fraction, c.slack_fraction);
    assert!(r.summary.mean_distance_m > c.mean_distance_m);
}

/// The second prediction model earns its place: on the hit, the paper's
/// model (configs/paper.toml) leaves the object metres off for over a
/// minute (measured, seed 0: 81.8 s against 14.2 s).
#[test]
fn the_taut_tether_model_recovers_where_the_papers_does_not() {
    let hit = circle_hit();
    let o = RunOptions::new(Mode::Team, 0);
    let tether = run_mission(&Config::default(), &hit, &o)
        .expect("run")
        .summary;
    let paper = run_mission(&tests::repo_config("paper.toml"), &hit, &o)
        .expect("run")
        .summary;
    let t = tether
        .recovery_time_s
        .expect("the taut-tether team recovers");
    assert!(
        paper.recovery_time_s.is_none_or(|p| t < p),
        "taut-tether {t} s vs paper {:?} s",
        paper.recovery_time_s
    );
    assert!(tether.mean_distance_m < paper.mean_distance_m);
}

/// The boat tows bow-first: after the gust at ~8 s of the seed-3 circle, the
/// team with a heading weight of 40 settles into backing along the path with
/// the UAV doing the towing (91 % of the lap astern, 0.17 m) while the
/// tracking figure stays fair. The shipped defaults, on the UAV's shipped
/// estimate, do not (0.0 % astern, 0.093 m).
#[test]
fn the_boat_does_not_tow_stern_first() {
    let mut o = RunOptions::new(Mode::Team, 3);
    o.recovery = false;
    let shipped = Config::default();
    let r = run_mission(&shipped, &Mission::paper_circle(), &o)
        .expect("run")
        .summary;
    assert!(
        r.usv_astern_fraction < 0.02,
        "astern {:.1} % of the lap",
        100.0 * r.usv_astern_fraction
    );
    assert!(
        r.mean_distance_m < 0.12,
        "mean distance {} m",
        r.mean_distance_m
    );
    // And the measure itself sees it: the old heading weight.
    let mut cfg = shipped;
    cfg.mpc.weights.usv_heading = 40.0;
    let old = run_mission(&cfg, &Mission::paper_circle(), &o)
        .expect("run")
        .summary;
    assert!(
        old.usv_astern_fraction > 0.5,
        "astern {:.1} % with heading 40",
        100.0 * old.usv_astern_fraction
    );
}

#[test]
fn the_field_world_is_the_worlds_alone() {
    let cfg = Config::default();
    let m = Mission::paper_circle();
    let field = runner::WorldKind::Field;
    let (ctrl, reference, sim) =
        runner::build_sim(&cfg, &m, Mode::Team, 7, false, &field).expect("world");
    // The controller keeps the nominal configuration, whatever was drawn.
    let mut nominal = cfg.clone();
    nominal.sim.seed = 7;
    assert_eq!(ctrl, nominal);
    let w = sim.world();
    let wc = w.config();
    assert_ne!(wc.usv.mass_kg, cfg.usv.mass_kg);
    assert_ne!(wc.sim.thrust_gain, cfg.sim.thrust_gain);
    assert!(wc.environment.waves.significant_height_m > 0.0);
    let f = &cfg.field;
    assert!(wc.sensors.gnss.latency_s >= f.sensor_error.latency_s[0]);
    assert_eq!(wc.sensors.gnss.horizontal_std_m, f.sensors.gnss_std_m[0]);
    assert_ne!(
        wc.sensors.gnss.horizontal_std_m,
        cfg.sensors.gnss.horizontal_std_m
    );
    assert_eq!(wc.sensors.uav_estimate, f.uav_estimate);
    // And the run starts off its path.
    let off = w
        .object_position()
        .horizontal_distance(reference.at(0.0).position);
    assert!((2.0..=4.01).contains(&off), "{off} m off the path");
}

/// The paper's line in the field world (seed 3, starting off the path):
/// the team reaches its path, flies clear of the water and holds the
/// object closer than the boat alone on the same world (measured: 0.96 m
/// with the path reached at 22.3 s, the UAV at 1.56 m at its lowest; the
/// boat alone 2.02 m). Its lines are slack 80 % of the run: the field
/// control issue, not guarded here.
#[test]
fn a_field_run_reaches_its_path_and_beats_the_boat_alone() {
    let field = |mode| {
        let mut o = RunOptions::new(mode, 3);
        o.world = runner::WorldKind::Field;
        run_mission(&Config::default(), &Mission::paper_line(), &o)
            .expect("run")
            .summary
    };
    let s = field(Mode::Team);
    assert_eq!(s.world, "field");
    assert!(s.failure.is_none() && !s.nan_detected, "{s:?}");
    assert!(s.approach_time_s.is_some_and(|t| t < 30.0), "{s:?}");
    assert!(s.uav_min_altitude_m.is_some_and(|z| z > 1.25), "{s:?}");
    let alone = field(Mode::UsvOnly);
    assert_eq!(alone.world, "field");
    assert!(
        s.mean_distance_m * 1.6 < alone.mean_distance_m,
        "team {} m, the boat alone {} m",
        s.mean_distance_m,
        alone.mean_distance_m
    );
}

/// A UAV dragged into the water is a lost UAV: the world ends the run
/// there as a failure, with its cause in the summary and the log, and every
/// tally counts it (the tuner scores it as failed: `tune`'s unit tests).
/// A 2.5 kN hit on the object drags the UAV down its line faster than its
/// thrust answers (1.5 kN leaves it at 0.24 m).
#[test]
fn a_uav_dragged_into_the_water_ends_the_run_as_a_failure() {
    let text = "[path]\nspeed = 0.5\nsegments = [{ line = { length = 30.0 } }]\n\
        [[disturbance]]\nat_s = 20.0\nforce_n = 2500.0\nduration_s = 0.5\ndirection = \"left\"\n";
    let m = Mission::from_toml_str(text, "drown.toml", "drown").expect("mission");
    let r = run(&m, Mode::Team);
    let f = r.summary.failure.as_ref().expect("a failure");
    assert_eq!(f.cause, "uav in water", "{f:?}");
    assert!(f.t_s > 20.0 && f.t_s < 23.0, "{f:?}");
    // The run ended there, not at the mission's end (60 s).
    assert!(r.summary.duration_s < 23.5, "{}", r.summary.duration_s);
    assert!(r
        .events
        .iter()
        .any(|(_, e)| matches!(e, runner::RunEvent::Crash(_))));
    // Its lowest is the crash's: at or under the water.
    assert!(r.summary.uav_min_altitude_m.is_some_and(|z| z <= 0.0));
    assert_eq!(
        runner::failures::cause_of(Some(&r.summary)),
        Some("uav in water")
    );
    assert!(runner::failures::ended_early(Some(&r.summary)));
}

/// The paper's 1 kN hit from the right of the circle drags the UAV down its
/// line (to 0.42-0.55 m over the test seeds); with the line on a slip reel
/// (`configs/uav-reel.toml`: it pays out above 32 N, half the UAV's spare
/// thrust) the UAV stays high and the object comes back no slower.
#[test]
fn a_slip_reel_keeps_the_uav_clear_of_the_papers_hit() {
    let mut m = runner::missions::circle_hit();
    m.disturbances[0].direction = mission::Direction::Right;
    let mut o = RunOptions::new(Mode::Team, 1001);
    o.recovery = false;
    let nominal = tests::repo_config("nominal-tuned.toml");
    let mut reel = nominal.clone();
    reel.tethers.uav_reel.enabled = true;
    let off = run_mission(&nominal, &m, &o).expect("run").summary;
    let on = run_mission(&reel, &m, &o).expect("run").summary;
    let low = |s: &runner::Summary| s.uav_min_altitude_m.unwrap_or(f64::NAN);
    assert!(low(&off) < 1.0, "without the reel {} m", low(&off));
    assert!(low(&on) > 1.3, "with the reel {} m", low(&on));
    assert!(on.failure.is_none() && off.failure.is_none());
    let back = |s: &runner::Summary| s.recovery_to_level_s.unwrap_or(f64::INFINITY);
    assert!(
        back(&on) <= 1.1 * back(&off),
        "back within 0.32 m: {} s with the reel, {} s without",
        back(&on),
        back(&off)
    );
}

/// Every configuration the repository ships (`configs/`) loads and
/// validates: a candidate left behind by a change of the schema fails here.
#[test]
fn every_shipped_configuration_loads() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("configs/") {
        let path = entry.expect("an entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let name = path.file_name().and_then(|f| f.to_str()).expect("a name");
            let _ = tests::repo_config(name);
            n += 1;
        }
    }
    assert!(n >= 6, "only {n} configurations in {}", dir.display());
}
