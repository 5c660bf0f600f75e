//! The simulated world: state, forces, and a fixed-step RK4 integrator.

use config::Config;
use hal::{EnuPoint, EnuVector, Timestamp, UavMode, UavSetpoint};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::autopilot::{Autopilot, NavState, ParamError, Px4Params};
use crate::crash::{Crash, CrashWatch, Line, Reading};
use crate::environment::Environment;
use crate::object::{ObjectModel, Surroundings};
use crate::sensors::{Sensors, Truth};
use crate::tether::{tether_energy_j, tether_force, Reel, TetherForce};
use crate::uav::{uav_acceleration, Px4Like, Target};
use crate::uav_estimate::{UavEstimate, UavEstimator};
use crate::usv::{UsvLoads, UsvModel, UsvPose};
use crate::waves::{WaterAt, Waves};
use crate::SimError;

/// Which bodies take part. Tethers act only between bodies that are present.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Presence {
    pub object: bool,
    pub usv: bool,
    pub uav: bool,
}

impl Presence {
    pub const ALL: Presence = Presence {
        object: true,
        usv: true,
        uav: true,
    };
}

/// Where the bodies start. The object's height is set to its resting draft
/// when `object_at_rest_draft` is true.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    pub object_position: EnuPoint,
    pub object_at_rest_draft: bool,
    pub usv: UsvPose,
    pub uav_position: EnuPoint,
}

impl InitialState {
    /// A towing posture: the boat heading `yaw_rad`, its stern a tether length
    /// (less `slack_m`) ahead of the object, and the UAV behind the object at
    /// `uav_height_m`, its tether `slack_m` short of taut.
    pub fn towing(
        cfg: &Config,
        object: EnuPoint,
        yaw_rad: f64,
        uav_height_m: f64,
        slack_m: f64,
    ) -> Self {
        let (s, c) = yaw_rad.sin_cos();
        let ahead = cfg.tethers.usv.length_m - slack_m - cfg.usv.tether_attach_x_m;
        let l_uav = (cfg.tethers.uav.length_m - slack_m).max(0.1);
        let dz = (uav_height_m - object.z).clamp(0.0, l_uav * 0.95);
        let back = (l_uav * l_uav - dz * dz).sqrt();
        InitialState {
            object_position: object,
            object_at_rest_draft: true,
            usv: UsvPose {
                x_m: object.x + c * ahead,
                y_m: object.y + s * ahead,
                yaw_rad,
                ..UsvPose::default()
            },
            uav_position: EnuPoint::new(object.x - c * back, object.y - s * back, object.z + dz),
        }
    }
}

/// A force on the object over a time window (the paper's 1 kN for 0.5 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForcePulse {
    pub start: Timestamp,
    pub end: Timestamp,
    pub force_n: EnuVector,
}

const N: usize = 21;
type X = [f64; N];
const OBJ_P: usize = 0;
const OBJ_V: usize = 3;
const USV: usize = 6;
const UAV_P: usize = 12;
const UAV_V: usize = 15;
const UAV_F: usize = 18;

fn v3(x: &X, i: usize) -> [f64; 3] {
    [x[i], x[i + 1], x[i + 2]]
}
fn put3(x: &mut X, i: usize, v: [f64; 3]) {
    x[i..i + 3].copy_from_slice(&v);
}
fn usv_of(x: &X) -> UsvPose {
    UsvPose {
        x_m: x[USV],
        y_m: x[USV + 1],
        yaw_rad: x[USV + 2],
        u_m_s: x[USV + 3],
        v_m_s: x[USV + 4],
        r_rad_s: x[USV + 5],
    }
}
fn put_usv(x: &mut X, s: &UsvPose) {
    x[USV..USV + 6].copy_from_slice(&[s.x_m, s.y_m, s.yaw_rad, s.u_m_s, s.v_m_s, s.r_rad_s]);
}

/// Inputs held constant over one physics step (the water's motion too,
/// taken where the bodies are at the step's start: it changes over seconds).
#[derive(Debug, Clone, Copy)]
struct Held {
    port_n: f64,
    starboard_n: f64,
    object_force_n: [f64; 3],
    wind: [f64; 2],
    current: [f64; 2],
    uav_demand_n: [f64; 3],
    object_water: WaterAt,
    usv_water: WaterAt,
    /// The waves' mean drift force on the hull, N, world.
    usv_drift_n: [f64; 2],
}

/// The two thrusters as VRX drives them: a normalised command, a curve, a time-out.
#[derive(Debug, Clone, Copy, Default)]
struct ThrusterInputs {
    port_cmd: f64,
    starboard_cmd: f64,
    /// The curve evaluated at the commands, cached: it costs two `powf`.
    port_n: f64,
    starboard_n: f64,
    last_command_ns: Option<u64>,
}

/// Tether readouts after the latest step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tensions {
    pub usv: TetherForce,
    pub uav: TetherForce,
}

#[derive(Debug)]
pub struct World {
    cfg: Config,
    presence: Presence,
    object: ObjectModel,
    usv: UsvModel,
    env: Environment,
    waves: Option<Waves>,
    x: X,
    t_ns: u64,
    /// `t_ns` for the clocks handed out, readable while the world is borrowed.
    clock: std::rc::Rc<std::cell::Cell<u64>>,
    step_ns: u64,
    dt: f64,
    thrusters: ThrusterInputs,
    fc: Px4Like,
    /// PX4's commander: parameters, modes, the offboard failsafe.
    autopilot: Autopilot,
    /// Where the UAV started: PX4's home, where Return goes.
    home: [f64; 3],
    fc_period_ns: u64,
    fc_next_ns: u64,
    env_period_ns: u64,
    env_next_ns: u64,
    setpoint_stream_since_ns: Option<u64>,
    last_setpoint_ns: Option<u64>,
    last_target: Option<Target>,
    pulses: Vec<ForcePulse>,
    tensions: Tensions,
    pub(crate) sensors: Sensors,
    faults: Faults,
    uav_estimator: UavEstimator,
    /// Energy drawn from the UAV's battery so far, J.
    uav_energy_j: f64,
    crash: CrashWatch,
    crash_next_ns: u64,
    uav_reel: Option<Reel>,
}

/// Which of the boat's two thrusters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Thruster {
    Port,
    Starboard,
}

/// Faults injected from outside (a mission's `[[fault]]` entries).
#[derive(Debug, Clone, Copy, Default)]
struct Faults {
    uav_uplink_down: bool,
    uav_downlink_down: bool,
    port_failed: bool,
    starboard_failed: bool,
    /// Extra force on the UAV, N, world ENU.
    uav_push_n: [f64; 3],
    /// Extra wind on top of the environment's, m/s ENU.
    gust_m_s: [f64; 2],
}

/// A setpoint stream counts as unbroken while setpoints arrive at more
/// than 2 Hz (PX4's documented proof of life); only for the stream's
/// length in reports: the offboard signal itself is COM_OF_LOSS_T.
const OFFBOARD_PROOF_OF_LIFE_NS: u64 = 500_000_000;
/// PX4's BAT_LOW_THR default: no arming under it.
pub const UAV_BATTERY_LOW: f64 = 0.15;

/// RNG stream numbers: one per random process, so adding one leaves the others unchanged.
pub(crate) fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

fn nanos(s: f64) -> u64 {
    Timestamp::from_secs_f64(s).as_nanos()
}

impl World {
    pub fn new(cfg: &Config, presence: Presence, init: &InitialState) -> Result<World, SimError> {
        cfg.validate().map_err(SimError::Config)?;
        let object = ObjectModel::new(&cfg.object, &cfg.physics);
        let usv = UsvModel::new(&cfg.usv);
        let step_ns = nanos(cfg.sim.physics_step_s).max(1);
        let env_period_ns = 10_000_000;
        let env = Environment::new(&cfg.environment, 0.01, rng_for(cfg.sim.seed, 1));
        let mut x = [0.0; N];
        let mut op = init.object_position.to_array();
        if init.object_at_rest_draft {
            op[2] = object.radius_m - object.rest_draft_m();
        }
        put3(&mut x, OBJ_P, op);
        put_usv(&mut x, &init.usv);
        let up = init.uav_position.to_array();
        put3(&mut x, UAV_P, up);
        let hover = cfg.uav.mass_kg * cfg.physics.gravity_m_s2;
        put3(&mut x, UAV_F, [0.0, 0.0, hover]);
        let fc_period_ns = nanos(1.0 / cfg.uav.controller.rate_hz).max(step_ns);
        let params = Px4Params::with(&cfg.uav.autopilot.parameters)
            .map_err(|e| SimError::OutOfRange(format!("uav.autopilot.parameters: {e}")))?;
        let mut world = World {
            cfg: cfg.clone(),
            presence,
            object,
            usv,
            env,
            waves: Waves::new(
                &cfg.environment.waves,
                cfg.physics.gravity_m_s2,
                cfg.physics.water_density_kg_m3,
                rng_for(cfg.sim.seed, 6),
            ),
            x,
            t_ns: 0,
            clock: std::rc::Rc::default(),
            step_ns,
            dt: cfg.sim.physics_step_s,
            thrusters: ThrusterInputs::default(),
            fc: Px4Like::new(up, hover),
            autopilot: Autopilot::new(params, cfg.uav.autopilot.rc_connected),
            home: up,
            fc_period_ns,
            fc_next_ns: 0,
            env_period_ns,
            env_next_ns: env_period_ns,
            setpoint_stream_since_ns: None,
            last_setpoint_ns: None,
            last_target: None,
            pulses: Vec::new(),
            tensions: Tensions::default(),
            sensors: Sensors::new(cfg),
            faults: Faults::default(),
            uav_estimator: UavEstimator::new(
                &cfg.sensors.uav_estimate,
                rng_for(cfg.sim.seed, 5),
                up,
                [0.0; 3],
            ),
            uav_energy_j: 0.0,
            crash: CrashWatch::default(),
            crash_next_ns: 0,
            uav_reel: Reel::new(&cfg.tethers.uav, &cfg.tethers.uav_reel),
        };
        world.tensions = world.tether_forces(&world.x);
        // The autopilot holds where it believes it starts.
        world.fc.target = Target::hold_at(world.uav_as_it_knows_itself().0);
        Ok(world)
    }

    pub fn config(&self) -> &Config {
        &self.cfg
    }
    pub fn presence(&self) -> Presence {
        self.presence
    }
    /// The world's time, shared: it reads the same while the world is borrowed.
    pub fn clock_cell(&self) -> std::rc::Rc<std::cell::Cell<u64>> {
        self.clock.clone()
    }

    pub fn time(&self) -> Timestamp {
        Timestamp::from_nanos(self.t_ns)
    }
    pub fn physics_step_s(&self) -> f64 {
        self.dt
    }

    // --- State read-outs (ground truth) ---

    pub fn object_position(&self) -> EnuPoint {
        EnuPoint::from_array(v3(&self.x, OBJ_P))
    }
    pub fn object_velocity(&self) -> EnuVector {
        EnuVector::from_array(v3(&self.x, OBJ_V))
    }
    /// Depth of the sphere's lowest point below the surface, m.
    pub fn object_draft_m(&self) -> f64 {
        self.object.draft_m(self.x[OBJ_P + 2])
    }
    pub fn object_model(&self) -> &ObjectModel {
        &self.object
    }
    pub fn usv_pose(&self) -> UsvPose {
        usv_of(&self.x)
    }
    /// Boat velocity over ground, world ENU.
    pub fn usv_velocity(&self) -> EnuVector {
        let s = self.usv_pose();
        let (sn, cs) = s.yaw_rad.sin_cos();
        EnuVector::new(
            cs * s.u_m_s - sn * s.v_m_s,
            sn * s.u_m_s + cs * s.v_m_s,
            0.0,
        )
    }
    pub fn uav_position(&self) -> EnuPoint {
        EnuPoint::from_array(v3(&self.x, UAV_P))
    }
    pub fn uav_velocity(&self) -> EnuVector {
        EnuVector::from_array(v3(&self.x, UAV_V))
    }
    /// The UAV's actual thrust vector, N, world.
    pub fn uav_thrust_n(&self) -> EnuVector {
        EnuVector::from_array(v3(&self.x, UAV_F))
    }
    /// What the UAV's autopilot says of its position and velocity (see
    /// `config::UavEstimateConfig`): the one estimate every simulated
    /// interface to the UAV reports.
    pub fn uav_estimate(&self) -> UavEstimate {
        if self.uav_estimator.exact() {
            return UavEstimate {
                stamp: self.time(),
                published: self.time(),
                position: self.uav_position(),
                velocity: self.uav_velocity(),
            };
        }
        self.uav_estimator.latest()
    }

    /// From now on the UAV's estimate is the truth (control on ground truth).
    pub fn make_uav_estimate_exact(&mut self) {
        let exact = config::UavEstimateConfig::exact();
        self.uav_estimator = UavEstimator::new(
            &exact,
            rng_for(self.cfg.sim.seed, 5),
            v3(&self.x, UAV_P),
            v3(&self.x, UAV_V),
        );
        self.cfg.sensors.uav_estimate = exact;
    }

    /// Estimates made so far; a new one each `1 / rate_hz`.
    pub fn uav_estimates_made(&self) -> u64 {
        self.uav_estimator.count
    }

    /// The UAV's battery charge, 0..1: hover power scaled by
    /// (thrust / weight)^1.5 (momentum theory), drawn since the start.
    pub fn uav_battery_fraction(&self) -> f64 {
        let u = &self.cfg.uav;
        let used = self.uav_energy_j / (u.battery_capacity_wh * 3600.0);
        (u.battery_start_fraction - used).max(0.0)
    }

    /// Roll, pitch (about the heading-aligned forward and left axes, FLU)
    /// and yaw of the UAV, rad, from its thrust vector and heading.
    pub fn uav_attitude_rad(&self) -> (f64, f64, f64) {
        let f = v3(&self.x, UAV_F);
        let yaw = self.fc.yaw_rad;
        let (s, c) = yaw.sin_cos();
        let forward = c * f[0] + s * f[1];
        let left = -s * f[0] + c * f[1];
        let up = f[2].max(1e-6);
        // Tilting forward (nose down) is a positive pitch about FLU's left axis.
        ((-left).atan2(forward.hypot(up)), forward.atan2(up), yaw)
    }

    pub fn tensions(&self) -> Tensions {
        self.tensions
    }
    /// The UAV's line out, m, as its reel's encoder reads it (`None`: no reel).
    pub fn uav_line_m(&self) -> Option<f64> {
        self.uav_reel.as_ref().map(Reel::line_m)
    }
    /// Thrust each thruster delivers now, N (port, starboard).
    pub fn thrust_n(&self) -> (f64, f64) {
        self.thrust_now()
    }
    /// The wind now, with any injected gust, m/s ENU.
    pub fn wind_m_s(&self) -> [f64; 2] {
        let w = self.env.wind_m_s();
        let g = self.faults.gust_m_s;
        [w[0] + g[0], w[1] + g[1]]
    }
    /// The whole state as numbers, for determinism checks and logs.
    pub fn state_vector(&self) -> [f64; N] {
        self.x
    }

    /// Kinetic plus potential (gravity, buoyancy, tether) energy, J.
    pub fn mechanical_energy_j(&self) -> f64 {
        let g = self.cfg.physics.gravity_m_s2;
        let mut e = 0.0;
        if self.presence.object {
            let v = v3(&self.x, OBJ_V);
            e += 0.5 * self.object.inertia_kg * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            e += self.object.potential_j(self.x[OBJ_P + 2]);
        }
        if self.presence.usv {
            e += self.usv.kinetic_energy_j(&self.usv_pose());
        }
        if self.presence.uav {
            let v = v3(&self.x, UAV_V);
            e += 0.5 * self.cfg.uav.mass_kg * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            e += self.cfg.uav.mass_kg * g * self.x[UAV_P + 2];
        }
        let t = self.tensions;
        e += tether_energy_j(&self.cfg.tethers.usv, t.usv.stretch_m);
        e += tether_energy_j(&self.cfg.tethers.uav, t.uav.stretch_m);
        e
    }

    /// Sensor readings lost so far to dropouts or full queues (gnss, imu, tracker).
    pub fn sensors_lost(&self) -> (u64, u64, u64) {
        self.sensors.lost()
    }

    /// Turns a simulated sensor off or on (fault injection).
    pub fn set_sensor_enabled(&mut self, which: crate::SensorId, on: bool) {
        self.sensors.set_enabled(which, on);
    }

    /// Cuts or restores the UAV's command link (fault injection): with it
    /// down the UAV device refuses every call and the flight controller,
    /// hearing no setpoints, holds after 1 s as PX4 does.
    pub fn set_uav_link(&mut self, up: bool) {
        self.set_uav_link_ways(up, up);
    }
    /// The link one way at a time: `uplink` carries commands and setpoints
    /// to the vehicle, `downlink` its reports back.
    pub fn set_uav_link_ways(&mut self, uplink: bool, downlink: bool) {
        self.faults.uav_uplink_down = !uplink;
        self.faults.uav_downlink_down = !downlink;
    }
    /// The UAV's own GNSS fix lost (`false`) or back: its estimate dead
    /// reckons, and is invalid after EKF2_NOAID_TOUT.
    pub fn set_uav_gnss(&mut self, up: bool) {
        self.uav_estimator.set_gnss(up, self.t_ns);
    }
    /// The UAV's receiver has a fix.
    pub fn uav_gnss_fix(&self) -> bool {
        self.uav_estimator.without_gnss_s(self.t_ns).is_none()
    }
    /// PX4's local position is valid (LOCAL_POSITION_NED streams, position
    /// modes can run): with GNSS, or dead reckoning under EKF2_NOAID_TOUT.
    pub fn uav_position_valid(&self) -> bool {
        let limit = self.autopilot.params.no_aiding_timeout_s();
        self.uav_estimator
            .without_gnss_s(self.t_ns)
            .is_none_or(|s| s < limit)
    }
    /// Both ways up.
    pub fn uav_link_up(&self) -> bool {
        self.uav_uplink_up() && self.uav_downlink_up()
    }
    pub fn uav_uplink_up(&self) -> bool {
        !self.faults.uav_uplink_down
    }
    pub fn uav_downlink_up(&self) -> bool {
        !self.faults.uav_downlink_down
    }

    /// A thruster that delivers nothing whatever it is commanded (fault injection).
    pub fn set_thruster_failed(&mut self, which: Thruster, failed: bool) {
        match which {
            Thruster::Port => self.faults.port_failed = failed,
            Thruster::Starboard => self.faults.starboard_failed = failed,
        }
    }

    /// An extra force on the UAV, N ENU, until set back to zero (fault injection).
    pub fn set_uav_push(&mut self, force_n: EnuVector) {
        self.faults.uav_push_n = force_n.to_array();
    }

    /// An extra wind on top of the environment's, m/s ENU (fault injection).
    pub fn set_gust(&mut self, wind_m_s: [f64; 2]) {
        self.faults.gust_m_s = wind_m_s;
    }

    /// Makes the IMU send invalid readings, or valid ones again (fault injection).
    pub fn set_imu_fault(&mut self, fault: Option<crate::ImuFault>) {
        self.sensors.set_imu_fault(fault);
    }

    // --- Inputs ---

    /// VRX-style thruster commands in [-1, 1]; non-finite values are refused
    /// by the caller (the hal device), this clamps.
    pub fn set_thruster_commands(&mut self, port: f64, starboard: f64) {
        let clean = |c: f64| {
            if c.is_finite() {
                c.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        let curve = &self.cfg.usv.thrust_curve;
        let th = &mut self.thrusters;
        th.port_cmd = clean(port);
        th.starboard_cmd = clean(starboard);
        th.port_n = curve.thrust_n(th.port_cmd);
        th.starboard_n = curve.thrust_n(th.starboard_cmd);
        th.last_command_ns = Some(self.t_ns);
    }

    /// The thruster commands in force, [-1, 1] (port, starboard).
    pub fn thruster_commands(&self) -> (f64, f64) {
        (self.thrusters.port_cmd, self.thrusters.starboard_cmd)
    }

    pub fn add_object_force_pulse(&mut self, pulse: ForcePulse) {
        self.pulses.push(pulse);
    }

    /// A setpoint for the UAV's flight controller (used in OFFBOARD only, as PX4).
    pub fn uav_setpoint(&mut self, sp: &UavSetpoint) {
        self.uav_target(Target::from_setpoint(sp));
    }

    /// A setpoint axis by axis (MAVLink's type mask); it also keeps the
    /// offboard stream alive. A non-finite one is ignored by the caller.
    pub fn uav_target(&mut self, target: Target) {
        let now = self.t_ns;
        let fresh = self
            .last_setpoint_ns
            .is_some_and(|t| now.saturating_sub(t) < OFFBOARD_PROOF_OF_LIFE_NS);
        if !fresh {
            self.setpoint_stream_since_ns = Some(now);
        }
        self.last_setpoint_ns = Some(now);
        self.last_target = Some(target);
        if self.autopilot.nav_state() == NavState::Offboard {
            self.fc.target = target;
        }
    }

    /// How long setpoints have streamed without a gap of 0.5 s, s.
    pub fn uav_setpoint_stream_s(&self) -> Option<f64> {
        let now = self.t_ns;
        let fresh = self
            .last_setpoint_ns
            .is_some_and(|t| now.saturating_sub(t) < OFFBOARD_PROOF_OF_LIFE_NS);
        let since = self.setpoint_stream_since_ns.filter(|_| fresh)?;
        Some(now.saturating_sub(since) as f64 * 1e-9)
    }

    /// PX4's offboard signal: a setpoint within COM_OF_LOSS_T.
    fn offboard_signal(&self) -> bool {
        let limit = self.autopilot.params.offboard_loss_ns();
        self.last_setpoint_ns
            .is_some_and(|t| self.t_ns.saturating_sub(t) <= limit)
    }

    /// Asks for OFFBOARD. As PX4: any mode while disarmed; armed, only
    /// with a setpoint within COM_OF_LOSS_T.
    pub fn uav_request_offboard(&mut self) -> Result<(), SimError> {
        self.uav_request_mode(NavState::Offboard)
    }

    /// A mode asked for by a command (or a pilot's switch).
    pub fn uav_request_mode(&mut self, mode: NavState) -> Result<(), SimError> {
        let signal = self.offboard_signal();
        self.autopilot
            .request(mode, self.fc.armed, signal)
            .map_err(SimError::Rejected)?;
        self.enter(mode);
        Ok(())
    }

    /// The flight controller's target on entering `mode`.
    fn enter(&mut self, mode: NavState) {
        let (here, _) = self.uav_as_it_knows_itself();
        self.fc.target = match (mode, self.last_target) {
            (NavState::Offboard, Some(t)) => t,
            (NavState::Altitude | NavState::Stabilized | NavState::Descend, _) => Target {
                position: [None, None, Some(here[2])],
                velocity: [None, None, Some(0.0)],
                acceleration: [Some(0.0), Some(0.0), None],
                yaw_rad: None,
            },
            _ => Target::hold_at(here),
        };
        if mode == NavState::Termination {
            self.fc.armed = false;
        }
    }

    /// PX4's navigation state now.
    pub fn uav_nav_state(&self) -> NavState {
        self.autopilot.nav_state()
    }

    /// The autopilot's parameters (read and set over its parameter protocol).
    pub fn uav_params(&self) -> &Px4Params {
        &self.autopilot.params
    }

    pub fn uav_set_param(&mut self, name: &str, value: f64) -> Result<f64, ParamError> {
        self.autopilot.params.set(name, value)
    }

    /// Holds the current position (AUTO_LOITER).
    pub fn uav_hold(&mut self) {
        self.force_mode(NavState::Loiter);
    }

    /// A mode taken whatever the checks say (a pilot's switch to one of
    /// the modes that need nothing the vehicle lacks).
    pub fn force_mode(&mut self, mode: NavState) {
        self.autopilot.force(mode);
        self.enter(mode);
    }

    /// Descends to just above the water and stays there (it lands on the
    /// boat or in a net in reality; the sim has neither).
    pub fn uav_land(&mut self) {
        self.force_mode(NavState::Land);
    }

    /// Why the UAV may not arm now, if it may not (PX4's pre-arm checks
    /// that the simulator has: a position estimate and a battery above
    /// its low threshold).
    pub fn uav_arming_refusal(&self) -> Option<&'static str> {
        if !self.presence.uav {
            return Some("no UAV");
        }
        if self.uav_battery_fraction() < UAV_BATTERY_LOW {
            return Some("battery low");
        }
        None
    }

    pub fn uav_arm(&mut self) -> Result<(), SimError> {
        if let Some(why) = self.uav_arming_refusal() {
            return Err(SimError::Rejected(why));
        }
        self.fc.armed = true;
        Ok(())
    }

    /// Disarms; refused in the air unless `force` (the motors stop).
    pub fn uav_disarm(&mut self, force: bool) -> Result<(), SimError> {
        if !force && !self.uav_landed() {
            return Err(SimError::Rejected("disarming refused in the air"));
        }
        self.fc.armed = false;
        Ok(())
    }

    /// On the water or ground: within 0.3 m of the surface and not climbing.
    pub fn uav_landed(&self) -> bool {
        let p = self.uav_position();
        p.z < 0.3 && self.uav_velocity().z <= 0.05
    }

    pub fn uav_mode(&self) -> UavMode {
        match self.autopilot.nav_state() {
            NavState::Offboard => UavMode::Offboard,
            NavState::Loiter => UavMode::Hold,
            NavState::Land | NavState::Descend => UavMode::Landing,
            _ => UavMode::Other,
        }
    }
    pub fn uav_armed(&self) -> bool {
        self.fc.armed
    }
    /// The flight controller's current position target (its own
    /// position on the axes it flies by velocity).
    pub fn uav_position_target(&self) -> EnuPoint {
        self.fc.target.position_or(v3(&self.x, UAV_P))
    }

    // --- Stepping ---

    /// Advances by one physics step.
    pub fn step(&mut self) {
        self.discrete_updates();
        let (port_n, starboard_n) = self.thrust_now();
        let t0 = self.t_ns;
        let mut object_force_n = [0.0; 3];
        for p in &self.pulses {
            // Active over [start, end): the step starting at t0 sees it.
            if t0 >= p.start.as_nanos() && t0 < p.end.as_nanos() {
                object_force_n[0] += p.force_n.x;
                object_force_n[1] += p.force_n.y;
                object_force_n[2] += p.force_n.z;
            }
        }
        let held = self.held(port_n, starboard_n, object_force_n);
        let h = self.dt;
        let x0 = self.x;
        let k1 = self.derivative(&x0, &held);
        let k2 = self.derivative(&axpy(&x0, &k1, 0.5 * h), &held);
        let k3 = self.derivative(&axpy(&x0, &k2, 0.5 * h), &held);
        let k4 = self.derivative(&axpy(&x0, &k3, h), &held);
        for i in 0..N {
            self.x[i] = x0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        if self.cfg.uav.thrust_time_constant_s <= 1e-6 {
            put3(&mut self.x, UAV_F, held.uav_demand_n);
        }
        self.t_ns += self.step_ns;
        self.clock.set(self.t_ns);
        self.tensions = self.tether_forces(&self.x);
        if let Some(r) = &mut self.uav_reel {
            r.update(&self.tensions.uav, &self.cfg.tethers.uav, h);
        }
        if self.presence.uav {
            self.uav_bookkeeping(h);
        }
        self.sample_sensors();
        self.watch_for_crash();
    }

    /// The lines every step (a snatch lasts tens of ms); the bodies every
    /// 10 ms, against the water under them.
    fn watch_for_crash(&mut self) {
        let t = &self.cfg.tethers;
        let mut r = Reading {
            t_ns: self.t_ns,
            uav_clearance_m: None,
            object_clearance_m: None,
            usv_yaw_rad: None,
            lines: [
                (
                    Line::Usv,
                    self.tensions.usv.tension_n,
                    t.usv.breaking_load_n,
                ),
                (
                    Line::Uav,
                    self.tensions.uav.tension_n,
                    t.uav.breaking_load_n,
                ),
            ],
        };
        if self.t_ns >= self.crash_next_ns {
            self.crash_next_ns = self.t_ns + self.env_period_ns;
            let p = self.presence;
            let (o, u) = (v3(&self.x, OBJ_P), v3(&self.x, UAV_P));
            r.uav_clearance_m = p.uav.then(|| u[2] - self.wave_elevation_m(u[0], u[1]));
            r.object_clearance_m = p
                .object
                .then(|| o[2] - self.object.radius_m - self.wave_elevation_m(o[0], o[1]));
            r.usv_yaw_rad = p.usv.then_some(self.x[USV + 2]);
        }
        self.crash.observe(&r);
    }

    /// The run's first crash and when, if the world has seen one.
    pub fn crash(&self) -> Option<(Crash, Timestamp)> {
        self.crash
            .first()
            .map(|(c, t)| (c, Timestamp::from_nanos(t)))
    }

    /// This step's inputs, with the water where the bodies are now.
    fn held(&self, port_n: f64, starboard_n: f64, object_force_n: [f64; 3]) -> Held {
        let t = self.time().as_secs_f64();
        let (object_water, usv_water) = match &self.waves {
            Some(w) => (
                w.at(self.x[OBJ_P], self.x[OBJ_P + 1], t),
                w.over_hull(
                    self.x[USV],
                    self.x[USV + 1],
                    t,
                    self.x[USV + 2],
                    self.cfg.usv.hull_length_m,
                    self.cfg.usv.beam_m,
                ),
            ),
            None => (WaterAt::default(), WaterAt::default()),
        };
        Held {
            port_n,
            starboard_n,
            object_force_n,
            wind: self.wind_m_s(),
            current: self.env.current_m_s,
            uav_demand_n: self.fc.demand_n,
            object_water,
            usv_water,
            usv_drift_n: self.drift_force_n(),
        }
    }

    /// The waves' mean drift on the hull: per metre of hull across the
    /// waves, along their direction.
    fn drift_force_n(&self) -> [f64; 2] {
        let Some(w) = &self.waves else {
            return [0.0; 2];
        };
        let (ws, wc) = w.direction;
        let (ys, yc) = self.x[USV + 2].sin_cos();
        // sin and cos of the angle between the waves and the hull.
        let across = (ws * yc - wc * ys).abs() * self.cfg.usv.hull_length_m
            + (wc * yc + ws * ys).abs() * self.cfg.usv.beam_m;
        let f = w.drift_n_per_m * across;
        [f * wc, f * ws]
    }

    /// The surface's height above the mean at (x, y) now, m.
    pub fn wave_elevation_m(&self, x: f64, y: f64) -> f64 {
        self.waves
            .as_ref()
            .map_or(0.0, |w| w.at(x, y, self.time().as_secs_f64()).elevation_m)
    }

    /// The UAV's estimate and battery after a step of `h` s.
    fn uav_bookkeeping(&mut self, h: f64) {
        let (p, v) = (v3(&self.x, UAV_P), v3(&self.x, UAV_V));
        let (waves, t) = (&self.waves, self.t_ns as f64 * 1e-9);
        self.uav_estimator.step(self.t_ns, p, v, |x, y| {
            waves.as_ref().map_or(0.0, |w| w.at(x, y, t).elevation_m)
        });
        let f = v3(&self.x, UAV_F);
        let u = &self.cfg.uav;
        let weight = u.mass_kg * self.cfg.physics.gravity_m_s2;
        let thrust = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        if self.fc.armed {
            self.uav_energy_j += u.hover_power_w * (thrust / weight).powf(1.5) * h;
        }
    }

    /// Steps until the clock is at the step nearest to `t`. Time moves in
    /// whole steps, so callers keep their periods multiples of the step
    /// (the configuration demands that the step divides 10 ms).
    pub fn advance_to(&mut self, t: Timestamp) {
        while self.t_ns + self.step_ns / 2 < t.as_nanos() {
            self.step();
        }
    }

    /// Steps for `seconds` of simulated time.
    pub fn run_for(&mut self, seconds: f64) {
        let end = self
            .time()
            .saturating_add(core::time::Duration::from_secs_f64(seconds.max(0.0)));
        self.advance_to(end);
    }

    fn thrust_now(&self) -> (f64, f64) {
        let th = &self.thrusters;
        let alive = th.last_command_ns.is_some_and(|t| {
            (self.t_ns.saturating_sub(t) as f64) * 1e-9 <= self.cfg.usv.command_timeout_s
        });
        if !alive || !self.presence.usv {
            return (0.0, 0.0);
        }
        let f = &self.faults;
        let gain = self.cfg.sim.thrust_gain;
        (
            if f.port_failed {
                0.0
            } else {
                gain[0] * th.port_n
            },
            if f.starboard_failed {
                0.0
            } else {
                gain[1] * th.starboard_n
            },
        )
    }

    fn discrete_updates(&mut self) {
        if self.t_ns >= self.env_next_ns {
            self.env.update();
            self.env_next_ns += self.env_period_ns;
        }
        if self.presence.uav && self.t_ns >= self.fc_next_ns {
            self.failsafe();
            let dt = self.fc_period_ns as f64 * 1e-9;
            let (p, v) = self.uav_as_it_knows_itself();
            self.fly_auto_mode(p, dt);
            self.fc
                .update(&self.cfg.uav, self.cfg.physics.gravity_m_s2, p, v, dt);
            self.fc_next_ns += self.fc_period_ns;
        }
    }

    /// PX4's mode fallback on offboard loss, and its end (`autopilot`).
    fn failsafe(&mut self) {
        let signal = self.offboard_signal();
        let position = self.uav_position_valid();
        if let Some(mode) = self.autopilot.update(self.fc.armed, signal, position) {
            tracing::warn!(
                t = self.time().as_secs_f64(),
                ?mode,
                signal,
                "sim UAV: offboard failsafe"
            );
            self.enter(mode);
        }
    }

    /// The targets of PX4's own modes: Land descends; Return climbs to
    /// RTL_RETURN_ALT above home, flies home and lands (PX4's RTL without
    /// a mission or rally point).
    /// The UAV's position and velocity as its autopilot flies on them: the
    /// truth with its estimate's slow error (PX4 controls on its EKF).
    fn uav_as_it_knows_itself(&self) -> ([f64; 3], [f64; 3]) {
        let (p, v) = (v3(&self.x, UAV_P), v3(&self.x, UAV_V));
        let surface = self.wave_elevation_m(p[0], p[1]);
        let (ep, ev) = self.uav_estimator.slow_error(self.t_ns, surface);
        (
            [p[0] + ep[0], p[1] + ep[1], p[2] + ep[2]],
            [v[0] + ev[0], v[1] + ev[1], v[2] + ev[2]],
        )
    }

    /// PX4's automatic modes on the position it believes (`p`).
    fn fly_auto_mode(&mut self, p: [f64; 3], dt: f64) {
        let home = self.home;
        let t = &mut self.fc.target;
        match self.autopilot.nav_state() {
            NavState::Land | NavState::Descend => {
                let k = &self.cfg.uav.controller;
                let z = t.position[2].unwrap_or(p[2]);
                t.position[2] = Some((z - 0.5 * k.max_descent_m_s * dt).max(0.5));
            }
            NavState::Return => {
                let alt = home[2] + self.autopilot.params.return_altitude_m();
                let z = t.position[2].unwrap_or(p[2]).max(alt);
                t.position[2] = Some(z);
                let up = p[2] > z - 1.0;
                if up {
                    t.position[0] = Some(home[0]);
                    t.position[1] = Some(home[1]);
                }
                if up && (p[0] - home[0]).hypot(p[1] - home[1]) < 1.0 {
                    self.force_mode(NavState::Land);
                }
            }
            _ => {}
        }
    }

    fn tether_forces(&self, x: &X) -> Tensions {
        self.tether_forces_with(x, x[USV + 2].sin_cos())
    }

    fn tether_forces_with(&self, x: &X, yaw_sc: (f64, f64)) -> Tensions {
        let mut out = Tensions::default();
        if !self.presence.object {
            return out;
        }
        let po = v3(x, OBJ_P);
        let vo = v3(x, OBJ_V);
        if self.presence.usv {
            let (pa, va) = self.usv.attachment_with(&usv_of(x), yaw_sc);
            out.usv = tether_force(&self.cfg.tethers.usv, po, vo, pa, va);
        }
        if self.presence.uav {
            let (pu, vu) = (v3(x, UAV_P), v3(x, UAV_V));
            out.uav = match &self.uav_reel {
                None => tether_force(&self.cfg.tethers.uav, po, vo, pu, vu),
                Some(r) => r.limit(tether_force(&r.line(&self.cfg.tethers.uav), po, vo, pu, vu)),
            };
        }
        out
    }

    fn derivative(&self, x: &X, held: &Held) -> X {
        let mut d = [0.0; N];
        let yaw_sc = x[USV + 2].sin_cos();
        let t = self.tether_forces_with(x, yaw_sc);
        if self.presence.object {
            let v = v3(x, OBJ_V);
            let w = &held.object_water;
            let around = Surroundings {
                water_m_s: [
                    held.current[0] + w.velocity_m_s[0],
                    held.current[1] + w.velocity_m_s[1],
                    w.velocity_m_s[2],
                ],
                surface_m: w.elevation_m,
                wind_m_s: held.wind,
            };
            let f = self.object.forces(x[OBJ_P + 2], v, &around);
            let m = self.object.inertia_kg;
            // Froude-Krylov and added mass in the long-wave limit: (m + A) a_w.
            let a = w.acceleration_m_s2;
            put3(&mut d, OBJ_P, v);
            put3(
                &mut d,
                OBJ_V,
                [
                    (f[0] + t.usv.on_a[0] + t.uav.on_a[0] + held.object_force_n[0]) / m + a[0],
                    (f[1] + t.usv.on_a[1] + t.uav.on_a[1] + held.object_force_n[1]) / m + a[1],
                    (f[2] + t.usv.on_a[2] + t.uav.on_a[2] + held.object_force_n[2]) / m,
                ],
            );
        }
        if self.presence.usv {
            let w = &held.usv_water;
            let loads = UsvLoads {
                tether_world: [-t.usv.on_a[0], -t.usv.on_a[1]],
                current_world: [
                    held.current[0] + w.velocity_m_s[0],
                    held.current[1] + w.velocity_m_s[1],
                ],
                wind_world: held.wind,
                water_accel_world: [w.acceleration_m_s2[0], w.acceleration_m_s2[1]],
                force_world: held.usv_drift_n,
            };
            let ds =
                self.usv
                    .derivative_with(&usv_of(x), yaw_sc, held.port_n, held.starboard_n, &loads);
            put_usv(&mut d, &ds);
        }
        if self.presence.uav {
            let v = v3(x, UAV_V);
            let thrust = v3(x, UAV_F);
            let push = self.faults.uav_push_n;
            let tether = [
                push[0] - t.uav.on_a[0],
                push[1] - t.uav.on_a[1],
                push[2] - t.uav.on_a[2],
            ];
            let g = self.cfg.physics.gravity_m_s2;
            put3(&mut d, UAV_P, v);
            put3(
                &mut d,
                UAV_V,
                uav_acceleration(&self.cfg.uav, g, v, thrust, held.wind, tether),
            );
            let tau = self.cfg.uav.thrust_time_constant_s;
            if tau > 1e-6 {
                put3(
                    &mut d,
                    UAV_F,
                    [
                        (held.uav_demand_n[0] - thrust[0]) / tau,
                        (held.uav_demand_n[1] - thrust[1]) / tau,
                        (held.uav_demand_n[2] - thrust[2]) / tau,
                    ],
                );
            }
        }
        d
    }

    /// Body-frame specific force of the boat (what its accelerometer reads), m/s^2.
    pub(crate) fn usv_specific_force(&self) -> [f64; 3] {
        let (port_n, starboard_n) = self.thrust_now();
        let held = self.held(port_n, starboard_n, [0.0; 3]);
        let d = self.derivative(&self.x, &held);
        let s = self.usv_pose();
        [
            d[USV + 3] - s.v_m_s * s.r_rad_s,
            d[USV + 4] + s.u_m_s * s.r_rad_s,
            self.cfg.physics.gravity_m_s2,
        ]
    }

    fn sample_sensors(&mut self) {
        let due = self.sensors.any_due(self.t_ns);
        if !due && !self.sensors.keeps_history() {
            return;
        }
        let truth = Truth {
            t_ns: self.t_ns,
            usv: self.usv_pose(),
            // Costs a derivative: only when a reading is made.
            usv_specific_force: if due {
                self.usv_specific_force()
            } else {
                [0.0; 3]
            },
            object: self.object_position(),
            object_velocity: self.object_velocity(),
        };
        if self.sensors.keeps_history() {
            self.sensors.remember(crate::sensors::Past::of(&truth));
        }
        if due {
            self.sensors.sample(&truth);
        }
    }
}

fn axpy(x: &X, k: &X, h: f64) -> X {
    let mut out = *x;
    for i in 0..N {
        out[i] += h * k[i];
    }
    out
}
