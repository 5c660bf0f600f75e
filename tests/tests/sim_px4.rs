//! The simulated PX4 against an independent offboard program (pymavlink):
//! PX4's rules for OFFBOARD, its failsafe at its defaults and at the
//! tethered values, the parameter protocol, the type mask, its telemetry,
//! arming checks and signing, as the commander relies on them.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Command, Stdio};

use serde_json::Value;
use tests::ros::{bin, free_udp_port, repo_root};

/// PX4's custom modes: main << 16 | sub << 24.
const OFFBOARD: u64 = 6 << 16;
const AUTO_LOITER: u64 = (4 << 16) | (3 << 24);
const AUTO_RTL: u64 = (4 << 16) | (5 << 24);
/// MAV_RESULT.
const ACCEPTED: u64 = 0;
const TEMPORARILY_REJECTED: u64 = 1;

/// Runs `tether-team sim-px4` for `seconds` against the peer's scenario; both JSONs.
fn run(scenario: &str, seconds: f64, vehicle_args: &[&str], peer_args: &[&str]) -> (Value, Value) {
    let py = repo_root().join(".venv-peers/bin/python");
    assert!(
        py.is_file(),
        "{} missing: run scripts/test-all",
        py.display()
    );
    let port = free_udp_port();
    let vehicle = Command::new(bin("tether-team"))
        .arg("sim-px4")
        .args([
            "--link",
            &format!("udpout:127.0.0.1:{port}"),
            "--bind",
            "127.0.0.1:0",
        ])
        .args(["--seconds", &seconds.to_string()])
        .args(vehicle_args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let peer = Command::new(py)
        .arg(repo_root().join("tests/peers/gcs_peer.py"))
        .args([&format!("udpin:127.0.0.1:{port}"), scenario])
        .args(peer_args)
        .output()
        .unwrap();
    let v = vehicle.wait_with_output().unwrap();
    let parse = |b: &[u8], who: &str| -> Value {
        let text = String::from_utf8_lossy(b);
        let line = text.lines().rev().find(|l| l.starts_with('{'));
        serde_json::from_str(line.unwrap_or_else(|| panic!("{who} printed nothing: {text}")))
            .unwrap()
    };
    let p = parse(
        &peer.stdout,
        &format!("peer ({})", String::from_utf8_lossy(&peer.stderr)),
    );
    (p, parse(&v.stdout, "tether-team sim-px4"))
}

#[test]
fn offboard_rules_failsafe_type_mask_and_telemetry_are_px4s() {
    let (p, v) = run("offboard", 22.0, &[], &[]);
    let hb = &p["heartbeat"];
    assert_eq!(hb["autopilot"], 12, "MAV_AUTOPILOT_PX4: {p}");
    assert_eq!(hb["type"], 2, "MAV_TYPE_QUADROTOR: {p}");
    assert_eq!(hb["mode"], AUTO_LOITER, "holds until told: {p}");
    let rate = |k: &str| p["rates_hz"][k].as_f64().unwrap_or(0.0);
    // PX4's onboard-link rates (30 and 100 Hz) over a 2 s window, a message
    // either way at its edges.
    assert!(rate("LOCAL_POSITION_NED") >= 29.0, "{p}");
    assert!(rate("ATTITUDE") >= 30.0 && rate("HEARTBEAT") >= 0.5, "{p}");
    assert!(
        rate("SYS_STATUS") > 0.0 && rate("EXTENDED_SYS_STATE") > 0.0,
        "{p}"
    );
    let battery = p["battery"].as_i64().unwrap();
    assert!((50..=100).contains(&battery), "{p}");
    assert_eq!(p["landed_state"], 2, "MAV_LANDED_STATE_IN_AIR: {p}");
    assert!(p["origin"].is_array(), "GPS_GLOBAL_ORIGIN: {p}");
    assert_eq!(p["request_origin"], ACCEPTED, "{p}");
    // OFFBOARD: refused without a setpoint within COM_OF_LOSS_T (none yet,
    // or the last 1.6 s ago); accepted in a 10 Hz stream.
    assert_eq!(p["offboard_without_stream"], TEMPORARILY_REJECTED, "{p}");
    assert_eq!(p["offboard_stale"], TEMPORARILY_REJECTED, "{p}");
    assert_eq!(p["offboard_after_10hz"], ACCEPTED, "{p}");
    assert_eq!(p["mode_while_streaming"], OFFBOARD, "{p}");
    // A position-only setpoint 2 m east and 1 m up is flown towards.
    let east = p["moved_east_m"].as_f64().unwrap();
    let up = p["moved_up_m"].as_f64().unwrap();
    assert!(east > 0.5 && up > 0.2, "east {east} m, up {up} m: {p}");
    // Setpoints silent at PX4's defaults without RC: Return after
    // COM_OF_LOSS_T (1 s) and a heartbeat, climbing on the tether; the
    // stream back, OFFBOARD again without asking.
    let hold = p["hold_after_silence_s"].as_f64().unwrap();
    assert_eq!(p["mode_after_silence"], AUTO_RTL, "{p}");
    assert!((0.9..2.6).contains(&hold), "Return after {hold} s: {p}");
    let rose = p["rose_m"].as_f64().unwrap();
    assert!(rose > 0.3, "Return climbs: rose {rose} m: {p}");
    assert_eq!(p["mode_after_resume"], OFFBOARD, "{p}");
    assert_eq!(p["arm_while_armed"], ACCEPTED, "{p}");
    assert_eq!(p["disarm_in_the_air"], TEMPORARILY_REJECTED, "{p}");
    // The vehicle counted what it ignored, and saw the stream's modes.
    let refused = &v["setpoints_refused"];
    assert_eq!(refused["force"], 1, "{v}");
    assert_eq!(refused["frame"], 1, "{v}");
    let modes: Vec<&str> = v["modes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["mode"].as_str().unwrap())
        .collect();
    // (After the peer's last setpoint, Return again if the run lasts.)
    assert_eq!(
        modes.get(..3),
        Some(&["OFFBOARD", "AUTO_RTL", "OFFBOARD"][..]),
        "{v}"
    );
    assert!(v["modes"][0]["stream_s"].as_f64().unwrap() > 1.0, "{v}");
    assert_eq!(v["modes"][1]["cause"], "failsafe", "{v}");
    assert_eq!(v["modes"][2]["cause"], "failsafe", "{v}");
}

#[test]
fn parameters_travel_bytewise_and_the_tethered_values_hold_on_loss() {
    let (p, v) = run("params", 14.0, &[], &[]);
    const INT32: u64 = 6;
    const REAL32: u64 = 9;
    let by_name = &p["by_name"];
    assert_eq!(by_name["value"], 0, "COM_OBL_RC_ACT's default: {p}");
    assert_eq!(by_name["type"], INT32, "{p}");
    let by_index = &p["by_index"];
    assert_eq!(by_index["name"], "COM_OF_LOSS_T", "{p}");
    assert_eq!(
        (by_index["value"].as_f64(), &by_index["type"]),
        (Some(1.0), &REAL32.into()),
        "{p}"
    );
    let count = by_index["count"].as_u64().unwrap();
    assert!(count >= 4, "{p}");
    assert_eq!(p["listed"], count, "PARAM_REQUEST_LIST sends each: {p}");
    assert_eq!(p["unknown"], Value::Null, "{p}");
    assert_eq!(
        p["set_wrong_type_answers"], 0,
        "a REAL32 set of an INT32 is ignored: {p}"
    );
    assert_eq!(p["set_echo"]["value"], 1, "{p}");
    assert_eq!(p["read_back"]["value"], 1, "{p}");
    assert_eq!(
        v["params_set"],
        serde_json::json!([["NAV_RCL_ACT", 1.0]]),
        "{v}"
    );
    // NAV_RCL_ACT = 1: the offboard loss without RC holds.
    assert_eq!(p["offboard"], ACCEPTED, "{p}");
    assert_eq!(p["mode_after_silence"], AUTO_LOITER, "{p}");
    let hold = p["hold_after_silence_s"].as_f64().unwrap();
    assert!((0.9..2.6).contains(&hold), "hold after {hold} s: {p}");
}

#[test]
fn arming_is_refused_when_not_ready() {
    let (p, _) = run("not-ready", 5.0, &["--battery", "0.1"], &[]);
    assert_eq!(p["battery"], 10, "{p}");
    assert_eq!(p["force_disarm"], ACCEPTED, "{p}");
    assert_eq!(p["arm_low_battery"], TEMPORARILY_REJECTED, "{p}");
}

#[test]
fn a_signed_vehicle_answers_signed_commands_only() {
    let dir = tempfile::tempdir().unwrap();
    let hex = "42".repeat(32);
    let key = dir.path().join("key");
    std::fs::write(&key, &hex).unwrap();
    let (p, v) = run(
        "signed",
        5.0,
        &["--key", key.to_str().unwrap()],
        &["--key", &hex],
    );
    assert_eq!(
        p["heard"], true,
        "signed telemetry verified by the peer: {p}"
    );
    assert_eq!(p["signed_command"], ACCEPTED, "{p}");
    assert_eq!(
        p["unsigned_command"],
        Value::Null,
        "no answer to unsigned: {p}"
    );
    assert!(v["unsigned_rejected"].as_u64().unwrap() >= 1, "{v}");
}
