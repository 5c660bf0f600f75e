//! PX4's boot clock on ours: when the vehicle measured what it sends, and
//! when it rebooted.
//!
//! PX4 answers a TIMESYNC request (tc1 0, ts1 our time in ns) with its boot
//! time in ns in tc1 and our ts1 back (`mavlink_timesync.cpp`). Each answer
//! gives a round trip and an offset, exact when the two ways take equally
//! long; the offset of the quickest round trip in the last [`WINDOW`]
//! answers is kept (the least queued one, as NTP's clock filter keeps). A
//! message's `time_boot_ms` less that offset is when PX4 made it, on our
//! clock, so the radio's delay is in the state's age, where the commander
//! predicts over it.
//!
//! A boot time more than [`REBOOT_STEP_MS`] behind the last one moved on by
//! our clock since is a reboot (the vehicle's clock restarted: it is behind
//! by its uptime before the reboot): the offset is forgotten and measured
//! again.

use std::collections::VecDeque;

use hal::Timestamp;

/// Answers kept for the offset.
pub const WINDOW: usize = 16;
/// A round trip longer than this is not used, s (a radio's queue).
pub const MAX_ROUND_TRIP_S: f64 = 1.0;
/// A measurement older than this on arrival is not believed, s: the stamp
/// falls back to the arrival (a wrong offset must not age a state by more).
pub const MAX_AGE_S: f64 = 0.5;
/// A boot time behind by more than this is a reboot, ms (a reordered or
/// queued datagram is behind by tens of ms).
pub const REBOOT_STEP_MS: u32 = 1000;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    round_trip_ns: u64,
    /// PX4's boot time less ours, ns.
    offset_ns: i128,
}

#[derive(Debug, Clone, Default)]
pub struct VehicleClock {
    samples: VecDeque<Sample>,
    /// The latest boot time heard, and when on our clock.
    latest_boot_ms: Option<(u32, Timestamp)>,
    pub reboots: u64,
}

/// A reboot, seen in the boot times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rebooted {
    pub before_ms: u32,
    pub now_ms: u32,
}

impl VehicleClock {
    /// The ts1 of a request sent now: our time in ns.
    pub fn request(now: Timestamp) -> i64 {
        i64::try_from(now.as_nanos()).unwrap_or(i64::MAX)
    }

    /// An answer (tc1 PX4's boot ns, ts1 our request's) heard at `now`;
    /// `false` when it is not one of ours or took too long.
    pub fn answer(&mut self, tc1: i64, ts1: i64, now: Timestamp) -> bool {
        let (Ok(sent), Ok(theirs)) = (u64::try_from(ts1), u64::try_from(tc1)) else {
            return false;
        };
        let now_ns = now.as_nanos();
        let Some(round_trip_ns) = now_ns.checked_sub(sent) else {
            return false; // from the future: not our request
        };
        if round_trip_ns as f64 * 1e-9 > MAX_ROUND_TRIP_S || theirs == 0 {
            return false;
        }
        let midpoint = i128::from(sent) + i128::from(round_trip_ns / 2);
        if self.samples.len() == WINDOW {
            self.samples.pop_front();
        }
        self.samples.push_back(Sample {
            round_trip_ns,
            offset_ns: i128::from(theirs) - midpoint,
        });
        true
    }

    fn best(&self) -> Option<Sample> {
        self.samples.iter().copied().min_by_key(|s| s.round_trip_ns)
    }

    /// The quickest round trip kept, s.
    pub fn round_trip_s(&self) -> Option<f64> {
        self.best().map(|s| s.round_trip_ns as f64 * 1e-9)
    }

    /// Notes a message's boot time heard at `now`; a reboot when it is
    /// behind the last one moved on to now.
    pub fn note_boot_ms(&mut self, boot_ms: u32, now: Timestamp) -> Option<Rebooted> {
        let (before, at) = self.latest_boot_ms.replace((boot_ms, now))?;
        let since_ms = u32::try_from(now.saturating_since(at).as_millis()).unwrap_or(u32::MAX);
        let expected = before.saturating_add(since_ms);
        if boot_ms.saturating_add(REBOOT_STEP_MS) >= expected {
            return None;
        }
        self.samples.clear();
        self.reboots += 1;
        Some(Rebooted {
            before_ms: before,
            now_ms: boot_ms,
        })
    }

    /// When PX4 made a message stamped `boot_ms`, on our clock, given it
    /// arrived at `arrival`: the arrival itself while the offset is not
    /// known, or when the result is not believable (ahead of the arrival by
    /// more than a round trip, or older than [`MAX_AGE_S`]).
    pub fn measured_at(&self, boot_ms: u32, arrival: Timestamp) -> Timestamp {
        let Some(best) = self.best() else {
            return arrival;
        };
        let ours_ns = i128::from(boot_ms) * 1_000_000 - best.offset_ns;
        let age_ns = i128::from(arrival.as_nanos()) - ours_ns;
        // time_boot_ms is whole ms: up to 1 ms early, and the offset is
        // good to half the round trip.
        let slack_ns = i128::from(best.round_trip_ns / 2) + 1_000_000;
        if age_ns < -slack_ns || age_ns as f64 * 1e-9 > MAX_AGE_S {
            return arrival;
        }
        let ns = u64::try_from(ours_ns.max(0)).unwrap_or(0);
        Timestamp::from_nanos(ns.min(arrival.as_nanos()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> Timestamp {
        Timestamp::from_secs_f64(s)
    }

    /// A vehicle booted at our 100 s, answering through a radio of
    /// `one_way_s` each way.
    fn sync(clock: &mut VehicleClock, at_s: f64, one_way_s: f64) {
        let ts1 = VehicleClock::request(t(at_s));
        let boot_ns = Timestamp::from_secs_f64(at_s + one_way_s - 100.0).as_nanos();
        let tc1 = i64::try_from(boot_ns).unwrap_or_default();
        assert!(clock.answer(tc1, ts1, t(at_s + 2.0 * one_way_s)));
    }

    #[test]
    fn a_message_is_stamped_when_the_vehicle_made_it_not_when_it_came() {
        let mut c = VehicleClock::default();
        // Before any answer: the arrival.
        assert_eq!(c.measured_at(50_000, t(150.08)), t(150.08));
        // One slow answer (queued) and quick ones: the quick ones decide.
        sync(&mut c, 140.0, 0.3);
        for i in 0..5 {
            sync(&mut c, 141.0 + f64::from(i), 0.08);
        }
        assert!((c.round_trip_s().unwrap_or_default() - 0.16).abs() < 1e-6);
        // Made at boot 50.000 s (our 150.0), came 80 ms later.
        let at = c.measured_at(50_000, t(150.08));
        assert!((at.as_secs_f64() - 150.0).abs() < 1e-6, "{at:?}");
    }

    #[test]
    fn unbelievable_stamps_fall_back_to_the_arrival() {
        let mut c = VehicleClock::default();
        sync(&mut c, 140.0, 0.01);
        // Made "in the future" (a wrong offset) or 2 s before it came.
        assert_eq!(c.measured_at(51_000, t(150.0)), t(150.0));
        assert_eq!(c.measured_at(48_000, t(150.0)), t(150.0));
        // An answer not to our request (ts1 ahead of now), too slow, or nonsense.
        assert!(!c.answer(1, VehicleClock::request(t(200.0)), t(150.0)));
        assert!(!c.answer(1, VehicleClock::request(t(140.0)), t(142.0)));
        assert!(!c.answer(-5, -5, t(150.0)));
    }

    #[test]
    fn a_boot_time_behind_is_a_reboot_and_forgets_the_offset() {
        let mut c = VehicleClock::default();
        sync(&mut c, 140.0, 0.01);
        assert_eq!(c.note_boot_ms(40_000, t(140.0)), None);
        assert_eq!(
            c.note_boot_ms(39_990, t(140.02)),
            None,
            "a reordered datagram"
        );
        assert_eq!(c.note_boot_ms(40_100, t(140.1)), None);
        // Quiet 3 s: a vehicle up 40 s would say 43.1 s; this one says 3 s.
        let r = c.note_boot_ms(3_000, t(143.1));
        assert_eq!(
            r,
            Some(Rebooted {
                before_ms: 40_100,
                now_ms: 3_000
            })
        );
        assert_eq!(c.reboots, 1);
        assert_eq!(c.round_trip_s(), None);
        assert_eq!(c.measured_at(3_100, t(150.0)), t(150.0));
    }
}
