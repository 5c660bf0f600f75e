//! The object, the USV, the UAV and the tethers.

use serde::{Deserialize, Serialize};

use std::f64::consts::PI;

use crate::check::Checker;
use crate::thrust_curve::ThrustCurve;
use crate::world::PhysicsConfig;

/// The floating object: a sphere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectConfig {
    /// Source: the paper, "a sphere with a radius of 0.25 m".
    pub radius_m: f64,
    /// Source: the paper, "a mass of 5 kg".
    pub mass_kg: f64,
    /// Added mass as a fraction of the displaced water's mass, all axes.
    /// Source: potential flow about a sphere (1/2); vehicle-parameters.md notes
    /// that a floating sphere has less than a deep one, which this scales with.
    pub added_mass_coefficient: f64,
    /// Linear drag, N/(m/s), scaled by the submerged volume fraction.
    /// Source: VRX buoyancy plugin, buoys 25 N/(m/s) times the submerged fraction.
    pub linear_drag_n_s_m: f64,
    /// Quadratic drag coefficient on the submerged frontal area.
    /// Source: textbook sphere C_d ~ 0.47 at Re ~ 1e5.
    pub drag_coefficient: f64,
    /// Extra heave damping, N/(m/s) (wave radiation). *Assumed*: gives a
    /// damping ratio near 0.3 for the heave oscillation.
    pub heave_damping_n_s_m: f64,
    /// Air drag coefficient on the frontal area above the water. Source:
    /// the sphere's, as `drag_coefficient`.
    pub air_drag_coefficient: f64,
}

impl Default for ObjectConfig {
    fn default() -> Self {
        ObjectConfig {
            radius_m: 0.25,
            mass_kg: 5.0,
            added_mass_coefficient: 0.5,
            linear_drag_n_s_m: 25.0,
            drag_coefficient: 0.47,
            heave_damping_n_s_m: 60.0,
            air_drag_coefficient: 0.47,
        }
    }
}

/// The sphere's hydrostatics, written once: the simulator's forces and the
/// MPC's model take them from here.
impl ObjectConfig {
    pub fn volume_m3(&self) -> f64 {
        4.0 / 3.0 * PI * self.radius_m.powi(3)
    }

    /// Submerged volume with the lowest point `h` deep (a spherical cap).
    pub fn cap_volume_m3(&self, h: f64) -> f64 {
        let r = self.radius_m;
        let h = h.clamp(0.0, 2.0 * r);
        PI * h * h * (3.0 * r - h) / 3.0
    }

    /// The draft at which buoyancy carries the weight (bisection: the cap's
    /// volume grows with the draft).
    pub fn rest_draft_m(&self, p: &PhysicsConfig) -> f64 {
        let target = self.mass_kg / p.water_density_kg_m3;
        let (mut lo, mut hi) = (0.0, 2.0 * self.radius_m);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.cap_volume_m3(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The centre's height above the still water at rest, m.
    pub fn rest_height_m(&self, p: &PhysicsConfig) -> f64 {
        self.radius_m - self.rest_draft_m(p)
    }

    /// Mass plus added mass, kg, the added mass at the resting draft.
    pub fn inertia_kg(&self, p: &PhysicsConfig) -> f64 {
        let rest_volume = (self.mass_kg / p.water_density_kg_m3).min(self.volume_m3());
        self.mass_kg + self.added_mass_coefficient * p.water_density_kg_m3 * rest_volume
    }

    /// The submerged part's frontal area (a circular segment) and its
    /// waterplane area at draft `h`, m^2.
    pub fn areas_m2(&self, h: f64) -> (f64, f64) {
        if h <= 0.0 {
            return (0.0, 0.0);
        }
        let r = self.radius_m;
        let d = r - h; // the centre's height above the surface, in [-r, r]
        let frontal = r * r * (d / r).clamp(-1.0, 1.0).acos() - d * (r * r - d * d).max(0.0).sqrt();
        (frontal, PI * (r * r - d * d).max(0.0))
    }

    /// Horizontal drag at the resting draft: linear, N/(m/s) (scaled by the
    /// submerged fraction), and quadratic, N/(m/s)^2.
    pub fn drag_at_rest(&self, p: &PhysicsConfig) -> (f64, f64) {
        let h = self.rest_draft_m(p);
        let fraction = self.cap_volume_m3(h) / self.volume_m3();
        let (frontal, _) = self.areas_m2(h);
        (
            self.linear_drag_n_s_m * fraction,
            0.5 * p.water_density_kg_m3 * self.drag_coefficient * frontal,
        )
    }

    pub(crate) fn check(&self, c: &mut Checker) {
        c.between("radius_m", self.radius_m, 0.01, 10.0);
        c.positive("mass_kg", self.mass_kg);
        c.between(
            "added_mass_coefficient",
            self.added_mass_coefficient,
            0.0,
            2.0,
        );
        c.non_negative("linear_drag_n_s_m", self.linear_drag_n_s_m);
        c.between("drag_coefficient", self.drag_coefficient, 0.0, 3.0);
        c.non_negative("heave_damping_n_s_m", self.heave_damping_n_s_m);
        c.between("air_drag_coefficient", self.air_drag_coefficient, 0.0, 3.0);
    }
}

/// The WAM-V as modelled in VRX (osrf/vrx, gazebo_classic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UsvConfig {
    /// Source: VRX wamv_base.urdf.xacro, 180 kg.
    pub mass_kg: f64,
    /// Source: VRX wamv_base.urdf.xacro, Izz 446 kg m^2.
    pub yaw_inertia_kg_m2: f64,
    /// Added mass in surge (-X_u_dot), kg. Source: VRX dynamics plugin, 0.
    pub added_mass_surge_kg: f64,
    /// Added mass in sway (-Y_v_dot), kg. Source: VRX dynamics plugin, 0.
    pub added_mass_sway_kg: f64,
    /// Added inertia in yaw (-N_r_dot), kg m^2. Source: VRX dynamics plugin, 0.
    pub added_inertia_yaw_kg_m2: f64,
    /// Linear surge damping X_u, N/(m/s). Source: VRX dynamics plugin, 51.3.
    pub damping_surge_linear: f64,
    /// Quadratic surge damping X_uu, N/(m/s)^2. Source: VRX dynamics plugin, 72.4.
    pub damping_surge_quadratic: f64,
    /// Linear sway damping Y_v, N/(m/s). Source: VRX dynamics plugin, 40.
    pub damping_sway_linear: f64,
    /// Quadratic sway damping Y_vv. Source: VRX dynamics plugin, 0.
    pub damping_sway_quadratic: f64,
    /// Linear yaw damping N_r, N m/(rad/s). Source: VRX dynamics plugin, 400.
    pub damping_yaw_linear: f64,
    /// Quadratic yaw damping N_rr. Source: VRX dynamics plugin, 0.
    pub damping_yaw_quadratic: f64,
    /// Thrusters' position along the hull, m (negative: aft).
    /// Source: VRX wamv_aft_thrusters.xacro, -2.373776.
    pub thruster_x_m: f64,
    /// Distance between the port and starboard thrusters, m.
    /// Source: VRX wamv_aft_thrusters.xacro, 2 x 1.027135 = 2.054.
    pub thruster_separation_m: f64,
    /// Command curve and thrust clamp of each thruster. Source: VRX.
    pub thrust_curve: ThrustCurve,
    /// The engine stops when no command arrives for this long, s.
    /// Source: VRX wamv_gazebo_thruster_config.xacro, 1.0.
    pub command_timeout_s: f64,
    /// Tether attachment along the hull, m. Source: the stern of a 4.9 m hull
    /// (VRX), -2.45.
    pub tether_attach_x_m: f64,
    /// Tether attachment height above the water, m. *Assumed*: a stern cleat.
    pub tether_attach_z_m: f64,
    /// Wind force coefficients (surge, sway, yaw): F = c v|v| on the relative
    /// wind. Source: VRX wind plugin, (0.5, 0.5, 0.33).
    pub wind_coefficients: [f64; 3],
    /// Overall length and beam, m (what the waves' drift force meets).
    /// Source: the WAM-V 16's 4.88 m x 2.44 m (VRX's hull 4.9 m).
    pub hull_length_m: f64,
    pub beam_m: f64,
}

impl Default for UsvConfig {
    fn default() -> Self {
        UsvConfig {
            mass_kg: 180.0,
            yaw_inertia_kg_m2: 446.0,
            added_mass_surge_kg: 0.0,
            added_mass_sway_kg: 0.0,
            added_inertia_yaw_kg_m2: 0.0,
            damping_surge_linear: 51.3,
            damping_surge_quadratic: 72.4,
            damping_sway_linear: 40.0,
            damping_sway_quadratic: 0.0,
            damping_yaw_linear: 400.0,
            damping_yaw_quadratic: 0.0,
            thruster_x_m: -2.373776,
            thruster_separation_m: 2.054270,
            thrust_curve: ThrustCurve::default(),
            command_timeout_s: 1.0,
            tether_attach_x_m: -2.45,
            tether_attach_z_m: 0.2,
            wind_coefficients: [0.5, 0.5, 0.33],
            hull_length_m: 4.88,
            beam_m: 2.44,
        }
    }
}

/// The hull's damping law (VRX's D(v)): per axis (surge, sway, yaw) a
/// linear coefficient plus a quadratic one times the speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullDamping {
    pub linear: [f64; 3],
    pub quadratic: [f64; 3],
}

impl HullDamping {
    /// The coefficients at body velocities `nu` relative to the water; the
    /// force is `-d * nu`.
    pub fn at(&self, nu: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| self.linear[i] + self.quadratic[i] * nu[i].abs())
    }
}

impl UsvConfig {
    pub fn damping_law(&self) -> HullDamping {
        HullDamping {
            linear: [
                self.damping_surge_linear,
                self.damping_sway_linear,
                self.damping_yaw_linear,
            ],
            quadratic: [
                self.damping_surge_quadratic,
                self.damping_sway_quadratic,
                self.damping_yaw_quadratic,
            ],
        }
    }

    /// The damping coefficients at `nu` (see [`HullDamping::at`]).
    pub fn damping(&self, nu: [f64; 3]) -> [f64; 3] {
        self.damping_law().at(nu)
    }

    /// Surge, sway and yaw inertia including added mass.
    pub fn inertia(&self) -> [f64; 3] {
        [
            self.mass_kg + self.added_mass_surge_kg,
            self.mass_kg + self.added_mass_sway_kg,
            self.yaw_inertia_kg_m2 + self.added_inertia_yaw_kg_m2,
        ]
    }

    pub(crate) fn check(&self, c: &mut Checker) {
        c.positive("mass_kg", self.mass_kg);
        c.positive("yaw_inertia_kg_m2", self.yaw_inertia_kg_m2);
        c.non_negative("added_mass_surge_kg", self.added_mass_surge_kg);
        c.non_negative("added_mass_sway_kg", self.added_mass_sway_kg);
        c.non_negative("added_inertia_yaw_kg_m2", self.added_inertia_yaw_kg_m2);
        c.non_negative("damping_surge_linear", self.damping_surge_linear);
        c.non_negative("damping_surge_quadratic", self.damping_surge_quadratic);
        c.non_negative("damping_sway_linear", self.damping_sway_linear);
        c.non_negative("damping_sway_quadratic", self.damping_sway_quadratic);
        c.non_negative("damping_yaw_linear", self.damping_yaw_linear);
        c.non_negative("damping_yaw_quadratic", self.damping_yaw_quadratic);
        c.require(
            self.damping_surge_linear + self.damping_surge_quadratic > 0.0,
            "damping_surge_linear",
            self.damping_surge_linear,
            "> 0 unless damping_surge_quadratic > 0 (the boat needs a top speed)",
        );
        c.between("thruster_x_m", self.thruster_x_m, -50.0, 50.0);
        c.between(
            "thruster_separation_m",
            self.thruster_separation_m,
            0.1,
            50.0,
        );
        c.positive("command_timeout_s", self.command_timeout_s);
        c.between("tether_attach_x_m", self.tether_attach_x_m, -50.0, 50.0);
        c.between("tether_attach_z_m", self.tether_attach_z_m, -5.0, 5.0);
        c.section("thrust_curve", |c| {
            let t = &self.thrust_curve;
            c.positive("max_forward_n", t.max_forward_n);
            c.require(
                t.max_reverse_n.is_finite() && t.max_reverse_n <= 0.0,
                "max_reverse_n",
                t.max_reverse_n,
                "a finite number <= 0",
            );
            c.between("dead_band", t.dead_band, 0.0, 0.5);
            c.require(
                t.reachable_forward_n() > 0.0,
                "forward",
                t.reachable_forward_n(),
                "a curve giving positive thrust at command 1",
            );
        });
        for (i, name) in [
            "wind_coefficients[0]",
            "wind_coefficients[1]",
            "wind_coefficients[2]",
        ]
        .iter()
        .enumerate()
        {
            c.non_negative(name, self.wind_coefficients[i]);
        }
        c.between("hull_length_m", self.hull_length_m, 0.1, 100.0);
        c.between("beam_m", self.beam_m, 0.1, 50.0);
    }
}

/// Gains and limits of the PX4-like position controller flying the simulated
/// UAV. Defaults are PX4's (mc_pos_control parameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavControllerConfig {
    /// Controller rate, Hz. *Assumed*: PX4 runs the position loop at 50-250 Hz.
    pub rate_hz: f64,
    /// Source: PX4 MPC_XY_P, 0.95.
    pub position_gain_xy: f64,
    /// Source: PX4 MPC_Z_P, 1.0.
    pub position_gain_z: f64,
    /// Source: PX4 MPC_XY_VEL_P_ACC, 1.8.
    pub velocity_gain_xy: f64,
    /// Source: PX4 MPC_XY_VEL_I_ACC, 0.4.
    pub velocity_integral_xy: f64,
    /// Source: PX4 MPC_Z_VEL_P_ACC, 4.0.
    pub velocity_gain_z: f64,
    /// Source: PX4 MPC_Z_VEL_I_ACC, 2.0.
    pub velocity_integral_z: f64,
    /// Source: PX4 MPC_XY_VEL_MAX, 12 m/s.
    pub max_speed_xy_m_s: f64,
    /// Source: PX4 MPC_Z_VEL_MAX_UP, 3 m/s.
    pub max_climb_m_s: f64,
    /// Source: PX4 MPC_Z_VEL_MAX_DN, 1.5 m/s.
    pub max_descent_m_s: f64,
    /// Source: PX4 MPC_TILTMAX_AIR, 45 degrees.
    pub max_tilt_rad: f64,
    /// Smallest collective thrust as a fraction of the maximum. Source: PX4 MPC_THR_MIN, 0.12.
    pub min_thrust_fraction: f64,
}

impl Default for UavControllerConfig {
    fn default() -> Self {
        UavControllerConfig {
            rate_hz: 100.0,
            position_gain_xy: 0.95,
            position_gain_z: 1.0,
            velocity_gain_xy: 1.8,
            velocity_integral_xy: 0.4,
            velocity_gain_z: 4.0,
            velocity_integral_z: 2.0,
            max_speed_xy_m_s: 12.0,
            max_climb_m_s: 3.0,
            max_descent_m_s: 1.5,
            max_tilt_rad: std::f64::consts::FRAC_PI_4,
            min_thrust_fraction: 0.12,
        }
    }
}

/// The UAV: Tarot T650 as in the MRS simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavConfig {
    /// Source: MRS t650.yaml, 3.5 kg.
    pub mass_kg: f64,
    /// Total thrust, N. Source: MRS t650.yaml, 4 motors x 7.3385e-7 x 5832^2 = 99.8 N.
    pub max_thrust_n: f64,
    /// First-order lag from thrust demand to thrust (attitude and motors), s.
    /// *Assumed*: typical of a 650 mm multirotor.
    pub thrust_time_constant_s: f64,
    /// Linear air drag (rotor drag), N/(m/s). *Assumed*.
    pub drag_linear_n_s_m: f64,
    /// Quadratic air drag, N/(m/s)^2: 0.5 rho C_d A with A ~ 0.3 m^2. *Assumed*.
    pub drag_quadratic_n_s2_m2: f64,
    /// Electrical power in hover, W. *Derived*: momentum theory for four
    /// 0.19 m rotors lifting 3.5 kg gives 190 W ideal; with a figure of
    /// merit of 0.6 and motors and ESCs at 80 %, about 400 W. Power grows
    /// with thrust^1.5.
    pub hover_power_w: f64,
    /// Battery energy, Wh. *Assumed*: a 4S 10 Ah LiPo (148 Wh), about 22
    /// minutes of hover.
    pub battery_capacity_wh: f64,
    /// Battery charge at the start of a run, 0..1.
    pub battery_start_fraction: f64,
    pub controller: UavControllerConfig,
    /// The simulated autopilot's own settings (the world's alone).
    pub autopilot: AutopilotConfig,
}

/// The simulated PX4's parameters as flashed and whether a pilot's RC is
/// connected: the vehicle the commander meets, not what it knows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    /// A pilot's RC linked the whole run. Default: none (a companion-only
    /// flight; PX4 then takes NAV_RCL_ACT on offboard loss).
    pub rc_connected: bool,
    /// PX4 parameters that differ from PX4 main's defaults, by name
    /// (`sim_backend::autopilot::PARAMS`); empty: PX4's defaults.
    pub parameters: std::collections::BTreeMap<String, f64>,
    /// The geoid's height above the WGS-84 ellipsoid at the site, m: PX4
    /// reports altitudes above mean sea level (EKF2 takes the receiver's
    /// `altitude_msl_m`), the datum is above the ellipsoid. Source: the
    /// Sydney basin's geoid is 22-23 m above the ellipsoid (Geoscience
    /// Australia, AUSGeoid2020; EGM96 likewise); 22.6 m *assumed* for the
    /// regatta centre of the default datum.
    pub geoid_height_m: f64,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        AutopilotConfig {
            rc_connected: false,
            parameters: std::collections::BTreeMap::new(),
            geoid_height_m: 22.6,
        }
    }
}

impl Default for UavConfig {
    fn default() -> Self {
        UavConfig {
            mass_kg: 3.5,
            max_thrust_n: 99.8,
            thrust_time_constant_s: 0.05,
            drag_linear_n_s_m: 0.3,
            drag_quadratic_n_s2_m2: 0.18,
            hover_power_w: 400.0,
            battery_capacity_wh: 148.0,
            battery_start_fraction: 0.95,
            controller: UavControllerConfig::default(),
            autopilot: AutopilotConfig::default(),
        }
    }
}

impl UavConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.positive("mass_kg", self.mass_kg);
        c.positive("max_thrust_n", self.max_thrust_n);
        c.require(
            self.max_thrust_n > self.mass_kg * 9.81,
            "max_thrust_n",
            self.max_thrust_n,
            "more than the UAV's weight (mass_kg x 9.81)",
        );
        c.between(
            "thrust_time_constant_s",
            self.thrust_time_constant_s,
            0.0,
            2.0,
        );
        c.non_negative("drag_linear_n_s_m", self.drag_linear_n_s_m);
        c.non_negative("drag_quadratic_n_s2_m2", self.drag_quadratic_n_s2_m2);
        c.between("hover_power_w", self.hover_power_w, 1.0, 1e5);
        c.between("battery_capacity_wh", self.battery_capacity_wh, 1.0, 1e5);
        c.between(
            "battery_start_fraction",
            self.battery_start_fraction,
            0.0,
            1.0,
        );
        // The geoid lies within -106..+85 m of the ellipsoid everywhere.
        c.section("autopilot", |c| {
            c.between(
                "geoid_height_m",
                self.autopilot.geoid_height_m,
                -110.0,
                90.0,
            );
        });
        c.section("controller", |c| {
            let k = &self.controller;
            c.between("rate_hz", k.rate_hz, 1.0, 1000.0);
            c.positive("position_gain_xy", k.position_gain_xy);
            c.positive("position_gain_z", k.position_gain_z);
            c.positive("velocity_gain_xy", k.velocity_gain_xy);
            c.non_negative("velocity_integral_xy", k.velocity_integral_xy);
            c.positive("velocity_gain_z", k.velocity_gain_z);
            c.non_negative("velocity_integral_z", k.velocity_integral_z);
            c.positive("max_speed_xy_m_s", k.max_speed_xy_m_s);
            c.positive("max_climb_m_s", k.max_climb_m_s);
            c.positive("max_descent_m_s", k.max_descent_m_s);
            c.between("max_tilt_rad", k.max_tilt_rad, 0.05, 1.4);
            c.between("min_thrust_fraction", k.min_thrust_fraction, 0.0, 0.9);
        });
    }
}

/// One tether: massless, tension only, a stiff damped spring when taut.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TetherConfig {
    pub length_m: f64,
    /// Axial stiffness when taut, N/m.
    pub stiffness_n_m: f64,
    /// Axial damping when taut, N/(m/s).
    pub damping_n_s_m: f64,
    /// Tension at which the line (or its weakest fitting) parts, N. The
    /// world ends a run as a failure there. A line that does not say gets
    /// the UAV's 3 kN, the weaker of the two.
    #[serde(default = "TetherConfig::uav_line_breaking_load_n")]
    pub breaking_load_n: f64,
}

impl TetherConfig {
    /// HMPE (Dyneema SK78) 12-strand braid: fibre tenacity 3.5 N/tex (DSM's
    /// SK78 data), density 975 kg/m^3, a braid's fibre fill near 0.5 of
    /// its circle, and 0.6 of the fibre's strength left after braiding and
    /// splicing (*assumed*, a usual construction efficiency): breaking load
    /// ~ 1000 N/mm^2 of the line's circle. Catalogues list 4 mm SK78 braids
    /// at 13-16 kN.
    const HMPE_BREAKING_N_PER_MM2: f64 = 0.6 * 3.5 * 0.5 * 0.975 * 1000.0;

    fn hmpe_breaking_load_n(diameter_mm: f64) -> f64 {
        Self::HMPE_BREAKING_N_PER_MM2 * std::f64::consts::FRAC_PI_4 * diameter_mm * diameter_mm
    }
    /// The boat's line: 4 mm HMPE braid, ~12.9 kN.
    pub fn usv_line_breaking_load_n() -> f64 {
        Self::hmpe_breaking_load_n(4.0)
    }
    /// The UAV's line: 2 mm HMPE braid (light enough to lift), ~3.2 kN.
    pub fn uav_line_breaking_load_n() -> f64 {
        Self::hmpe_breaking_load_n(2.0)
    }

    fn check(&self, c: &mut Checker) {
        c.between("length_m", self.length_m, 0.1, 100.0);
        c.positive("stiffness_n_m", self.stiffness_n_m);
        c.non_negative("damping_n_s_m", self.damping_n_s_m);
        c.positive("breaking_load_n", self.breaking_load_n);
    }
}

/// Both tethers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TethersConfig {
    /// Source: the paper, 4 m. Stiffness *assumed*: 100 kN/m stretches 1 cm
    /// under 1 kN (a 4 mm Dyneema line is stiffer still); damping *assumed*,
    /// a damping ratio near 0.3 against the object.
    pub usv: TetherConfig,
    /// Source: the paper, 5 m. Stiffness and damping *assumed* as for the USV's.
    pub uav: TetherConfig,
    /// A slip reel on the UAV's line (off by default).
    pub uav_reel: ReelConfig,
}

/// A slip reel at the object's end of the UAV's line: above its slip load
/// the line pays out (a reel's drag: a friction clutch), and below a
/// lighter pull a motor winds it back to its length. Modelled on an
/// electric fishing reel: Shimano's BeastMaster MD6000 gives a drag of up
/// to 43 kg (422 N), a practical winding force of 38 kg and winding at up
/// to 170 m/min (2.8 m/s) (fish.shimano.com, "ビーストマスターMD6000",
/// 2023); the settings below are within those ranges. Spool inertia is
/// neglected (the drag acts at once) and the reel's mass (over 1 kg) is
/// the object's to carry, which the model leaves out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReelConfig {
    /// Off until measured on the hits (`experiment hits`).
    pub enabled: bool,
    /// Tension at which the line pays out, N. *Chosen*: half the UAV's
    /// spare thrust (99.8 N - 3.5 kg g = 65 N), so the line never pulls
    /// harder than half of what the UAV can answer, and 6x the line's
    /// nominal tow tension (`mpc.tether_uav_nominal_tension_n`, 5 N).
    pub slip_load_n: f64,
    /// Winding back while the line pulls less than `retrieve_below_n`, m/s.
    pub retrieve_speed_m_s: f64,
    pub retrieve_below_n: f64,
    /// Line on the spool beyond the line's length, m; at its end the line
    /// holds as a fixed one.
    pub max_payout_m: f64,
}

impl Default for ReelConfig {
    fn default() -> Self {
        ReelConfig {
            enabled: false,
            slip_load_n: 32.0,
            retrieve_speed_m_s: 0.5,
            retrieve_below_n: 20.0,
            max_payout_m: 15.0,
        }
    }
}

impl ReelConfig {
    fn check(&self, c: &mut Checker) {
        c.between("slip_load_n", self.slip_load_n, 1.0, 10_000.0);
        c.between("retrieve_speed_m_s", self.retrieve_speed_m_s, 0.0, 3.0);
        c.between(
            "retrieve_below_n",
            self.retrieve_below_n,
            0.0,
            self.slip_load_n,
        );
        c.between("max_payout_m", self.max_payout_m, 0.0, 100.0);
    }
}

impl Default for TethersConfig {
    fn default() -> Self {
        TethersConfig {
            usv: TetherConfig {
                length_m: 4.0,
                stiffness_n_m: 100_000.0,
                damping_n_s_m: 500.0,
                breaking_load_n: TetherConfig::usv_line_breaking_load_n(),
            },
            uav: TetherConfig {
                length_m: 5.0,
                stiffness_n_m: 80_000.0,
                damping_n_s_m: 260.0,
                breaking_load_n: TetherConfig::uav_line_breaking_load_n(),
            },
            uav_reel: ReelConfig::default(),
        }
    }
}

impl TethersConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.section("usv", |c| self.usv.check(c));
        c.section("uav", |c| self.uav.check(c));
        c.section("uav_reel", |c| self.uav_reel.check(c));
    }
}
