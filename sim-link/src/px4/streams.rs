//! PX4's message streams: each at its MAVLink mode's default rate until
//! MAV_CMD_SET_MESSAGE_INTERVAL changes it. Rates from PX4-Autopilot's
//! `src/modules/mavlink/mavlink_main.cpp` (`streams_mode_onboard`,
//! `streams_mode_normal`); the interval's meaning (-1 off, 0 default) from
//! MAVLink's common.xml, MAV_CMD_SET_MESSAGE_INTERVAL.

/// A MAVLink instance's mode (PX4's MAV_x_MODE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MavlinkMode {
    /// A companion computer's link (PX4 SITL's offboard port 14540).
    #[default]
    Onboard,
    /// A ground station's, TELEM1's default: a telemetry radio.
    Normal,
}

impl MavlinkMode {
    pub fn parse(s: &str) -> Option<MavlinkMode> {
        match s {
            "onboard" => Some(MavlinkMode::Onboard),
            "normal" => Some(MavlinkMode::Normal),
            _ => None,
        }
    }
}

/// The streams the simulated vehicle sends, by message id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    LocalPositionNed = 32,
    Attitude = 30,
    SysStatus = 1,
    ExtendedSysState = 245,
    HomePosition = 242,
    GpsRawInt = 24,
}

const ALL: [Stream; 6] = [
    Stream::LocalPositionNed,
    Stream::Attitude,
    Stream::SysStatus,
    Stream::ExtendedSysState,
    Stream::HomePosition,
    Stream::GpsRawInt,
];

impl Stream {
    fn default_hz(self, mode: MavlinkMode) -> f64 {
        match (self, mode) {
            (Stream::LocalPositionNed, MavlinkMode::Onboard) => 30.0,
            (Stream::LocalPositionNed, MavlinkMode::Normal) => 1.0,
            (Stream::Attitude, MavlinkMode::Onboard) => 100.0,
            (Stream::Attitude, MavlinkMode::Normal) => 15.0,
            (Stream::SysStatus | Stream::ExtendedSysState, MavlinkMode::Onboard) => 5.0,
            (Stream::SysStatus | Stream::ExtendedSysState, MavlinkMode::Normal) => 1.0,
            (Stream::HomePosition, _) => 0.5,
            // Onboard: unlimited, each receiver solution; 10 Hz *assumed*
            // (a u-blox F9P's navigation rate).
            (Stream::GpsRawInt, MavlinkMode::Onboard) => 10.0,
            (Stream::GpsRawInt, MavlinkMode::Normal) => 1.0,
        }
    }

    fn index(self) -> usize {
        ALL.iter().position(|s| *s == self).unwrap_or(0)
    }
}

/// Each stream's interval (None: off) and when it was last sent.
#[derive(Debug, Clone)]
pub struct Streams {
    mode: MavlinkMode,
    interval_ns: [Option<u64>; ALL.len()],
    last_ns: [Option<u64>; ALL.len()],
}

fn ns_of_hz(hz: f64) -> u64 {
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let ns = (1e9 / hz).round() as u64;
    ns
}

impl Streams {
    pub fn new(mode: MavlinkMode) -> Streams {
        Streams {
            mode,
            interval_ns: ALL.map(|s| Some(ns_of_hz(s.default_hz(mode)))),
            last_ns: [None; ALL.len()],
        }
    }

    pub fn mode(&self) -> MavlinkMode {
        self.mode
    }

    /// SET_MESSAGE_INTERVAL(id, interval µs); `false` for a message this
    /// vehicle does not stream.
    pub fn set_interval(&mut self, id: f32, interval_us: f32) -> bool {
        let Some(s) = ALL.into_iter().find(|s| (*s as u32) as f32 == id) else {
            return false;
        };
        let i = s.index();
        self.interval_ns[i] = if interval_us < -0.5 {
            None
        } else if interval_us < 0.5 {
            Some(ns_of_hz(s.default_hz(self.mode)))
        } else {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            Some((f64::from(interval_us) * 1e3).round() as u64)
        };
        tracing::info!(stream = ?s, interval_us, "simulated PX4: stream interval set");
        true
    }

    /// Whether `s` is due at `now_ns`, as PX4's `MavlinkStream::update`
    /// judges it: an interval after the last send, under the interval in
    /// force now (a new one takes effect at once). A late send counts from
    /// its slot, unless it is 1.5 intervals late, so the rate keeps its mean
    /// without a burst after a long pause.
    pub fn due(&mut self, s: Stream, now_ns: u64) -> bool {
        let i = s.index();
        let (Some(every), Some(last)) = (self.interval_ns[i], self.last_ns.get_mut(i)) else {
            return false;
        };
        let Some(prev) = *last else {
            *last = Some(now_ns);
            return true;
        };
        let dt = now_ns.saturating_sub(prev);
        if dt < every {
            return false;
        }
        *last = Some(if 2 * dt < 3 * every {
            prev + every
        } else {
            now_ns
        });
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sends of `stream` in the 10 s from `from_s`, ticked every 5 ms.
    fn count(s: &mut Streams, stream: Stream, from_s: u64) -> usize {
        (from_s * 200..(from_s + 10) * 200)
            .filter(|k| s.due(stream, k * 5_000_000))
            .count()
    }

    #[test]
    fn each_mode_streams_at_px4s_default_rates() {
        let mut onboard = Streams::new(MavlinkMode::Onboard);
        assert_eq!(count(&mut onboard, Stream::LocalPositionNed, 0), 300);
        let mut normal = Streams::new(MavlinkMode::Normal);
        assert_eq!(count(&mut normal, Stream::LocalPositionNed, 0), 10);
        assert_eq!(count(&mut normal, Stream::Attitude, 0), 150);
    }

    #[test]
    fn set_message_interval_sets_stops_and_restores_a_stream() {
        let mut s = Streams::new(MavlinkMode::Normal);
        assert!(s.set_interval(32.0, 50_000.0));
        assert_eq!(count(&mut s, Stream::LocalPositionNed, 0), 200);
        assert!(s.set_interval(32.0, -1.0));
        assert_eq!(count(&mut s, Stream::LocalPositionNed, 10), 0);
        assert!(s.set_interval(32.0, 0.0));
        assert_eq!(count(&mut s, Stream::LocalPositionNed, 20), 10);
        assert!(
            !s.set_interval(999.0, 1000.0),
            "not a stream of this vehicle"
        );
    }

    #[test]
    fn a_faster_interval_takes_effect_at_once() {
        let mut s = Streams::new(MavlinkMode::Normal);
        assert!(s.due(Stream::LocalPositionNed, 0));
        assert!(!s.due(Stream::LocalPositionNed, 100_000_000));
        // At 1 Hz the next would be at 1 s; asked for 20 Hz at 0.1 s, PX4
        // sends at once (its dt is already past the new interval).
        assert!(s.set_interval(32.0, 50_000.0));
        assert!(s.due(Stream::LocalPositionNed, 105_000_000));
        assert!(!s.due(Stream::LocalPositionNed, 120_000_000));
        assert!(s.due(Stream::LocalPositionNed, 160_000_000));
    }
}
