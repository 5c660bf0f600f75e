//! The simulated sensors through the hal traits: rates, noise, frames.

use config::Config;
use hal::{Gnss, Imu, ObjectTracker, ThrustCommand, UsvThrusters};
use sim_backend::{Presence, SensorId, Sim};
use tests::{at_origin, world};

#[test]
fn sensors_deliver_at_their_rates_with_sane_values() {
    let cfg = Config::default();
    let sim = Sim::new(world(&cfg, Presence::ALL, &at_origin()));
    let (mut gnss, mut imu, mut tracker) = (sim.gnss(), sim.imu(), sim.tracker());
    let (mut n_gnss, mut n_imu, mut n_tracker) = (0, 0, 0);
    let mut sum_lat = 0.0;
    for _ in 0..100 {
        sim.world().run_for(0.1);
        while let Some(f) = gnss.poll_fix().expect("gnss") {
            assert!(f.position.is_valid());
            sum_lat += f.position.latitude_deg;
            n_gnss += 1;
        }
        while let Some(s) = imu.poll_sample().expect("imu") {
            assert!((s.linear_acceleration_m_s2[2] - 9.81).abs() < 0.2);
            n_imu += 1;
        }
        while let Some(f) = tracker.poll_fix().expect("tracker") {
            assert!(f.position.horizontal_distance(hal::EnuPoint::origin()) < 0.3);
            n_tracker += 1;
        }
    }
    // 10 s at 15, 15 and 10 Hz.
    assert!((149..=151).contains(&n_gnss), "{n_gnss}");
    assert!((149..=151).contains(&n_imu), "{n_imu}");
    assert!((99..=101).contains(&n_tracker), "{n_tracker}");
    // The boat sits at the datum: the mean fix is within a metre of it
    // (1e-5 degrees of latitude is 1.1 m).
    let mean_lat = sum_lat / f64::from(n_gnss);
    assert!((mean_lat - cfg.sensors.gnss.datum.latitude_deg).abs() < 1e-5);
}

#[test]
fn a_disabled_sensor_goes_silent_and_counts_its_losses() {
    let cfg = Config::default();
    let sim = Sim::new(world(&cfg, Presence::ALL, &at_origin()));
    sim.world().set_sensor_enabled(SensorId::Gnss, false);
    sim.world().run_for(1.0);
    assert!(sim.gnss().poll_fix().expect("gnss").is_none());
    assert!(sim.world().sensors_lost().0 >= 14);
}

#[test]
fn thrusters_refuse_out_of_range_and_nan() {
    let cfg = Config::default();
    let sim = Sim::new(world(&cfg, Presence::ALL, &at_origin()));
    let mut th = sim.thrusters();
    let lim = th.limits();
    assert!((lim.max_forward_n - 242.7).abs() < 0.1);
    assert_eq!(lim.max_reverse_n, -100.0);
    use hal::Error as _;
    let e = th
        .set_thrust(ThrustCommand {
            port_n: f64::NAN,
            starboard_n: 0.0,
        })
        .unwrap_err();
    assert_eq!(e.kind(), hal::ErrorKind::OutOfRange);
    assert!(th
        .set_thrust(ThrustCommand {
            port_n: 300.0,
            starboard_n: 0.0
        })
        .is_err());
    th.set_thrust(ThrustCommand {
        port_n: 80.6,
        starboard_n: -15.3,
    })
    .expect("in range");
    sim.world().step();
    let (p, s) = sim.world().thrust_n();
    assert!(
        (p - 80.6).abs() < 0.01 && (s + 15.3).abs() < 0.01,
        "{p} {s}"
    );
}
