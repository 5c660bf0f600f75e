//! The vessel's record (`~out DIR`: `usv_node.mcap`): each input on its
//! own topic when it came, each cycle's time, each output as sent; and
//! the reading of it back for `replay`. The topics are the node's own.

use std::collections::BTreeMap;

use hal::Timestamp;
use rosrust::RosMsg;

use super::core::{CycleOutput, Received, VesselInput};
use crate::ros::msgs::std_msgs;
use crate::ros::recording::{channel_topic, RosRecord};
use crate::ros::topics;

pub const FILE: &str = "usv_node.mcap";
pub const NODE: &str = "usv_node";
/// One control cycle ran at the message's stamp (its log time).
pub const CYCLE: &str = "tether_team/usv_node/cycle";
/// The local datum the vessel took, as a NavSatFix.
pub const DATUM: &str = "tether_team/usv_node/datum";

pub fn input(rec: &mut RosRecord, r: &Received) {
    match &r.input {
        VesselInput::Gnss(m) => rec.message(topics::GPS.name, r.at, m),
        VesselInput::Imu(m) => rec.message(topics::IMU.name, r.at, m),
        VesselInput::Track(m) => rec.message(topics::USV_REFERENCE.name, r.at, m),
        VesselInput::ThrustPlan(m) => rec.message(topics::USV_THRUST_PLAN.name, r.at, m),
        VesselInput::Datum(m) => rec.message(DATUM, r.at, m),
    }
}

/// The cycle's marker, then what it sent (thrust whenever it was made,
/// whether or not the publish went through; the odometry).
pub fn cycle(rec: &mut RosRecord, seq: u32, now: Timestamp, out: &CycleOutput) {
    let mut marker = crate::ros::convert::header(now, "");
    marker.seq = seq;
    rec.message(CYCLE, now, &marker);
    if let Ok((l, r)) = &out.thrust {
        rec.message(topics::LEFT_THRUST.name, now, l);
        rec.message(topics::RIGHT_THRUST.name, now, r);
    }
    if let Some(o) = &out.odom {
        rec.message(topics::USV_ODOM.name, now, o);
    }
}

/// One thing the record holds, in the order the node did it.
#[derive(Debug, Clone)]
pub enum Item {
    Input(Box<Received>),
    Cycle(Timestamp),
    Left(Timestamp, f32),
    Right(Timestamp, f32),
    /// The odometry as its bytes (compared whole).
    Odom(Timestamp, Vec<u8>),
}

#[derive(Debug)]
pub struct VesselRecord {
    pub metadata: BTreeMap<String, String>,
    pub items: Vec<Item>,
    /// Messages on topics the vessel does not read (left out).
    pub other: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("{topic}: {source}")]
    Decode {
        topic: String,
        source: std::io::Error,
    },
    #[error("not a usv_node record (metadata `tether_team` has node {0:?})")]
    NotVessel(Option<String>),
}

fn decode<M: RosMsg>(topic: &str, data: &[u8]) -> Result<M, ReadError> {
    crate::ros::recording::decode(data).map_err(|source| ReadError::Decode {
        topic: topic.to_owned(),
        source,
    })
}

/// Reads a vessel record: its metadata and every item in file order.
pub fn read(bytes: &[u8]) -> Result<VesselRecord, ReadError> {
    let metadata = metadata(bytes)?;
    if metadata.get("node").map(String::as_str) != Some(NODE) {
        return Err(ReadError::NotVessel(metadata.get("node").cloned()));
    }
    let mut items = Vec::new();
    let mut other = 0;
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        let t = m.channel.topic.as_str();
        let at = Timestamp::from_nanos(m.log_time);
        let is = |name: &str| t == channel_topic(name);
        let input = |input| Item::Input(Box::new(Received { at, input }));
        let item = if is(topics::GPS.name) {
            input(VesselInput::Gnss(decode(t, &m.data)?))
        } else if is(topics::IMU.name) {
            input(VesselInput::Imu(decode(t, &m.data)?))
        } else if is(topics::USV_REFERENCE.name) {
            input(VesselInput::Track(decode(t, &m.data)?))
        } else if is(topics::USV_THRUST_PLAN.name) {
            input(VesselInput::ThrustPlan(decode(t, &m.data)?))
        } else if is(DATUM) {
            input(VesselInput::Datum(decode(t, &m.data)?))
        } else if is(CYCLE) {
            Item::Cycle(at)
        } else if is(topics::LEFT_THRUST.name) {
            Item::Left(at, decode::<std_msgs::Float32>(t, &m.data)?.data)
        } else if is(topics::RIGHT_THRUST.name) {
            Item::Right(at, decode::<std_msgs::Float32>(t, &m.data)?.data)
        } else if is(topics::USV_ODOM.name) {
            Item::Odom(at, m.data.to_vec())
        } else {
            other += 1;
            continue;
        };
        items.push(item);
    }
    Ok(VesselRecord {
        metadata,
        items,
        other,
    })
}

/// The record's `tether_team` metadata (empty when it has none).
pub fn metadata(bytes: &[u8]) -> Result<BTreeMap<String, String>, ReadError> {
    let Some(summary) = mcap::read::Summary::read(bytes)? else {
        return Ok(BTreeMap::new());
    };
    for index in &summary.metadata_indexes {
        if index.name == "tether_team" {
            return Ok(mcap::read::metadata(bytes, index)?.metadata);
        }
    }
    Ok(BTreeMap::new())
}
