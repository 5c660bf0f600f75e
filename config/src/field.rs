//! The field world: how the simulated world differs from what the
//! controller assumes (`--world field`). The controller never sees these;
//! the simulator draws a world from them per seed (`sim_backend::field`).
//!
//! Two presets: `FieldConfig::harbour` (`[field]`, `--world field`) and
//! `FieldConfig::rough` (`[field_rough]`, `--world field-rough`). Every
//! figure is set from physics or a source, not from a result; a relative
//! range `f` means the world's value is drawn uniformly in
//! nominal * [1 - f, 1 + f].

use serde::{Deserialize, Serialize};

use crate::check::Checker;
use crate::world::{UavEstimateConfig, WaveConfig, WaveSpectrum};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// The sea. The waves travel with the wind, within the spread; their
    /// direction is drawn with the wind's.
    pub waves: WaveConfig,
    /// Current speed, m/s, in a direction drawn per seed.
    pub current_m_s: f64,
    /// Mean wind speed, m/s, in a direction drawn per seed.
    pub wind_m_s: f64,
    /// Gusts, m/s (std per axis).
    pub gust_std_m_s: f64,
    pub model_error: ModelErrorConfig,
    pub sensor_error: SensorErrorConfig,
    /// The sensors the world's boat and object carry.
    pub sensors: FieldSensorsConfig,
    /// The UAV's estimate as its PX4 gives it.
    pub uav_estimate: UavEstimateConfig,
    pub start: StartConfig,
}

/// The `field` preset's place: a harbour basin or a lake.
pub const HARBOUR_FETCH_M: f64 = 2000.0;
/// Beaufort 3 ("gentle breeze", 3.4-5.4 m/s) at its top, both presets.
pub const FIELD_WIND_M_S: f64 = 5.0;

/// Fetch-limited deep-water waves from the JONSWAP growth relations
/// (Hasselmann et al. 1973, as the Shore Protection Manual 1984 eqs. 3-33
/// and 3-34 give them): g Hs / U^2 = 1.6e-3 (g F / U^2)^(1/2) and
/// g Tp / U = 0.286 (g F / U^2)^(1/3), capped at the fully developed sea
/// (0.2433 and 8.134). Returns (Hs m, Tp s) for wind `u_m_s` over `fetch_m`.
pub fn fetch_limited_sea(u_m_s: f64, fetch_m: f64) -> (f64, f64) {
    const G: f64 = 9.81;
    let x = G * fetch_m / (u_m_s * u_m_s);
    let hs = (1.6e-3 * x.sqrt()).min(0.2433) * u_m_s * u_m_s / G;
    let tp = (0.286 * x.cbrt()).min(8.134) * u_m_s / G;
    (hs, tp)
}

/// Turbulence intensity near the ground or water, I_v = 1 / ln(z / z0),
/// below z_min at z_min (EN 1991-1-4:2005 eq. 4.7, k_I = c_0 = 1; z0 and
/// z_min by terrain category, Table 4.1).
pub fn turbulence_intensity(z_m: f64, z0_m: f64, z_min_m: f64) -> f64 {
    1.0 / (z_m.max(z_min_m) / z0_m).ln()
}

impl Default for FieldConfig {
    fn default() -> Self {
        FieldConfig::harbour()
    }
}

impl FieldConfig {
    /// `--world field`: a harbour or lake with 2 km of fetch, and the sensor
    /// suite a team of this kind flies there: RTK on the boat, the object
    /// and the UAV, the UAV's height from a downward rangefinder.
    pub fn harbour() -> Self {
        let (hs, tp) = fetch_limited_sea(FIELD_WIND_M_S, HARBOUR_FETCH_M);
        // EN 1991-1-4 category I (lakes; z0 0.01 m, z_min 1 m): the object
        // and the boat are under z_min.
        let gusts = turbulence_intensity(1.0, 0.01, 1.0) * FIELD_WIND_M_S;
        FieldConfig {
            waves: WaveConfig {
                significant_height_m: hs,
                peak_period_s: tp,
                spectrum: WaveSpectrum::Jonswap,
                ..WaveConfig::default()
            },
            // The wind's surface drift, ~3 % of the wind speed (Wu 1983,
            // J. Phys. Oceanogr. 13, "Sea-surface drift currents induced by
            // wind and waves"); no tide in a basin.
            current_m_s: 0.03 * FIELD_WIND_M_S,
            wind_m_s: FIELD_WIND_M_S,
            gust_std_m_s: gusts,
            model_error: ModelErrorConfig::default(),
            sensor_error: SensorErrorConfig::rtk(),
            sensors: FieldSensorsConfig::rtk(),
            uav_estimate: UavEstimateConfig::rtk_rangefinder(),
            start: StartConfig::default(),
        }
    }

    /// `--world field-rough`, the stress case: WMO sea state 2 ("smooth,
    /// wavelets", 0.1-0.5 m) in open water, Hs 0.4 m at Tp 3.5 s
    /// (Pierson-Moskowitz's peak for the 5 m/s wind, omega_p = 0.877 g / U,
    /// reached with ~25-30 km of fetch by `fetch_limited_sea`), plain
    /// receivers on the boat and a standalone GNSS on the UAV. Kept as the
    /// field world was when the shipped defaults were tuned on it.
    pub fn rough() -> Self {
        FieldConfig {
            waves: WaveConfig {
                significant_height_m: 0.4,
                peak_period_s: 3.5,
                spectrum: WaveSpectrum::Jonswap,
                ..WaveConfig::default()
            },
            // The wind's drift (3 %, 0.15 m/s, Wu 1983) and a weak tidal
            // stream of open water.
            current_m_s: 0.2,
            wind_m_s: FIELD_WIND_M_S,
            // EN 1991-1-4 eq. 4.7 over the sea (category 0, z0 0.003 m) or
            // a lake (I, 0.01 m) at z_min 1 m: I_v 0.17-0.22, 0.86-1.09 m/s.
            gust_std_m_s: 1.0,
            model_error: ModelErrorConfig::default(),
            sensor_error: SensorErrorConfig::default(),
            sensors: FieldSensorsConfig::default(),
            uav_estimate: UavEstimateConfig::gnss(),
            start: StartConfig::default(),
        }
    }
}

/// The world's boat GNSS and object tracker, as the receivers give them
/// (each fix reports this accuracy as its covariance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldSensorsConfig {
    /// The boat's GNSS noise, horizontal per axis and vertical, m.
    pub gnss_std_m: [f64; 2],
    /// The object tracker's position noise per axis, m, and velocity, m/s.
    pub tracker_std_m: f64,
    pub tracker_velocity_std_m_s: f64,
}

impl Default for FieldSensorsConfig {
    /// The nominal world's (`config::GnssConfig`, `TrackerConfig`): a plain
    /// single-band receiver on the boat, a 5 cm tracker.
    fn default() -> Self {
        FieldSensorsConfig {
            gnss_std_m: [0.3, 0.5],
            tracker_std_m: 0.05,
            tracker_velocity_std_m_s: 0.05,
        }
    }
}

impl FieldSensorsConfig {
    /// RTK receivers of the u-blox ZED-F9P class on the boat and on the
    /// object: 0.01 m + 1 ppm CEP horizontal (datasheet), 0.01 m per axis
    /// (CEP / 1.18, plus a kilometre's baseline); twice that vertically;
    /// velocity 0.05 m/s (datasheet).
    pub fn rtk() -> Self {
        FieldSensorsConfig {
            gnss_std_m: [0.01, 0.02],
            tracker_std_m: 0.01,
            tracker_velocity_std_m_s: 0.05,
        }
    }
}

/// How far the world's bodies are from the controller's nominal ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelErrorConfig {
    /// The object's mass and its drag (both coefficients), relative.
    /// *Assumed* +-20 %: a load of unknown fill, fouling; no trials yet.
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
    /// GNSS and tracker latency, s, drawn in this range: the age of a fix
    /// when its driver stamps it on arrival (nmea_navsat_driver does). A
    /// plain receiver's NMEA at 9600-38400 baud and 5-10 Hz arrives 100-200
    /// ms late (a GGA+RMC burst of ~150 B takes 40-160 ms on the wire, after
    /// the solution's own latency).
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

impl SensorErrorConfig {
    /// RTK receivers on a fast serial link (UBX at 115200 baud or USB):
    /// 20-50 ms from measurement to stamp (*assumed*: u-blox quotes the
    /// F9P's RTK solution latency in tens of ms; ~100 B of NAV-PVT take
    /// 9 ms at 115200 baud).
    pub fn rtk() -> Self {
        SensorErrorConfig {
            latency_s: [0.02, 0.05],
            ..SensorErrorConfig::default()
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
        c.section("sensors", |c| {
            let s = &self.sensors;
            c.between("gnss_std_m[0]", s.gnss_std_m[0], 0.0, 10.0);
            c.between("gnss_std_m[1]", s.gnss_std_m[1], 0.0, 10.0);
            c.between("tracker_std_m", s.tracker_std_m, 0.0, 10.0);
            c.between(
                "tracker_velocity_std_m_s",
                s.tracker_velocity_std_m_s,
                0.0,
                10.0,
            );
        });
        c.section("uav_estimate", |c| self.uav_estimate.check(c));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The growth relations against their own published figures: 1 km and
    /// 5 km of fetch at 5 m/s give the lake's 0.08 m / 1.1 s and 0.18 m /
    /// 1.8 s; ~28 km the open water's 0.4 m; a long fetch stops growing at
    /// the fully developed sea.
    #[test]
    fn fetch_limited_waves_grow_with_the_fetch_as_jonswap_says() {
        let (h1, t1) = fetch_limited_sea(5.0, 1000.0);
        assert!(
            (h1 - 0.081).abs() < 0.002 && (t1 - 1.07).abs() < 0.02,
            "{h1} {t1}"
        );
        let (h5, t5) = fetch_limited_sea(5.0, 5000.0);
        assert!(
            (h5 - 0.181).abs() < 0.003 && (t5 - 1.83).abs() < 0.03,
            "{h5} {t5}"
        );
        let (h28, _) = fetch_limited_sea(5.0, 28_000.0);
        assert!((h28 - 0.43).abs() < 0.02, "{h28}");
        let (hd, td) = fetch_limited_sea(5.0, 1e9);
        assert!((hd - 0.2433 * 25.0 / 9.81).abs() < 1e-9, "{hd}");
        assert!((td - 8.134 * 5.0 / 9.81).abs() < 1e-9, "{td}");
    }

    #[test]
    fn the_presets_are_valid_and_say_where_they_are() {
        let h = FieldConfig::harbour();
        let (hs, tp) = fetch_limited_sea(FIELD_WIND_M_S, HARBOUR_FETCH_M);
        assert_eq!(h.waves.significant_height_m, hs);
        assert!(
            (0.1..0.13).contains(&hs) && (1.2..1.5).contains(&tp),
            "{hs} {tp}"
        );
        // EN 1991-1-4: I_v = 1 / ln(1 / 0.01) at a lake's z_min.
        assert!((h.gust_std_m_s - 5.0 / 100f64.ln()).abs() < 1e-12);
        assert!(h.uav_estimate.rangefinder_std_m > 0.0);
        let r = FieldConfig::rough();
        assert_eq!(r.waves.significant_height_m, 0.4);
        assert_eq!(r.uav_estimate, UavEstimateConfig::gnss());
        for (name, f) in [("harbour", h), ("rough", r)] {
            let mut c = Checker::default();
            f.check(&mut c);
            assert!(c.problems.is_empty(), "{name}: {:?}", c.problems);
        }
    }
}
