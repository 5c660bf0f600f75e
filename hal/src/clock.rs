//! One injected clock. Simulated time advances by steps; tests never sleep.

use core::time::Duration;

/// A point in time on the robot's clock, in nanoseconds since an arbitrary
/// epoch (the start of a run in simulation). Integer so that stepping is exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp(u64);

impl Timestamp {
    pub const ZERO: Timestamp = Timestamp(0);

    pub const fn from_nanos(ns: u64) -> Self {
        Timestamp(ns)
    }

    /// From seconds; negative and non-finite inputs give zero.
    pub fn from_secs_f64(s: f64) -> Self {
        if s.is_finite() && s > 0.0 {
            Timestamp(u64::try_from(Duration::from_secs_f64(s).as_nanos()).unwrap_or(u64::MAX))
        } else {
            Timestamp(0)
        }
    }

    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    pub fn as_secs_f64(self) -> f64 {
        Duration::from_nanos(self.0).as_secs_f64()
    }

    /// Time since `earlier`, zero if `earlier` is later.
    pub fn saturating_since(self, earlier: Timestamp) -> Duration {
        Duration::from_nanos(self.0.saturating_sub(earlier.0))
    }

    /// `d` earlier, zero if `d` is longer than the time since zero.
    pub fn saturating_sub(self, d: Duration) -> Timestamp {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        Timestamp(self.0.saturating_sub(ns))
    }

    pub fn saturating_add(self, d: Duration) -> Timestamp {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        Timestamp(self.0.saturating_add(ns))
    }
}

/// The robot's clock. The simulator's advances only when the world steps;
/// on the vessel it is ROS time (wall time; `drivers::ros::node::WallClock`).
pub trait Clock {
    fn now(&self) -> Timestamp;
}

/// Compute time, for reports and budgets: the host's monotonic clock, never
/// the robot's (a simulated robot's clock stands still while the MPC solves).
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch(std::time::Instant);

impl Stopwatch {
    #[allow(clippy::disallowed_methods)] // the one host-clock read of the control crates
    pub fn start() -> Self {
        Stopwatch(std::time::Instant::now())
    }

    pub fn elapsed(&self) -> Duration {
        self.0.elapsed()
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now(&self) -> Timestamp {
        (**self).now()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_round_trip_and_saturate() {
        let t = Timestamp::from_secs_f64(1.5);
        assert_eq!(t.as_nanos(), 1_500_000_000);
        assert_eq!(Timestamp::from_secs_f64(f64::NAN), Timestamp::ZERO);
        assert_eq!(Timestamp::from_secs_f64(-3.0), Timestamp::ZERO);
        assert_eq!(
            Timestamp::ZERO.saturating_since(t),
            Duration::ZERO,
            "earlier minus later saturates"
        );
        assert_eq!(
            t.saturating_add(Duration::from_millis(500)).as_secs_f64(),
            2.0
        );
    }
}
