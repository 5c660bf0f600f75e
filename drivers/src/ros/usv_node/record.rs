//! The vessel's record (`~out DIR`: `usv_node.mcap`): each input on its
//! own topic when it came, each cycle's time, each output as sent; and
//! the reading of it back for `replay`. The topics are the node's own.

use std::collections::BTreeMap;

use hal::Timestamp;
use rosrust::RosMsg;

use super::core::{CycleOutput, Received, VesselInput};
use crate::ros::msgs::{nav_msgs, std_msgs};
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
    #[error("bag {0}")]
    Bag(String),
    #[error("not a usv_node record (metadata `tether_team` has node {0:?})")]
    NotVessel(Option<String>),
}

fn decode<M: RosMsg>(topic: &str, data: &[u8]) -> Result<M, ReadError> {
    crate::ros::recording::decode(data).map_err(|source| ReadError::Decode {
        topic: topic.to_owned(),
        source,
    })
}

/// Reads a vessel record: its metadata and every item in file order. An
/// MCAP of the vessel's topics made by someone else (no `tether_team`
/// metadata: a bag converted, another stack's record) is read as a bag is.
pub fn read(bytes: &[u8]) -> Result<VesselRecord, ReadError> {
    let metadata = metadata(bytes)?;
    if metadata.is_empty() {
        let mut rec = Foreign::default();
        for m in mcap::MessageStream::new(bytes)? {
            let m = m?;
            rec.message(&m.channel.topic, m.log_time, &m.data)?;
        }
        return Ok(rec.finish());
    }
    if metadata.get("node").map(String::as_str) != Some(NODE) {
        return Err(ReadError::NotVessel(metadata.get("node").cloned()));
    }
    let mut rec = VesselRecord {
        metadata,
        items: Vec::new(),
        other: 0,
    };
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        let at = Timestamp::from_nanos(m.log_time);
        match item(&m.channel.topic, at, &m.data)? {
            Some(i) => rec.items.push(i),
            None => rec.other += 1,
        }
    }
    Ok(rec)
}

/// Reads a ROS 1 bag of the vessel's topics (`rosbag record`).
pub fn read_bag(path: &std::path::Path) -> Result<VesselRecord, ReadError> {
    use rosbag::{ChunkRecord, MessageRecord, RosBag};
    let bag_err = |e: &dyn std::fmt::Display| ReadError::Bag(format!("{}: {e}", path.display()));
    let bag = RosBag::new(path).map_err(|e| bag_err(&e))?;
    let mut topics: BTreeMap<u32, String> = BTreeMap::new();
    let mut rec = Foreign::default();
    for chunk in bag.chunk_records() {
        let ChunkRecord::Chunk(chunk) = chunk.map_err(|e| bag_err(&e))? else {
            continue;
        };
        for m in chunk.messages() {
            match m.map_err(|e| bag_err(&e))? {
                MessageRecord::Connection(c) => {
                    topics.insert(c.id, c.topic.to_owned());
                }
                MessageRecord::MessageData(d) => {
                    let topic = topics.get(&d.conn_id).map_or("", String::as_str);
                    rec.message(topic, d.time, d.data)?;
                }
            }
        }
    }
    Ok(rec.finish())
}

/// A record of the vessel's topics made by a recorder, not the node: each
/// message at the time the recorder received it. Without the node's cycle
/// marks (a `rosbag record` of the topics) a cycle is taken to have run at
/// each port thrust command's time, then moved to its odometry's stamp, and
/// everything put in time order; with them (the node's own record turned
/// into a bag and back) the record is the node's, as it was.
#[derive(Debug, Default)]
struct Foreign {
    items: Vec<Item>,
    other: u64,
    /// Where cycles were inferred from a thrust command.
    inferred: Vec<usize>,
    marked: bool,
}

impl Foreign {
    fn message(&mut self, topic: &str, t_ns: u64, data: &[u8]) -> Result<(), ReadError> {
        let at = Timestamp::from_nanos(t_ns);
        match item(topic, at, data)? {
            Some(Item::Odom(t, bytes)) => self.items.push(Item::Odom(t, unsequenced(&bytes))),
            Some(i @ Item::Left(..)) => {
                self.inferred.push(self.items.len());
                self.items.push(Item::Cycle(at));
                self.items.push(i);
            }
            Some(i) => {
                self.marked |= matches!(i, Item::Cycle(_));
                self.items.push(i);
            }
            None => self.other += 1,
        }
        Ok(())
    }

    fn finish(mut self) -> VesselRecord {
        if self.marked {
            let mut inferred = self.inferred.into_iter().peekable();
            let mut k = 0;
            self.items.retain(|_| {
                let drop = inferred.next_if_eq(&k).is_some();
                k += 1;
                !drop
            });
        } else {
            cycles_at_odometry_stamps(&mut self.items);
        }
        VesselRecord {
            metadata: BTreeMap::new(),
            items: self.items,
            other: self.other,
        }
    }
}

/// An odometry message as the node built it: rosrust numbers the header
/// as it sends (the node's own record is made before).
fn unsequenced(bytes: &[u8]) -> Vec<u8> {
    match decode::<nav_msgs::Odometry>("", bytes) {
        Ok(mut o) => {
            o.header.seq = 0;
            crate::ros::recording::encode(&o).unwrap_or_else(|_| bytes.to_vec())
        }
        Err(_) => bytes.to_vec(),
    }
}

/// A bag's cycles moved to the time the node itself stamped on the cycle's
/// odometry (its header: the cycle's own clock reading), when the cycle
/// made one; then everything in time order (the recorder received each
/// input about when the node did, on the same host).
fn cycles_at_odometry_stamps(items: &mut [Item]) {
    for i in 0..items.len() {
        let Item::Cycle(at) = items[i] else {
            continue;
        };
        let odom = items.iter().skip(i + 1).take(3).find_map(|it| match it {
            Item::Odom(_, bytes) => decode::<nav_msgs::Odometry>("", bytes).ok(),
            _ => None,
        });
        if let Some(o) = odom {
            let stamp = crate::ros::convert::stamp(o.header.stamp);
            if stamp <= at && at.saturating_since(stamp) < std::time::Duration::from_millis(20) {
                items[i] = Item::Cycle(stamp);
            }
        }
    }
    items.sort_by_key(|it| match it {
        Item::Input(r) => r.at,
        Item::Cycle(t) | Item::Left(t, _) | Item::Right(t, _) | Item::Odom(t, _) => *t,
    });
}

/// What a message on `topic` is to the vessel; `None` for another topic.
fn item(t: &str, at: Timestamp, data: &[u8]) -> Result<Option<Item>, ReadError> {
    let is = |name: &str| t == channel_topic(name);
    let input = |input| Some(Item::Input(Box::new(Received { at, input })));
    Ok(if is(topics::GPS.name) {
        input(VesselInput::Gnss(decode(t, data)?))
    } else if is(topics::IMU.name) {
        input(VesselInput::Imu(decode(t, data)?))
    } else if is(topics::USV_REFERENCE.name) {
        input(VesselInput::Track(decode(t, data)?))
    } else if is(topics::USV_THRUST_PLAN.name) {
        input(VesselInput::ThrustPlan(decode(t, data)?))
    } else if is(DATUM) {
        input(VesselInput::Datum(decode(t, data)?))
    } else if is(CYCLE) {
        Some(Item::Cycle(at))
    } else if is(topics::LEFT_THRUST.name) {
        Some(Item::Left(at, decode::<std_msgs::Float32>(t, data)?.data))
    } else if is(topics::RIGHT_THRUST.name) {
        Some(Item::Right(at, decode::<std_msgs::Float32>(t, data)?.data))
    } else if is(topics::USV_ODOM.name) {
        Some(Item::Odom(at, data.to_vec()))
    } else {
        None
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
