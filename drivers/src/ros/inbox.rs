//! Readings from subscriber callbacks to the control thread: the object's
//! fixes through `hal::ObjectTracker` (`Inbox`), a node's inputs in the order
//! they came (`Mailbox`). Bounded: when the control thread falls behind,
//! the oldest readings go and are counted.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use hal::{ErrorKind, ErrorType, ObjectFix, Timestamp};

const CAPACITY: usize = 64;
/// The object topic taken this long silent, the other one is taken.
const OBJECT_SOURCE_SILENT: Duration = Duration::from_secs(1);

/// Where an object fix came from: the same tracker may be published as a
/// local point and as a NavSatFix (`sim_node` does both).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectSource {
    Position,
    Fix,
}

#[derive(Debug, Default)]
struct Queues {
    object: VecDeque<ObjectFix>,
    /// The object topic taken: the first heard. Fixes on the other are
    /// counted in `object_ignored` and never fused, so that one fix
    /// published twice is not weighed twice.
    object_source: Option<ObjectSource>,
    /// The stamp of the last fix taken from it.
    object_last: Option<Timestamp>,
    object_ignored: u64,
    /// Set by a reading that should wake the control thread.
    wake: bool,
    dropped: u64,
}

/// Shared between the callbacks (push) and the control thread (poll, wait).
#[derive(Debug, Clone, Default)]
pub struct Inbox(Arc<(Mutex<Queues>, Condvar)>);

fn push<T>(q: &mut VecDeque<T>, v: T, dropped: &mut u64) {
    push_bounded(q, v, dropped, CAPACITY);
}

fn push_bounded<T>(q: &mut VecDeque<T>, v: T, dropped: &mut u64, capacity: usize) {
    if q.len() >= capacity {
        q.pop_front();
        *dropped += 1;
    }
    q.push_back(v);
}

/// Waits on `cv` until the flag `wake` picks out is set (and clears it:
/// `true`) or `deadline` passes (`false`).
fn wait_woken<S>(
    m: &Mutex<S>,
    cv: &Condvar,
    deadline: Instant,
    wake: fn(&mut S) -> &mut bool,
) -> bool {
    // A poisoned lock means a callback panicked; every update is one push,
    // so the state is still consistent.
    let mut g = match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    };
    loop {
        let flag = wake(&mut g);
        if *flag {
            *flag = false;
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

    pub fn push_object(&self, source: ObjectSource, f: ObjectFix) {
        self.with(|q| match q.object_source {
            Some(s)
                if s != source
                    && q
                        .object_last
                        .is_some_and(|t| f.stamp.saturating_since(t) < OBJECT_SOURCE_SILENT) =>
            {
                if q.object_ignored == 0 {
                    tracing::warn!(
                        taken = ?s,
                        ignored = ?source,
                        "object fixes on two topics: fusing the first heard only"
                    );
                }
                q.object_ignored += 1;
            }
            _ => {
                if q.object_source.is_some_and(|s| s != source) {
                    tracing::info!(taken = ?source, "the object topic taken fell silent: switching");
                }
                q.object_source = Some(source);
                q.object_last = Some(f.stamp);
                push(&mut q.object, f, &mut q.dropped);
            }
        });
    }

    /// Object fixes ignored because they came on the topic not taken.
    pub fn object_ignored(&self) -> u64 {
        self.with(|q| q.object_ignored)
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
        wait_woken(m, cv, deadline, |q| &mut q.wake)
    }

    pub fn tracker(&self) -> InboxTracker {
        InboxTracker(self.clone())
    }
}

#[derive(Debug, Clone)]
pub struct InboxTracker(Inbox);

impl ErrorType for InboxTracker {
    type Error = ErrorKind;
}

impl hal::ObjectTracker for InboxTracker {
    fn poll_fix(&mut self) -> Result<Option<ObjectFix>, ErrorKind> {
        Ok(self.0.with(|q| q.object.pop_front()))
    }
}

/// A node's inputs in arrival order, bounded like the inbox, with the
/// same wake-up: the control thread takes them all at once.
#[derive(Debug)]
pub struct Mailbox<T>(Arc<(Mutex<Letters<T>>, Condvar)>);

/// The queue, whether to wake, and how many were dropped.
type Letters<T> = (VecDeque<T>, bool, u64);

impl<T> Clone for Mailbox<T> {
    fn clone(&self) -> Self {
        Mailbox(self.0.clone())
    }
}

impl<T> Default for Mailbox<T> {
    fn default() -> Self {
        Mailbox(Arc::new((
            Mutex::new((VecDeque::new(), false, 0)),
            Condvar::new(),
        )))
    }
}

/// Room for a second of a 100 Hz IMU with a GNSS beside it, and plans.
const MAILBOX_CAPACITY: usize = 256;

impl<T> Mailbox<T> {
    fn lock(&self) -> std::sync::MutexGuard<'_, Letters<T>> {
        match self.0 .0.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        }
    }

    /// Queues `v`; `wake` wakes the control thread.
    pub fn push(&self, v: T, wake: bool) {
        {
            let mut g = self.lock();
            let (q, w, dropped) = &mut *g;
            push_bounded(q, v, dropped, MAILBOX_CAPACITY);
            *w |= wake;
        }
        if wake {
            self.0 .1.notify_one();
        }
    }

    /// Everything queued, oldest first, into `out`.
    pub fn drain_into(&self, out: &mut Vec<T>) {
        out.extend(self.lock().0.drain(..));
    }

    pub fn dropped(&self) -> u64 {
        self.lock().2
    }

    /// Waits until woken or `deadline`; `true` when woken.
    pub fn wait_until(&self, deadline: Instant) -> bool {
        let (m, cv) = &*self.0;
        wait_woken(m, cv, deadline, |q| &mut q.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hal::{EnuPoint, ObjectTracker};

    fn fix(t: u64) -> ObjectFix {
        ObjectFix {
            stamp: Timestamp::from_nanos(t),
            position: EnuPoint::new(1.0, 2.0, 0.0),
            covariance_m2: [0.0; 9],
            velocity: None,
            velocity_variance_m2_s2: 0.0,
        }
    }

    /// Each tracker fix on both topics: the fixes fused are one topic's.
    #[test]
    fn a_fix_on_two_topics_is_fused_once() {
        let inbox = Inbox::default();
        for t in 0..10 {
            inbox.push_object(ObjectSource::Fix, fix(t));
            inbox.push_object(ObjectSource::Position, fix(t));
        }
        let mut tracker = inbox.tracker();
        let mut fused = Vec::new();
        while let Ok(Some(f)) = tracker.poll_fix() {
            fused.push(f.stamp.as_nanos());
        }
        assert_eq!(fused, (0..10).collect::<Vec<_>>());
        assert_eq!(inbox.object_ignored(), 10);
        // The topic taken falls silent: after a second the other is taken.
        let s = 1_000_000_000;
        inbox.push_object(ObjectSource::Position, fix(s / 2));
        assert_eq!(inbox.object_ignored(), 11);
        inbox.push_object(ObjectSource::Position, fix(s + 20));
        inbox.push_object(ObjectSource::Fix, fix(s + 30));
        assert_eq!(inbox.object_ignored(), 12);
        let taken: Vec<_> = std::iter::from_fn(|| tracker.poll_fix().ok().flatten())
            .map(|f| f.stamp.as_nanos())
            .collect();
        assert_eq!(taken, [s + 20]);
    }
}
