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

/// The boat cruising east at full thrust for 8 s with `cfg`'s sensors; the
/// last fix and IMU sample, the world's pose and time.
#[allow(clippy::expect_used)]
fn cruise(cfg: &Config) -> (hal::GnssFix, hal::ImuSample, sim_backend::UsvPose, f64) {
    let sim = Sim::new(world(cfg, Presence::ALL, &at_origin()));
    let (mut gnss, mut imu) = (sim.gnss(), sim.imu());
    let (mut fix, mut sample) = (None, None);
    for _ in 0..80 {
        sim.world().set_thruster_commands(1.0, 1.0);
        sim.world().run_for(0.1);
        while let Some(f) = gnss.poll_fix().expect("gnss") {
            fix = Some(f);
        }
        while let Some(s) = imu.poll_sample().expect("imu") {
            sample = Some(s);
        }
    }
    let w = sim.world();
    let t = w.time().as_secs_f64();
    (
        fix.expect("a fix"),
        sample.expect("a sample"),
        w.usv_pose(),
        t,
    )
}

#[test]
fn late_fixes_a_lever_arm_and_biases_are_what_the_sensors_report() {
    let mut cfg = Config::default();
    cfg.sensors.gnss.horizontal_std_m = 0.0;
    cfg.sensors.gnss.vertical_std_m = 0.0;
    cfg.sensors.imu.orientation_std_rad = 0.0;
    cfg.sensors.imu.gyro_std_rad_s = 0.0;
    let (fix, _, pose, _) = cruise(&cfg);
    let datum = geodesy::LocalDatum::from_config(&cfg.sensors.gnss.datum);
    let at = |f: &hal::GnssFix| datum.to_enu(&f.position).expect("near the datum");
    let on_time = at(&fix);
    // Stamped at arrival, 150 ms late: the fix lags the boat by its speed
    // times the latency, along its track.
    let mut late = cfg.clone();
    late.sensors.gnss.latency_s = 0.15;
    let (fix_late, _, _, _) = cruise(&late);
    let lag = on_time.x - at(&fix_late).x;
    assert!(
        (lag - 0.15 * pose.u_m_s).abs() < 0.05,
        "lag {lag} m at {} m/s",
        pose.u_m_s
    );
    assert_eq!(fix_late.stamp, fix.stamp);
    // An antenna 1 m forward and 0.5 m to port of the reference point.
    let mut arm = cfg.clone();
    arm.sensors.gnss.antenna_m = [1.0, 0.5];
    let (fix_arm, _, _, _) = cruise(&arm);
    let d = at(&fix_arm);
    assert!((d.x - on_time.x - 1.0).abs() < 1e-3 && (d.y - on_time.y - 0.5).abs() < 1e-3);
    // A heading and a gyro bias show up as such.
    let mut biased = cfg.clone();
    biased.sensors.imu.heading_bias_rad = 0.02;
    biased.sensors.imu.gyro_bias_rad_s = 0.001;
    let (_, s, _, _) = cruise(&biased);
    let (_, s0, _, _) = cruise(&cfg);
    let dyaw = s.orientation.yaw_rad() - s0.orientation.yaw_rad();
    assert!((dyaw - 0.02).abs() < 1e-9, "{dyaw}");
    let dr = s.angular_velocity_rad_s[2] - s0.angular_velocity_rad_s[2];
    assert!((dr - 0.001).abs() < 1e-12, "{dr}");
}
