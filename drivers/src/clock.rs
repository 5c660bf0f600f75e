//! The wall clock as a `hal::Clock`: time since the Unix epoch, the base
//! ROS uses without simulated time, so stamps from MAVLink and ROS agree.

use hal::{Clock, Timestamp};

#[derive(Debug, Clone, Copy, Default)]
pub struct WallClock;

impl Clock for WallClock {
    fn now(&self) -> Timestamp {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::SystemTime::UNIX_EPOCH)
            .unwrap_or_default();
        Timestamp::from_nanos(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
    }
}
