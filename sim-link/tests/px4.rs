//! The simulated PX4 against our own MAVLink driver over loopback UDP:
//! what one side says, the other understands, in the world's frame.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// Real-time tests wait on the host's clock.
#![allow(clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use config::Config;
use drivers::mavlink::wire::LocalOrigin;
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
        let cfg = Config::default();
        let init = InitialState::towing(&cfg, EnuPoint::new(5.0, -20.0, 0.0), 0.3, 3.0, 0.05);
        let world = World::new(&cfg, Presence::ALL, &init).unwrap();
        let port = free_udp_port();
        let mut v = VehicleConfig::new(
            format!("udpout:127.0.0.1:{port}").parse().unwrap(),
            datum(&cfg),
        );
        v.bind = Some("127.0.0.1:0".into());
        let px4 = SimPx4::start(v, &world).unwrap();
        let uav = MavlinkUav::connect(MavlinkConfig::new(
            format!("udpin:127.0.0.1:{port}").parse().unwrap(),
        ))
        .unwrap();
        Pair {
            world,
            px4,
            uav,
            t0: Instant::now(),
        }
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
    let enu = d.to_enu(&o.position).unwrap();
    let here = p.world.uav_position();
    assert!(
        (enu - here).norm() < 0.05,
        "origin {enu:?}, the UAV started at {here:?}"
    );
    p.uav.set_origin(LocalOrigin { enu });
    p.run(0.3, |_| {});
    let s = p.uav.state().unwrap();
    let e = p.world.uav_estimate();
    assert!(
        (s.position - e.position).norm() < 0.05,
        "{:?} vs {:?}",
        s.position,
        e.position
    );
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
