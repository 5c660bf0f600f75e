//! Physics constants, environment, sensors and the simulator's own settings.

use serde::{Deserialize, Serialize};

use crate::check::Checker;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Standard gravity, m/s^2.
    pub gravity_m_s2: f64,
    /// Source: VRX, 997.8 kg/m^3.
    pub water_density_kg_m3: f64,
    /// ISA sea level, 1.225 kg/m^3.
    pub air_density_kg_m3: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            gravity_m_s2: 9.81,
            water_density_kg_m3: 997.8,
            air_density_kg_m3: 1.225,
        }
    }
}

impl PhysicsConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.between("gravity_m_s2", self.gravity_m_s2, 0.1, 30.0);
        c.between(
            "water_density_kg_m3",
            self.water_density_kg_m3,
            500.0,
            2000.0,
        );
        c.between("air_density_kg_m3", self.air_density_kg_m3, 0.0, 5.0);
    }
}

/// Water current and wind. Gusts are a first-order random process on top of
/// the mean wind, as in VRX's wind plugin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvironmentConfig {
    /// Uniform current, m/s, ENU (east, north).
    pub current_m_s: [f64; 2],
    /// Mean wind, m/s, ENU (east, north).
    pub wind_m_s: [f64; 2],
    /// Standard deviation of the gust speed on each horizontal axis, m/s.
    pub gust_std_m_s: f64,
    /// Correlation time of the gusts, s. Source: VRX wind plugin time constant, 2 s.
    pub gust_time_constant_s: f64,
    /// Waves; none by default (significant height 0).
    pub waves: WaveConfig,
}

/// Which standard wave spectrum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaveSpectrum {
    /// Pierson-Moskowitz: a fully developed sea (JONSWAP with gamma 1).
    PiersonMoskowitz,
    /// JONSWAP: a fetch-limited sea, its peak sharpened by `peak_enhancement`.
    Jonswap,
}

/// A long-crested-ish irregular sea: linear (Airy) deep-water waves summed
/// from components of a standard spectrum with random phases, as VRX's
/// wavefield sums Gerstner components of a Pierson-Moskowitz spectrum from
/// its gain, period and direction (`WavefieldModelProperties`). Spectrum
/// forms from DNV-RP-C205 (2019) section 3.5.5 (JONSWAP in terms of Hs and
/// Tp, sigma 0.07 / 0.09).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaveConfig {
    /// Significant height Hs = 4 sqrt(m0), m; 0: no waves.
    pub significant_height_m: f64,
    /// Peak period Tp, s.
    pub peak_period_s: f64,
    /// Direction the waves travel towards, rad ENU (from east, anticlockwise).
    pub direction_rad: f64,
    pub spectrum: WaveSpectrum,
    /// JONSWAP's gamma. Source: DNV-RP-C205, 3.3 for the mean JONSWAP sea.
    pub peak_enhancement: f64,
    /// Half-width of the spread of the components' directions, rad
    /// (short-crested sea). *Assumed*: 30 degrees.
    pub spread_rad: f64,
    /// Number of components summed. 40 keeps the record from repeating
    /// for the length of a mission (random frequencies within each band).
    pub components: usize,
    /// The boat's mean (second-order) drift force: rho g Hs^2 / 16 times
    /// the hull's length across the waves times this reflection
    /// coefficient R^2 (Faltinsen 1990, ch. 5, wall-sided body). *Assumed*
    /// 0.05: waves of 10-30 m pass a 0.5 m-wide twin hull mostly unreflected.
    pub drift_coefficient: f64,
}

impl Default for WaveConfig {
    fn default() -> Self {
        WaveConfig {
            significant_height_m: 0.0,
            peak_period_s: 3.5,
            direction_rad: 0.0,
            spectrum: WaveSpectrum::Jonswap,
            peak_enhancement: 3.3,
            spread_rad: 30f64.to_radians(),
            components: 40,
            drift_coefficient: 0.05,
        }
    }
}

impl WaveConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.between("significant_height_m", self.significant_height_m, 0.0, 5.0);
        c.between("peak_period_s", self.peak_period_s, 1.0, 25.0);
        c.between("direction_rad", self.direction_rad, -10.0, 10.0);
        c.between("peak_enhancement", self.peak_enhancement, 1.0, 10.0);
        c.between("spread_rad", self.spread_rad, 0.0, 1.6);
        c.between("components", self.components as f64, 1.0, 500.0);
        c.between("drift_coefficient", self.drift_coefficient, 0.0, 1.0);
    }
}

impl Default for EnvironmentConfig {
    fn default() -> Self {
        EnvironmentConfig {
            current_m_s: [0.0, 0.0],
            wind_m_s: [0.0, 0.0],
            gust_std_m_s: 0.0,
            gust_time_constant_s: 2.0,
            waves: WaveConfig::default(),
        }
    }
}

impl EnvironmentConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.between("current_m_s[0]", self.current_m_s[0], -5.0, 5.0);
        c.between("current_m_s[1]", self.current_m_s[1], -5.0, 5.0);
        c.between("wind_m_s[0]", self.wind_m_s[0], -40.0, 40.0);
        c.between("wind_m_s[1]", self.wind_m_s[1], -40.0, 40.0);
        c.between("gust_std_m_s", self.gust_std_m_s, 0.0, 20.0);
        c.between(
            "gust_time_constant_s",
            self.gust_time_constant_s,
            0.01,
            600.0,
        );
        c.section("waves", |c| self.waves.check(c));
    }
}

/// The local ENU frame's origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatumConfig {
    /// Source: VRX sydney_regatta world origin, -33.724223.
    pub latitude_deg: f64,
    /// Source: VRX sydney_regatta world origin, 150.679736.
    pub longitude_deg: f64,
    pub altitude_m: f64,
}

impl Default for DatumConfig {
    fn default() -> Self {
        DatumConfig {
            latitude_deg: -33.724223,
            longitude_deg: 150.679736,
            altitude_m: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssConfig {
    /// Source: VRX `/wamv/sensors/gps/gps/fix`, 15 Hz.
    pub rate_hz: f64,
    /// Horizontal noise per axis, m. *Assumed*: a plain single-band receiver.
    pub horizontal_std_m: f64,
    /// Vertical noise, m. *Assumed*.
    pub vertical_std_m: f64,
    /// Chance that a fix is lost, per fix.
    pub dropout_probability: f64,
    pub datum: DatumConfig,
    /// The antenna's position on the hull, m, body (forward, left) from the
    /// boat's reference point; the estimator takes it out of each fix.
    pub antenna_m: [f64; 2],
    /// Age of the position a fix reports when it is stamped, s (a driver
    /// stamping on arrival, as nmea_navsat_driver does). The simulated
    /// receiver's; the estimator does not know it.
    pub latency_s: f64,
}

impl Default for GnssConfig {
    fn default() -> Self {
        GnssConfig {
            rate_hz: 15.0,
            horizontal_std_m: 0.3,
            vertical_std_m: 0.5,
            dropout_probability: 0.0,
            datum: DatumConfig::default(),
            antenna_m: [0.0, 0.0],
            latency_s: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Source: VRX `/wamv/sensors/imu/imu/data`, 15 Hz.
    pub rate_hz: f64,
    /// Gyro noise, rad/s. *Assumed*: MEMS grade.
    pub gyro_std_rad_s: f64,
    /// Accelerometer noise, m/s^2. *Assumed*: MEMS grade.
    pub accel_std_m_s2: f64,
    /// Orientation noise per axis, rad (an AHRS with a compass). *Assumed*.
    pub orientation_std_rad: f64,
    pub dropout_probability: f64,
    /// Constant error of the yaw rate, rad/s, and of the heading, rad (a
    /// compass's residual deviation): the simulated sensor's, unknown to the
    /// estimator.
    pub gyro_bias_rad_s: f64,
    pub heading_bias_rad: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        ImuConfig {
            rate_hz: 15.0,
            gyro_std_rad_s: 0.002,
            accel_std_m_s2: 0.02,
            orientation_std_rad: 0.01,
            dropout_probability: 0.0,
            gyro_bias_rad_s: 0.0,
            heading_bias_rad: 0.0,
        }
    }
}

/// The object tracker (the object's own GNSS or a camera).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// *Assumed*: 10 Hz, the MPC's rate.
    pub rate_hz: f64,
    /// Position noise per axis, m. *Assumed*.
    pub position_std_m: f64,
    /// Velocity noise per axis, m/s; 0: no velocity reported. *Assumed*: a
    /// GNSS receiver on the object reports Doppler velocity to ~0.05 m/s.
    pub velocity_std_m_s: f64,
    pub dropout_probability: f64,
    /// Age of what a fix reports when it is stamped, s (as the GNSS's).
    pub latency_s: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            rate_hz: 10.0,
            position_std_m: 0.05,
            velocity_std_m_s: 0.05,
            dropout_probability: 0.0,
            latency_s: 0.0,
        }
    }
}

/// The UAV's own state estimate as its autopilot reports it (PX4's EKF2
/// output in LOCAL_POSITION_NED): the truth some time ago, plus a slowly
/// wandering bias (first-order Gauss-Markov) and white noise. The simulated
/// UAV, in process or behind MAVLink, reports this one estimate.
///
/// Two presets: [`UavEstimateConfig::rtk`] (the default: centimetres, an RTK
/// receiver such as u-blox ZED-F9P, 0.01 m + 1 ppm CEP) and
/// [`UavEstimateConfig::gnss`] (decimetres of wander: a standalone receiver
/// such as u-blox M9N, ~1.5 m CEP absolute, whose EKF output drifts slowly
/// rather than jumps). The figures are *assumed* from those datasheets and
/// PX4's EKF2 tuning guide (EKF2_GPS_P_NOISE 0.5 m, output predictor
/// latency of tens of milliseconds); [`UavEstimateConfig::exact`] is the
/// truth itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavEstimateConfig {
    /// Rate of the estimate, Hz (PX4 streams LOCAL_POSITION_NED at 30 Hz on
    /// an onboard link by default and up to 50 Hz and more when asked).
    pub rate_hz: f64,
    /// Age of the truth the estimate reports, s.
    pub delay_s: f64,
    /// White noise per horizontal axis, m, and vertical, m.
    pub position_noise_std_m: [f64; 2],
    /// Steady-state spread of the slow bias, horizontal and vertical, m.
    pub position_bias_std_m: [f64; 2],
    /// Correlation time of the bias, s.
    pub bias_time_constant_s: f64,
    /// White noise per axis of the velocity, m/s.
    pub velocity_noise_std_m_s: f64,
    /// 0: the height comes from GNSS (and baro) like the rest. Else a
    /// downward rangefinder gives it, with this noise, m: the range to the
    /// water under the UAV, waves and all, and none of the GNSS's vertical
    /// bias. PX4 uses one so below EKF2_RNG_A_HMAX (5 m) when slow (range
    /// aid, docs.px4.io "Terrain Following/Holding & Range Aid"), or always
    /// with EKF2_HGT_REF = range.
    pub rangefinder_std_m: f64,
}

impl UavEstimateConfig {
    /// RTK: centimetres.
    pub fn rtk() -> Self {
        UavEstimateConfig {
            rate_hz: 50.0,
            delay_s: 0.03,
            position_noise_std_m: [0.005, 0.01],
            position_bias_std_m: [0.015, 0.03],
            bias_time_constant_s: 120.0,
            velocity_noise_std_m_s: 0.02,
            rangefinder_std_m: 0.0,
        }
    }

    /// RTK across, a downward rangefinder for the height: a lidar of the
    /// Benewake TFmini Plus / LightWare class, centimetres of noise over a
    /// rippled surface (*assumed* from their datasheets' +-5 cm at short
    /// range, taken as 2 sigma).
    pub fn rtk_rangefinder() -> Self {
        UavEstimateConfig {
            rangefinder_std_m: 0.025,
            ..UavEstimateConfig::rtk()
        }
    }

    /// A standalone GNSS receiver: decimetres of slow wander.
    pub fn gnss() -> Self {
        UavEstimateConfig {
            rate_hz: 50.0,
            delay_s: 0.05,
            position_noise_std_m: [0.03, 0.05],
            position_bias_std_m: [0.3, 0.4],
            bias_time_constant_s: 60.0,
            velocity_noise_std_m_s: 0.05,
            rangefinder_std_m: 0.0,
        }
    }

    /// The truth, now (controls on ground truth).
    pub fn exact() -> Self {
        UavEstimateConfig {
            rate_hz: 50.0,
            delay_s: 0.0,
            position_noise_std_m: [0.0; 2],
            position_bias_std_m: [0.0; 2],
            bias_time_constant_s: 60.0,
            velocity_noise_std_m_s: 0.0,
            rangefinder_std_m: 0.0,
        }
    }

    /// No error and no delay: the estimate is the truth at every read.
    pub fn is_exact(&self) -> bool {
        self.delay_s == 0.0
            && self.position_noise_std_m == [0.0; 2]
            && self.position_bias_std_m == [0.0; 2]
            && self.velocity_noise_std_m_s == 0.0
            && self.rangefinder_std_m == 0.0
    }
}

impl UavEstimateConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let u = self;
        c.between("rate_hz", u.rate_hz, 1.0, 1000.0);
        c.between("delay_s", u.delay_s, 0.0, 1.0);
        for v in u.position_noise_std_m {
            c.between("position_noise_std_m", v, 0.0, 10.0);
        }
        for v in u.position_bias_std_m {
            c.between("position_bias_std_m", v, 0.0, 10.0);
        }
        c.between("bias_time_constant_s", u.bias_time_constant_s, 0.1, 1e5);
        c.between(
            "velocity_noise_std_m_s",
            u.velocity_noise_std_m_s,
            0.0,
            10.0,
        );
        c.between("rangefinder_std_m", u.rangefinder_std_m, 0.0, 1.0);
    }
}

impl Default for UavEstimateConfig {
    fn default() -> Self {
        UavEstimateConfig::rtk()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    pub gnss: GnssConfig,
    pub imu: ImuConfig,
    pub tracker: TrackerConfig,
    pub uav_estimate: UavEstimateConfig,
}

impl SensorsConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.section("gnss", |c| {
            let g = &self.gnss;
            c.between("rate_hz", g.rate_hz, 0.1, 1000.0);
            c.non_negative("horizontal_std_m", g.horizontal_std_m);
            c.non_negative("vertical_std_m", g.vertical_std_m);
            c.between("dropout_probability", g.dropout_probability, 0.0, 1.0);
            c.between("antenna_m[0]", g.antenna_m[0], -20.0, 20.0);
            c.between("antenna_m[1]", g.antenna_m[1], -20.0, 20.0);
            c.between("latency_s", g.latency_s, 0.0, 1.0);
            c.section("datum", |c| {
                c.between("latitude_deg", g.datum.latitude_deg, -89.0, 89.0);
                c.between("longitude_deg", g.datum.longitude_deg, -180.0, 180.0);
                c.between("altitude_m", g.datum.altitude_m, -500.0, 9000.0);
            });
        });
        c.section("imu", |c| {
            let i = &self.imu;
            c.between("rate_hz", i.rate_hz, 0.1, 2000.0);
            c.non_negative("gyro_std_rad_s", i.gyro_std_rad_s);
            c.non_negative("accel_std_m_s2", i.accel_std_m_s2);
            c.non_negative("orientation_std_rad", i.orientation_std_rad);
            c.between("dropout_probability", i.dropout_probability, 0.0, 1.0);
            c.between("gyro_bias_rad_s", i.gyro_bias_rad_s, -1.0, 1.0);
            c.between("heading_bias_rad", i.heading_bias_rad, -1.0, 1.0);
        });
        c.section("tracker", |c| {
            let t = &self.tracker;
            c.between("rate_hz", t.rate_hz, 0.1, 1000.0);
            c.non_negative("position_std_m", t.position_std_m);
            c.non_negative("velocity_std_m_s", t.velocity_std_m_s);
            c.between("dropout_probability", t.dropout_probability, 0.0, 1.0);
            c.between("latency_s", t.latency_s, 0.0, 1.0);
        });
        c.section("uav_estimate", |c| self.uav_estimate.check(c));
    }
}

/// The simulator's own settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Physics step, s (fixed-step RK4). Must divide 10 ms so that the 100 Hz
    /// controllers see whole steps. 5 ms resolves the stiffest tether mode
    /// (~180 rad/s) to centimetres (docs/tuning.md).
    pub physics_step_s: f64,
    /// Seed of every random process (gusts, sensor noise, dropouts).
    pub seed: u64,
    /// What each thruster delivers as a fraction of its curve (port,
    /// starboard): a fouled or worn propeller. The world's alone; the
    /// controller inverts the nominal curve.
    pub thrust_gain: [f64; 2],
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            physics_step_s: 0.005,
            seed: 0,
            thrust_gain: [1.0, 1.0],
        }
    }
}

impl SimConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.between("physics_step_s", self.physics_step_s, 1e-5, 0.01);
        c.between("thrust_gain[0]", self.thrust_gain[0], 0.0, 2.0);
        c.between("thrust_gain[1]", self.thrust_gain[1], 0.0, 2.0);
        let per_10ms = 0.01 / self.physics_step_s;
        c.require(
            (per_10ms - per_10ms.round()).abs() < 1e-9,
            "physics_step_s",
            self.physics_step_s,
            "a divisor of 0.01 s (0.001, 0.002, 0.0025, 0.005, 0.01...)",
        );
    }
}
