//! The ROS nodes against Debian's real roscore, with rostopic/rospy as the
//! independent peer. These fail (never skip) when ROS is missing: the
//! README's test command (scripts/test-all) installs it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// Real-time tests wait on the host's clock.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use rosrust::Message as _;
use tests::ros::{self as common, peer, Master, Node, Package};

use drivers::ros::msgs;

#[test]
fn message_md5_sums_match_rosmsg() {
    let ours = [
        ("std_msgs/Float32", msgs::std_msgs::Float32::md5sum()),
        ("std_msgs/Float64", msgs::std_msgs::Float64::md5sum()),
        ("std_msgs/String", msgs::std_msgs::String::md5sum()),
        (
            "sensor_msgs/NavSatFix",
            msgs::sensor_msgs::NavSatFix::md5sum(),
        ),
        ("sensor_msgs/Imu", msgs::sensor_msgs::Imu::md5sum()),
        (
            "geometry_msgs/PointStamped",
            msgs::geometry_msgs::PointStamped::md5sum(),
        ),
        (
            "geometry_msgs/PoseStamped",
            msgs::geometry_msgs::PoseStamped::md5sum(),
        ),
        (
            "geometry_msgs/TwistStamped",
            msgs::geometry_msgs::TwistStamped::md5sum(),
        ),
        ("nav_msgs/Path", msgs::nav_msgs::Path::md5sum()),
        ("nav_msgs/Odometry", msgs::nav_msgs::Odometry::md5sum()),
        (
            "visualization_msgs/MarkerArray",
            msgs::visualization_msgs::MarkerArray::md5sum(),
        ),
        (
            "trajectory_msgs/JointTrajectory",
            msgs::trajectory_msgs::JointTrajectory::md5sum(),
        ),
    ];
    // rospack keeps its cache in ROS_HOME: this test's own.
    let home = tempfile::tempdir().unwrap();
    for (name, md5) in ours {
        let out = common::command("rosmsg")
            .env("ROS_HOME", home.path())
            .args(["md5", name])
            .output()
            .expect("rosmsg runs");
        assert!(
            out.status.success(),
            "rosmsg md5 {name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), md5, "{name}");
    }
    let out = common::command("rossrv")
        .env("ROS_HOME", home.path())
        .args(["md5", "std_srvs/Trigger"])
        .output()
        .expect("rossrv runs");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        msgs::std_srvs::Trigger::md5sum()
    );
}

/// Fake GNSS (10 m north of the datum), IMU at 100 Hz and a reference ahead
/// for 5 s, then silence: thrust at 100 Hz, in range, forward, zero within
/// 0.5 s of the last reference; odometry in ENU.
#[test]
fn vessel_drives_forward_stops_on_silence_and_reports_enu() {
    let m = Master::start();
    let node = Node::spawn(&m, "usv_node", &["_datum:=[-33.724223, 150.679736]"]);
    let r = peer(&m, "vessel_peer.py", &["/", "10", "5", "1.5"]);
    let rate = r["drive_rate_hz"].as_f64().unwrap();
    assert!((95.0..=105.0).contains(&rate), "thrust rate {rate} Hz: {r}");
    assert!(
        r["all_min"].as_f64().unwrap() >= -1.0 && r["all_max"].as_f64().unwrap() <= 1.0,
        "{r}"
    );
    assert!(
        r["drive_left_min"].as_f64().unwrap() > 0.0,
        "port not forward: {r}"
    );
    assert!(
        r["drive_right_min"].as_f64().unwrap() > 0.0,
        "starboard not forward: {r}"
    );
    // Measured from the peer's last reference; the node's clock starts at
    // the last one it received, up to 0.1 s earlier.
    let z = r["zero_after_stop_s"]
        .as_f64()
        .expect("both thrusts went to zero");
    assert!(z <= 0.5, "zero after {z} s: {r}");
    assert_eq!(r["after_stop_max_abs"].as_f64().unwrap(), 0.0, "{r}");
    let odom = r["odom"].as_array().unwrap();
    assert_eq!(odom[0].as_str().unwrap(), "map");
    assert!(odom[1].as_f64().unwrap().abs() < 0.05, "x {odom:?}");
    assert!(
        (odom[2].as_f64().unwrap() - 10.0).abs() < 0.05,
        "a fix 10 m north is y = +10: {odom:?}"
    );
    // Clean shutdown: SIGINT, and the master forgets the node.
    node.interrupt_and_wait();
    let list = m.output("rosnode", &["list"]);
    assert!(!list.contains("/usv_node"), "node still registered: {list}");
}

/// `__ns`, a remapped topic and a private parameter take effect.
#[test]
fn namespace_remap_and_private_parameters_take_effect() {
    let m = Master::start();
    let _node = Node::spawn(
        &m,
        "usv_node",
        &[
            "__ns:=boat1",
            "wamv/thrusters/left_thrust_cmd:=port_cmd",
            "_reference_timeout:=2.0",
        ],
    );
    let r = peer(&m, "vessel_peer.py", &["/boat1", "0", "4", "3", "port_cmd"]);
    assert!(
        r["left_count"].as_u64().unwrap() > 300,
        "remapped topic silent: {r}"
    );
    let z = r["zero_after_stop_s"].as_f64().expect("stopped");
    assert!(
        (1.8..=2.3).contains(&z),
        "~reference_timeout 2.0 gave a stop after {z} s"
    );
    let topics = m.output("rostopic", &["list"]);
    assert!(topics.contains("/boat1/port_cmd"), "{topics}");
    assert!(
        topics.contains("/boat1/wamv/thrusters/right_thrust_cmd"),
        "{topics}"
    );
}

/// A `~config` file is read and checked: a wrong value stops the node with
/// the file and the field named.
#[test]
fn config_parameter_is_read_and_checked() {
    let m = Master::start();
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[usv]\nmass_kg = -5.0\n").unwrap();
    let out = Node::run_to_end(
        &m,
        "usv_node",
        &[&format!("_config:={}", bad.display())],
        Duration::from_secs(15),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("usv.mass_kg"),
        "{err}"
    );
}

#[test]
fn rosrun_finds_the_nodes() {
    let m = Master::start();
    let pkg = Package::install();
    let mut child = pkg
        .command(&m, "rosrun")
        .args(["tether_team", "usv_node", "__name:=vessel_by_rosrun"])
        .spawn()
        .unwrap();
    let ok = m.wait_for(Duration::from_secs(15), || {
        m.output("rosnode", &["list"]).contains("/vessel_by_rosrun")
    });
    let _ = child.kill();
    let _ = child.wait();
    assert!(ok, "rosrun did not start usv_node");
}

/// No master at start: the node waits and says so, then connects.
#[test]
fn waits_for_the_master_then_connects() {
    let port = common::free_port();
    let node = Node::spawn_on_port(port, "usv_node", &[]);
    std::thread::sleep(Duration::from_secs(2));
    assert!(node.is_running(), "node gave up without a master");
    assert!(
        node.stderr().contains("no ROS master yet"),
        "{}",
        node.stderr()
    );
    let m = Master::start_on(port);
    let ok = m.wait_for(Duration::from_secs(20), || {
        m.output("rostopic", &["list"])
            .contains("/wamv/thrusters/left_thrust_cmd")
    });
    assert!(ok, "node never registered: {}", node.stderr());
}

/// A node told to stop while its master is gone stops (it used to hang in
/// rosrust's shutdown, forwarding the shutdown's own log to /rosout).
#[test]
fn a_node_stops_on_sigint_with_its_master_gone() {
    let m = Master::start();
    let node = Node::spawn(&m, "usv_node", &[]);
    let up = m.wait_for(Duration::from_secs(20), || {
        m.output("rosnode", &["list"]).contains("/usv_node")
    });
    assert!(up, "never registered: {}", node.stderr());
    drop(m);
    std::thread::sleep(Duration::from_secs(3));
    node.interrupt();
    let (status, said) = node.wait(Duration::from_secs(10));
    assert!(status.success(), "{status}: {said}");
}

/// The whole system through ROS topics alone: sim.launch on a short arc,
/// the boat alone (the launch's default) in the calm world, on the calm
/// world's tuning (the shipped one, the field world's, leaves the boat
/// alone's object behind in calm water: docs/tuning.md).
#[test]
fn sim_launch_follows_a_short_arc() {
    let _slot = common::real_time_slot();
    let m = Master::start();
    let pkg = Package::install();
    let mission = common::repo_root().join("missions/short-arc.toml");
    let config = common::repo_root().join("configs/nominal-tuned.toml");
    let mut launch = pkg
        .command(&m, "roslaunch")
        .args([
            "tether_team",
            "sim.launch",
            &format!("mission:={}", mission.display()),
            &format!("config:={}", config.display()),
        ])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    let r = peer(&m, "track_peer.py", &["120"]);
    let _ = nix_interrupt(&launch);
    let _ = launch.wait();
    assert_eq!(
        r["finished"],
        true,
        "mission did not finish in {:?}: {r}",
        t.elapsed()
    );
    assert!(r["matched"].as_u64().unwrap() > 300, "{r}");
    let mean = r["mean_distance_m"].as_f64().unwrap();
    assert!(mean < 0.5, "mean distance {mean} m: {r}");
}

fn nix_interrupt(c: &std::process::Child) -> std::io::Result<std::process::ExitStatus> {
    common::command("kill")
        .args(["-INT", &c.id().to_string()])
        .status()
}

/// The vessel computer's systemd units are valid units (their programs
/// exist, their keys are known).
#[test]
fn the_systemd_units_verify() {
    let dir = common::repo_root().join("ros/tether_team/systemd");
    let units: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "service"))
        .collect();
    assert_eq!(units.len(), 2, "{units:?}");
    let out = common::command("systemd-analyze")
        .arg("verify")
        .args(&units)
        .output()
        .unwrap();
    assert!(
        out.status.success() && out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
