//! The commander core's record: each thing the core took in, in the order
//! it took it (a cycle's time, the object's fixes, a request, the vessel's
//! odometry, every call on the UAV and its answer), on one channel of
//! `commander_node.mcap` as JSON with a schema made from these types; and
//! the reading of it back for `replay`. The ROS messages the node heard
//! are recorded beside it as they came (ROS 1); these are what the core
//! consumed of them, at the cut where the core starts.

use std::collections::BTreeMap;

use hal::{EnuPoint, EnuVector, ErrorKind, ObjectFix, Timestamp, UavLink, UavMode};
use hal::{UavSetpoint, UavState, UsvState};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::ros::convert::Odom;
use crate::ros::recording::RosRecord;

pub const NODE: &str = "commander_node";
/// The core's inputs, in order (JSON, schema `tether_team/CommanderCore`).
pub const CORE: &str = "/tether_team/commander_node/core";
const SCHEMA_NAME: &str = "tether_team/CommanderCore";

/// One thing the core took in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "item", rename_all = "snake_case")]
pub enum CoreItem {
    /// A cycle began at this time of the node's clock.
    Cycle {
        now_ns: u64,
    },
    Fix {
        fix: FixRecord,
    },
    /// `start` or `stop`, as the cycle took it.
    Request {
        request: String,
    },
    /// The vessel's odometry as read, when it changed.
    Odom {
        odom: OdomRecord,
    },
    Uav {
        call: UavCall,
    },
    /// The node ended the team outside a cycle (shutdown, master restart).
    End {
        now_ns: u64,
        why: String,
    },
}

type Xyz = [f64; 3];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FixRecord {
    pub stamp_ns: u64,
    pub position: Xyz,
    pub covariance_m2: [f64; 9],
    pub velocity: Option<Xyz>,
    pub velocity_variance_m2_s2: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct OdomRecord {
    pub stamp_ns: u64,
    pub position: Xyz,
    pub yaw_rad: f64,
    pub surge_m_s: f64,
    pub sway_m_s: f64,
    pub yaw_rate_rad_s: f64,
    pub position_variance_m2: f64,
}

/// A device error: its kind (`hal::ErrorKind`'s name) and its text.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ErrorRecord {
    pub kind: String,
    pub text: String,
}

pub type Answer<T> = Result<T, ErrorRecord>;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct UavStateRecord {
    pub stamp_ns: u64,
    pub position: Xyz,
    pub velocity: Xyz,
    pub yaw_rad: f64,
    pub armed: bool,
    pub mode: String,
    pub link: String,
    pub landed: bool,
    pub battery_fraction: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SetpointRecord {
    pub position: Xyz,
    pub velocity: Option<Xyz>,
    pub acceleration: Option<Xyz>,
    pub yaw_rad: Option<f64>,
}

/// A call on `hal::Uav` and what it returned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum UavCall {
    State(Answer<UavStateRecord>),
    Arm(Answer<()>),
    RequestOffboard(Answer<()>),
    SendSetpoint(SetpointRecord, Answer<()>),
    Hold(Answer<()>),
    Land(Answer<()>),
    LastRefusal(Option<String>),
    UplinkDelay(f64),
}

impl UavCall {
    /// The call's name, to match a replayed call with a recorded one.
    pub fn name(&self) -> &'static str {
        match self {
            UavCall::State(_) => "state",
            UavCall::Arm(_) => "arm",
            UavCall::RequestOffboard(_) => "request_offboard",
            UavCall::SendSetpoint(..) => "send_setpoint",
            UavCall::Hold(_) => "hold",
            UavCall::Land(_) => "land",
            UavCall::LastRefusal(_) => "last_refusal",
            UavCall::UplinkDelay(_) => "uplink_delay_s",
        }
    }
}

fn xyz(x: f64, y: f64, z: f64) -> Xyz {
    [x, y, z]
}

fn point([x, y, z]: Xyz) -> EnuPoint {
    EnuPoint::new(x, y, z)
}

fn vector([x, y, z]: Xyz) -> EnuVector {
    EnuVector::new(x, y, z)
}

impl From<&ObjectFix> for FixRecord {
    fn from(f: &ObjectFix) -> Self {
        FixRecord {
            stamp_ns: f.stamp.as_nanos(),
            position: xyz(f.position.x, f.position.y, f.position.z),
            covariance_m2: f.covariance_m2,
            velocity: f.velocity.map(|v| xyz(v.x, v.y, v.z)),
            velocity_variance_m2_s2: f.velocity_variance_m2_s2,
        }
    }
}

impl From<&FixRecord> for ObjectFix {
    fn from(f: &FixRecord) -> Self {
        ObjectFix {
            stamp: Timestamp::from_nanos(f.stamp_ns),
            position: point(f.position),
            covariance_m2: f.covariance_m2,
            velocity: f.velocity.map(vector),
            velocity_variance_m2_s2: f.velocity_variance_m2_s2,
        }
    }
}

impl From<&Odom> for OdomRecord {
    fn from(o: &Odom) -> Self {
        let u = &o.usv;
        OdomRecord {
            stamp_ns: o.stamp.as_nanos(),
            position: xyz(u.position.x, u.position.y, u.position.z),
            yaw_rad: u.yaw_rad,
            surge_m_s: u.surge_m_s,
            sway_m_s: u.sway_m_s,
            yaw_rate_rad_s: u.yaw_rate_rad_s,
            position_variance_m2: o.position_variance_m2,
        }
    }
}

impl From<&OdomRecord> for Odom {
    fn from(o: &OdomRecord) -> Self {
        Odom {
            stamp: Timestamp::from_nanos(o.stamp_ns),
            usv: UsvState {
                position: point(o.position),
                yaw_rad: o.yaw_rad,
                surge_m_s: o.surge_m_s,
                sway_m_s: o.sway_m_s,
                yaw_rate_rad_s: o.yaw_rate_rad_s,
            },
            position_variance_m2: o.position_variance_m2,
        }
    }
}

const MODES: [(UavMode, &str); 4] = [
    (UavMode::Offboard, "offboard"),
    (UavMode::Hold, "hold"),
    (UavMode::Landing, "landing"),
    (UavMode::Other, "other"),
];

fn mode_name(m: UavMode) -> &'static str {
    MODES
        .iter()
        .find(|(k, _)| *k == m)
        .map_or("other", |(_, n)| n)
}

fn mode_of(name: &str) -> UavMode {
    MODES
        .iter()
        .find(|(_, n)| *n == name)
        .map_or(UavMode::Other, |(k, _)| *k)
}

impl From<&UavState> for UavStateRecord {
    fn from(s: &UavState) -> Self {
        UavStateRecord {
            stamp_ns: s.stamp.as_nanos(),
            position: xyz(s.position.x, s.position.y, s.position.z),
            velocity: xyz(s.velocity.x, s.velocity.y, s.velocity.z),
            yaw_rad: s.yaw_rad,
            armed: s.armed,
            mode: mode_name(s.mode).to_owned(),
            link: if s.link == UavLink::Up { "up" } else { "lost" }.to_owned(),
            landed: s.landed,
            battery_fraction: s.battery_fraction,
        }
    }
}

impl From<&UavStateRecord> for UavState {
    fn from(s: &UavStateRecord) -> Self {
        UavState {
            stamp: Timestamp::from_nanos(s.stamp_ns),
            position: point(s.position),
            velocity: vector(s.velocity),
            yaw_rad: s.yaw_rad,
            armed: s.armed,
            mode: mode_of(&s.mode),
            link: if s.link == "up" {
                UavLink::Up
            } else {
                UavLink::Lost
            },
            landed: s.landed,
            battery_fraction: s.battery_fraction,
        }
    }
}

impl From<&UavSetpoint> for SetpointRecord {
    fn from(s: &UavSetpoint) -> Self {
        SetpointRecord {
            position: xyz(s.position.x, s.position.y, s.position.z),
            velocity: s.velocity.map(|v| xyz(v.x, v.y, v.z)),
            acceleration: s.acceleration.map(|v| xyz(v.x, v.y, v.z)),
            yaw_rad: s.yaw_rad,
        }
    }
}

impl<E: hal::Error> From<&E> for ErrorRecord {
    fn from(e: &E) -> Self {
        ErrorRecord {
            kind: e.kind().to_string(),
            text: e.to_string(),
        }
    }
}

/// A device error read back from a record: its kind and text as they were.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedError {
    pub kind: ErrorKind,
    pub text: String,
}

impl std::fmt::Display for RecordedError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

impl hal::Error for RecordedError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

impl From<&ErrorRecord> for RecordedError {
    fn from(e: &ErrorRecord) -> Self {
        RecordedError {
            kind: e.kind.parse().unwrap_or(ErrorKind::Other),
            text: e.text.clone(),
        }
    }
}

/// Where the core's inputs go: the node's record, or nowhere.
#[derive(Debug, Clone, Default)]
pub struct CoreLog(Option<RosRecord>);

impl CoreLog {
    pub fn new(rec: Option<&RosRecord>) -> CoreLog {
        CoreLog(rec.cloned())
    }

    pub fn item(&self, at: Timestamp, item: &CoreItem) {
        let Some(rec) = &self.0 else {
            return;
        };
        match serde_json::to_vec(item) {
            Ok(data) => rec
                .recorder()
                .message(CORE, channel_kind, at.as_nanos(), data),
            Err(e) => tracing::warn!(error = %e, "a core input not recorded"),
        }
    }
}

fn channel_kind() -> record::ChannelKind {
    let schema = schemars::schema_for!(CoreItem);
    record::ChannelKind {
        schema_name: SCHEMA_NAME.to_owned(),
        schema_encoding: "jsonschema",
        schema: serde_json::to_string(&schema).unwrap_or_default(),
        message_encoding: "json",
    }
}

/// A commander's record read back: its metadata, the core's inputs in
/// order (with their log times), and what the node published.
#[derive(Debug, Default)]
pub struct CommanderRecord {
    pub metadata: BTreeMap<String, String>,
    pub items: Vec<(Timestamp, CoreItem)>,
    /// The events as published, in order.
    pub events: Vec<(Timestamp, String)>,
    /// The boat's thrust plans as published (ROS 1 bytes), in order.
    pub thrust_plans: Vec<(Timestamp, Vec<u8>)>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error(transparent)]
    Vessel(#[from] crate::ros::usv_node::record::ReadError),
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("{CORE} at {at_ns} ns: {source}")]
    Json {
        at_ns: u64,
        source: serde_json::Error,
    },
    #[error("{0}: {1}")]
    Decode(&'static str, std::io::Error),
    #[error("not a commander_node record (metadata `tether_team` has node {0:?})")]
    NotCommander(Option<String>),
}

/// Reads `commander_node.mcap`.
pub fn read(bytes: &[u8]) -> Result<CommanderRecord, ReadError> {
    use crate::ros::recording::{channel_topic, decode};
    use crate::ros::{msgs::std_msgs, topics};
    let metadata = crate::ros::usv_node::record::metadata(bytes)?;
    if metadata.get("node").map(String::as_str) != Some(NODE) {
        return Err(ReadError::NotCommander(metadata.get("node").cloned()));
    }
    let mut rec = CommanderRecord {
        metadata,
        ..CommanderRecord::default()
    };
    let (events, plans) = (
        channel_topic(topics::EVENTS.name),
        channel_topic(topics::USV_THRUST_PLAN.name),
    );
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        let at = Timestamp::from_nanos(m.log_time);
        let topic = m.channel.topic.as_str();
        if topic == CORE {
            let item = serde_json::from_slice(&m.data).map_err(|source| ReadError::Json {
                at_ns: m.log_time,
                source,
            })?;
            rec.items.push((at, item));
        } else if topic == events {
            let e: std_msgs::String =
                decode(&m.data).map_err(|e| ReadError::Decode(topics::EVENTS.name, e))?;
            rec.events.push((at, e.data));
        } else if topic == plans {
            rec.thrust_plans.push((at, m.data.to_vec()));
        }
    }
    Ok(rec)
}
