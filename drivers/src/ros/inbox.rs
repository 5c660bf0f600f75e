//! Sensor readings from subscriber callbacks to the control thread, through
//! the `hal` sensor traits. Bounded: when the control thread falls behind,
//! the oldest readings go and are counted.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use hal::{ErrorKind, ErrorType, GnssFix, ImuSample, ObjectFix};

const CAPACITY: usize = 64;

#[derive(Debug, Default)]
struct Queues {
    gnss: VecDeque<GnssFix>,
    imu: VecDeque<ImuSample>,
    object: VecDeque<ObjectFix>,
    /// Set by a reading that should wake the control thread.
    wake: bool,
    dropped: u64,
}

/// Shared between the callbacks (push) and the control thread (poll, wait).
#[derive(Debug, Clone, Default)]
pub struct Inbox(Arc<(Mutex<Queues>, Condvar)>);

fn push<T>(q: &mut VecDeque<T>, v: T, dropped: &mut u64) {
    if q.len() >= CAPACITY {
        q.pop_front();
        *dropped += 1;
    }
    q.push_back(v);
}

impl Inbox {
    fn with<R>(&self, f: impl FnOnce(&mut Queues) -> R) -> R {
        // A poisoned lock means a callback panicked; the queues are still
        // consistent (every update is one push), so carry on.
        let mut g = match self.0 .0.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        f(&mut g)
    }

    pub fn push_gnss(&self, f: GnssFix) {
        self.with(|q| push(&mut q.gnss, f, &mut q.dropped));
    }
    /// An IMU sample also wakes the control thread.
    pub fn push_imu(&self, s: ImuSample) {
        self.with(|q| {
            push(&mut q.imu, s, &mut q.dropped);
            q.wake = true;
        });
        self.0 .1.notify_one();
    }
    pub fn push_object(&self, f: ObjectFix) {
        self.with(|q| push(&mut q.object, f, &mut q.dropped));
    }
    /// Wakes the control thread without a reading (a new plan).
    pub fn wake(&self) {
        self.with(|q| q.wake = true);
        self.0 .1.notify_one();
    }

    pub fn dropped(&self) -> u64 {
        self.with(|q| q.dropped)
    }

    /// Waits until woken or `deadline`; `true` when woken.
    pub fn wait_until(&self, deadline: Instant) -> bool {
        let (m, cv) = &*self.0;
        let mut g = match m.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        loop {
            if g.wake {
                g.wake = false;
                return true;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            let wait = deadline
                .saturating_duration_since(now)
                .min(Duration::from_millis(50));
            g = match cv.wait_timeout(g, wait) {
                Ok((g, _)) => g,
                Err(p) => p.into_inner().0,
            };
        }
    }

    pub fn gnss(&self) -> InboxGnss {
        InboxGnss(self.clone())
    }
    pub fn imu(&self) -> InboxImu {
        InboxImu(self.clone())
    }
    pub fn tracker(&self) -> InboxTracker {
        InboxTracker(self.clone())
    }
}

#[derive(Debug, Clone)]
pub struct InboxGnss(Inbox);
#[derive(Debug, Clone)]
pub struct InboxImu(Inbox);
#[derive(Debug, Clone)]
pub struct InboxTracker(Inbox);

impl ErrorType for InboxGnss {
    type Error = ErrorKind;
}
impl ErrorType for InboxImu {
    type Error = ErrorKind;
}
impl ErrorType for InboxTracker {
    type Error = ErrorKind;
}

impl hal::Gnss for InboxGnss {
    fn poll_fix(&mut self) -> Result<Option<GnssFix>, ErrorKind> {
        Ok(self.0.with(|q| q.gnss.pop_front()))
    }
}
impl hal::Imu for InboxImu {
    fn poll_sample(&mut self) -> Result<Option<ImuSample>, ErrorKind> {
        Ok(self.0.with(|q| q.imu.pop_front()))
    }
}
impl hal::ObjectTracker for InboxTracker {
    fn poll_fix(&mut self) -> Result<Option<ObjectFix>, ErrorKind> {
        Ok(self.0.with(|q| q.object.pop_front()))
    }
}
