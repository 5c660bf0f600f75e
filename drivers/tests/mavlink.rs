//! The MAVLink UAV driver against independent peers over loopback: a
//! PX4-like pymavlink vehicle (drivers/tests/peers/px4_vehicle.py), over UDP
//! both ways and over a socat pty pair. These fail (never skip) when the
//! peers are missing: scripts/test-all installs them.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// Real-time tests wait on the host's clock.
#![allow(clippy::disallowed_methods)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use config::Px4ParamPolicy;
use drivers::mavlink::{LinkUrl, MavlinkConfig, MavlinkError, MavlinkUav};
use hal::{EnuPoint, EnuVector, Uav as _, UavMode, UavParameters as _, UavSetpoint};
use mission::px4_params::prepare;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn python() -> PathBuf {
    let p = repo().join(".venv-peers/bin/python");
    assert!(
        p.is_file(),
        "{} missing: run scripts/test-all, which makes the venv with pymavlink",
        p.display()
    );
    p
}

/// The venv's python with a HOME of its own: MAVProxy, MAVSDK and
/// matplotlib write their caches there, never into the user's.
fn python_in(home: &std::path::Path) -> Command {
    let mut c = Command::new(python());
    c.env("HOME", home);
    c
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A peer process, and the HOME it writes into (kept as long as it runs).
struct Peer(Option<Child>, #[allow(dead_code)] tempfile::TempDir);

impl Peer {
    fn start(url: &str, duration_s: f64, extra: &[&str]) -> Peer {
        let home = tempfile::tempdir().unwrap();
        let child = python_in(home.path())
            .arg(repo().join("drivers/tests/peers/px4_vehicle.py"))
            .arg(url)
            .arg(duration_s.to_string())
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Peer(Some(child), home)
    }

    fn result(mut self) -> serde_json::Value {
        let out = self.0.take().unwrap().wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text
            .lines()
            .rev()
            .find(|l| l.starts_with('{'))
            .unwrap_or_else(|| {
                panic!(
                    "peer printed no result: {text}\n{}",
                    String::from_utf8_lossy(&out.stderr)
                )
            });
        serde_json::from_str(line).unwrap()
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

const TARGET: EnuPoint = EnuPoint::new(3.0, 4.0, 5.0);

fn setpoint() -> UavSetpoint {
    UavSetpoint {
        position: TARGET,
        velocity: Some(EnuVector::new(1.0, 0.0, 0.0)),
        acceleration: Some(EnuVector::new(0.0, 0.0, 0.5)),
        yaw_rad: None,
    }
}

fn wait_ready(uav: &mut MavlinkUav, within: Duration) {
    let t = Instant::now();
    while t.elapsed() < within {
        if uav.state().is_ok() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!(
        "no state from the vehicle: {:?} {:?}",
        uav.state(),
        uav.stats()
    );
}

/// Streams setpoints at 20 Hz for `secs`, asking for OFFBOARD after 1.5 s
/// (as the team loop does). Returns the last state error, if any.
fn fly(uav: &mut MavlinkUav, secs: f64) -> Option<MavlinkError> {
    let start = Instant::now();
    let mut asked = false;
    let mut k = 0u32;
    while start.elapsed().as_secs_f64() < secs {
        let due = start + Duration::from_millis(50) * k;
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        k += 1;
        if let Err(e) = uav.send_setpoint(&setpoint()) {
            return Some(e);
        }
        if !asked && start.elapsed() > Duration::from_millis(1500) {
            uav.request_offboard().unwrap();
            asked = true;
        }
    }
    uav.state().err()
}

/// The pymavlink vehicle on a free UDP port for `duration_s` (with `extra`
/// arguments), and our driver connected to it and hearing it.
fn udp_vehicle(duration_s: f64, extra: &[&str]) -> (Peer, MavlinkUav) {
    let port = free_udp_port();
    let peer = Peer::start(&format!("udpin:127.0.0.1:{port}"), duration_s, extra);
    std::thread::sleep(Duration::from_millis(700));
    let mut uav = MavlinkUav::connect(cfg(&format!("udpout:127.0.0.1:{port}"))).unwrap();
    wait_ready(&mut uav, Duration::from_secs(3));
    (peer, uav)
}

fn cfg(url: &str) -> MavlinkConfig {
    let mut c = MavlinkConfig::new(url.parse::<LinkUrl>().unwrap());
    c.link.arm = true;
    c
}

#[test]
fn px4_like_vehicle_reaches_offboard_armed_and_gets_ned_setpoints_at_20_hz() {
    let (peer, mut uav) = udp_vehicle(7.5, &[]);
    // Too early: PX4 refuses OFFBOARD without a setpoint stream.
    uav.request_offboard().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(uav.state().unwrap().mode, UavMode::Other);
    assert!(fly(&mut uav, 5.0).is_none());
    let s = uav.state().unwrap();
    assert_eq!(s.mode, UavMode::Offboard);
    assert!(s.armed, "arming was configured");
    assert!(
        s.position.distance(TARGET) < 0.5,
        "vehicle at {:?}, ENU target {TARGET:?}",
        s.position
    );
    let r = peer.result();
    assert!(r["offboard_denied"].as_u64().unwrap() >= 1, "{r}");
    let rate = r["offboard_rate_hz"].as_f64().unwrap();
    assert!(
        (18.0..=22.0).contains(&rate),
        "setpoint rate {rate} Hz: {r}"
    );
    let sp = &r["last_setpoint"];
    // ENU (3, 4, 5) is NED (4, 3, -5); ENU velocity east is NED y.
    for (k, want) in [
        ("x", 4.0),
        ("y", 3.0),
        ("z", -5.0),
        ("vx", 0.0),
        ("vy", 1.0),
        ("afz", -0.5),
    ] {
        assert!((sp[k].as_f64().unwrap() - want).abs() < 1e-5, "{k}: {sp}");
    }
    assert_eq!(sp["frame"], 1, "MAV_FRAME_LOCAL_NED");
    let mask = sp["type_mask"].as_u64().unwrap();
    assert_eq!(mask & 512, 0, "force bit set: PX4 would reject");
    assert_eq!(mask & 1024, 1024, "yaw not given: ignored");
}

#[test]
fn signing_same_key_works_wrong_key_and_unsigned_are_rejected_and_counted() {
    let key = "11".repeat(32);
    // Same key both ways, unsigned refused by both.
    let port = free_udp_port();
    let peer = Peer::start(
        &format!("udpin:127.0.0.1:{port}"),
        5.0,
        &["--key", &key, "--require-signing"],
    );
    std::thread::sleep(Duration::from_millis(700));
    let mut c = cfg(&format!("udpout:127.0.0.1:{port}"));
    c.signing = Some(([0x11; 32], 1, true));
    let mut uav = MavlinkUav::connect(c).unwrap();
    wait_ready(&mut uav, Duration::from_secs(3));
    assert!(fly(&mut uav, 3.0).is_none());
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    let r = peer.result();
    assert_eq!(r["unsigned_rejected"], 0, "{r}");
    assert!(r["setpoints"].as_u64().unwrap() > 40, "{r}");

    // A wrong key: neither side accepts the other; we count the rejects.
    let port = free_udp_port();
    let peer = Peer::start(
        &format!("udpin:127.0.0.1:{port}"),
        3.0,
        &["--key", &key, "--require-signing"],
    );
    std::thread::sleep(Duration::from_millis(700));
    let mut c = cfg(&format!("udpout:127.0.0.1:{port}"));
    c.signing = Some(([0x22; 32], 1, true));
    let mut uav = MavlinkUav::connect(c).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(matches!(uav.state(), Err(MavlinkError::NotReady)));
    assert!(uav.stats().rx.bad_signature > 0, "{:?}", uav.stats());
    let r = peer.result();
    assert_eq!(r["setpoints"], 0, "{r}");

    // An unsigned vehicle while we require signing.
    let port = free_udp_port();
    let _peer = Peer::start(&format!("udpin:127.0.0.1:{port}"), 3.0, &[]);
    std::thread::sleep(Duration::from_millis(700));
    let mut c = cfg(&format!("udpout:127.0.0.1:{port}"));
    c.signing = Some(([0x11; 32], 1, true));
    let mut uav = MavlinkUav::connect(c).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(matches!(uav.state(), Err(MavlinkError::NotReady)));
    assert!(uav.stats().rx.unsigned_rejected > 0, "{:?}", uav.stats());
}

#[test]
fn heartbeat_loss_is_link_lost_and_a_pilot_mode_change_is_released() {
    let (_peer, mut uav) = udp_vehicle(7.0, &["--silent-at", "4.5"]);
    assert!(fly(&mut uav, 3.0).is_none());
    std::thread::sleep(Duration::from_millis(2500));
    let e = uav.state().unwrap_err();
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::LinkLost, "{e}");
    assert!(
        uav.send_setpoint(&setpoint()).is_err(),
        "no setpoints to a lost link"
    );

    let (_peer, mut uav) = udp_vehicle(7.0, &["--posctl-at", "4.5"]);
    assert!(fly(&mut uav, 3.0).is_none());
    std::thread::sleep(Duration::from_millis(2000));
    let e = uav.state().unwrap_err();
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::Released, "{e}");
}

#[test]
fn offboard_lost_with_the_link_can_be_taken_back() {
    let (peer, mut uav) = udp_vehicle(14.0, &["--silent-at", "5.0", "--silent-for", "2.5"]);
    // The tethered values first: at PX4's defaults the loss would Return.
    prepare(&mut uav, Px4ParamPolicy::Set).unwrap();
    assert!(fly(&mut uav, 3.0).is_none());
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    // Stream on into the silence: the link is lost, setpoints refused.
    let t = Instant::now();
    let lost = loop {
        std::thread::sleep(Duration::from_millis(50));
        if let Err(e) = uav.send_setpoint(&setpoint()) {
            break e;
        }
        assert!(t.elapsed() < Duration::from_secs(5), "the link never went");
    };
    assert_eq!(hal::Error::kind(&lost), hal::ErrorKind::LinkLost, "{lost}");
    // Back: PX4 held meanwhile (its own failsafe), which is no release.
    let t = Instant::now();
    let back = loop {
        match uav.state() {
            Ok(s) => break s,
            Err(e) if t.elapsed() < Duration::from_secs(6) => {
                assert_eq!(hal::Error::kind(&e), hal::ErrorKind::LinkLost, "{e}");
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => panic!("the link did not come back: {e}"),
        }
    };
    assert_eq!(back.mode, UavMode::Hold);
    // And OFFBOARD can be asked for again.
    assert!(fly(&mut uav, 3.0).is_none());
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    let out = peer.result();
    assert!(out["offboard_accepted"].as_u64().unwrap_or(0) >= 2, "{out}");
}

/// PX4's parameter protocol against an independent vehicle: its defaults
/// refused by `check`, set by `set` in the parameter's own type (INT32
/// bytewise), and then the offboard loss holds instead of returning.
#[test]
fn px4s_failsafe_parameters_are_checked_set_and_then_hold() {
    let (peer, mut uav) = udp_vehicle(9.0, &[]);
    assert_eq!(uav.parameter("NAV_RCL_ACT").unwrap(), 2.0);
    assert_eq!(uav.parameter("COM_OF_LOSS_T").unwrap(), 1.0);
    let e = prepare(&mut uav, Px4ParamPolicy::Check).unwrap_err();
    assert!(e.to_string().contains("NAV_RCL_ACT = 2"), "{e}");
    let set = prepare(&mut uav, Px4ParamPolicy::Set).unwrap();
    assert_eq!(
        set.iter().map(|c| (c.name, c.to)).collect::<Vec<_>>(),
        [("NAV_RCL_ACT", 1.0)]
    );
    assert!(fly(&mut uav, 3.0).is_none());
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    // Setpoints stop: the vehicle's own fallback, AUTO_LOITER.
    let r = peer.result();
    assert_eq!(r["mode"], (4 << 16) | (3 << 24), "offboard loss held: {r}");
    assert_eq!(
        r["params_set"],
        serde_json::json!([["NAV_RCL_ACT", 1]]),
        "{r}"
    );
}

/// The independent peer's altitudes are above mean sea level with the
/// geoid 25 m up: the driver places the origin from its GPS_GLOBAL_ORIGIN
/// and GPS_RAW_INT so that the UAV's height above the water is right.
#[test]
fn the_origin_is_placed_from_px4s_altitudes_above_mean_sea_level() {
    let (peer, mut uav) = udp_vehicle(5.0, &["--geoid", "25"]);
    let datum = geodesy::LocalDatum::new(hal::GeodeticPosition {
        latitude_deg: -33.724223,
        longitude_deg: 150.679736,
        altitude_m: 0.0,
    })
    .unwrap();
    let placed = uav.place_origin(datum, None, 3.0).unwrap();
    assert_eq!(
        (placed.from.source, placed.geoid_source),
        ("GPS_GLOBAL_ORIGIN", "GPS_RAW_INT")
    );
    assert!(placed.origin.enu.coords().norm() < 0.01, "{placed:?}");
    std::thread::sleep(Duration::from_millis(300));
    // The peer hovers 2 m above its origin on the water.
    let z = uav.state().unwrap().position.z;
    assert!((z - 2.0).abs() < 0.2, "height {z}");
    assert!(peer.result()["origin_requests"].as_u64().unwrap() >= 1);
}

/// A vehicle in PX4's normal mode streams positions at 1 Hz until our
/// SET_MESSAGE_INTERVAL lands (here the first ones are lost, as over a
/// radio): no loss is called meanwhile, and once at rate a silence is
/// called within the configured 0.5 s, not the start-up's 2.5 s.
#[test]
fn a_slow_default_position_stream_is_no_loss_until_our_rate_lands() {
    let (peer, mut uav) = udp_vehicle(
        8.0,
        &[
            "--position-hz",
            "1",
            "--interval-from",
            "1.5",
            "--silent-at",
            "5.0",
        ],
    );
    let t = Instant::now();
    while t.elapsed() < Duration::from_millis(3000) {
        if let Err(e) = uav.state() {
            panic!(
                "{e} at {:?} on a 1 Hz stream: {:?}",
                t.elapsed(),
                uav.stats()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // The peer started ~0.7 s before we connected and falls silent at 5 s.
    let lost = loop {
        match uav.state() {
            Ok(_) => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => break (e, t.elapsed()),
        }
        assert!(
            t.elapsed() < Duration::from_secs(6),
            "the silence was never called"
        );
    };
    assert!(
        matches!(lost.0, MavlinkError::PositionLost(_)),
        "{}",
        lost.0
    );
    // Silent at 5.0 s peer time = ~4.3 s here; 0.5 s limit, polled each 10 ms.
    assert!(lost.1 < Duration::from_millis(5300), "{lost:?}");
    let out = peer.result();
    let asked = out["interval_requests"].as_array().unwrap();
    assert!(
        asked.iter().any(|r| r["id"] == 32 && r["us"] == 50_000.0),
        "{out}"
    );
}

/// A vehicle back from a 3 s silence as a rebooted PX4 (disarmed, its
/// position stream at its 1 Hz default again, its time since boot from 0)
/// is asked for our rates again, and its positions come at them. The
/// driver sees the reboot; the vehicle had never armed, so it is not
/// released. Its TIMESYNC answers (pymavlink's, not ours) give the offset.
#[test]
fn a_vehicle_heard_again_after_a_silence_is_asked_for_its_rates_again() {
    let (peer, mut uav) = udp_vehicle(
        10.0,
        &[
            "--position-hz",
            "1",
            "--silent-at",
            "3.0",
            "--silent-for",
            "3.0",
            "--reboot-after-silence",
        ],
    );
    // Past the silence (peer time 6 s, ~5.3 s here) and 2 s on.
    std::thread::sleep(Duration::from_millis(7500));
    if let Err(e) = uav.state() {
        panic!("{e} after the vehicle came back: {:?}", uav.stats());
    }
    let stats = uav.stats();
    assert_eq!(stats.reboots, 1, "{stats:?}");
    assert!((0.0001..0.2).contains(&stats.round_trip_s), "{stats:?}");
    let out = peer.result();
    assert!(out["timesyncs_answered"].as_u64().unwrap() >= 3, "{out}");
    let asked: Vec<f64> = out["interval_requests"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["id"] == 32)
        .map(|r| r["t"].as_f64().unwrap())
        .collect();
    assert!(
        asked.iter().any(|t| *t < 3.0) && asked.iter().any(|t| *t > 6.0 && *t < 7.5),
        "asked for the position rate at {asked:?} s"
    );
}

#[test]
fn battery_under_threshold_releases_the_vehicle() {
    let port = free_udp_port();
    let _peer = Peer::start(
        &format!("udpin:127.0.0.1:{port}"),
        4.0,
        &["--battery", "12"],
    );
    std::thread::sleep(Duration::from_millis(700));
    let mut uav = MavlinkUav::connect(cfg(&format!("udpout:127.0.0.1:{port}"))).unwrap();
    // Released within a watchdog tick of the first SYS_STATUS; the peer's
    // Python may take a second or two to start on a loaded machine.
    let t = Instant::now();
    let e = loop {
        match uav.state() {
            Err(e) if hal::Error::kind(&e) != hal::ErrorKind::NotReady => break e,
            s => assert!(t.elapsed() < Duration::from_secs(4), "not released: {s:?}"),
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::Released, "{e}");
    assert!(e.to_string().contains("battery"), "{e}");
}

/// A bound socket locks to the first flight controller; a stray sender
/// (junk and a PX4-looking heartbeat) changes nothing and hears nothing.
#[test]
fn udpin_locks_to_the_first_flight_controller() {
    let port = free_udp_port();
    let mut uav = MavlinkUav::connect(cfg(&format!("udpin:127.0.0.1:{port}"))).unwrap();
    let peer = Peer::start(&format!("udpout:127.0.0.1:{port}"), 6.0, &[]);
    wait_ready(&mut uav, Duration::from_secs(5));
    let stray = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    stray
        .set_read_timeout(Some(Duration::from_millis(10)))
        .unwrap();
    let hb = drivers::mavlink::framing::encode(
        mavlink::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        },
        &mavlink::dialects::common::MavMessage::HEARTBEAT(
            mavlink::dialects::common::HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: mavlink::dialects::common::MavType::MAV_TYPE_QUADROTOR,
                autopilot: mavlink::dialects::common::MavAutopilot::MAV_AUTOPILOT_PX4,
                base_mode: mavlink::dialects::common::MavModeFlag::empty(),
                system_status: mavlink::dialects::common::MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            },
        ),
        None,
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let heard = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let spam = {
        let (stop, heard) = (stop.clone(), heard.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let _ = stray.send_to(b"\xfd\x09junkjunkjunk", ("127.0.0.1", port));
                let _ = stray.send_to(&hb, ("127.0.0.1", port));
                if stray.recv_from(&mut buf).is_ok() {
                    heard.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        })
    };
    assert!(fly(&mut uav, 4.0).is_none());
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    spam.join().unwrap();
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    assert_eq!(
        heard.load(std::sync::atomic::Ordering::Relaxed),
        0,
        "the stray heard us"
    );
    assert!(uav.stats().stray_datagrams > 20, "{:?}", uav.stats());
    let r = peer.result();
    let rate = r["offboard_rate_hz"].as_f64().unwrap();
    assert!(
        (18.0..=22.0).contains(&rate),
        "setpoints diverted: {rate} Hz {r}"
    );
}

/// The same over a serial line: a socat pty pair at 57600 baud.
#[test]
fn serial_over_a_socat_pty_pair() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("fc"), dir.path().join("us"));
    let socat = Command::new("socat")
        .args([
            &format!("pty,raw,echo=0,link={}", a.display()),
            &format!("pty,raw,echo=0,link={}", b.display()),
        ])
        .stderr(Stdio::null())
        .spawn()
        .expect("socat missing: run scripts/test-all, which installs it");
    let mut socat = Peer(Some(socat), tempfile::tempdir().unwrap());
    let t = Instant::now();
    while !(a.exists() && b.exists()) && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let peer = Peer::start(&format!("serial:{}:57600", a.display()), 6.0, &[]);
    std::thread::sleep(Duration::from_millis(700));
    let mut uav = MavlinkUav::connect(cfg(&format!("serial:{}:57600", b.display()))).unwrap();
    wait_ready(&mut uav, Duration::from_secs(3));
    assert!(fly(&mut uav, 4.0).is_none());
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    let r = peer.result();
    let rate = r["offboard_rate_hz"].as_f64().unwrap();
    assert!((18.0..=22.0).contains(&rate), "{rate} Hz: {r}");
    drop(socat.0.take().map(|mut c| c.kill()));
}

/// MAVProxy (PyPI) as a router between us and the vehicle.
#[test]
fn through_mavproxy_as_a_router() {
    let (fc, us) = (free_udp_port(), free_udp_port());
    let peer = Peer::start(&format!("udpin:127.0.0.1:{fc}"), 7.0, &[]);
    std::thread::sleep(Duration::from_millis(500));
    let dir = tempfile::tempdir().unwrap();
    let mavproxy = repo().join(".venv-peers/bin/mavproxy.py");
    assert!(mavproxy.is_file(), "MAVProxy missing: run scripts/test-all");
    let router = python_in(dir.path())
        .arg(&mavproxy)
        .args([
            &format!("--master=udpout:127.0.0.1:{fc}"),
            &format!("--out=udpout:127.0.0.1:{us}"),
            "--daemon",
            "--non-interactive",
            "--default-modules=",
        ])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _router = Peer(Some(router), tempfile::tempdir().unwrap());
    let mut uav = MavlinkUav::connect(cfg(&format!("udpin:127.0.0.1:{us}"))).unwrap();
    wait_ready(&mut uav, Duration::from_secs(5));
    assert!(fly(&mut uav, 4.0).is_none());
    let s = uav.state().unwrap();
    assert_eq!(s.mode, UavMode::Offboard);
    assert!(s.armed);
    let r = peer.result();
    let rate = r["offboard_rate_hz"].as_f64().unwrap();
    assert!(
        (18.0..=22.0).contains(&rate),
        "{rate} Hz through MAVProxy: {r}"
    );
}

/// The same over TCP (the vehicle listens, as PX4's TCP port does).
#[test]
fn over_tcp() {
    let port = free_udp_port();
    let peer = Peer::start(&format!("tcpin:127.0.0.1:{port}"), 6.0, &[]);
    std::thread::sleep(Duration::from_millis(800));
    let mut uav = MavlinkUav::connect(cfg(&format!("tcpout:127.0.0.1:{port}"))).unwrap();
    wait_ready(&mut uav, Duration::from_secs(3));
    assert!(fly(&mut uav, 4.0).is_none());
    assert_eq!(uav.state().unwrap().mode, UavMode::Offboard);
    let r = peer.result();
    let rate = r["offboard_rate_hz"].as_f64().unwrap();
    assert!((18.0..=22.0).contains(&rate), "{rate} Hz over TCP: {r}");
}

/// MAVSDK's vehicle side (a second, independent implementation; it reports a
/// generic autopilot, so the PX4 check is off).
#[test]
fn mavsdk_vehicle_side_as_a_second_peer() {
    let port = free_udp_port();
    let home = tempfile::tempdir().unwrap();
    let child = python_in(home.path())
        .arg(repo().join("drivers/tests/peers/mavsdk_vehicle.py"))
        .args([&format!("udpin://127.0.0.1:{port}"), "7"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let peer = Peer(Some(child), home);
    std::thread::sleep(Duration::from_millis(1000));
    let mut c = cfg(&format!("udpout:127.0.0.1:{port}"));
    c.link.require_px4 = false;
    let mut uav = MavlinkUav::connect(c).unwrap();
    wait_ready(&mut uav, Duration::from_secs(4));
    assert!(fly(&mut uav, 4.0).is_none());
    let s = uav.state().unwrap();
    assert!(
        s.position.distance(TARGET) < 1e-3,
        "MAVSDK's NED (4, 3, -5) is ENU {TARGET:?}: {:?}",
        s.position
    );
    let r = peer.result();
    assert_eq!(r["offboard_requested"], true, "{r}");
    assert_eq!(s.mode, UavMode::Offboard, "{r}");
    assert_eq!(r["armed"], true, "{r}");
    let rate = r["rate_hz"].as_f64().unwrap();
    assert!((18.0..=22.0).contains(&rate), "{rate} Hz: {r}");
    let sp = &r["last_setpoint"];
    assert!(
        (sp["x"].as_f64().unwrap() - 4.0).abs() < 1e-5
            && (sp["z"].as_f64().unwrap() + 5.0).abs() < 1e-5,
        "{sp}"
    );
}
