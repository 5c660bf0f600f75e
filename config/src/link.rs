//! The UAV's MAVLink link: its URL grammar and the `[uav_link]` section.

use serde::{Deserialize, Serialize};

use crate::check::Checker;

/// Where the MAVLink link goes: `udpout:HOST:PORT` (a known peer),
/// `udpin:HOST:PORT` (a bound socket), `tcpout:HOST:PORT`, `serial:PATH:BAUD`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkUrl {
    UdpOut(String),
    UdpIn(String),
    TcpOut(String),
    Serial { path: String, baud: u32 },
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("link URL '{0}': expected udpout:HOST:PORT, udpin:HOST:PORT, tcpout:HOST:PORT or serial:PATH:BAUD")]
pub struct BadLinkUrl(pub String);

impl std::str::FromStr for LinkUrl {
    type Err = BadLinkUrl;
    fn from_str(s: &str) -> Result<Self, BadLinkUrl> {
        let bad = || BadLinkUrl(s.to_owned());
        let (scheme, rest) = s.split_once(':').ok_or_else(bad)?;
        let host_port = |r: &str| -> Result<String, BadLinkUrl> {
            let (h, p) = r.rsplit_once(':').ok_or_else(bad)?;
            if h.is_empty() || p.parse::<u16>().is_err() {
                return Err(bad());
            }
            Ok(r.to_owned())
        };
        match scheme {
            "udpout" | "udp" => Ok(LinkUrl::UdpOut(host_port(rest)?)),
            "udpin" => Ok(LinkUrl::UdpIn(host_port(rest)?)),
            "tcpout" | "tcp" => Ok(LinkUrl::TcpOut(host_port(rest)?)),
            "serial" => {
                let (path, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
                let baud = baud.parse::<u32>().map_err(|_| bad())?;
                if path.is_empty() || baud == 0 {
                    return Err(bad());
                }
                Ok(LinkUrl::Serial {
                    path: path.to_owned(),
                    baud,
                })
            }
            _ => Err(bad()),
        }
    }
}

impl std::fmt::Display for LinkUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkUrl::UdpOut(a) => write!(f, "udpout:{a}"),
            LinkUrl::UdpIn(a) => write!(f, "udpin:{a}"),
            LinkUrl::TcpOut(a) => write!(f, "tcpout:{a}"),
            LinkUrl::Serial { path, baud } => write!(f, "serial:{path}:{baud}"),
        }
    }
}

impl Serialize for LinkUrl {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for LinkUrl {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// What the commander does when the UAV is released (battery low).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReleaseAction {
    /// Stop commanding; PX4's own failsafe takes over.
    Nothing,
    Hold,
    Land,
    ReturnToLaunch,
}

/// The commander's MAVLink link to the UAV's PX4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UavLinkConfig {
    /// Default: PX4 SITL's offboard API port, bound (the vehicle sends
    /// there from 14580); a telemetry radio is `serial:/dev/ttyUSB0:57600`.
    pub url: LinkUrl,
    /// Our ids: an onboard computer (MAV_COMP_ID_ONBOARD_COMPUTER 191) of
    /// the vehicle's system, as PX4's companion computers are.
    pub system_id: u8,
    pub component_id: u8,
    /// Accept only a PX4 autopilot's heartbeat (else any vehicle's).
    pub require_px4: bool,
    /// No heartbeat for this long: the link is lost, s. PX4 sends 1 Hz:
    /// two missed and a half.
    pub heartbeat_timeout_s: f64,
    /// No LOCAL_POSITION_NED for this long: the link (or the estimate) is
    /// lost, s. PX4 streams it at 30 Hz or more on an onboard link: this
    /// is what notices a silent link quickly.
    pub position_timeout_s: f64,
    /// At start-up, a vehicle that has not answered in this long is an
    /// error, s.
    pub connect_timeout_s: f64,
    /// COMMAND_ACK wait, s, and retries (the confirmation counts up).
    pub command_timeout_s: f64,
    pub command_retries: u8,
    /// Arm after OFFBOARD is confirmed.
    pub arm: bool,
    /// Battery fraction under which the vehicle is released (PX4's
    /// BAT_LOW_THR is 0.15; we leave before it does).
    pub battery_min_fraction: f64,
    pub on_release: ReleaseAction,
    /// PX4's local origin as `[lat, lon, alt]` (degrees, m above mean sea
    /// level, as PX4 reports it); empty: taken from the vehicle
    /// (GPS_GLOBAL_ORIGIN, else HOME_POSITION less home's local position).
    pub origin: Vec<f64>,
    /// The geoid's height above the WGS-84 ellipsoid, m, for when the
    /// vehicle's GPS_RAW_INT carries no `alt_ellipsoid`: PX4's altitudes are
    /// above mean sea level, the datum's above the ellipsoid. Unset: PX4's
    /// GPS_RAW_INT is the only source, and its silence is an error.
    pub geoid_height_m: Option<f64>,
    /// MAVLink 2 signing key file (32 raw bytes or 64 hex digits); empty:
    /// unsigned.
    pub key_file: String,
    /// The stream rates asked of the vehicle (MAV_CMD_SET_MESSAGE_INTERVAL)
    /// when it is first heard, Hz. PX4's defaults are 30 (position) and
    /// 100 (attitude) on an onboard link but 1 and 15 in normal mode, a
    /// telemetry radio's usual setting (mavlink_main.cpp,
    /// `streams_mode_normal`): 1 Hz would trip `position_timeout_s`. 20 and
    /// 5 Hz with the 20 Hz setpoints use about half of a 57600-baud radio.
    pub position_rate_hz: f64,
    pub attitude_rate_hz: f64,
    /// PX4's parameters that decide what it does when the commander goes
    /// quiet (`mission::px4_params`): `set` writes the tethered values at
    /// start-up and logs each change; `check` refuses to start, naming each.
    pub px4_parameters: Px4ParamPolicy,
}

/// What the commander does with PX4 parameters unsafe for a tethered UAV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Px4ParamPolicy {
    #[default]
    Set,
    Check,
}

impl Default for UavLinkConfig {
    fn default() -> Self {
        UavLinkConfig {
            url: LinkUrl::UdpIn("0.0.0.0:14540".into()),
            system_id: 1,
            component_id: 191,
            require_px4: true,
            heartbeat_timeout_s: 2.5,
            position_timeout_s: 0.5,
            connect_timeout_s: 15.0,
            command_timeout_s: 0.5,
            command_retries: 3,
            arm: false,
            battery_min_fraction: 0.2,
            on_release: ReleaseAction::Nothing,
            origin: Vec::new(),
            geoid_height_m: None,
            key_file: String::new(),
            position_rate_hz: 20.0,
            attitude_rate_hz: 5.0,
            px4_parameters: Px4ParamPolicy::Set,
        }
    }
}

impl UavLinkConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.require(
            self.system_id > 0,
            "system_id",
            f64::from(self.system_id),
            "1..=255",
        );
        c.require(
            self.component_id > 0,
            "component_id",
            f64::from(self.component_id),
            "1..=255",
        );
        c.between("heartbeat_timeout_s", self.heartbeat_timeout_s, 1.1, 30.0);
        c.between("position_timeout_s", self.position_timeout_s, 0.05, 10.0);
        c.between("connect_timeout_s", self.connect_timeout_s, 0.5, 600.0);
        c.between("command_timeout_s", self.command_timeout_s, 0.05, 10.0);
        c.require(
            self.command_retries <= 10,
            "command_retries",
            f64::from(self.command_retries),
            "0..=10",
        );
        c.between("battery_min_fraction", self.battery_min_fraction, 0.0, 1.0);
        c.between("attitude_rate_hz", self.attitude_rate_hz, 0.1, 250.0);
        // Three positions at least within the position time-out.
        c.between(
            "position_rate_hz",
            self.position_rate_hz,
            3.0 / self.position_timeout_s.max(0.05),
            250.0,
        );
        if let Some(n) = self.geoid_height_m {
            c.between("geoid_height_m", n, -110.0, 90.0);
        }
        match self.origin.as_slice() {
            [] => {}
            [lat, lon] | [lat, lon, _] => {
                c.between("origin", *lat, -89.0, 89.0);
                c.between("origin", *lon, -180.0, 180.0);
            }
            _ => c.require(
                false,
                "origin",
                self.origin.len() as f64,
                "[] (from the vehicle), [lat, lon] or [lat, lon, alt]",
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_parse_print_and_say_what_is_allowed() {
        for (text, url) in [
            (
                "udpout:127.0.0.1:14540",
                LinkUrl::UdpOut("127.0.0.1:14540".into()),
            ),
            (
                "udpin:0.0.0.0:14540",
                LinkUrl::UdpIn("0.0.0.0:14540".into()),
            ),
            (
                "serial:/dev/ttyUSB0:57600",
                LinkUrl::Serial {
                    path: "/dev/ttyUSB0".into(),
                    baud: 57600,
                },
            ),
        ] {
            assert_eq!(text.parse::<LinkUrl>().unwrap(), url);
            assert_eq!(url.to_string(), text);
        }
        for bad in [
            "",
            "udpout:",
            "udpout:host",
            "udpout:host:99999",
            "serial:/dev/x",
            "ftp:a:1",
        ] {
            let e = bad.parse::<LinkUrl>().unwrap_err().to_string();
            assert!(e.contains("expected udpout:HOST:PORT"), "{bad}: {e}");
        }
    }
}
