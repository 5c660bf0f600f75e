//! The team MPC's model parameters, weights, bounds and solver settings.

use serde::{Deserialize, Serialize};

use crate::check::Checker;

/// Which prediction model the MPC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PredictionModel {
    /// The paper's: the object's acceleration is the robots' accelerations.
    Paper,
    /// Each taut tether's force, linearised at the tick's geometry, moves
    /// the object and pulls back on its robot (the boat feels its tow, the
    /// UAV its line); the object's own water drag is in the model.
    TautTether,
}

/// The longest line-of-sight look-ahead a configuration may set, m.
pub const MAX_LOS_LOOKAHEAD_M: f64 = 100.0;

/// The largest tension floor a configuration may plan a line to keep, N.
pub const MAX_TENSION_FLOOR_N: f64 = 1000.0;

/// Where the boat's station (its reference) is, against the object's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoatStation {
    /// On the path, a boat-to-object distance further along it: on an arc,
    /// a chord inside the tow's geometry.
    PathAhead,
    /// A boat-to-object distance along the object's reference heading: the
    /// steady tow's geometry, outside the path on an arc (radius
    /// `sqrt(R^2 + l^2)`), the boat heading along its own track.
    Tangent,
}

/// Which QP solver the MPC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolver {
    /// Riccati-based interior point on the problem's stage structure (ours).
    Riccati,
    /// clarabel on the sparse QP: the general solver, kept to compare against.
    Clarabel,
}

/// Diagonal weights on the tracking error, per state group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StateWeights {
    /// Object position, 1/m^2.
    pub object_position: f64,
    /// Object velocity, 1/(m/s)^2.
    pub object_velocity: f64,
    /// USV position (its reference: a tether length ahead of the object's).
    pub usv_position: f64,
    /// USV heading (reference: the path's direction), 1/rad^2.
    pub usv_heading: f64,
    /// USV surge and sway.
    pub usv_velocity: f64,
    /// USV yaw rate.
    pub usv_yaw_rate: f64,
    /// UAV horizontal position (reference: behind the object, on its band).
    pub uav_position: f64,
    /// UAV altitude (reference: the middle of its band).
    pub uav_altitude: f64,
    /// UAV velocity (10: closer on every mission than 5; docs/tuning.md).
    pub uav_velocity: f64,
}

impl Default for StateWeights {
    /// The team's, for the taut-tether model: `tether-team tune` in the
    /// harbour, the default field world, to 3 significant figures, but the
    /// heading's (docs/tuning.md). The object's weight well above the rest
    /// but the heading's above it (set by hand: the tuner sees no faults),
    /// so the plan never turns the boat to swing its stern (a lever the
    /// linear model overrates) and the boat does not settle into towing
    /// stern-first.
    fn default() -> Self {
        StateWeights {
            object_position: 400.0,
            object_velocity: 86.0,
            usv_position: 0.0607,
            usv_heading: 27_400.0,
            usv_velocity: 2.99,
            usv_yaw_rate: 3.85,
            uav_position: 1.70,
            uav_altitude: 0.409,
            uav_velocity: 4.28,
        }
    }
}

impl StateWeights {
    fn check(&self, c: &mut Checker) {
        let w = self;
        for (name, v) in [
            ("object_position", w.object_position),
            ("object_velocity", w.object_velocity),
            ("usv_position", w.usv_position),
            ("usv_heading", w.usv_heading),
            ("usv_velocity", w.usv_velocity),
            ("usv_yaw_rate", w.usv_yaw_rate),
            ("uav_position", w.uav_position),
            ("uav_altitude", w.uav_altitude),
            ("uav_velocity", w.uav_velocity),
        ] {
            c.non_negative(name, v);
        }
    }

    /// The weights hand-tuned for the paper's model (the team's before the
    /// taut-tether model; the boat alone's tuner started from them).
    pub fn paper() -> Self {
        StateWeights {
            object_position: 40.0,
            object_velocity: 10.0,
            usv_position: 0.5,
            usv_heading: 20.0,
            usv_velocity: 1.0,
            usv_yaw_rate: 5.0,
            uav_position: 2.0,
            uav_altitude: 2.0,
            uav_velocity: 10.0,
        }
    }
}

/// The boat towing alone (the paper's single-robot baseline): the same MPC
/// without the UAV, with its own model and tuning, as the baseline deserves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UsvOnlyConfig {
    /// The paper's: the taut-tether model made the boat alone unstable (docs/tuning.md).
    pub model: PredictionModel,
    /// Shorter than the team's: the boat alone must close its own offset
    /// (docs/tuning.md).
    pub los_lookahead_m: f64,
    pub weights: StateWeights,
    pub station: BoatStation,
}

impl Default for UsvOnlyConfig {
    fn default() -> Self {
        UsvOnlyConfig {
            model: PredictionModel::Paper,
            // `tether-team tune --mode usv-only` (docs/tuning.md), to 3
            // significant figures.
            los_lookahead_m: 0.788,
            weights: StateWeights {
                object_velocity: 0.0165,
                usv_position: 275.0,
                usv_heading: 15_300.0,
                usv_velocity: 0.289,
                usv_yaw_rate: 613.0,
                ..StateWeights::paper()
            },
            station: BoatStation::PathAhead,
        }
    }
}

/// How the reference's progress waits for the object (`[mpc.capture]`):
/// the paper's reference runs on at its speed whatever the object does, so
/// a start a few metres off the path is never caught up with. Here the
/// reference runs at full speed while the object is within `near_m` of it,
/// stands while it is `far_m` or more away (the object ahead of it counts
/// only sideways), and its rate changes by at most 1 / `ramp_s` per second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureConfig {
    pub enabled: bool,
    /// Full speed within this, m: the approach's own 0.5 m.
    pub near_m: f64,
    pub far_m: f64,
    /// The slowest the reference goes, a fraction of its speed: a standing
    /// reference has no direction for the boat to head (the line-of-sight
    /// heading needs a motion), and the boat circles.
    pub min_rate: f64,
    /// From standing to full speed, s. *Assumed*: a tow's start, gentle
    /// enough for the lines to take up the load.
    pub ramp_s: f64,
    /// Once the object has first reached the path, wait for it again
    /// after a hit (true), or let the reference run on as the paper's does.
    pub after_capture: bool,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        CaptureConfig {
            // Off: on the harbour's training seeds it made both modes
            // worse (docs/tuning.md, the harbour after the wave averaging).
            enabled: false,
            near_m: 0.5,
            far_m: 1.5,
            min_rate: 0.3,
            ramp_s: 5.0,
            after_capture: true,
        }
    }
}

impl CaptureConfig {
    fn check(&self, c: &mut Checker) {
        c.between("near_m", self.near_m, 0.0, 50.0);
        c.require(
            self.far_m.is_finite() && self.far_m > self.near_m && self.far_m <= 100.0,
            "far_m",
            self.far_m,
            "in (near_m, 100]",
        );
        c.between("ramp_s", self.ramp_s, 0.0, 120.0);
        c.between("min_rate", self.min_rate, 0.0, 1.0);
    }
}

/// The MPC. Weights are *assumed* (tuned here); the paper does not publish its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    pub model: PredictionModel,
    /// Stages in the horizon (the QP's size).
    pub horizon: usize,
    /// Length of the first stages, s, and the control period. Source: the
    /// paper, MPC at 10 Hz.
    pub dt_s: f64,
    /// How many stages are `dt_s` long; the rest are `coarse_dt_s` long (the
    /// MRS tracker uses 0.1 s then 0.2 s). Equal to `horizon` gives the
    /// paper's uniform horizon. 10 x 0.1 s + 15 x 0.2 s covers a uniform
    /// 40-stage horizon's 4 s with 25 stages (docs/tuning.md).
    pub fine_steps: usize,
    pub coarse_dt_s: f64,
    /// UAV double integrator: x' = a1 u, u' = b1 a. Source: the paper's
    /// model; 1, 1 makes it an exact double integrator in SI units.
    pub uav_a1: f64,
    pub uav_b1: f64,
    /// Object's water damping in the model, N/(m/s). *Assumed* 0: in the
    /// paper's coupling the robots' accelerations carry the object.
    pub object_damping_n_s_m: f64,
    pub weights: StateWeights,
    /// Weight on thrust, per (100 N)^2.
    pub weight_thrust: f64,
    /// Weight on UAV acceleration, per (m/s^2)^2.
    pub weight_uav_acceleration: f64,
    /// Weight on changes of thrust between steps, per (100 N)^2.
    pub weight_thrust_rate: f64,
    /// Weight on changes of UAV acceleration between steps.
    pub weight_uav_jerk: f64,
    /// Terminal weight as a multiple of the stage weight.
    pub terminal_factor: f64,
    /// Line-of-sight look-ahead for the robots' reference heading, m (0: the
    /// path's tangent, as the paper). Tuned with the weights.
    pub los_lookahead_m: f64,
    /// Where the boat's reference is (docs/tuning.md).
    pub station: BoatStation,
    /// What the boat towing alone uses instead of `model`, `weights`,
    /// `los_lookahead_m` and `station` (the MPC built without the UAV).
    pub usv_only: UsvOnlyConfig,
    /// Couple a robot's acceleration to the object only while its tether is
    /// taut (ramping to nothing at 0.5 m slack); false is the paper's model,
    /// always coupled. On: a slack line no longer plans a pull it cannot
    /// give (docs/tuning.md).
    pub slack_aware_coupling: bool,
    /// Offset-free MPC on the boat: time constant of its disturbance
    /// estimate (the wind, the waves' drift, the current, a weak thruster),
    /// s; 0 turns it off (the default: at 5 s it halves the field world's
    /// waves' harm but loses the IMU-NaN fault and raises the nominal
    /// circle's slack; `configs/disturbance-observer.toml`, docs/tuning.md).
    pub disturbance_time_constant_s: f64,
    /// Its limits: surge and sway, m/s^2 (0.3 is 54 N on the 180 kg hull),
    /// and yaw, rad/s^2.
    pub disturbance_max_m_s2: f64,
    pub disturbance_max_yaw_rad_s2: f64,
    /// The taut-tether model (`model = "taut-tether"`): the tethers' axial
    /// stiffness and damping as the MPC sees them, N/m and N/(m/s). Far
    /// softer than the lines (a stiff line makes the prediction hinge on
    /// centimetres of stretch no sensor resolves): *assumed*, near critical
    /// damping on the object's inertia with a 0.1 s time constant.
    pub tether_axial_stiffness_n_m: f64,
    pub tether_axial_damping_n_s_m: f64,
    /// The pull the UAV's line is assumed to carry when its share of the
    /// tow cannot be told apart from the boat's, N. *Assumed*.
    pub tether_uav_nominal_tension_n: f64,
    /// The taut-tether model plans each line to keep at least this tension
    /// (a soft row per stage: a slack line steers nothing), N: the boat's,
    /// then the UAV's (tuned with the weights: docs/tuning.md).
    pub tether_min_tension_n: f64,
    pub tether_uav_min_tension_n: f64,
    /// ...and bounds the boat's heading change within the horizon, rad (a
    /// soft row per stage): the model is linear in it, and beyond ~0.6 rad
    /// it takes a turn for a sideways swing of the stern that the boat
    /// never makes. *Assumed* (sin 0.6 = 0.94 x 0.6).
    pub tether_max_turn_rad: f64,
    /// Half-width of the UAV's tether band, m (the paper's epsilon).
    pub tether_band_m: f64,
    /// Largest UAV acceleration command per axis, m/s^2.
    pub uav_max_acceleration_m_s2: f64,
    /// Largest UAV speed per axis, m/s.
    pub uav_max_speed_m_s: f64,
    /// Lowest UAV altitude, m (the team's floor is 1 m).
    pub uav_min_altitude_m: f64,
    /// The UAV's hard floor above the water, m: a planned setpoint under it
    /// is raised to it (the MPC's altitude bound is soft).
    pub uav_floor_m: f64,
    /// No-lift margin: the UAV tether's vertical pull is kept below this
    /// fraction of the object's weight (see `team-mpc` docs).
    pub no_lift_fraction: f64,
    /// The velocity bounds (UAV speed, USV surge and yaw rate) apply at every
    /// this many stages and at the last: each bounded stage widens the KKT
    /// system the solver factors. 1 bounds every stage (4: docs/tuning.md).
    pub state_bounds_every: usize,
    /// USV surge bounds, m/s.
    pub usv_min_surge_m_s: f64,
    pub usv_max_surge_m_s: f64,
    /// USV yaw rate bound, rad/s.
    pub usv_max_yaw_rate_rad_s: f64,
    /// Exact-penalty weights of the slack on soft state constraints: the
    /// linear weight keeps the penalty exact, a small quadratic one keeps
    /// the solver quick (docs/tuning.md).
    pub slack_l1: f64,
    pub slack_l2: f64,
    /// Solver tolerance, on every row at its own scale and on every
    /// complementarity pair: the loosest that keeps the first input within
    /// 1 N of a tight solve's (docs/tuning.md).
    pub solver_tolerance: f64,
    /// Interior-point iterations per solve: the paper's hit at an 80-stage
    /// horizon takes 96, at 25 stages 49 (docs/tuning.md).
    pub solver_max_iterations: u32,
    /// Warm start: how far from zero the previous solution's row variables
    /// start the next solve (fewest iterations: docs/tuning.md).
    pub solver_warm_floor: f64,
    /// Which solver (ours is several times faster than clarabel: `bench mpc`).
    pub solver: QpSolver,
    pub capture: CaptureConfig,
    /// Integral action on the object's path error (`mission::path_integral`:
    /// the MPC aims beyond the path by the integrated error, in the path's
    /// frame): its time constant, s (0: off), its bound per axis, m, and
    /// the distance within which it integrates, m. On (10 s) since the
    /// harbour's training seeds chose it (docs/tuning.md).
    pub path_integral_time_s: f64,
    pub path_integral_max_m: f64,
    pub path_integral_within_m: f64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            model: PredictionModel::TautTether,
            horizon: 25,
            dt_s: 0.1,
            fine_steps: 10,
            coarse_dt_s: 0.2,
            uav_a1: 1.0,
            uav_b1: 1.0,
            object_damping_n_s_m: 0.0,
            weights: StateWeights::default(),
            weight_thrust: 0.05,
            weight_uav_acceleration: 2.0,
            weight_thrust_rate: 0.5,
            weight_uav_jerk: 20.0,
            terminal_factor: 10.0,
            // `tether-team tune` (docs/tuning.md), as the weights.
            los_lookahead_m: 6.97,
            station: BoatStation::PathAhead,
            usv_only: UsvOnlyConfig::default(),
            slack_aware_coupling: true,
            disturbance_time_constant_s: 0.0,
            disturbance_max_m_s2: 0.3,
            disturbance_max_yaw_rad_s2: 0.1,
            tether_axial_stiffness_n_m: 750.0,
            tether_axial_damping_n_s_m: 150.0,
            tether_uav_nominal_tension_n: 5.0,
            // `tether-team tune` (docs/tuning.md).
            tether_min_tension_n: 17.8,
            tether_uav_min_tension_n: 2.47,
            tether_max_turn_rad: 0.6,
            tether_band_m: 0.1,
            uav_max_acceleration_m_s2: 4.0,
            uav_max_speed_m_s: 5.0,
            uav_min_altitude_m: 1.5,
            uav_floor_m: 1.0,
            no_lift_fraction: 0.8,
            state_bounds_every: 4,
            usv_min_surge_m_s: -0.5,
            usv_max_surge_m_s: 2.2,
            usv_max_yaw_rate_rad_s: 0.6,
            slack_l1: 1000.0,
            slack_l2: 1.0,
            solver_tolerance: 1e-4,
            solver_max_iterations: 100,
            solver_warm_floor: 0.03,
            solver: QpSolver::Riccati,
            capture: CaptureConfig::default(),
            path_integral_time_s: 10.0,
            path_integral_max_m: 0.5,
            path_integral_within_m: 1.0,
        }
    }
}

impl MpcConfig {
    /// These settings as the boat towing alone uses them (`usv_only` applied).
    pub fn for_usv_only(&self) -> MpcConfig {
        let mut m = self.clone();
        m.model = self.usv_only.model;
        m.los_lookahead_m = self.usv_only.los_lookahead_m;
        m.weights = self.usv_only.weights.clone();
        m.station = self.usv_only.station;
        m
    }

    /// The taut-tether model's line settings.
    fn check_tethers(&self, c: &mut Checker) {
        c.between(
            "tether_axial_stiffness_n_m",
            self.tether_axial_stiffness_n_m,
            1.0,
            1e6,
        );
        c.between(
            "tether_axial_damping_n_s_m",
            self.tether_axial_damping_n_s_m,
            0.0,
            1e5,
        );
        c.between(
            "tether_uav_nominal_tension_n",
            self.tether_uav_nominal_tension_n,
            0.0,
            1000.0,
        );
        c.between(
            "tether_min_tension_n",
            self.tether_min_tension_n,
            0.0,
            MAX_TENSION_FLOOR_N,
        );
        c.between(
            "tether_uav_min_tension_n",
            self.tether_uav_min_tension_n,
            0.0,
            MAX_TENSION_FLOOR_N,
        );
    }

    fn check_disturbance(&self, c: &mut Checker) {
        c.between(
            "disturbance_time_constant_s",
            self.disturbance_time_constant_s,
            0.0,
            600.0,
        );
        c.between("disturbance_max_m_s2", self.disturbance_max_m_s2, 0.0, 5.0);
        c.between(
            "disturbance_max_yaw_rad_s2",
            self.disturbance_max_yaw_rad_s2,
            0.0,
            5.0,
        );
    }

    pub(crate) fn check(&self, c: &mut Checker) {
        c.require(
            (2..=400).contains(&self.horizon),
            "horizon",
            self.horizon as f64,
            "an integer in [2, 400]",
        );
        c.between("dt_s", self.dt_s, 0.01, 1.0);
        // The control loop ticks every 10 ms: the MPC's period is whole ticks.
        let ticks = self.dt_s / 0.01;
        c.require(
            (ticks - ticks.round()).abs() < 1e-9,
            "dt_s",
            self.dt_s,
            "a multiple of 0.01 s (the control loop's tick)",
        );
        c.require(
            self.fine_steps >= 1 && self.fine_steps <= self.horizon,
            "fine_steps",
            self.fine_steps as f64,
            "an integer in [1, horizon]",
        );
        c.require(
            self.coarse_dt_s.is_finite()
                && self.coarse_dt_s >= self.dt_s
                && self.coarse_dt_s <= 2.0,
            "coarse_dt_s",
            self.coarse_dt_s,
            "in [dt_s, 2.0]",
        );
        c.positive("uav_a1", self.uav_a1);
        c.positive("uav_b1", self.uav_b1);
        c.non_negative("object_damping_n_s_m", self.object_damping_n_s_m);
        c.section("weights", |c| self.weights.check(c));
        c.positive("weight_thrust", self.weight_thrust);
        c.positive("weight_uav_acceleration", self.weight_uav_acceleration);
        c.non_negative("weight_thrust_rate", self.weight_thrust_rate);
        c.non_negative("weight_uav_jerk", self.weight_uav_jerk);
        c.non_negative("terminal_factor", self.terminal_factor);
        c.between(
            "los_lookahead_m",
            self.los_lookahead_m,
            0.0,
            MAX_LOS_LOOKAHEAD_M,
        );
        c.section("usv_only", |c| {
            let u = &self.usv_only;
            c.between(
                "los_lookahead_m",
                u.los_lookahead_m,
                0.0,
                MAX_LOS_LOOKAHEAD_M,
            );
            c.section("weights", |c| u.weights.check(c));
        });
        self.check_disturbance(c);
        c.section("capture", |c| self.capture.check(c));
        c.between(
            "path_integral_time_s",
            self.path_integral_time_s,
            0.0,
            600.0,
        );
        c.between("path_integral_max_m", self.path_integral_max_m, 0.0, 5.0);
        c.between(
            "path_integral_within_m",
            self.path_integral_within_m,
            0.0,
            20.0,
        );
        self.check_tethers(c);
        c.between("tether_band_m", self.tether_band_m, 0.01, 2.0);
        c.positive("uav_max_acceleration_m_s2", self.uav_max_acceleration_m_s2);
        c.positive("uav_max_speed_m_s", self.uav_max_speed_m_s);
        c.between("uav_min_altitude_m", self.uav_min_altitude_m, 0.5, 50.0);
        c.between(
            "uav_floor_m",
            self.uav_floor_m,
            0.0,
            self.uav_min_altitude_m,
        );
        c.between("no_lift_fraction", self.no_lift_fraction, 0.05, 1.0);
        c.require(
            self.usv_min_surge_m_s.is_finite()
                && self.usv_max_surge_m_s.is_finite()
                && self.usv_min_surge_m_s < self.usv_max_surge_m_s,
            "usv_max_surge_m_s",
            self.usv_max_surge_m_s,
            "greater than usv_min_surge_m_s",
        );
        c.require(
            (1..=100).contains(&self.state_bounds_every),
            "state_bounds_every",
            self.state_bounds_every as f64,
            "an integer in [1, 100]",
        );
        c.positive("usv_max_yaw_rate_rad_s", self.usv_max_yaw_rate_rad_s);
        c.positive("slack_l1", self.slack_l1);
        c.non_negative("slack_l2", self.slack_l2);
        c.between("solver_tolerance", self.solver_tolerance, 1e-12, 1e-2);
        c.between("solver_warm_floor", self.solver_warm_floor, 1e-4, 10.0);
        c.require(
            (5..=1000).contains(&self.solver_max_iterations),
            "solver_max_iterations",
            f64::from(self.solver_max_iterations),
            "an integer in [5, 1000]",
        );
    }
}
