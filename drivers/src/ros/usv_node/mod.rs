//! `usv_node`, the vessel: GNSS + IMU + the commander's plan in, thrust
//! commands and odometry out, with a watchdog. The vessel itself is
//! `core::VesselCore`; this is its transport: the subscribers queue what
//! they hear in arrival order, the control thread takes it all each cycle,
//! and with `~out DIR` records it (`record`) for `tether-team replay`.
//!
//! Timing: the control cycle runs on each IMU sample when the IMU streams at
//! 80 Hz or more (lowest latency from sensor to thrust), else on a 100 Hz
//! timer; with a streaming IMU the timer is only a 15 ms fallback.

pub mod core;
pub mod record;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use hal::{Clock, Timestamp, UsvThrusters as _};

use self::core::{datum_msg, Received, Settings, VesselCore, VesselInput, VesselParams};
use super::inbox::Mailbox;
use super::msgs::nav_msgs;
use super::node::{self, MasterWatch, NodeError, WallClock};
use super::recording::RosRecord;
use super::thrusters::RosThrusters;
use super::topics;

/// Counts refused messages and logs the 1st, 2nd, 4th, 8th... of each kind.
#[derive(Debug, Default)]
pub struct Rejects(AtomicU64);

impl Rejects {
    pub fn note(&self, topic: &str, why: &dyn std::fmt::Display) {
        let n = self.0.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_power_of_two() {
            tracing::warn!(topic, refused = n, "message refused: {why}");
        }
    }
    pub fn count(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

pub fn main() -> Result<(), NodeError> {
    node::run_node("usv_node", run)
}

fn run() -> Result<(), NodeError> {
    let s = Settings::new(node::load_config()?, VesselParams::load()?);
    let out = node::param_string("~out", "")?;
    let watch = MasterWatch::start();
    let io = VesselIo::subscribe()?;
    let left = topics::LEFT_THRUST.publish(10)?;
    let right = topics::RIGHT_THRUST.publish(10)?;
    let thrusters = RosThrusters::new(left, right, s.cfg.usv.thrust_curve);
    let record = if out.is_empty() {
        None
    } else {
        Some(RosRecord::create(
            &PathBuf::from(out),
            record::FILE,
            record::NODE,
            s.metadata(),
        )?)
    };
    UsvNode::new(s, io, thrusters, watch, record)?.run()
}

/// The subscriptions (alive as long as this is) and the odometry out.
struct VesselIo {
    mailbox: Mailbox<Received>,
    odom: rosrust::Publisher<nav_msgs::Odometry>,
    _subscribers: Vec<rosrust::Subscriber>,
}

impl VesselIo {
    /// Each callback only stamps its message and queues it; an IMU sample
    /// or a plan wakes the control thread.
    fn subscribe() -> Result<VesselIo, NodeError> {
        let mailbox: Mailbox<Received> = Mailbox::default();
        let m = &mailbox;
        let gps = topics::GPS.subscribe(10, queue(m, false, VesselInput::Gnss))?;
        let imu = topics::IMU.subscribe(10, queue(m, true, VesselInput::Imu))?;
        let reference = topics::USV_REFERENCE.subscribe(2, queue(m, true, VesselInput::Track))?;
        let thrust =
            topics::USV_THRUST_PLAN.subscribe(2, queue(m, false, VesselInput::ThrustPlan))?;
        Ok(VesselIo {
            mailbox,
            odom: topics::USV_ODOM.publish(10)?,
            _subscribers: vec![gps, imu, reference, thrust],
        })
    }
}

/// A callback that stamps a message on arrival and queues it.
fn queue<M: 'static>(
    mailbox: &Mailbox<Received>,
    wake: bool,
    input: fn(M) -> VesselInput,
) -> impl Fn(M) + Send + 'static {
    let m = mailbox.clone();
    move |msg| {
        let at = WallClock.now();
        m.push(
            Received {
                at,
                input: input(msg),
            },
            wake,
        );
    }
}

/// When the next cycle runs: on each IMU sample when the IMU streams at
/// 80 Hz or more, else every period.
#[derive(Debug)]
struct Cadence {
    period: Duration,
    last_cycle: Instant,
    deadline: Instant,
    imu_interval_s: f64,
    last_imu: Option<Timestamp>,
}

impl Cadence {
    fn new(rate_hz: f64) -> Self {
        let period = Duration::from_secs_f64(1.0 / rate_hz);
        let now = Instant::now();
        Cadence {
            period,
            last_cycle: now,
            deadline: now + period,
            imu_interval_s: f64::INFINITY,
            last_imu: None,
        }
    }

    fn streaming(&self) -> bool {
        self.imu_interval_s <= 1.0 / 80.0
    }

    /// Whether to run a cycle after a wake-up (`woken`: by a reading).
    fn due(&self, woken: bool, now: Instant) -> bool {
        let spaced = now.duration_since(self.last_cycle) >= self.period.mul_f64(0.5);
        !woken || (self.streaming() && spaced) || now >= self.deadline
    }

    fn note_imu(&mut self, stamp: Timestamp) {
        if let Some(prev) = self.last_imu {
            let dt = stamp.saturating_since(prev).as_secs_f64();
            if dt > 0.0 {
                self.imu_interval_s = if self.imu_interval_s.is_finite() {
                    0.8 * self.imu_interval_s + 0.2 * dt
                } else {
                    dt
                };
            }
        }
        self.last_imu = Some(stamp);
    }

    fn ran(&mut self, now: Instant) {
        self.last_cycle = now;
        self.deadline = if self.streaming() {
            now + self.period.mul_f64(1.5)
        } else if self.deadline + self.period > now {
            self.deadline + self.period
        } else {
            // Fell behind by more than a period: resynchronise, don't burst.
            now + self.period
        };
    }
}

struct UsvNode {
    core: VesselCore,
    io: VesselIo,
    thrusters: RosThrusters,
    cadence: Cadence,
    datum_shared: bool,
    watch: MasterWatch,
    record: Option<RosRecord>,
    inputs: Vec<Received>,
    cycles: u32,
}

impl UsvNode {
    fn new(
        s: Settings,
        io: VesselIo,
        thrusters: RosThrusters,
        watch: MasterWatch,
        record: Option<RosRecord>,
    ) -> Result<UsvNode, NodeError> {
        let datum = node::datum()?;
        let mut n = UsvNode {
            cadence: Cadence::new(s.params.rate),
            core: VesselCore::new(s),
            datum_shared: false,
            io,
            thrusters,
            watch,
            record,
            inputs: Vec::new(),
            cycles: 0,
        };
        if let Some(p) = datum {
            n.act_on(&Received {
                at: WallClock.now(),
                input: VesselInput::Datum(datum_msg(&p)),
            });
        }
        Ok(n)
    }

    fn run(mut self) -> Result<(), NodeError> {
        let p = &self.core.settings().params;
        tracing::info!(rate_hz = p.rate, world_frame = %p.world_frame, "usv_node running; thrust 0 until a reference arrives");
        let mut result = Ok(());
        while node::running() {
            if let Some(why) = self.watch.restarted() {
                result = Err(NodeError::MasterRestarted(why));
                break;
            }
            let woken = self.io.mailbox.wait_until(self.cadence.deadline);
            let now_i = Instant::now();
            if self.cadence.due(woken, now_i) {
                self.cycle(WallClock.now());
                self.cadence.ran(now_i);
            }
        }
        tracing::info!(
            refused = self.core.rejects.count(),
            dropped = self.io.mailbox.dropped(),
            estimator_refused = self.core.estimator_refused(),
            "usv_node shutting down: thrust 0"
        );
        // Leave the engines stopped.
        let _ = self.thrusters.set_thrust(hal::ThrustCommand::ZERO);
        if let Some(r) = self.record.take() {
            r.finish();
        }
        result
    }

    /// Folds one input in and records it.
    fn act_on(&mut self, r: &Received) {
        if let Some(rec) = self.record.as_mut() {
            record::input(rec, r);
        }
        self.core.apply(r);
        if let Some(stamp) = self.core.last_imu.take() {
            self.cadence.note_imu(stamp);
        }
    }

    fn read_inputs(&mut self) {
        let mut inputs = std::mem::take(&mut self.inputs);
        self.io.mailbox.drain_into(&mut inputs);
        for r in inputs.drain(..) {
            if matches!(r.input, VesselInput::Gnss(_)) && self.core.datum().is_none() {
                self.adopt_shared_datum(r.at);
            }
            self.act_on(&r);
        }
        self.inputs = inputs;
        if !self.datum_shared {
            if let Some(d) = self.core.datum() {
                node::publish_shared_datum(&d.origin);
                self.datum_shared = true;
            }
        }
    }

    /// Before the first fix becomes the datum, another node's (the world's
    /// in simulation, a previous vessel's) is taken if it has appeared.
    fn adopt_shared_datum(&mut self, at: Timestamp) {
        match node::datum() {
            Ok(Some(p)) => {
                self.datum_shared = true;
                tracing::info!("local ENU datum from {}", node::SHARED_DATUM);
                self.act_on(&Received {
                    at,
                    input: VesselInput::Datum(datum_msg(&p)),
                });
            }
            Ok(None) => {}
            Err(e) => tracing::warn!(error = %e, "datum parameter unreadable"),
        }
    }

    fn cycle(&mut self, now: Timestamp) {
        self.read_inputs();
        let out = self.core.cycle(now);
        match &out.thrust {
            Ok((l, r)) => {
                if let Err(e) = self.thrusters.send(l.clone(), r.clone()) {
                    tracing::error!(error = %e, "thrust command not sent");
                }
            }
            Err(e) => tracing::error!(error = %e, "thrust command not sent"),
        }
        match &out.changed {
            Some(Some(r)) => tracing::warn!(reason = %r, "thrusters stopped"),
            Some(None) => tracing::info!("reference fresh and state good: thrusters running"),
            None => {}
        }
        if let Some(o) = &out.odom {
            if let Err(e) = self.io.odom.send(o.clone()) {
                tracing::warn!(error = %e, "odometry not sent");
            }
        }
        self.cycles = self.cycles.wrapping_add(1);
        if let Some(rec) = self.record.as_mut() {
            record::cycle(rec, self.cycles, now, &out);
        }
    }
}
