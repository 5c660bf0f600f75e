//! Splits a byte stream (or a datagram) into MAVLink frames and checks them:
//! CRC (through the mavlink crate's reader), then the signature when signing
//! is set up. The crate drops badly signed frames without a word; going
//! through the raw path here lets every reject be counted.

use mavlink::dialects::common::MavMessage;
use mavlink::{
    MAVLinkMessageRaw, MavHeader, MavlinkReader, MavlinkVersion, Message as _, SigningData,
};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const IFLAG_SIGNED: u8 = 0x01;

/// What the receive path saw, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxCounts {
    pub frames: u64,
    /// Bytes skipped looking for a frame start, and frames with a bad CRC.
    pub garbage: u64,
    pub unsigned_rejected: u64,
    pub bad_signature: u64,
    /// CRC-valid frames of a message this dialect cannot parse.
    pub unparsed: u64,
}

/// A streaming frame splitter with a bounded buffer.
#[derive(Debug, Default)]
pub struct Deframer {
    buf: Vec<u8>,
    pub counts: RxCounts,
}

const MAX_BUFFER: usize = 16 * 1024;

impl Deframer {
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        if self.buf.len() > MAX_BUFFER {
            let drop = self.buf.len() - MAX_BUFFER;
            self.buf.drain(..drop);
            self.counts.garbage += drop as u64;
        }
    }

    /// The next good message, if a whole one is buffered. `signing`: when
    /// set, frames must pass it (its `allow_unsigned` decides for unsigned).
    pub fn next(&mut self, signing: Option<&SigningData>) -> Option<(MavHeader, MavMessage)> {
        loop {
            let start = self.buf.iter().position(|b| *b == STX_V1 || *b == STX_V2);
            match start {
                None => {
                    self.counts.garbage += self.buf.len() as u64;
                    self.buf.clear();
                    return None;
                }
                Some(i) if i > 0 => {
                    self.counts.garbage += i as u64;
                    self.buf.drain(..i);
                }
                _ => {}
            }
            if self.buf.len() < 3 {
                return None;
            }
            let len = usize::from(self.buf[1]);
            let frame_len = if self.buf[0] == STX_V2 {
                let signed = self.buf[2] & IFLAG_SIGNED != 0;
                12 + len + if signed { 13 } else { 0 }
            } else {
                8 + len
            };
            if self.buf.len() < frame_len {
                return None;
            }
            let frame: Vec<u8> = self.buf[..frame_len].to_vec();
            let mut reader = MavlinkReader::new(frame.as_slice());
            // The reader skips ahead inside the slice on a bad frame: only a
            // frame that starts here and fills the slice is this frame.
            let parsed = reader
                .read_any_raw_message::<MavMessage>()
                .ok()
                .filter(|raw| {
                    let bytes = match raw {
                        MAVLinkMessageRaw::V1(r) => r.raw_bytes(),
                        MAVLinkMessageRaw::V2(r) => r.raw_bytes(),
                    };
                    bytes == frame.as_slice()
                });
            match parsed {
                Some(raw) => {
                    self.buf.drain(..frame_len);
                    if let Some(m) = self.accept(&raw, signing) {
                        return Some(m);
                    }
                }
                None => {
                    // Not a frame after all (or a bad CRC): resynchronise
                    // one byte on.
                    self.counts.garbage += 1;
                    self.buf.drain(..1);
                }
            }
        }
    }

    fn accept(
        &mut self,
        raw: &MAVLinkMessageRaw,
        signing: Option<&SigningData>,
    ) -> Option<(MavHeader, MavMessage)> {
        let version = match raw {
            MAVLinkMessageRaw::V1(_) => MavlinkVersion::V1,
            MAVLinkMessageRaw::V2(_) => MavlinkVersion::V2,
        };
        if let Some(s) = signing {
            let ok = match raw {
                MAVLinkMessageRaw::V2(r) => s.verify_signature(r),
                // MAVLink 1 cannot be signed: accepted only with unsigned allowed.
                MAVLinkMessageRaw::V1(_) => {
                    s.verify_signature(&mavlink::MAVLinkV2MessageRaw::new())
                }
            };
            if !ok {
                let signed = matches!(raw, MAVLinkMessageRaw::V2(r) if r.incompatibility_flags() & IFLAG_SIGNED != 0);
                if signed {
                    self.counts.bad_signature += 1;
                } else {
                    self.counts.unsigned_rejected += 1;
                }
                return None;
            }
        }
        match MavMessage::parse(version, raw.message_id(), raw.payload()) {
            Ok(m) => {
                self.counts.frames += 1;
                Some((
                    MavHeader {
                        system_id: raw.system_id(),
                        component_id: raw.component_id(),
                        sequence: raw.sequence(),
                    },
                    m,
                ))
            }
            Err(_) => {
                self.counts.unparsed += 1;
                None
            }
        }
    }
}

/// Serialises a message as MAVLink 2, signed when `signing` says so.
/// The record's channels of the link's raw bytes, each read or write
/// whole (a UDP datagram, a serial read: frames, partial frames, garbage).
pub const IN_TOPIC: &str = "/tether_team/mavlink/in";
pub const OUT_TOPIC: &str = "/tether_team/mavlink/out";

/// Records `bytes` on `topic` at `at`; the schema names the dialect.
pub fn record(tap: &record::Recorder, topic: &str, at: hal::Timestamp, bytes: &[u8]) {
    let kind = || {
        record::ChannelKind {
        schema_name: "mavlink/common".into(),
        schema_encoding: "text",
        schema: "MAVLink 2 (dialect common, rust-mavlink): the link's bytes as read or written, frames whole or split across records".into(),
        message_encoding: "mavlink",
    }
    };
    tap.message(topic, kind, at.as_nanos(), bytes.to_vec());
}

pub fn encode(header: MavHeader, msg: &MavMessage, signing: Option<&SigningData>) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    if let Err(e) = mavlink::write_v2_msg_signed(&mut out, header, msg, signing) {
        tracing::error!(error = %e, "MAVLink encode failed");
        out.clear();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};
    use mavlink::SigningConfig;

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0x60000,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn header() -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        }
    }

    #[test]
    fn frames_across_reads_and_garbage_between() {
        let f = encode(header(), &heartbeat(), None);
        let mut d = Deframer::default();
        let mut stream = vec![0x00, 0x13, 0xFD, 0x02];
        stream.extend_from_slice(&f);
        stream.extend_from_slice(&f);
        let (a, b) = stream.split_at(7);
        d.push(a);
        assert!(d.next(None).is_none(), "half a frame");
        d.push(b);
        assert!(matches!(d.next(None), Some((_, MavMessage::HEARTBEAT(_)))));
        assert!(matches!(d.next(None), Some((_, MavMessage::HEARTBEAT(_)))));
        assert!(d.next(None).is_none());
        assert!(d.counts.garbage >= 3);
    }

    #[test]
    fn signing_rejects_wrong_keys_and_unsigned_frames_and_counts_them() {
        let key = [7u8; 32];
        let tx = SigningData::from_config(SigningConfig::new(key, 0, true, false));
        let rx = SigningData::from_config(SigningConfig::new(key, 0, false, false));
        let wrong = SigningData::from_config(SigningConfig::new([8u8; 32], 0, true, false));
        let mut d = Deframer::default();
        d.push(&encode(header(), &heartbeat(), Some(&tx)));
        assert!(d.next(Some(&rx)).is_some(), "same key accepted");
        d.push(&encode(header(), &heartbeat(), Some(&wrong)));
        assert!(d.next(Some(&rx)).is_none());
        d.push(&encode(header(), &heartbeat(), None));
        assert!(d.next(Some(&rx)).is_none());
        assert_eq!((d.counts.bad_signature, d.counts.unsigned_rejected), (1, 1));
    }

    #[test]
    fn random_and_truncated_bytes_never_panic_and_the_next_good_frame_comes_through() {
        let good = encode(header(), &heartbeat(), None);
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut d = Deframer::default();
        for i in 0..20_000 {
            #[allow(clippy::cast_possible_truncation)]
            let n = (rnd() % 300) as usize;
            let mut junk: Vec<u8> = (0..n).map(|_| (rnd() & 0xff) as u8).collect();
            if i % 3 == 0 {
                // A truncated or bit-flipped good frame.
                let mut f = good.clone();
                #[allow(clippy::cast_possible_truncation)]
                let cut = (rnd() as usize) % f.len();
                f.truncate(cut.max(1));
                if let Some(b) = f.last_mut() {
                    *b ^= 0x5a;
                }
                junk.extend_from_slice(&f);
            }
            d.push(&junk);
            while d.next(None).is_some() {}
        }
        // Flush whatever partial frame the junk left, then a good one.
        d.push(&[0u8; 300]);
        while d.next(None).is_some() {}
        d.push(&good);
        assert!(matches!(d.next(None), Some((_, MavMessage::HEARTBEAT(_)))));
    }
}
