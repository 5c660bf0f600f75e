//! The field world: how the simulated world differs from what the
//! controller assumes (`--world field`). The controller never sees these;
//! the simulator draws a world from them per seed (`sim_backend::field`).
//!
//! Every figure is set from physics or a source, not from a result; a
//! relative range `f` means the world's value is drawn uniformly in
//! nominal * [1 - f, 1 + f].

use serde::{Deserialize, Serialize};

use crate::check::Checker;
use crate::world::{UavEstimateConfig, WaveConfig, WaveSpectrum};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// The sea. Default: WMO sea state 2 ("smooth, wavelets", 0.1-0.5 m),
    /// Hs 0.4 m; Tp 3.5 s is Pierson-Moskowitz's peak for the 5 m/s wind
    /// (omega_p = 0.877 g / U), JONSWAP for a fetch-limited lake or bay. The
    /// waves travel with the wind, within the spread; their direction is
    /// drawn with the wind's.
    pub waves: WaveConfig,
    /// Current speed, m/s, in a direction drawn per seed. Source: the issue's
    /// 0.2 m/s, a slow river or tidal bay.
    pub current_m_s: f64,
    /// Mean wind speed, m/s, in a direction drawn per seed (Beaufort 3).
    pub wind_m_s: f64,
    /// Gusts, m/s (std per axis). *Assumed*: turbulence intensity 20 %
    /// near the surface.
    pub gust_std_m_s: f64,
    pub model_error: ModelErrorConfig,
    pub sensor_error: SensorErrorConfig,
    /// The UAV's estimate as PX4 on a standalone GNSS gives it.
    pub uav_estimate: UavEstimateConfig,
    pub start: StartConfig,
}

impl Default for FieldConfig {
    fn default() -> Self {
        FieldConfig {
            waves: WaveConfig {
                significant_height_m: 0.4,
                peak_period_s: 3.5,
                spectrum: WaveSpectrum::Jonswap,
                ..WaveConfig::default()
            },
            current_m_s: 0.2,
            wind_m_s: 5.0,
            gust_std_m_s: 1.0,
            model_error: ModelErrorConfig::default(),
            sensor_error: SensorErrorConfig::default(),
            uav_estimate: UavEstimateConfig::gnss(),
            start: StartConfig::default(),
        }
    }
}

/// How far the world's bodies are from the controller's nominal ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelErrorConfig {
    /// The object's mass and its drag (both coefficients), relative. The
    /// issue's +-20 %: a load of unknown fill, fouling.
    pub object_mass: f64,
    pub object_drag: f64,
    /// The boat's mass, yaw inertia and damping, relative: payload and fuel
    /// (+-20 % of 180 kg is a person), the damping fitted from trials.
    pub usv_mass: f64,
    pub usv_inertia: f64,
    pub usv_damping: f64,
    /// Both thrusters' gain, relative (+-10 %: VRX's curve is a fit to one
    /// motor), and their imbalance, relative, one up and one down.
    pub thrust_gain: f64,
    pub thrust_imbalance: f64,
    /// Each tether's length, m (+-5 cm: knots and stretch), and where the
    /// boat's is made fast along the hull, m.
    pub tether_length_m: f64,
    pub attachment_m: f64,
    /// The UAV's mass (payload, battery) and its maximum thrust (battery
    /// sag), relative.
    pub uav_mass: f64,
    pub uav_thrust: f64,
}

impl Default for ModelErrorConfig {
    fn default() -> Self {
        ModelErrorConfig {
            object_mass: 0.2,
            object_drag: 0.2,
            usv_mass: 0.2,
            usv_inertia: 0.2,
            usv_damping: 0.2,
            thrust_gain: 0.1,
            thrust_imbalance: 0.05,
            tether_length_m: 0.05,
            attachment_m: 0.05,
            uav_mass: 0.1,
            uav_thrust: 0.1,
        }
    }
}

/// The sensors' errors the estimators are not told of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorErrorConfig {
    /// GNSS and tracker latency, s, drawn in this range. Source: the issue,
    /// 100-200 ms for a receiver stamped on arrival.
    pub latency_s: [f64; 2],
    /// Gyro bias, rad/s: a MEMS gyro's in-run bias after calibration,
    /// ~0.1 deg/s (0.0017). *Assumed* from consumer IMU datasheets.
    pub gyro_bias_rad_s: f64,
    /// Heading bias, rad: a calibrated compass's residual deviation, ~1 deg.
    pub heading_bias_rad: f64,
    /// Error of the antenna's surveyed lever arm, m per axis.
    pub antenna_error_m: f64,
}

impl Default for SensorErrorConfig {
    fn default() -> Self {
        SensorErrorConfig {
            latency_s: [0.1, 0.2],
            gyro_bias_rad_s: 0.0017,
            heading_bias_rad: 0.0175,
            antenna_error_m: 0.05,
        }
    }
}

/// Where a field run starts: from rest, off the path, as the paper's runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartConfig {
    /// The object's distance from its reference, m, drawn in this range in
    /// a direction drawn per seed.
    pub object_offset_m: [f64; 2],
    /// The boat's heading off the path's, rad, drawn in +-this.
    pub heading_offset_rad: f64,
}

impl Default for StartConfig {
    fn default() -> Self {
        StartConfig {
            object_offset_m: [2.0, 4.0],
            heading_offset_rad: 45f64.to_radians(),
        }
    }
}

impl FieldConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.section("waves", |c| self.waves.check(c));
        c.between("current_m_s", self.current_m_s, 0.0, 3.0);
        c.between("wind_m_s", self.wind_m_s, 0.0, 30.0);
        c.between("gust_std_m_s", self.gust_std_m_s, 0.0, 20.0);
        c.section("model_error", |c| {
            let m = &self.model_error;
            for (name, v) in [
                ("object_mass", m.object_mass),
                ("object_drag", m.object_drag),
                ("usv_mass", m.usv_mass),
                ("usv_inertia", m.usv_inertia),
                ("usv_damping", m.usv_damping),
                ("thrust_gain", m.thrust_gain),
                ("thrust_imbalance", m.thrust_imbalance),
                ("uav_mass", m.uav_mass),
                ("uav_thrust", m.uav_thrust),
            ] {
                c.between(name, v, 0.0, 0.9);
            }
            c.between("tether_length_m", m.tether_length_m, 0.0, 1.0);
            c.between("attachment_m", m.attachment_m, 0.0, 1.0);
        });
        c.section("sensor_error", |c| {
            let s = &self.sensor_error;
            c.between("latency_s[0]", s.latency_s[0], 0.0, 1.0);
            c.between("latency_s[1]", s.latency_s[1], s.latency_s[0], 1.0);
            c.between("gyro_bias_rad_s", s.gyro_bias_rad_s, 0.0, 0.5);
            c.between("heading_bias_rad", s.heading_bias_rad, 0.0, 0.5);
            c.between("antenna_error_m", s.antenna_error_m, 0.0, 1.0);
        });
        let st = &self.start;
        c.section("start", |c| {
            c.between("object_offset_m[0]", st.object_offset_m[0], 0.0, 50.0);
            c.between(
                "object_offset_m[1]",
                st.object_offset_m[1],
                st.object_offset_m[0],
                50.0,
            );
            c.between("heading_offset_rad", st.heading_offset_rad, 0.0, 3.2);
        });
    }
}
