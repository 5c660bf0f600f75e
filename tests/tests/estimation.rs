//! The USV estimator on the simulated sensors (15 Hz GNSS with 0.3 m noise,
//! IMU), against the world's truth while the boat tows and turns.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::{UsvEstimator, UsvEstimatorConfig};
use geodesy::LocalDatum;
use hal::{Clock, EnuPoint, Gnss, Imu};
use sim_backend::{InitialState, Presence, Sim, World};

#[test]
fn usv_estimate_within_half_a_metre_rms_and_two_degrees() {
    let cfg = config::Config::default();
    assert_eq!(cfg.sensors.gnss.rate_hz, 15.0);
    assert_eq!(cfg.sensors.gnss.horizontal_std_m, 0.3);
    let init = InitialState::towing(&cfg, EnuPoint::new(0.0, 0.0, 0.3), 0.0, 3.0, 0.05);
    let presence = Presence {
        object: true,
        usv: true,
        uav: false,
    };
    let sim = Sim::new(World::new(&cfg, presence, &init).unwrap());
    let datum = Some(LocalDatum::from_config(&cfg.sensors.gnss.datum));
    let mut est = UsvEstimator::new(UsvEstimatorConfig::default(), datum);
    let (mut gnss, mut imu, clock) = (sim.gnss(), sim.imu(), sim.clock());
    let (mut se_pos, mut se_yaw, mut n) = (0.0, 0.0, 0u32);
    for tick in 0..12_000u32 {
        // 120 s at 100 Hz: straight, then a left and a right turn.
        let t = f64::from(tick) * 0.01;
        let (p, s) = match t {
            t if t < 40.0 => (0.6, 0.6),
            t if t < 70.0 => (0.4, 0.8),
            t if t < 100.0 => (0.8, 0.4),
            _ => (0.6, 0.6),
        };
        sim.world().set_thruster_commands(p, s);
        let now = clock.now();
        sim.world()
            .advance_to(now.saturating_add(std::time::Duration::from_millis(10)));
        while let Ok(Some(f)) = gnss.poll_fix() {
            est.gnss(&f);
        }
        while let Ok(Some(i)) = imu.poll_sample() {
            est.imu(&i);
        }
        let now = clock.now();
        if t > 5.0 {
            let st = est.state(now).expect("fresh sensors give a state");
            let truth = sim.world().usv_pose();
            se_pos += (st.position.x - truth.x_m).powi(2) + (st.position.y - truth.y_m).powi(2);
            se_yaw += hal::frame::wrap_angle(st.yaw_rad - truth.yaw_rad).powi(2);
            n += 1;
        }
    }
    let rms_pos = (se_pos / f64::from(n)).sqrt();
    let rms_yaw_deg = (se_yaw / f64::from(n)).sqrt().to_degrees();
    eprintln!("USV estimate: position RMS {rms_pos:.3} m, heading RMS {rms_yaw_deg:.2} deg");
    assert!(rms_pos < 0.5, "position RMS {rms_pos} m");
    assert!(rms_yaw_deg < 2.0, "heading RMS {rms_yaw_deg} deg");
}
