//! A node's record in ROS 1 terms: each message on its topic, ROS
//! 1-encoded with its full definition (so the official mcap readers and
//! Foxglove decode it), stamped with when the node received or sent it.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use hal::Timestamp;
use record::{ChannelKind, Recorder};

use super::node::NodeError;

/// Clones share one file: subscriber callbacks, publishers and the
/// MAVLink I/O thread record beside the control thread.
#[derive(Clone)]
pub struct RosRecord {
    recorder: Recorder,
    encode_errors: Arc<AtomicU64>,
}

impl std::fmt::Debug for RosRecord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosRecord").finish_non_exhaustive()
    }
}

/// The record's channel for a node's relative topic name.
pub fn channel_topic(name: &str) -> String {
    if name.starts_with('/') {
        name.to_owned()
    } else {
        format!("/{name}")
    }
}

/// `file` in `dir`, or `stem-N.ext` with the first N free: a respawned
/// node keeps the record of the one before.
fn free_name(dir: &Path, file: &str) -> std::path::PathBuf {
    let first = dir.join(file);
    let p = Path::new(file);
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or(file);
    let ext = p.extension().and_then(|s| s.to_str()).unwrap_or("mcap");
    std::iter::once(first)
        .chain((1..).map(|n| dir.join(format!("{stem}-{n}.{ext}"))))
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(file))
}

/// A message in ROS 1's serialisation, without the length prefix the
/// wire puts before it (rosrust's `encode_vec` has it; MCAP has not).
pub fn encode<M: rosrust::RosMsg>(m: &M) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::with_capacity(128);
    m.encode(&mut out)?;
    Ok(out)
}

/// The inverse of [`encode`].
pub fn decode<M: rosrust::RosMsg>(data: &[u8]) -> std::io::Result<M> {
    M::decode(data)
}

impl RosRecord {
    /// `dir/file`, with the node's start-up values as metadata `node`.
    pub fn create(
        dir: &Path,
        file: &str,
        node: &str,
        mut metadata: BTreeMap<String, String>,
    ) -> Result<RosRecord, NodeError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| NodeError::Other(format!("~out {}: {e}", dir.display())))?;
        let path = free_name(dir, file);
        let recorder =
            Recorder::create(&path).map_err(|e| NodeError::Other(format!("~out: {e}")))?;
        metadata.insert("node".into(), node.into());
        recorder.metadata("tether_team", metadata);
        tracing::info!(file = %path.display(), "recording every input and output");
        Ok(RosRecord {
            recorder,
            encode_errors: Arc::default(),
        })
    }

    pub fn message<M: rosrust::Message>(&self, topic: &str, at: Timestamp, m: &M) {
        match encode(m) {
            Ok(data) => {
                let kind = || ChannelKind::ros1(&M::msg_type(), &M::msg_definition());
                self.recorder
                    .message(&channel_topic(topic), kind, at.as_nanos(), data);
            }
            Err(e) => {
                let n = self.encode_errors.fetch_add(1, Ordering::Relaxed) + 1;
                if n.is_power_of_two() {
                    tracing::error!(topic, error = %e, "message not recorded");
                }
            }
        }
    }

    /// The recorder underneath, for a writer of raw bytes (the MAVLink link).
    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    /// Writes what is queued and closes the file, for every clone.
    pub fn finish(&self) {
        let lost = self.recorder.lost();
        match self.recorder.finish() {
            Ok(n) => tracing::info!(messages = n, lost, "record closed"),
            Err(e) => tracing::error!(error = %e, lost, "record not closed cleanly"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{sensor_msgs, std_msgs};

    /// MCAP's ros1 encoding is the message alone: a float64 is 8 bytes.
    #[test]
    fn a_message_is_encoded_without_the_wires_length_prefix() {
        let m = std_msgs::Float64 { data: 1.5 };
        let b = encode(&m).expect("encode");
        assert_eq!(b, 1.5_f64.to_le_bytes());
        let f = sensor_msgs::NavSatFix {
            latitude: -33.7,
            longitude: 150.7,
            ..Default::default()
        };
        let back: sensor_msgs::NavSatFix = decode(&encode(&f).expect("encode")).expect("decode");
        assert_eq!(back, f);
    }
}
