//! The simulated PX4 against our own MAVLink driver over loopback UDP:
//! what one side says, the other understands, in the world's frame.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// Real-time tests wait on the host's clock.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use config::Config;
use drivers::mavlink::{MavlinkConfig, MavlinkUav};
use geodesy::LocalDatum;
use hal::{EnuPoint, EnuVector, GeodeticPosition, Timestamp, Uav as _, UavMode, UavSetpoint};
use sim_backend::{InitialState, Presence, World};
use sim_link::px4::{SimPx4, VehicleConfig};

fn datum(cfg: &Config) -> GeodeticPosition {
    LocalDatum::from_config(&cfg.sensors.gnss.datum).origin
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Pair {
    world: World,
    px4: SimPx4,
    uav: MavlinkUav,
    t0: Instant,
}

impl Pair {
    fn new() -> Pair {
        Pair::with(|_| {}, |_| {})
    }

    /// A pair with the vehicle's and the driver's settings changed.
    fn with(
        vehicle: impl FnOnce(&mut VehicleConfig),
        link: impl FnOnce(&mut MavlinkConfig),
    ) -> Pair {
        let cfg = Config::default();
        let init = InitialState::towing(&cfg, EnuPoint::new(5.0, -20.0, 0.0), 0.3, 3.0, 0.05);
        let world = World::new(&cfg, Presence::ALL, &init).unwrap();
        let port = free_udp_port();
        let mut v = VehicleConfig::new(
            format!("udpout:127.0.0.1:{port}").parse().unwrap(),
            datum(&cfg),
        );
        v.bind = Some("127.0.0.1:0".into());
        vehicle(&mut v);
        let px4 = SimPx4::start(v, &world).unwrap();
        let mut c = MavlinkConfig::new(format!("udpin:127.0.0.1:{port}").parse().unwrap());
        link(&mut c);
        let uav = MavlinkUav::connect(c).unwrap();
        Pair {
            world,
            px4,
            uav,
            t0: Instant::now(),
        }
    }

    /// The driver's UAV position is the vehicle's estimate, in the world.
    fn assert_state_is_the_estimate(&mut self) {
        let s = self.uav.state().unwrap();
        let e = self.world.uav_estimate();
        assert!(
            (s.position - e.position).norm() < 0.05,
            "{:?} vs {:?}",
            s.position,
            e.position
        );
    }

    /// Streams `sp` at 20 Hz for `secs`, asking for OFFBOARD once, when the
    /// pair has run `ask_after_s`.
    fn stream_and_ask(&mut self, sp: &UavSetpoint, secs: f64, ask_after_s: f64) {
        use hal::Uav as _;
        let mut last_sent = Instant::now() - Duration::from_secs(1);
        let mut asked = false;
        self.run(secs, |p| {
            if last_sent.elapsed() >= Duration::from_millis(50) {
                last_sent = Instant::now();
                p.uav.send_setpoint(sp).unwrap();
            }
            if !asked && p.t0.elapsed().as_secs_f64() > ask_after_s {
                asked = true;
                p.uav.request_offboard().unwrap();
            }
        });
    }

    /// Runs the world in real time for `secs`, serving the vehicle.
    fn run(&mut self, secs: f64, mut each: impl FnMut(&mut Pair)) {
        let end = Instant::now() + Duration::from_secs_f64(secs);
        while Instant::now() < end {
            let t = self.t0.elapsed();
            self.world
                .advance_to(Timestamp::from_nanos(u64::try_from(t.as_nanos()).unwrap()));
            self.px4.service(&mut self.world);
            each(self);
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

#[test]
fn state_and_setpoints_cross_the_link_in_the_worlds_frame() {
    let mut p = Pair::new();
    p.run(1.5, |_| {});
    assert!(p.uav.heard(), "no heartbeat");
    let o = p
        .uav
        .vehicle_origin()
        .expect("the vehicle reports its origin");
    assert_eq!(o.source, "GPS_GLOBAL_ORIGIN");
    let d = LocalDatum::from_config(&Config::default().sensors.gnss.datum);
    let (placed, mut p) = serving(p, move |uav| uav.place_origin(d, None, 2.0));
    let placed = placed.unwrap();
    let here = p.world.uav_position();
    assert!(
        (placed.origin.enu - EnuPoint::new(here.x, here.y, 0.0)).norm() < 0.05,
        "origin {placed:?}: under the UAV's start, on the water"
    );
    p.run(0.3, |_| {});
    p.assert_state_is_the_estimate();
    // A setpoint 2 m east and 1 m up, streamed: the vehicle's target.
    let target = here + EnuVector::new(2.0, 0.0, 1.0);
    let sp = UavSetpoint {
        position: target,
        velocity: Some(EnuVector::new(0.5, 0.0, 0.1)),
        acceleration: Some(EnuVector::new(0.0, 0.0, 0.2)),
        yaw_rad: None,
    };
    let mut last_sent = Instant::now() - Duration::from_secs(1);
    let mut asked = false;
    p.run(2.5, |p| {
        if last_sent.elapsed() >= Duration::from_millis(50) {
            last_sent = Instant::now();
            p.uav.send_setpoint(&sp).unwrap();
        }
        if !asked && p.t0.elapsed() > Duration::from_secs(3) {
            asked = true;
            p.uav.request_offboard().unwrap();
        }
    });
    assert_eq!(p.world.uav_mode(), UavMode::Offboard);
    let t = p.world.uav_position_target();
    assert!((t - target).norm() < 1e-3, "target {t:?}, sent {target:?}");
}

/// The driver's blocking parameter calls on their own thread while this
/// one serves the vehicle (the world is not `Send`).
fn serving<T: Send + 'static>(
    p: Pair,
    f: impl FnOnce(&mut MavlinkUav) -> T + Send + 'static,
) -> (T, Pair) {
    let Pair {
        mut world,
        mut px4,
        mut uav,
        t0,
    } = p;
    let driver = std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(5);
        while !uav.heard() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let r = f(&mut uav);
        (r, uav)
    });
    while !driver.is_finished() {
        let t = u64::try_from(t0.elapsed().as_nanos()).unwrap();
        world.advance_to(Timestamp::from_nanos(t));
        px4.service(&mut world);
        std::thread::sleep(Duration::from_millis(2));
    }
    let (r, uav) = driver.join().unwrap();
    (
        r,
        Pair {
            world,
            px4,
            uav,
            t0,
        },
    )
}

#[test]
fn parameters_are_read_and_set_in_their_own_type_and_start_up_sets_the_tethered_ones() {
    use config::Px4ParamPolicy;
    use hal::UavParameters as _;
    use mission::px4_params::{prepare, Px4ParamError};
    let ((found, unknown, checked, set, rechecked), Pair { world, px4, .. }) =
        serving(Pair::new(), |uav| {
            let found = [
                uav.parameter("NAV_RCL_ACT").unwrap(),
                uav.parameter("COM_OF_LOSS_T").unwrap(),
            ];
            let unknown = uav.parameter("NO_SUCH_PARAM");
            let checked = prepare(uav, Px4ParamPolicy::Check);
            let set = prepare(uav, Px4ParamPolicy::Set);
            (
                found,
                unknown,
                checked,
                set,
                prepare(uav, Px4ParamPolicy::Check),
            )
        });
    // PX4's defaults, an INT32 and a float, decoded from their bytes.
    assert_eq!(found, [2.0, 1.0]);
    let e = unknown.unwrap_err().to_string();
    assert!(
        e.contains("NO_SUCH_PARAM") && e.contains("no PARAM_VALUE"),
        "{e}"
    );
    let Err(Px4ParamError::Unsafe(f)) = &checked else {
        panic!("PX4's defaults pass the check: {checked:?}");
    };
    assert_eq!(
        f.iter().map(|f| f.name).collect::<Vec<_>>(),
        ["NAV_RCL_ACT"]
    );
    let set = set.unwrap();
    assert_eq!(set.len(), 1, "{set:?}");
    assert_eq!(
        (set[0].name, set[0].from, set[0].to),
        ("NAV_RCL_ACT", 2.0, 1.0)
    );
    assert_eq!(rechecked, Ok(Vec::new()));
    // The vehicle holds what was set, as an integer (not 1.0's bits).
    assert_eq!(world.uav_params().get("NAV_RCL_ACT"), Some(1.0));
    assert_eq!(px4.report().params_set, [("NAV_RCL_ACT".to_owned(), 1.0)]);
}

/// PX4's altitudes are above mean sea level, the datum's above the
/// ellipsoid: with the geoid 25 m up, the UAV's height above the water
/// is still right (issue: within 0.2 m), from PX4's own GPS_RAW_INT.
#[test]
fn the_uavs_height_is_right_with_the_geoid_25_m_above_the_ellipsoid() {
    let p = Pair::with(|v| v.geoid_height_m = 25.0, |_| {});
    let d = LocalDatum::from_config(&Config::default().sensors.gnss.datum);
    let (placed, mut p) = serving(p, move |uav| uav.place_origin(d, None, 3.0));
    let placed = placed.unwrap();
    assert_eq!(placed.geoid_source, "GPS_RAW_INT");
    assert!((placed.geoid_height_m - 25.0).abs() < 0.002, "{placed:?}");
    p.run(0.5, |_| {});
    let s = p.uav.state().unwrap();
    let truth = p.world.uav_position();
    assert!(
        (s.position.z - truth.z).abs() < 0.2 && truth.z > 1.0,
        "height {} against the world's {}",
        s.position.z,
        truth.z
    );
    // Read as a NavSatFix altitude (the mistake this guards) it is 25 m out.
    // Taken as if above the ellipsoid: what the typing now forbids by accident.
    let naive = d.to_enu(&placed.from.amsl.above_ellipsoid(0.0)).unwrap();
    assert!((naive.z + 25.0).abs() < 0.01, "{naive:?}");
}

/// A receiver without `alt_ellipsoid`: no origin until the geoid is
/// configured, and the error says so.
#[test]
fn without_a_geoid_height_the_origin_is_refused_until_one_is_configured() {
    let d = LocalDatum::from_config(&Config::default().sensors.gnss.datum);
    let p = Pair::with(|v| v.reports_ellipsoid = false, |_| {});
    let (refused, _) = serving(p, move |uav| uav.place_origin(d, None, 1.5));
    let e = refused.unwrap_err().to_string();
    assert!(
        e.contains("alt_ellipsoid") && e.contains("geoid_height_m"),
        "{e}"
    );
    let p = Pair::with(
        |v| {
            v.reports_ellipsoid = false;
            v.geoid_height_m = 25.0;
        },
        |c| c.link.geoid_height_m = Some(25.0),
    );
    let (placed, mut p) = serving(p, move |uav| uav.place_origin(d, None, 2.0));
    assert_eq!(placed.unwrap().geoid_source, "configuration");
    p.run(0.5, |_| {});
    let z = p.uav.state().unwrap().position.z;
    assert!((z - p.world.uav_position().z).abs() < 0.2, "{z}");
}

/// PX4's EKF origin reset mid-flight (a reboot, SET_GPS_GLOBAL_ORIGIN):
/// the new GPS_GLOBAL_ORIGIN moves the placed origin, and the UAV's
/// position stays where it is.
#[test]
fn a_reset_ekf_origin_is_placed_again_and_the_position_stays_right() {
    let d = LocalDatum::from_config(&Config::default().sensors.gnss.datum);
    let (placed, mut p) = serving(Pair::new(), move |uav| uav.place_origin(d, None, 2.0));
    placed.unwrap();
    // The UAV drifts on its tether; the origin resets under where it is.
    p.run(1.0, |_| {});
    p.px4.reset_origin(&p.world);
    p.run(1.0, |_| {});
    assert_eq!(p.px4.report().origin_resets, 1);
    assert_eq!(p.uav.stats().origin_changes, 1);
    p.assert_state_is_the_estimate();
}

/// A vehicle that refuses OFFBOARD: TEMPORARILY_REJECTED, and PX4's own
/// reason (its STATUSTEXT) reaches the driver's `last_refusal`.
#[test]
fn a_refused_offboard_comes_with_px4s_reason() {
    use hal::Uav as _;
    let mut p = Pair::with(|v| v.refuse_offboard = true, |_| {});
    p.run(1.0, |_| {});
    let sp = UavSetpoint::hold_at(p.world.uav_position());
    p.stream_and_ask(&sp, 3.0, 2.0);
    assert_ne!(p.uav.state().unwrap().mode, UavMode::Offboard);
    let why = p.uav.last_refusal().expect("a refusal");
    assert_eq!(
        why,
        "TEMPORARILY_REJECTED: Switching to Offboard is currently not available"
    );
    assert_eq!(p.uav.stats().commands_refused, 1);
}

/// A disarm in the air while in OFFBOARD (a kill switch): the driver
/// releases the vehicle and says so; no more setpoints go out.
#[test]
fn a_disarm_in_offboard_releases_the_vehicle() {
    use hal::Uav as _;
    let mut p = Pair::new();
    p.run(1.0, |_| {});
    let sp = UavSetpoint::hold_at(p.world.uav_position());
    p.stream_and_ask(&sp, 3.5, 2.0);
    assert_eq!(p.uav.state().unwrap().mode, UavMode::Offboard);
    p.world.uav_disarm(true).unwrap();
    p.run(1.5, |_| {});
    let e = p.uav.send_setpoint(&sp).unwrap_err();
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::Released, "{e}");
    assert!(e.to_string().contains("disarmed while in OFFBOARD"), "{e}");
}

/// Through a radio of 80 ms each way, the driver's UAV state is stamped
/// when PX4 made it (TIMESYNC's offset on `time_boot_ms`), not when it
/// came: its age holds the radio's delay, which the commander predicts
/// over. Stamped on arrival, the age would be under one stream period.
#[test]
fn through_an_80_ms_radio_the_state_is_stamped_when_px4_made_it() {
    use hal::{Clock as _, Uav as _};
    let mut p = Pair::with(|v| v.radio_latency_s = 0.08, |_| {});
    p.run(4.0, |_| {});
    let rtt = p.uav.stats().round_trip_s;
    assert!((0.16..0.25).contains(&rtt), "round trip {rtt} s");
    let mut ages = Vec::new();
    p.run(2.0, |p| {
        if let Ok(s) = p.uav.state() {
            let now = drivers::clock::WallClock.now();
            ages.push(now.saturating_since(s.stamp).as_secs_f64());
        }
    });
    ages.sort_by(f64::total_cmp);
    let (min, median) = (ages[0], ages[ages.len() / 2]);
    // 80 ms, plus up to a 30 Hz stream period and the loop's 5 ms steps.
    assert!(
        min > 0.07 && (0.08..0.14).contains(&median),
        "ages {min} .. {median} s"
    );
    assert!(
        p.uav.stats().positions_on_arrival < 200,
        "{:?}",
        p.uav.stats()
    );
}

/// PX4 reboots in the air: it disarms (the UAV falls), goes quiet, and
/// comes back with its time since boot from 0 and a new EKF origin. The
/// driver sees the reboot in the boot times and releases the vehicle.
#[test]
fn a_reboot_in_the_air_is_seen_and_releases_the_vehicle() {
    use hal::Uav as _;
    let d = LocalDatum::from_config(&Config::default().sensors.gnss.datum);
    let (placed, mut p) = serving(Pair::new(), move |uav| uav.place_origin(d, None, 2.0));
    placed.unwrap();
    // Up a few seconds (a flight: minutes), then rebooted.
    p.run(3.0, |_| {});
    assert!(p.uav.state().unwrap().armed);
    p.px4.reboot(&mut p.world, 2.0);
    p.run(4.0, |_| {});
    assert_eq!(p.px4.report().reboots, 1);
    let stats = p.uav.stats();
    assert_eq!((stats.reboots, stats.origin_changes), (1, 1), "{stats:?}");
    let e = p.uav.state().unwrap_err();
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::Released, "{e}");
    assert!(e.to_string().contains("rebooted"), "{e}");
}

/// The UAV's GNSS lost in OFFBOARD, the link up: GPS_RAW_INT says no fix
/// at once and the driver says so (no link loss, not released); PX4 dead
/// reckons, and after EKF2_NOAID_TOUT (5 s) stops LOCAL_POSITION_NED and
/// descends (AUTO_LAND's custom mode). With the fix back the state is
/// whole again.
#[test]
fn a_lost_gnss_is_said_as_such_and_px4_descends_after_its_timeout() {
    use hal::Uav as _;
    let mut p = Pair::new();
    p.run(1.0, |_| {});
    let sp = UavSetpoint::hold_at(p.world.uav_position());
    p.stream_and_ask(&sp, 3.0, 2.0);
    assert_eq!(p.uav.state().unwrap().mode, UavMode::Offboard);
    p.world.set_uav_gnss(false);
    p.stream_and_ask(&sp, 2.0, f64::INFINITY);
    let e = p.uav.state().unwrap_err();
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::NotReady, "{e}");
    assert!(e.to_string().contains("no 3-D fix"), "{e}");
    let sent = p.px4.report().positions_sent;
    p.stream_and_ask(&sp, 4.5, f64::INFINITY);
    assert_eq!(p.world.uav_nav_state(), sim_backend::NavState::Descend);
    let r = p.px4.report();
    assert!(
        r.positions_sent - sent < 120,
        "positions after the timeout: {r:?}"
    );
    assert_eq!(r.modes.last().map(|m| m.mode.as_str()), Some("AUTO_LAND"));
    p.world.set_uav_gnss(true);
    p.stream_and_ask(&sp, 1.5, f64::INFINITY);
    let s = p.uav.state().expect("whole again, not released");
    assert_eq!(s.mode, UavMode::Offboard, "PX4 back in OFFBOARD by itself");
}

/// Asked for OFFBOARD, refused, and then switched by a pilot to Position
/// before OFFBOARD was ever confirmed: the vehicle is theirs. The driver
/// releases it and a retry is refused by the driver itself.
#[test]
fn a_pilots_switch_before_offboard_is_confirmed_releases_the_vehicle() {
    use hal::Uav as _;
    let mut p = Pair::with(|v| v.refuse_offboard = true, |_| {});
    p.run(1.0, |_| {});
    let sp = UavSetpoint::hold_at(p.world.uav_position());
    p.stream_and_ask(&sp, 2.5, 2.0);
    assert_ne!(p.uav.state().unwrap().mode, UavMode::Offboard);
    p.world
        .uav_request_mode(sim_backend::NavState::Position)
        .unwrap();
    p.run(1.5, |_| {});
    let e = p.uav.request_offboard().unwrap_err();
    assert_eq!(hal::Error::kind(&e), hal::ErrorKind::Released, "{e}");
    assert!(
        e.to_string().contains("before OFFBOARD was confirmed"),
        "{e}"
    );
}
