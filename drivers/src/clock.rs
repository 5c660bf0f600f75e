//! The nodes' clock: wall time that never steps. It reads the system clock
//! once, at its first use in the process, and from then on advances by the
//! monotonic clock (CLOCK_MONOTONIC, which NTP and chrony slew with the
//! wall clock but never step). So stamps from MAVLink and ROS agree with
//! other hosts' as ROS time does, and a step of the system clock mid-mission
//! (ntpd's, or chrony's `makestep`) moves no watchdog, cadence or mission
//! clock. Processes started after a step disagree with earlier ones by it:
//! docs/field.md says how to keep the clock slewed (chrony).

use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime};

use hal::{Clock, Timestamp};

#[derive(Debug, Clone, Copy, Default)]
pub struct WallClock;

fn anchor() -> (Instant, Duration) {
    static ANCHOR: OnceLock<(Instant, Duration)> = OnceLock::new();
    *ANCHOR.get_or_init(|| {
        let wall = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap_or_default();
        (Instant::now(), wall)
    })
}

impl Clock for WallClock {
    fn now(&self) -> Timestamp {
        let (at, wall) = anchor();
        let d = wall.saturating_add(at.elapsed());
        Timestamp::from_nanos(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
    }
}

/// A loop's fixed rate on the monotonic clock (rosrust's `rate` runs on
/// ROS time, and a clock stepped back would stall it by the step).
#[derive(Debug)]
pub struct Ticker {
    period: Duration,
    next: Instant,
}

impl Ticker {
    pub fn new(period: Duration) -> Ticker {
        Ticker {
            period,
            next: Instant::now(),
        }
    }

    /// Sleeps until the next tick; a loop that fell behind by more than a
    /// period starts afresh from now rather than running a burst.
    pub fn sleep(&mut self) {
        let now = Instant::now();
        self.next += self.period;
        if self.next + self.period < now {
            self.next = now;
        }
        std::thread::sleep(self.next.saturating_duration_since(now));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_is_wall_time_and_never_goes_back() {
        let sys = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64();
        let a = WallClock.now();
        assert!((a.as_secs_f64() - sys).abs() < 1.0, "{a:?} against {sys}");
        let b = WallClock.now();
        assert!(b >= a);
    }
}
