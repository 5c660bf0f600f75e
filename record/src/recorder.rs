//! A node's record of what it heard and said: messages already encoded
//! (ROS 1 with their definitions, MAVLink frames as raw bytes), written to
//! MCAP on a thread of its own so that the control thread only hands them
//! over (no file I/O on the control path). Channels are declared on first
//! use; the file's order is the order the node acted in.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use mcap::records::{MessageHeader, Metadata};

use crate::LogError;

/// What a channel carries: its schema and its message encoding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelKind {
    /// The schema's name (a ROS type such as `sensor_msgs/NavSatFix`).
    pub schema_name: String,
    /// `ros1msg` for ROS 1 definitions.
    pub schema_encoding: &'static str,
    pub schema: String,
    /// `ros1`, or the name of a raw byte format.
    pub message_encoding: &'static str,
}

impl ChannelKind {
    /// A ROS 1 message type with its full definition (gendeps' layout).
    pub fn ros1(msg_type: &str, definition: &str) -> ChannelKind {
        ChannelKind {
            schema_name: msg_type.to_owned(),
            schema_encoding: "ros1msg",
            schema: definition.to_owned(),
            message_encoding: "ros1",
        }
    }
}

enum Item {
    Channel {
        id: u16,
        topic: String,
        kind: ChannelKind,
    },
    Message {
        id: u16,
        t_ns: u64,
        data: Vec<u8>,
    },
    Metadata(String, BTreeMap<String, String>),
    /// Close the file: what comes after is lost (and counted).
    Finish,
}

/// The recording side: cheap to call, never blocks on the disk. Clones
/// share one file.
#[derive(Clone)]
pub struct Recorder(Arc<Shared>);

struct Shared {
    tx: mpsc::Sender<Item>,
    /// Each topic's channel; held while a channel is declared, so that its
    /// declaration goes before any message on it.
    ids: Mutex<HashMap<String, u16>>,
    writer: Mutex<Option<JoinHandle<Result<u64, LogError>>>>,
    path: PathBuf,
    /// Items the writer thread could no longer take (closed or failed).
    lost: AtomicU64,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.0.path)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    pub fn create(path: &Path) -> Result<Recorder, LogError> {
        let io_err = |source| LogError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = File::create(path).map_err(io_err)?;
        let writer = mcap::Writer::new(BufWriter::new(file))?;
        let (tx, rx) = mpsc::channel();
        let writer = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || write_all(writer, &rx))
            .map_err(io_err)?;
        Ok(Recorder(Arc::new(Shared {
            tx,
            ids: Mutex::new(HashMap::new()),
            writer: Mutex::new(Some(writer)),
            path: path.to_owned(),
            lost: AtomicU64::new(0),
        })))
    }

    fn send(&self, item: Item) {
        if self.0.tx.send(item).is_err() {
            self.0.lost.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Items that came after the file was closed or its writer failed.
    pub fn lost(&self) -> u64 {
        self.0.lost.load(Ordering::Relaxed)
    }

    /// Named key-value records (the configuration a node started with).
    pub fn metadata(&self, name: &str, values: BTreeMap<String, String>) {
        self.send(Item::Metadata(name.to_owned(), values));
    }

    /// One message on `topic`, encoded already, at `t_ns` (when the node
    /// received or sent it). `kind` is read only on the topic's first use.
    pub fn message(
        &self,
        topic: &str,
        kind: impl FnOnce() -> ChannelKind,
        t_ns: u64,
        data: Vec<u8>,
    ) {
        let id = {
            let mut ids = self.0.ids.lock().unwrap_or_else(PoisonError::into_inner);
            match ids.get(topic) {
                Some(&id) => id,
                None => {
                    let id = u16::try_from(ids.len()).unwrap_or(u16::MAX);
                    ids.insert(topic.to_owned(), id);
                    let topic = topic.to_owned();
                    self.send(Item::Channel {
                        id,
                        topic,
                        kind: kind(),
                    });
                    id
                }
            }
        };
        self.send(Item::Message { id, t_ns, data });
    }

    /// Writes what is queued and closes the file (for every clone); the
    /// messages written. Once closed: `Ok(0)`.
    pub fn finish(&self) -> Result<u64, LogError> {
        self.send(Item::Finish);
        let writer = self
            .0
            .writer
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        let Some(writer) = writer else {
            return Ok(0);
        };
        writer.join().unwrap_or_else(|_| {
            Err(LogError::Io {
                path: self.0.path.display().to_string(),
                source: std::io::Error::other("the recorder's thread panicked"),
            })
        })
    }
}

fn write_all(
    mut w: mcap::Writer<BufWriter<File>>,
    rx: &mpsc::Receiver<Item>,
) -> Result<u64, LogError> {
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut written = 0_u64;
    let mut sequence = 0_u32;
    for item in rx {
        match item {
            Item::Channel { id, topic, kind } => {
                let sid = w.add_schema(
                    &kind.schema_name,
                    kind.schema_encoding,
                    kind.schema.as_bytes(),
                )?;
                let cid = w.add_channel(sid, &topic, kind.message_encoding, &BTreeMap::new())?;
                channels.insert(id, cid);
            }
            Item::Message { id, t_ns, data } => {
                let Some(&channel_id) = channels.get(&id) else {
                    continue;
                };
                sequence = sequence.wrapping_add(1);
                let header = MessageHeader {
                    channel_id,
                    sequence,
                    log_time: t_ns,
                    publish_time: t_ns,
                };
                w.write_to_known_channel(&header, &data)?;
                written += 1;
            }
            Item::Metadata(name, metadata) => w.write_metadata(&Metadata { name, metadata })?,
            Item::Finish => break,
        }
    }
    w.finish()?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_come_back_in_order_on_their_channels_with_the_metadata() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("r.mcap");
        let r = Recorder::create(&path).expect("create");
        let other = r.clone();
        let kind = || ChannelKind::ros1("std_msgs/Float64", "float64 data\n");
        r.metadata("node", BTreeMap::from([("k".to_owned(), "v".to_owned())]));
        r.message("/a", kind, 1, vec![1]);
        other.message("/b", kind, 2, vec![2]);
        r.message("/a", kind, 3, vec![3]);
        assert_eq!(r.finish().expect("finish"), 3);
        // Closed for every clone: what comes later is counted, not written.
        other.message("/a", kind, 4, vec![4]);
        assert_eq!(other.lost(), 1);
        assert_eq!(other.finish().expect("closed"), 0);
        let bytes = std::fs::read(&path).expect("read");
        let got: Vec<(String, u64, Vec<u8>)> = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .map(|m| {
                let m = m.expect("message");
                (m.channel.topic.clone(), m.log_time, m.data.to_vec())
            })
            .collect();
        assert_eq!(
            got,
            vec![
                ("/a".into(), 1, vec![1]),
                ("/b".into(), 2, vec![2]),
                ("/a".into(), 3, vec![3])
            ]
        );
        let summary = mcap::read::Summary::read(&bytes)
            .expect("summary")
            .expect("some");
        let meta = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).expect("meta");
        assert_eq!(meta.name, "node");
        assert_eq!(meta.metadata["k"], "v");
    }
}
