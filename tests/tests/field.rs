//! The team as it goes on the boat and the drone: roscore, `usv_node`,
//! `commander_node` in team mode and the simulated world with its PX4
//! behind a real MAVLink link, as separate processes. Real time: each test
//! runs a short mission (under a minute). These fail, never skip, when ROS
//! or the release binaries are missing (`scripts/test-all` has both).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;
use tests::ros::{
    free_udp_port, mcap_events, mcap_messages, read_json, real_time_slot, repo_root, wall_s,
    Launch, Master, Node, Package,
};

const MISSION_TIMEOUT: Duration = Duration::from_secs(150);

fn mission(name: &str) -> PathBuf {
    repo_root().join("missions").join(name)
}

/// `sim.launch` in team mode on free ports, its records in `out`.
fn team_launch(pkg: &Package, m: &Master, mission: &Path, out: &Path, extra: &[&str]) -> Launch {
    team_launch_with_env(pkg, m, mission, out, extra, &[])
}

fn team_launch_with_env(
    pkg: &Package,
    m: &Master,
    mission: &Path,
    out: &Path,
    extra: &[&str],
    env: &[(String, String)],
) -> Launch {
    let port = free_udp_port();
    let mut args = vec![
        "mode:=team".to_string(),
        "seed:=0".into(),
        format!("mission:={}", mission.display()),
        format!("out:={}", out.display()),
        format!("uav_link:=udpin:127.0.0.1:{port}"),
        format!("vehicle_link:=udpout:127.0.0.1:{port}"),
        format!("vehicle_bind:=127.0.0.1:{}", free_udp_port()),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    Launch::start_with_env(pkg, m, "sim.launch", &args, env)
}

/// The team's mean distance on `mission`, seed 0, in process: the
/// yardstick of a run through the links.
fn in_process_team_mean(mission: &Path) -> f64 {
    runner::run_mission(
        &config::Config::default(),
        &mission::Mission::load(mission).unwrap(),
        &runner::RunOptions::new(mission::Mode::Team, 0),
    )
    .unwrap()
    .summary
    .mean_distance_m
}

fn modes(truth: &Value) -> Vec<(String, String)> {
    truth["vehicle"]["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["mode"].as_str().unwrap().to_owned(),
                m["cause"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

fn position(events: &[String], prefix: &str) -> Option<usize> {
    events.iter().position(|e| e.starts_with(prefix))
}

/// The short arc in team mode through ROS and MAVLink tracks the object as
/// the in-process team does on the same mission and seed, entered OFFBOARD
/// by DO_SET_MODE after more than 1 s of setpoints, and flew its tether
/// taut; the commander's summary has the link's figures.
#[test]
fn the_team_across_ros_and_mavlink_tracks_as_in_process() {
    let _slot = real_time_slot();
    let m = Master::start();
    let pkg = Package::install();
    let out = tempfile::tempdir().unwrap();
    let arc = mission("short-arc.toml");
    let mut l = team_launch(&pkg, &m, &arc, out.path(), &[]);
    let status = l.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}:\n{}", l.log());
    let truth = read_json(&out.path().join("truth.json"));
    let first = &truth["vehicle"]["modes"][0];
    assert_eq!(first["mode"], "OFFBOARD", "{truth}");
    assert_eq!(first["cause"], "MAV_CMD_DO_SET_MODE", "{truth}");
    assert!(first["stream_s"].as_f64().unwrap() > 1.0, "{first}");
    let t = &truth["tethers"];
    assert!(t["uav_taut_fraction"].as_f64().unwrap() > 0.8, "{t}");
    assert!(t["uav_mean_n"].as_f64().unwrap() > 2.0, "{t}");
    let ros = truth["summary"]["mean_distance_m"].as_f64().unwrap();
    let inproc = in_process_team_mean(&arc);
    assert!(
        (ros - inproc).abs() < 0.05,
        "through ROS and MAVLink {ros:.3} m, in process {inproc:.3} m"
    );
    let s = read_json(&out.path().join("summary.json"));
    assert_eq!(s["state"], "field");
    assert_eq!(s["degraded_to_usv_only"], false, "{s}");
    let link = &s["uav_link"];
    assert!(link["setpoints_sent"].as_u64().unwrap() > 500, "{link}");
    assert!(link["heartbeats_heard"].as_u64().unwrap() > 30, "{link}");
    assert!(
        link["commands_acknowledged"].as_u64().unwrap() >= 2,
        "{link}"
    );
    assert_eq!(link["commands_refused"], 0, "{link}");
    assert!(link["offboard_s"].as_f64().unwrap() > 30.0, "{link}");
    assert_eq!(link["origin"], "GPS_GLOBAL_ORIGIN", "{link}");
    // The log holds every sample the summary was made of.
    let mcap = out.path().join("run.mcap");
    let distances = mcap_messages(&mcap, "/tether_team/tracking/distance").len();
    let expected = s["duration_s"].as_f64().unwrap() * 10.0;
    assert!(
        (distances as f64 - expected).abs() < 0.05 * expected,
        "{distances} of {expected}"
    );
    vessel_record_replays_identically(&out.path().join("usv_node.mcap"), expected * 10.0);
    // The commander's record: every ROS channel decodes, and pymavlink
    // finds in the link's raw bytes every setpoint the summary counts.
    let d = decoded(&out.path().join("commander_node.mcap"));
    let channels = d["channels"].as_object().unwrap();
    let mav_out = &channels["/tether_team/mavlink/out"];
    assert_eq!(
        mav_out["types"]["SET_POSITION_TARGET_LOCAL_NED"], link["setpoints_sent"],
        "{mav_out}"
    );
    let mav_in = &channels["/tether_team/mavlink/in"];
    assert!(
        mav_in["types"]["LOCAL_POSITION_NED"].as_u64().unwrap() > 300,
        "{mav_in}"
    );
    for (topic, c) in channels {
        assert_eq!(c["decoded"], c["count"], "{topic}: {c}");
        assert!(c["bad_data"].is_null(), "{topic}: {c}");
    }
    for topic in [
        "/tether_team/usv/odom",
        "/tether_team/object/fix",
        "/tether_team/usv/reference",
    ] {
        assert_eq!(channels[topic]["encoding"], "ros1", "{topic}: {d}");
    }
    let run = decoded(&mcap);
    for (topic, c) in run["channels"].as_object().unwrap() {
        assert_eq!(c["decoded"], c["count"], "{topic}: {c}");
        let json = topic == "/tether_team/mpc/status";
        assert_eq!(
            c["encoding"],
            if json { "json" } else { "ros1" },
            "{topic}: {c}"
        );
    }
    let core = &channels["/tether_team/commander_node/core"];
    assert_eq!(core["schema_encoding"], "jsonschema", "{core}");
    // The commander's record through its core again: every setpoint the
    // link sent, every thrust plan and event.
    let r = commander_record_replays_identically(&out.path().join("commander_node.mcap"), expected);
    assert_eq!(r["setpoints_recorded"], link["setpoints_sent"], "{r}");
    // The replayed day's own record and summary are the day's.
    for k in ["mean_distance_m", "duration_s", "approach_time_s"] {
        assert_eq!(r["summary"][k], s[k], "{k}: replayed {r}, recorded {s}");
    }
}

/// The commander's record, fed back through the commander's core by
/// `replay`, gives every UAV setpoint, boat's thrust plan and event it
/// recorded (count and value).
fn commander_record_replays_identically(record: &Path, min_ticks: f64) -> Value {
    let r = replay_json(record);
    assert_eq!(r["identical"], true, "{r}");
    assert_eq!(r["setpoints_equal"], r["setpoints_recorded"], "{r}");
    let plans = r["thrust_plans_equal"].as_u64().unwrap();
    assert!(plans as f64 > 0.8 * min_ticks, "{plans} plans: {r}");
    assert_eq!(r["thrust_plans_recorded"], plans, "{r}");
    assert_eq!(r["events_equal"], r["events_recorded"], "{r}");
    r
}

/// The official mcap reader's and pymavlink's reading of a record.
fn decoded(record: &Path) -> Value {
    let py = repo_root().join(".venv-peers/bin/python");
    let peer = repo_root().join("tests/peers/mcap_decode.py");
    json_stdout(std::process::Command::new(py).arg(peer).arg(record))
}

/// A command's JSON on stdout; it must succeed.
fn json_stdout(cmd: &mut std::process::Command) -> Value {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A usv-only day with `record:=true`: the vessel's own record replays
/// identically, and the `rosbag record` bag of every topic replays close
/// to what the vessel did (a bag has the recorder's receive times, not the
/// node's, and no cycle marks: the thrust command's time stands in).
#[test]
fn a_usv_only_day_replays_from_the_nodes_record_and_from_a_rosbag() {
    let _slot = real_time_slot();
    let m = Master::start();
    let pkg = Package::install();
    let out = tempfile::tempdir().unwrap();
    let arc = mission("short-arc.toml");
    let args = vec![
        "mode:=usv-only".to_string(),
        "seed:=0".into(),
        "record:=true".into(),
        format!("mission:={}", arc.display()),
        format!("out:={}", out.path().display()),
    ];
    let mut l = Launch::start(&pkg, &m, "sim.launch", &args);
    let status = l.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}:\n{}", l.log());
    let s = read_json(&out.path().join("summary.json"));
    let cycles = s["duration_s"].as_f64().unwrap() * 100.0;
    vessel_record_replays_identically(&out.path().join("usv_node.mcap"), cycles);
    let r = commander_record_replays_identically(
        &out.path().join("commander_node.mcap"),
        cycles / 10.0,
    );
    assert_eq!(r["setpoints_recorded"], 0, "{r}");
    let r = replay_json(&out.path().join("vessel.bag"));
    let thrust = r["thrust_recorded"].as_f64().unwrap();
    assert!(thrust > 2.0 * 0.8 * cycles, "{r}");
    // The recorder may stop before the node's last command or two, and
    // under load rosbag's queue drops a few (10 of 8300 seen idle).
    let replayed = r["thrust_replayed"].as_f64().unwrap();
    assert!(
        (replayed - thrust).abs() <= 4.0_f64.max(0.005 * thrust),
        "{r}"
    );
    // A wrong datum or topic is ~1 (measured 0.08 idle, 0.15 under CI).
    assert!(r["thrust_rms_diff"].as_f64().unwrap() < 0.35, "{r}");
    let within = r["thrust_within_5pct"].as_f64().unwrap() / thrust;
    assert!(within > 0.6, "{within:.2} within 0.05: {r}");
    // The bag turned into MCAP by the standard libraries replays as the
    // bag does (messages of one time may come in another order).
    let converted = out.path().join("vessel-from-bag.mcap");
    let status = std::process::Command::new(repo_root().join("scripts/bag2mcap"))
        .arg(out.path().join("vessel.bag"))
        .arg(&converted)
        .status()
        .unwrap();
    assert!(status.success(), "bag2mcap: {status}");
    let c = replay_json(&converted);
    for k in [
        "cycles",
        "thrust_recorded",
        "thrust_replayed",
        "odom_recorded",
    ] {
        assert_eq!(c[k], r[k], "{k}: from the bag {r}, converted {c}");
    }
    let rms = |v: &Value| v["thrust_rms_diff"].as_f64().unwrap();
    assert!((rms(&c) - rms(&r)).abs() < 0.01, "bag {r}, converted {c}");
    // And back: the node's own record as a bag replays identically.
    let back = out.path().join("usv_node-as.bag");
    let status = std::process::Command::new(repo_root().join("scripts/mcap2bag"))
        .arg(out.path().join("usv_node.mcap"))
        .arg(&back)
        .status()
        .unwrap();
    assert!(status.success(), "mcap2bag: {status}");
    let b = replay_json(&back);
    assert_eq!(b["identical"], true, "{b}");
    assert_eq!(b["thrust_equal"], b["thrust_recorded"], "{b}");
}

/// `tether-team replay --json` of a record; its plots beside it.
fn replay_json(record: &Path) -> Value {
    json_stdout(
        std::process::Command::new(tests::ros::bin("tether-team"))
            .args(["replay", "--json", "--out"])
            .arg(record.with_file_name("replay"))
            .arg(record),
    )
}

/// The vessel's record, fed back through the vessel's code by `replay`,
/// gives every thrust command and odometry message it recorded (count and
/// value); the official mcap reader decodes every channel as ROS 1.
fn vessel_record_replays_identically(record: &Path, min_cycles: f64) {
    let r = replay_json(record);
    assert_eq!(r["identical"], true, "{r}");
    let cycles = r["cycles"].as_u64().unwrap();
    assert!(cycles as f64 > 0.8 * min_cycles, "{cycles} cycles: {r}");
    assert_eq!(r["thrust_recorded"], 2 * cycles, "{r}");
    assert_eq!(r["thrust_equal"], r["thrust_recorded"], "{r}");
    assert!(r["odom_equal"].as_u64().unwrap() > cycles / 2, "{r}");
    let d = decoded(record);
    let channels = d["channels"].as_object().unwrap();
    for topic in [
        "/wamv/sensors/gps/gps/fix",
        "/wamv/sensors/imu/imu/data",
        "/tether_team/usv/reference",
    ] {
        assert!(channels.contains_key(topic), "{topic} not recorded: {d}");
    }
    for (topic, c) in channels {
        assert_eq!(c["encoding"], "ros1", "{topic}: {c}");
        assert_eq!(c["decoded"], c["count"], "{topic}: {c}");
    }
}

/// The host's clock stepped mid-mission, +5 s and then back, as ntpd or a
/// misconfigured chrony does: every node, the world and its PX4 see it at
/// once. No watchdog may call it a gap: no degrade, no stop, no failsafe,
/// and the team tracks as on a steady clock.
#[test]
fn a_stepped_system_clock_is_no_gap() {
    let _slot = real_time_slot();
    let m = Master::start();
    let pkg = Package::install();
    let out = tempfile::tempdir().unwrap();
    let clock = tests::ros::SteppedClock::new(out.path());
    let arc = mission("short-arc.toml");
    let prefix = clock.launch_arg();
    let mut l = team_launch_with_env(&pkg, &m, &arc, out.path(), &[&prefix], &clock.env());
    let t0 = wall_s();
    for (at_s, offset_s) in [(15.0, 5), (27.0, 0)] {
        std::thread::sleep(Duration::from_secs_f64((at_s - (wall_s() - t0)).max(0.0)));
        clock.set_offset(offset_s);
    }
    let status = l.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}:\n{}", l.log());
    let events = mcap_events(&out.path().join("run.mcap"));
    for bad in ["DegradedToUsvOnly", "Stopped"] {
        assert!(position(&events, bad).is_none(), "{bad}: {events:?}");
    }
    let stops: Vec<_> = events
        .iter()
        .filter(|e| e.starts_with("TeamStopped"))
        .collect();
    assert_eq!(stops, ["TeamStopped(mission finished)"], "{events:?}");
    assert!(events.iter().any(|e| e == "Finished"), "{events:?}");
    let truth = read_json(&out.path().join("truth.json"));
    let seen = modes(&truth);
    let offboard = seen.iter().filter(|(m, _)| m == "OFFBOARD").count();
    let failsafe = seen.iter().any(|(_, c)| c == "failsafe");
    assert!(offboard == 1 && !failsafe, "{seen:?}");
    let s = read_json(&out.path().join("summary.json"));
    // A steady clock's run here is 0.07-0.10 m (the first test's figure).
    let mean = truth["summary"]["mean_distance_m"].as_f64().unwrap();
    assert!(mean < 0.2, "{mean} m: {s}");
    assert!(s["duration_s"].as_f64().unwrap() > 35.0, "{s}");
}

/// One mission through `sim.launch`, three losses of the UAV: MAVLink
/// silent both ways 3 s at 8 s, the uplink alone 3 s at 20 s, the UAV's
/// GNSS fix 5 s at 32 s (inside EKF2_NOAID_TOUT: PX4 dead reckons). After
/// each the team goes on USV-only, saying which it was, and is whole again
/// once PX4 is back in OFFBOARD by itself (its failsafe's Hold ends with the
/// first setpoint of the rejoin's hold): never asked OFFBOARD again, never
/// released as if a pilot took it; the mission ends.
#[test]
fn a_silent_link_a_lost_uplink_and_a_lost_gnss_each_degrade_and_rejoin() {
    let _slot = real_time_slot();
    let m = Master::start();
    let pkg = Package::install();
    let out = tempfile::tempdir().unwrap();
    let file = out.path().join("losses.toml");
    std::fs::write(
        &file,
        "name = \"losses\"\n[path]\nstart = [0.0, -20.0]\nspeed = 1.0\n\
         segments = [{ line = { length = 10.0 } }, { arc = { radius = 40.0, angle_deg = 62.0 } }]\n\
         [[fault]]\nkind = \"uav_lost\"\nat_s = 8.0\nduration_s = 3.0\n\
         [[fault]]\nkind = \"uav_lost\"\nlost = \"uplink\"\nat_s = 20.0\nduration_s = 3.0\n\
         [[fault]]\nkind = \"uav_gnss_lost\"\nat_s = 32.0\nduration_s = 5.0\n",
    )
    .unwrap();
    let mut l = team_launch(&pkg, &m, &file, out.path(), &[]);
    let status = l.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}:\n{}", l.log());
    let events = mcap_events(&out.path().join("run.mcap"));
    let mut from = 0;
    for why in [
        "(link lost)",
        "the UAV left OFFBOARD for Hold",
        "the UAV's GNSS has had no 3-D fix",
    ] {
        let rest = &events[from..];
        let lost = rest
            .iter()
            .position(|e| e.starts_with("DegradedToUsvOnly") && e.contains(why))
            .unwrap_or_else(|| panic!("no degrade with {why}: {events:?}"));
        let back = position(&rest[lost..], "Rejoined")
            .unwrap_or_else(|| panic!("no rejoin after {why}: {events:?}"));
        from += lost + back + 1;
    }
    let asked = events.iter().filter(|e| *e == "OffboardRequested").count();
    assert_eq!(asked, 1, "{events:?}");
    assert!(events.iter().any(|e| e == "Finished"), "{events:?}");
    let truth = read_json(&out.path().join("truth.json"));
    let seen: Vec<String> = modes(&truth)
        .iter()
        .map(|(m, c)| format!("{m} {c}"))
        .collect();
    let fallback = ["AUTO_LOITER failsafe", "OFFBOARD failsafe"];
    assert_eq!(seen[0], "OFFBOARD MAV_CMD_DO_SET_MODE", "{seen:?}");
    // Then the mission's end: our Hold.
    assert_eq!(
        seen[1..7],
        [fallback, fallback, fallback].concat(),
        "{seen:?}"
    );
    assert!(
        truth["vehicle"]["dropped_while_silent"].as_u64().unwrap() > 5,
        "{truth}"
    );
    let s = read_json(&out.path().join("summary.json"));
    assert!(
        !s.to_string().contains("left OFFBOARD without our request"),
        "released as if a pilot: {s}"
    );
    let lowest = truth["summary"]["uav_min_altitude_m"].as_f64().unwrap();
    assert!(lowest > 1.0, "the UAV down to {lowest} m");
}

/// usv_node killed mid-mission: within 0.5 s the commander has the UAV
/// hold and says why; roslaunch respawns the node and the mission goes on.
#[test]
fn a_killed_vessel_node_holds_the_uav_and_the_mission_goes_on_after_respawn() {
    let _slot = real_time_slot();
    let m = Master::start();
    let pkg = Package::install();
    let out = tempfile::tempdir().unwrap();
    let mut l = team_launch(&pkg, &m, &mission("short-arc.toml"), out.path(), &[]);
    // Into the mission, the UAV in OFFBOARD.
    let up = m.wait_for(Duration::from_secs(40), || {
        l.log().contains("event=OffboardRequested")
    });
    assert!(up, "no OFFBOARD:\n{}", l.log());
    std::thread::sleep(Duration::from_secs(5));
    let killed_at = wall_s();
    assert!(
        l.kill_node("usv_node"),
        "no usv_node of this launch to kill:\n{}",
        l.log()
    );
    let status = l.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}:\n{}", l.log());
    let truth = read_json(&out.path().join("truth.json"));
    let hold = truth["vehicle"]["modes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["mode"] == "AUTO_LOITER" && m["wall_s"].as_f64().unwrap() > killed_at)
        .unwrap_or_else(|| panic!("no hold after the kill: {truth}"));
    let after = hold["wall_s"].as_f64().unwrap() - killed_at;
    assert_eq!(hold["cause"], "MAV_CMD_DO_SET_MODE", "{hold}:\n{}", l.log());
    eprintln!("the UAV held {after:.3} s after the vessel died");
    assert!(
        after <= 0.5,
        "the UAV held {after:.2} s after the vessel died:\n{}",
        l.log()
    );
    let events = mcap_events(&out.path().join("run.mcap"));
    let stop = position(&events, "Stopped(\"USV odometry").expect("a stop naming the vessel");
    let resumed = position(&events, "Resumed").expect("resumed");
    let offboard = events
        .iter()
        .rposition(|e| e == "OffboardRequested")
        .unwrap();
    assert!(stop < resumed && resumed < offboard, "{events:?}");
    let log = l.log();
    let starts = log
        .lines()
        .filter(|l| l.contains("process[usv_node") && l.contains("started with pid"))
        .count();
    assert_eq!(starts, 2, "respawned once:\n{log}");
    let s = read_json(&out.path().join("summary.json"));
    assert!(s["stops"].as_u64().unwrap() >= 1, "{s}");
}

/// roscore restarted under the nodes: each one notices, says so and exits
/// non-zero (rosrust cannot register again); roslaunch respawns the
/// vessel's node against the new master; its thrust was 0 on the way out.
#[test]
fn a_restarted_roscore_makes_every_node_exit_and_be_respawned() {
    let _slot = real_time_slot();
    let port = tests::ros::free_port();
    let m = Master::start_on(port);
    let pkg = Package::install();
    let arc = format!("_mission:={}", mission("short-arc.toml").display());
    let sim = Node::spawn(&m, "sim_node", &[&arc]);
    let vessel = Launch::start(&pkg, &m, "vessel.launch", &[]);
    let cmd = Node::spawn(&m, "commander_node", &[&arc, "_autostart:=true"]);
    let driving = m.wait_for(Duration::from_secs(30), || {
        m.output(
            "rostopic",
            &["echo", "-n", "1", "/tether_team/tracking/distance"],
        )
        .contains("data")
    });
    assert!(driving, "the mission did not start: {}", cmd.stderr());
    let watcher = m
        .command("/usr/bin/python3")
        .arg(repo_root().join("tests/peers/thrust_watch.py"))
        .arg("12")
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    drop(m);
    let m = Master::start_on(port);
    for (name, node) in [("sim_node", sim), ("commander_node", cmd)] {
        let (status, said) = node.wait(Duration::from_secs(20));
        assert!(!status.success(), "{name} {status}");
        assert!(said.contains("no longer knows"), "{name}: {said}");
    }
    let back = m.wait_for(Duration::from_secs(20), || {
        m.output("rosnode", &["list"]).contains("/usv_node")
    });
    assert!(back, "usv_node not respawned:\n{}", vessel.log());
    assert!(
        vessel.log().contains("no longer knows /usv_node"),
        "{}",
        vessel.log()
    );
    let w = watcher.wait_with_output().unwrap();
    let r: Value = serde_json::from_slice(
        w.stdout
            .rsplit(|b| *b == b'\n')
            .find(|l| l.starts_with(b"{"))
            .unwrap(),
    )
    .unwrap();
    assert!(r["nonzero"].as_u64().unwrap() > 10, "it was driving: {r}");
    assert_eq!(r["last_left"], 0.0, "{r}");
    assert_eq!(r["last_right"], 0.0, "{r}");
}

/// A wrong `~uav_link` and a vehicle that never answers are clear errors
/// naming the parameter, not hangs.
#[test]
fn a_wrong_uav_link_or_a_silent_vehicle_is_an_error_naming_the_parameter() {
    let m = Master::start();
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("fast.toml");
    std::fs::write(&cfg, "[uav_link]\nconnect_timeout_s = 2.0\n").unwrap();
    let bad = Node::spawn(
        &m,
        "commander_node",
        &["_mode:=team", "_uav_link:=udp:nowhere"],
    );
    let (status, said) = bad.wait(Duration::from_secs(15));
    assert!(!status.success());
    assert!(
        said.contains("~uav_link") && said.contains("expected udpout:HOST:PORT"),
        "{said}"
    );
    let silent_url = format!("_uav_link:=udpin:127.0.0.1:{}", free_udp_port());
    let silent = Node::spawn(
        &m,
        "commander_node",
        &[
            "_mode:=team",
            &silent_url,
            &format!("_config:={}", cfg.display()),
        ],
    );
    let (status, said) = silent.wait(Duration::from_secs(15));
    assert!(!status.success());
    assert!(
        said.contains("~uav_link") && said.contains("no flight controller answered"),
        "{said}"
    );
}

/// The three nodes of a team run started one by one (no launch file), the
/// vehicle with `vehicle_args` more: the world and its PX4, the vessel, and
/// the commander, whose end the caller waits for.
struct TeamNodes {
    sim: Node,
    _usv: Node,
    cmd: Node,
}

fn team_nodes(m: &Master, mission: &Path, out: &Path, vehicle_args: &[&str]) -> TeamNodes {
    let port = free_udp_port();
    let line = format!("_mission:={}", mission.display());
    let o = format!("_out:={}", out.display());
    let link = format!("_uav_link:=udpout:127.0.0.1:{port}");
    let bind = format!("_uav_bind:=127.0.0.1:{}", free_udp_port());
    let mut sim_args = vec![line.as_str(), "_mode:=team", &o, &link, &bind];
    sim_args.extend_from_slice(vehicle_args);
    let sim = Node::spawn(m, "sim_node", &sim_args);
    let usv = Node::spawn(m, "usv_node", &[]);
    let uav_link = format!("_uav_link:=udpin:127.0.0.1:{port}");
    let cmd = Node::spawn(
        m,
        "commander_node",
        &[&line, "_mode:=team", "_autostart:=true", &o, &uav_link],
    );
    TeamNodes {
        sim,
        _usv: usv,
        cmd,
    }
}

/// An 80 ms radio each way on the UAV's link (a telemetry radio's class):
/// the commander stamps the UAV's state when PX4 made it (TIMESYNC) and
/// predicts over the delay, so the team tracks the short arc as the
/// in-process team does without any radio.
#[test]
fn through_an_80_ms_radio_the_team_tracks_as_without_it() {
    let _slot = real_time_slot();
    let m = Master::start();
    let out = tempfile::tempdir().unwrap();
    let arc = mission("short-arc.toml");
    let TeamNodes { sim, _usv, cmd } = team_nodes(
        &m,
        &arc,
        out.path(),
        &["_seed:=0", "_uav_radio_latency:=0.08"],
    );
    let (status, said) = cmd.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}: {said}");
    sim.interrupt_and_wait();
    let s = read_json(&out.path().join("summary.json"));
    assert_eq!(s["degraded_to_usv_only"], false, "{s}");
    let rtt = s["uav_link"]["round_trip_s"].as_f64().unwrap();
    assert!((0.16..0.3).contains(&rtt), "{s}");
    let truth = read_json(&out.path().join("truth.json"));
    let radio = truth["summary"]["mean_distance_m"].as_f64().unwrap();
    let inproc = in_process_team_mean(&arc);
    assert!(
        (radio - inproc).abs() < 0.05,
        "through an 80 ms radio {radio:.3} m, in process {inproc:.3} m"
    );
}

/// Junk on the link and a second vehicle's heartbeat and positions, from
/// the vehicle's side: counted, logged, and the mission and its record are
/// whole.
#[test]
fn bad_input_from_the_vehicle_side_is_counted_and_nothing_is_lost() {
    let _slot = real_time_slot();
    let m = Master::start();
    let out = tempfile::tempdir().unwrap();
    let nodes = team_nodes(
        &m,
        &mission("short-arc.toml"),
        out.path(),
        &["_uav_junk_hz:=20", "_uav_second_vehicle:=true"],
    );
    let cmd = nodes.cmd;
    let (status, said) = cmd.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}: {said}");
    let s = read_json(&out.path().join("summary.json"));
    let link = &s["uav_link"];
    assert!(link["garbage"].as_u64().unwrap() > 100, "{link}");
    assert!(link["foreign"].as_u64().unwrap() > 10, "{link}");
    assert_eq!(s["degraded_to_usv_only"], false, "{s}");
    assert!(s["mean_distance_m"].as_f64().unwrap() < 0.3, "{s}");
    let events = mcap_events(&out.path().join("run.mcap"));
    assert!(events.iter().any(|e| e == "Finished"), "{events:?}");
    let distances = mcap_messages(
        &out.path().join("run.mcap"),
        "/tether_team/tracking/distance",
    )
    .len();
    let expected = s["duration_s"].as_f64().unwrap() * 10.0;
    assert!(
        (distances as f64 - expected).abs() < 0.05 * expected,
        "{distances} of {expected}"
    );
}

/// A vehicle that refuses OFFBOARD (TEMPORARILY_REJECTED, PX4's reason as
/// a STATUSTEXT): asked three times, then the boat goes on alone and says
/// why in PX4's words; the UAV is never flown, the mission ends.
#[test]
fn a_refused_offboard_is_asked_again_then_the_boat_goes_on_alone_saying_why() {
    let _slot = real_time_slot();
    let m = Master::start();
    let out = tempfile::tempdir().unwrap();
    // Given up 9 s in: a short line is enough to see the boat finish alone.
    let file = out.path().join("line.toml");
    std::fs::write(
        &file,
        "name = \"short-line\"\n[path]\nspeed = 1.0\nsegments = [{ line = { length = 20.0 } }]\n",
    )
    .unwrap();
    let TeamNodes { sim, _usv, cmd } =
        team_nodes(&m, &file, out.path(), &["_uav_refuse_offboard:=true"]);
    let (status, said) = cmd.wait(MISSION_TIMEOUT);
    assert!(status.success(), "{status}: {said}");
    let events = mcap_events(&out.path().join("run.mcap"));
    let asked = events.iter().filter(|e| *e == "OffboardRequested").count();
    assert_eq!(asked, 3, "{events:?}");
    let refused = position(
        &events,
        "OffboardRefused(\"TEMPORARILY_REJECTED: Switching to Offboard is currently not available\")",
    )
    .unwrap_or_else(|| panic!("no refusal in PX4's words: {events:?}"));
    let alone = position(
        &events,
        "DegradedToUsvOnly(\"the UAV refused OFFBOARD 3 times",
    )
    .unwrap_or_else(|| panic!("no degrade: {events:?}"));
    assert!(refused < alone, "{events:?}");
    assert!(events.iter().all(|e| e != "Rejoined"), "{events:?}");
    assert!(events.iter().any(|e| e == "Finished"), "{events:?}");
    // The world writes its truth as it ends.
    sim.interrupt_and_wait();
    let truth = read_json(&out.path().join("truth.json"));
    assert!(
        modes(&truth).iter().all(|(m, _)| m != "OFFBOARD"),
        "{truth}"
    );
    let s = read_json(&out.path().join("summary.json"));
    assert_eq!(s["degraded_to_usv_only"], true, "{s}");
    assert_eq!(s["uav_link"]["commands_refused"], 3, "{s}");
}

/// The deployment recipe: the vessel and the shore in two network
/// namespaces joined by a veth pair, ROS across it, MAVLink over a
/// 57600-baud radio (a pty pair at the radio's byte rate), the vehicle in
/// PX4's normal mode: the team flies on the stream rates the commander
/// asks for, within the radio's budget.
#[test]
fn two_hosts_in_network_namespaces_with_a_serial_radio() {
    let _slot = real_time_slot();
    let pkg = Package::install();
    let out = tempfile::tempdir().unwrap();
    let status = std::process::Command::new(repo_root().join("scripts/field-netns"))
        .arg(mission("short-arc.toml"))
        .arg(out.path())
        .arg("--serial")
        .env("ROS_PACKAGE_PATH", pkg.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    let log =
        |n: &str| std::fs::read_to_string(out.path().join("logs").join(n)).unwrap_or_default();
    assert!(
        status.success(),
        "{status}:\n{}\n{}",
        log("commander_node.log"),
        log("sim_node.log")
    );
    let s = read_json(&out.path().join("summary.json"));
    assert!(
        s["uav_link"]["url"]
            .as_str()
            .unwrap()
            .starts_with("serial:"),
        "{s}"
    );
    assert!(
        s["uav_link"]["offboard_s"].as_f64().unwrap() > 30.0,
        "{s}\n{}\n{}",
        log("commander_node.log"),
        log("sim_node.log")
    );
    let truth = read_json(&out.path().join("truth.json"));
    let radio = read_json(&out.path().join("radio.json"));
    eprintln!(
        "mean {:.3} m; radio: {radio}; link: {}",
        truth["summary"]["mean_distance_m"], s["uav_link"]
    );
    // Through the radio (20 Hz positions in PX4's normal mode, a 5.76
    // kB/s link) the team's mean was 0.09-0.26 m over runs here, against
    // 0.07 m over UDP; the boat alone degraded is 1.3 m. The bound keeps
    // that apart. Beside two busy threads it held (0.09 m) once each node,
    // the world and the radio ran in a session of its own with its weight
    // raised (scripts/field-netns); before, autogroup scheduling starved
    // the roslaunch-started usv_node and the links stalled 0.5 s.
    assert!(
        truth["summary"]["mean_distance_m"].as_f64().unwrap() < 0.35,
        "{truth}"
    );
    assert_eq!(s["degraded_to_usv_only"], false, "{s}");
    // The radio's own count: what the commander asked for fits a
    // 57600-baud radio with room to spare, and nothing was dropped.
    for way in ["a_to_b", "b_to_a"] {
        let d = &radio[way];
        assert_eq!(d["dropped"], 0, "{way}: {radio}");
        assert!(d["mean_use"].as_f64().unwrap() < 0.6, "{way}: {radio}");
        assert!(d["peak_use"].as_f64().unwrap() < 0.9, "{way}: {radio}");
    }
    let link = &s["uav_link"];
    let carried = radio["a_to_b"]["bytes"].as_u64().unwrap();
    let heard = link["bytes_received"].as_u64().unwrap();
    assert!(
        // The radio carries on for the seconds between the commander's
        // summary and the world's stop (~1 kB/s): a tenth or so more.
        heard <= carried && heard * 10 >= carried * 8,
        "the commander heard {heard} of the radio's {carried} bytes"
    );
}
