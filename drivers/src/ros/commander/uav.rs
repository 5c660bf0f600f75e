//! Team mode's UAV: the MAVLink link opened, the flight controller heard,
//! PX4's local origin placed in our ENU world, the first state read. Each
//! failure is an error naming the parameter to look at, never a hang.

use std::time::{Duration, Instant};

use geodesy::LocalDatum;
use hal::Uav as _;

use super::params::Params;
use crate::mavlink::{load_key, MavlinkConfig, MavlinkUav};
use crate::ros::node::{self, NodeError, WallClock};
use crate::ros::recording::RosRecord;

/// How long the vehicle has to report its origin once asked, s.
const ORIGIN_WAIT_S: f64 = 5.0;

fn bad(name: &str, why: impl Into<String>) -> NodeError {
    NodeError::Param {
        name: name.into(),
        why: why.into(),
    }
}

/// Polls `f` every 20 ms until it gives a value or `timeout_s` passes.
fn wait_for<T>(timeout_s: f64, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if t0.elapsed().as_secs_f64() > timeout_s || !node::running() {
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// What the commander says about where PX4's origin came from.
#[derive(Debug)]
pub struct Connected {
    pub uav: MavlinkUav,
    /// "parameter", "GPS_GLOBAL_ORIGIN" or "HOME_POSITION".
    pub origin_source: String,
}

/// `rec`: where the link's bytes are recorded, both ways.
pub fn connect(p: &Params, rec: Option<&RosRecord>) -> Result<Connected, NodeError> {
    let link = &p.uav_link;
    let mut c = MavlinkConfig::from_settings(link);
    c.tap = rec.map(|r| r.recorder().clone());
    if !link.key_file.is_empty() {
        let k = load_key(std::path::Path::new(&link.key_file))
            .map_err(|e| bad("~uav_key", e.to_string()))?;
        c.signing = Some((k, 1, true));
    }
    let uav = MavlinkUav::connect_with_clock(c, std::sync::Arc::new(WallClock))
        .map_err(|e| bad("~uav_link", format!("{}: {e}", link.url)))?;
    let timeout = link.connect_timeout_s;
    if wait_for(timeout, || uav.heard().then_some(())).is_none() {
        return Err(bad(
            "~uav_link",
            format!(
                "no flight controller answered on {} within {timeout} s (PX4 SITL sends from 14580 to 14540; a radio is serial:PATH:BAUD; with signing, are the keys the same?)",
                link.url
            ),
        ));
    }
    let datum = shared_datum(timeout)?;
    let placed = uav
        .place_origin(datum, p.uav_origin, ORIGIN_WAIT_S)
        .map_err(|e| {
            bad(
                "~uav_origin",
                format!("{e}; or give PX4's origin as [lat, lon, alt above mean sea level]"),
            )
        })?;
    let o = placed.from.amsl;
    tracing::info!(
        source = placed.from.source,
        latitude = o.latitude_deg,
        longitude = o.longitude_deg,
        altitude_amsl = o.altitude_amsl_m,
        geoid_height = placed.geoid_height_m,
        geoid_source = placed.geoid_source,
        enu = ?placed.origin.enu.to_array(),
        "PX4 local origin placed"
    );
    let mut uav = uav;
    let first = wait_for(timeout, || uav.state().ok());
    if first.is_none() {
        return Err(bad(
            "~uav_link",
            format!(
                "the flight controller on {} sent no LOCAL_POSITION_NED within {timeout} s",
                link.url
            ),
        ));
    }
    mission::px4_params::prepare(&mut uav, link.px4_parameters)
        .map_err(|e| bad("~px4_parameters", e.to_string()))?;
    Ok(Connected {
        uav,
        origin_source: placed.from.source.into(),
    })
}

/// The datum every node agrees on (`~datum`, else `/tether_team/datum`,
/// which the vessel publishes from its first fix).
fn shared_datum(timeout_s: f64) -> Result<LocalDatum, NodeError> {
    let mut last_err = None;
    let d = wait_for(timeout_s, || match node::datum() {
        Ok(d) => d.and_then(LocalDatum::new),
        Err(e) => {
            last_err = Some(e.to_string());
            None
        }
    });
    d.ok_or_else(|| {
        bad(
            "~datum",
            last_err.unwrap_or_else(|| {
                format!("no datum within {timeout_s} s: set ~datum or start the vessel (it publishes {})", node::SHARED_DATUM)
            }),
        )
    })
}
