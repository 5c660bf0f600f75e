//! SITL mode: the simulated USV and object with a MAVLink vehicle (the
//! pymavlink PX4-like peer) as the UAV, in real time. When the vehicle's
//! heartbeat stops, or its pilot takes it out of OFFBOARD, the team loop goes
//! on as USV-only and the mission finishes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use drivers::mavlink::{LinkUrl, MavlinkConfig, MavlinkUav};
use mission::{Event, Mission, Mode, Piece};
use runner::{run_mission_with_uav, RunEvent, RunOptions};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn run_with_peer(fault: &[&str]) -> runner::RunResult {
    let py = repo().join(".venv-peers/bin/python");
    assert!(
        py.is_file(),
        "{} missing: run scripts/test-all",
        py.display()
    );
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut peer = Command::new(py)
        .arg(repo().join("drivers/tests/peers/px4_vehicle.py"))
        .args([&format!("udpin:127.0.0.1:{port}"), "40"])
        .args(fault)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let mut c = MavlinkConfig::new(
        format!("udpout:127.0.0.1:{port}")
            .parse::<LinkUrl>()
            .unwrap(),
    );
    c.link.arm = true;
    let mut uav = MavlinkUav::connect(c).unwrap();
    let mission = Mission::from_pieces(
        "sitl-line",
        [0.0, 0.0],
        0.0,
        1.0,
        &[Piece::Line { length_m: 20.0 }],
    );
    let opts = RunOptions::new(Mode::Team, 1);
    let r = run_mission_with_uav(&config::Config::default(), &mission, &opts, &mut uav);
    let _ = peer.kill();
    let _ = peer.wait();
    r.unwrap()
}

fn check(r: &runner::RunResult) {
    let degraded = r
        .events
        .iter()
        .any(|(_, e)| matches!(e, RunEvent::Loop(Event::DegradedToUsvOnly(_))));
    assert!(degraded, "no switch to USV-only: {:?}", r.events);
    let offboard_first = r
        .events
        .iter()
        .position(|(_, e)| *e == RunEvent::Loop(Event::OffboardRequested));
    assert!(offboard_first.is_some(), "{:?}", r.events);
    assert!(
        r.summary.duration_s >= 19.5,
        "mission cut short at {} s",
        r.summary.duration_s
    );
    assert!(!r.summary.nan_detected, "NaN in the run");
    // Before the fault the MPC plans for a UAV whose pull never comes (the
    // SITL vehicle flies free): errors of a few metres are expected there.
    // After the switch the boat alone brings the object back.
    assert!(
        r.summary.max_distance_m < 8.0,
        "object lost: {:?}",
        r.summary
    );
    let end = r.samples.last().map_or(f64::INFINITY, |s| s.distance_m);
    assert!(
        end < 1.5,
        "object {end} m from its reference at the end: {:?}",
        r.summary
    );
}

#[test]
fn heartbeat_loss_degrades_to_usv_only_and_the_mission_goes_on() {
    check(&run_with_peer(&["--silent-at", "8"]));
}

#[test]
fn a_pilot_mode_change_degrades_to_usv_only_and_the_mission_goes_on() {
    check(&run_with_peer(&["--posctl-at", "8"]));
}
