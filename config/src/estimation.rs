//! What the estimators take of the sensors' stamps (`[estimation]`): the
//! controller's own figures, from the receivers' datasheets; the simulated
//! sensors' latencies are the world's (`sensors`, `field.sensor_errors`).

use serde::{Deserialize, Serialize};

use crate::Checker;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimationConfig {
    /// How old the vessel's GNSS fix is at its stamp, s: a driver stamping
    /// on arrival (nmea_navsat_driver) leaves the receiver's latency in it;
    /// 0 when the stamp is the measurement's own. The estimator folds the
    /// fix in this much earlier and predicts to now. Default: the middle of
    /// an RTK receiver's 20-50 ms on a fast serial link (u-blox F9P; the
    /// harbour's sensors, `SensorErrorConfig::rtk`).
    pub gnss_latency_s: f64,
    /// The same for the object's tracker (an RTK receiver on the object).
    pub tracker_latency_s: f64,
    /// How old the UAV's state is at its stamp, s: PX4's estimate's own
    /// lag. The MAVLink driver stamps LOCAL_POSITION_NED with when PX4 made
    /// it (its `time_boot_ms` through TIMESYNC's clock offset), so the
    /// radio's delay is in the age since the stamp; the commander moves
    /// the state on at its velocity over both. *Assumed*: tens of ms, the
    /// class of the fixes' latency.
    pub uav_latency_s: f64,
}

impl Default for EstimationConfig {
    fn default() -> Self {
        EstimationConfig {
            gnss_latency_s: 0.035,
            tracker_latency_s: 0.035,
            uav_latency_s: 0.03,
        }
    }
}

impl EstimationConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.between("gnss_latency_s", self.gnss_latency_s, 0.0, 1.0);
        c.between("tracker_latency_s", self.tracker_latency_s, 0.0, 1.0);
        c.between("uav_latency_s", self.uav_latency_s, 0.0, 1.0);
    }
}
