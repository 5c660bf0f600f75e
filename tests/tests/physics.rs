//! Acceptance of the simulated world: each test asserts a physical
//! property that a wrong model would break.

use config::Config;
use hal::{EnuPoint, EnuVector, Timestamp, Uav, UavSetpoint};
use sim_backend::{ForcePulse, InitialState, Presence, Sim, UsvPose, World};
use tests::{at_origin, world};

const USV_ONLY: Presence = Presence {
    object: false,
    usv: true,
    uav: false,
};

#[test]
fn wamv_at_full_forward_reaches_vrx_top_speed() {
    let cfg = Config::default();
    let mut w = world(&cfg, USV_ONLY, &at_origin());
    for _ in 0..120 {
        // Commands at 10 Hz, well inside the 1 s engine time-out.
        w.set_thruster_commands(1.0, 1.0);
        w.run_for(0.5);
    }
    let u = w.usv_pose().u_m_s;
    assert!(
        (u - 2.27).abs() < 0.05 * 2.27,
        "top speed {u} m/s, VRX 2.27"
    );
    assert!(
        w.usv_pose().yaw_rad.abs() < 1e-9,
        "equal thrust must not turn"
    );
}

#[test]
fn engines_stop_one_second_after_the_last_command() {
    let cfg = Config::default();
    let mut w = world(&cfg, USV_ONLY, &at_origin());
    w.set_thruster_commands(1.0, 1.0);
    w.run_for(0.9);
    assert!(w.thrust_n().0 > 200.0);
    w.run_for(0.2);
    assert_eq!(w.thrust_n(), (0.0, 0.0));
}

#[test]
fn object_at_rest_floats_85_mm_deep() {
    let cfg = Config::default();
    let mut init = at_origin();
    // Dropped from 10 cm above its resting height: it must settle back.
    init.object_at_rest_draft = false;
    init.object_position = EnuPoint::new(0.0, 0.0, 0.265);
    let only = Presence {
        object: true,
        usv: false,
        uav: false,
    };
    let mut w = world(&cfg, only, &init);
    w.run_for(30.0);
    let d = w.object_draft_m();
    assert!((d - 0.085).abs() <= 0.01, "draft {d} m");
    assert!(w.object_velocity().norm() < 1e-3);
}

#[test]
fn unpowered_boat_and_object_never_gain_energy() {
    let cfg = Config::default();
    // The boat coasts at 2 m/s and turning; the tether is 0.3 m slack, so it
    // snaps taut (the stiffest event the integrator meets) and then tows.
    let mut init = InitialState::towing(&cfg, EnuPoint::new(0.0, 0.0, 0.0), 0.0, 3.0, 0.3);
    init.usv.u_m_s = 2.0;
    init.usv.r_rad_s = 0.2;
    init.object_position.z += 0.03; // and the object bobs
    init.object_at_rest_draft = false;
    let pres = Presence {
        object: true,
        usv: true,
        uav: false,
    };
    let mut w = world(&cfg, pres, &init);
    let e0 = w.mechanical_energy_j();
    let mut worst = f64::MIN;
    let mut taut = false;
    let mut prev = e0;
    let mut max_rise = 0.0_f64;
    while w.time() < Timestamp::from_secs_f64(30.0) {
        w.step();
        let e = w.mechanical_energy_j();
        worst = worst.max(e - e0);
        max_rise = max_rise.max(e - prev);
        prev = e;
        taut |= w.tensions().usv.tension_n > 10.0;
    }
    assert!(
        taut,
        "the tether never became taut: the test would prove nothing"
    );
    assert!(worst <= 1e-3 * e0, "energy grew by {worst} J over {e0} J");
    // And step by step it never rises by more than the drift allowance.
    assert!(max_rise <= 1e-3 * e0, "one step gained {max_rise} J");
    assert!(
        w.mechanical_energy_j() < 0.5 * e0,
        "water drag must dissipate"
    );
}

#[test]
fn steady_1kn_pull_stretches_no_tether_over_one_percent() {
    let cfg = Config::default();
    let init = InitialState::towing(&cfg, EnuPoint::new(0.0, 0.0, 0.0), 0.0, 3.0, 0.0);
    let sim = Sim::new(world(&cfg, Presence::ALL, &init));
    let mut uav = sim.uav();
    // The UAV holds a point on its tether circle, behind the object.
    let hold = sim.world().uav_position();
    for _ in 0..30 {
        uav.send_setpoint(&UavSetpoint::hold_at(hold))
            .expect("setpoint");
        sim.world().run_for(0.05);
    }
    uav.request_offboard()
        .expect("offboard after a 1.5 s stream");
    // 1 kN pulling the object back, away from the boat, for 10 s, with the
    // boat at full ahead against it.
    let start = sim.world().time();
    sim.world().add_object_force_pulse(ForcePulse {
        start,
        end: Timestamp::from_secs_f64(start.as_secs_f64() + 10.0),
        force_n: EnuVector::new(-1000.0, 0.0, 0.0),
    });
    let mut max_usv: f64 = 0.0;
    let mut max_uav: f64 = 0.0;
    let mut peak_tension: f64 = 0.0;
    for _ in 0..200 {
        uav.send_setpoint(&UavSetpoint::hold_at(hold))
            .expect("setpoint");
        let mut w = sim.world();
        w.set_thruster_commands(1.0, 1.0);
        for _ in 0..25 {
            w.step();
            let t = w.tensions();
            max_usv = max_usv.max(t.usv.stretch_m);
            max_uav = max_uav.max(t.uav.stretch_m);
            peak_tension = peak_tension.max(t.usv.tension_n);
        }
    }
    assert!(
        peak_tension > 500.0,
        "the pull must load the tether ({peak_tension} N)"
    );
    assert!(
        max_usv < 0.01 * cfg.tethers.usv.length_m,
        "USV tether stretched {max_usv} m"
    );
    assert!(
        max_uav < 0.01 * cfg.tethers.uav.length_m,
        "UAV tether stretched {max_uav} m"
    );
}

/// The UAV at `uav` with its tether's object at the origin (or no object);
/// no boat.
fn uav_world(cfg: &Config, uav: EnuPoint, object: bool) -> World {
    let init = InitialState {
        object_position: EnuPoint::new(0.0, 0.0, 0.0),
        object_at_rest_draft: true,
        usv: UsvPose::default(),
        uav_position: uav,
    };
    let pres = Presence {
        object,
        usv: false,
        uav: true,
    };
    world(cfg, pres, &init)
}

#[test]
fn taut_tether_pulls_both_ends_and_the_uav_feels_it() {
    let cfg = Config::default();
    // UAV 6 m from the object (5 m tether): taut. Nothing else moves it.
    let mut w = uav_world(&cfg, EnuPoint::new(-6.0, 0.0, 0.165), true);
    w.step();
    let t = w.tensions().uav;
    assert!(t.tension_n > 1000.0);
    // The object is pulled towards the UAV (-x), the UAV towards the object.
    assert!(w.object_velocity().x < 0.0);
    assert!(w.uav_velocity().x > 0.0);
}

/// PX4 flies on its own estimate: a UAV holding still on standalone GNSS
/// keeps its estimate on the hold point (on average), and its true
/// position off it by the estimate's bias (decimetres).
#[test]
fn the_uav_holds_where_its_estimate_says_not_where_it_is() {
    let mut cfg = Config::default();
    cfg.sensors.uav_estimate = config::UavEstimateConfig::gnss();
    let mut w = uav_world(&cfg, EnuPoint::new(-2.0, 0.0, 3.0), false);
    let hold = w.uav_position_target();
    let (mut off, mut apart, mut n) = ([0.0; 2], 0.0, 0.0);
    while w.time() < Timestamp::from_secs_f64(20.0) {
        w.step();
        let (e, t) = (w.uav_estimate().position, w.uav_position());
        if w.time() > Timestamp::from_secs_f64(5.0) {
            off[0] += e.x - hold.x;
            off[1] += e.y - hold.y;
            apart += e.horizontal_distance(t);
            n += 1.0;
        }
    }
    let off = (off[0] / n).hypot(off[1] / n);
    let apart = apart / n;
    assert!(off < 0.05, "the estimate {off} m off its hold on average");
    assert!(
        apart > 0.1,
        "truth and estimate {apart} m apart: flying on truth?"
    );
    assert!(w.uav_position_target() == hold, "the hold moved");
}

#[test]
fn hovering_uav_with_slack_tether_holds_altitude() {
    let cfg = Config::default();
    let mut w = uav_world(&cfg, EnuPoint::new(-2.0, 0.0, 3.0), true);
    let z0 = w.uav_position().z;
    let mut worst: f64 = 0.0;
    while w.time() < Timestamp::from_secs_f64(30.0) {
        w.step();
        worst = worst.max((w.uav_position().z - z0).abs());
        assert_eq!(w.tensions().uav.tension_n, 0.0, "tether must stay slack");
    }
    assert!(worst < 0.05, "altitude wandered {worst} m");
}

fn gusty_run(seed: u64) -> Vec<[f64; 21]> {
    let mut cfg = Config::default();
    cfg.sim.seed = seed;
    cfg.environment.wind_m_s = [4.0, 1.0];
    cfg.environment.gust_std_m_s = 2.0;
    cfg.environment.current_m_s = [0.2, 0.1];
    let init = InitialState::towing(&cfg, EnuPoint::new(0.0, 0.0, 0.0), 0.0, 3.0, 0.0);
    let mut w = world(&cfg, Presence::ALL, &init);
    let mut out = Vec::new();
    for _ in 0..100 {
        w.set_thruster_commands(0.5, 0.45);
        w.run_for(0.1);
        out.push(w.state_vector());
    }
    out
}

#[test]
fn same_seed_is_bit_identical_and_another_seed_differs() {
    let a = gusty_run(7);
    let b = gusty_run(7);
    let c = gusty_run(8);
    let bits =
        |v: &Vec<[f64; 21]>| -> Vec<u64> { v.iter().flatten().map(|x| x.to_bits()).collect() };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
    assert!(a.iter().flatten().all(|x| x.is_finite()));
}

/// The default step must agree with a ten times finer one through the
/// harshest event the missions have: a 1 kN hit that snaps both tethers
/// and throws the object metres.
#[test]
fn default_step_converges_through_a_1kn_hit() {
    let run = |dt: f64| {
        let mut cfg = Config::default();
        cfg.sim.physics_step_s = dt;
        let init = InitialState::towing(&cfg, EnuPoint::new(0.0, 0.0, 0.0), 0.0, 3.0, 0.05);
        let sim = Sim::new(world(&cfg, Presence::ALL, &init));
        sim.world().add_object_force_pulse(ForcePulse {
            start: Timestamp::from_secs_f64(5.0),
            end: Timestamp::from_secs_f64(5.5),
            force_n: EnuVector::new(0.0, 1000.0, 0.0),
        });
        let mut uav = sim.uav();
        let mut peak_tension: f64 = 0.0;
        let mut track = Vec::new();
        for k in 0..300 {
            let hold = sim.world().uav_position_target();
            uav.send_setpoint(&UavSetpoint::hold_at(hold))
                .expect("setpoint");
            if k == 30 {
                uav.request_offboard().expect("offboard");
            }
            let mut w = sim.world();
            w.set_thruster_commands(0.6, 0.6);
            for _ in 0..5 {
                w.run_for(0.01);
                peak_tension = peak_tension.max(w.tensions().usv.tension_n);
            }
            track.push((w.object_position(), w.usv_pose(), w.uav_position()));
        }
        (track, peak_tension)
    };
    let dt0 = Config::default().sim.physics_step_s;
    let (coarse, peak) = run(dt0);
    let (fine, _) = run(dt0 / 10.0);
    assert!(peak > 300.0, "the hit must load the tether, peak {peak} N");
    let mut worst: f64 = 0.0;
    for ((o1, b1, u1), (o2, b2, u2)) in coarse.iter().zip(&fine) {
        worst = worst
            .max(o1.distance(*o2))
            .max((b1.x_m - b2.x_m).hypot(b1.y_m - b2.y_m))
            .max(u1.distance(*u2));
    }
    // Measured (worst deviation over 15 s after the hit, vs 10x finer):
    // 3.5 cm at 5 ms, 0.8 cm at 2.5 ms, 0.2 cm at 1 ms. The tether's kinks
    // (slack/taut) keep the order below RK4's four.
    assert!(
        worst < 0.05,
        "default step differs from a 10x finer one by {worst} m"
    );
}

/// The rough field preset's sea (Hs 0.4 m, Tp 3.5 s: waves long against
/// the sphere) on the towing pair, no thrust: (the boat's and the object's
/// kinetic energy, the object's heave and the line's tension) each step.
fn adrift_in_waves(seconds: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, World) {
    let mut cfg = Config::default();
    cfg.environment.waves = config::FieldConfig::rough().waves;
    cfg.environment.waves.direction_rad = 0.7;
    let init = InitialState::towing(&cfg, EnuPoint::new(0.0, 0.0, 0.0), 0.0, 3.0, 0.3);
    let pres = Presence {
        object: true,
        usv: true,
        uav: false,
    };
    let mut w = world(&cfg, pres, &init);
    let z0 = w.object_position().z;
    let (mut ke, mut heave, mut tension) = (Vec::new(), Vec::new(), Vec::new());
    while w.time() < Timestamp::from_secs_f64(seconds) {
        w.step();
        let m = w.object_model().inertia_kg;
        let e_obj = 0.5 * m * w.object_velocity().norm().powi(2);
        let e_usv = 0.5 * cfg.usv.mass_kg * w.usv_velocity().norm().powi(2);
        ke.push(e_obj + e_usv);
        heave.push(w.object_position().z - z0);
        tension.push(w.tensions().usv.tension_n);
    }
    (ke, heave, tension, w)
}

#[test]
fn the_sea_moves_the_bodies_as_much_as_the_water_and_no_more() {
    let (ke, heave, tension, w) = adrift_in_waves(300.0);
    assert!(ke.iter().all(|e| e.is_finite()));
    // Energy stays bounded: the last minute holds no more than the first
    // minutes' peak (damping takes out what the waves put in).
    let n = ke.len();
    let early = ke[n / 10..n / 2].iter().copied().fold(0.0, f64::max);
    let late = ke[n - n / 5..].iter().copied().fold(0.0, f64::max);
    assert!(
        late < 2.0 * early,
        "kinetic energy grew: {early} J then {late} J"
    );
    // The object heaves with the surface: Hs 0.4 m means a heave std near
    // 0.1 m (the sphere follows waves this long), not more.
    let mean = heave.iter().sum::<f64>() / n as f64;
    let sd = (heave.iter().map(|h| (h - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    assert!((0.06..0.13).contains(&sd), "heave std {sd} m");
    // The boat drifts with the mean drift force, slowly: under 0.5 m/s.
    let v = w.usv_velocity().horizontal_norm();
    assert!(v < 0.5, "boat adrift at {v} m/s");
    let peak = tension.iter().copied().fold(0.0, f64::max);
    assert!(peak < 2000.0, "the line snapped taut at {peak} N");
}
