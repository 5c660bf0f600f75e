//! Simulated sensors: rates, Gaussian noise, dropouts, bounded queues.

use std::collections::VecDeque;

use config::Config;
use hal::{EnuPoint, GnssFix, GnssStatus, ImuSample, ObjectFix, Quaternion, Timestamp};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::usv::UsvPose;
use crate::world::rng_for;

/// What the sensors measure, taken from the world at a sample instant.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Truth {
    pub t_ns: u64,
    pub usv: UsvPose,
    pub usv_specific_force: [f64; 3],
    pub object: EnuPoint,
    pub object_velocity: hal::EnuVector,
}

/// What a late sensor reports: the truth as it was.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Past {
    pub t_ns: u64,
    pub usv: UsvPose,
    pub object: EnuPoint,
    pub object_velocity: hal::EnuVector,
}

impl Past {
    pub fn of(t: &Truth) -> Self {
        Past {
            t_ns: t.t_ns,
            usv: t.usv,
            object: t.object,
            object_velocity: t.object_velocity,
        }
    }
}

/// Readings not yet taken are kept up to this many; older ones are dropped.
const QUEUE: usize = 64;

#[derive(Debug)]
struct Channel<T> {
    period_ns: u64,
    next_ns: u64,
    dropout: f64,
    rng: ChaCha8Rng,
    queue: VecDeque<T>,
    /// Readings lost to dropouts or a full queue.
    lost: u64,
    enabled: bool,
}

impl<T> Channel<T> {
    fn new(rate_hz: f64, dropout: f64, rng: ChaCha8Rng) -> Self {
        let period_ns = Timestamp::from_secs_f64(1.0 / rate_hz).as_nanos().max(1);
        Channel {
            period_ns,
            next_ns: period_ns,
            dropout,
            rng,
            queue: VecDeque::new(),
            lost: 0,
            enabled: true,
        }
    }

    fn due(&self, t_ns: u64) -> bool {
        t_ns >= self.next_ns
    }

    /// Advances the schedule; true when a reading should be produced now.
    fn tick(&mut self, t_ns: u64) -> bool {
        if !self.due(t_ns) {
            return false;
        }
        while self.next_ns <= t_ns {
            self.next_ns += self.period_ns;
        }
        let drop: f64 = self.rng.random();
        if !self.enabled || drop < self.dropout {
            self.lost += 1;
            return false;
        }
        true
    }

    fn normal(&mut self, std: f64) -> f64 {
        let n: f64 = self.rng.sample(StandardNormal);
        std * n
    }

    fn push(&mut self, v: T) {
        if self.queue.len() >= QUEUE {
            self.queue.pop_front();
            self.lost += 1;
        }
        self.queue.push_back(v);
    }
}

/// How a failing IMU misbehaves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImuFault {
    /// Every value NaN (a driver passing on a failed read).
    NotANumber,
    /// The last good values repeated with fresh stamps (a hung sensor).
    Frozen,
}

#[derive(Debug)]
pub(crate) struct Sensors {
    gnss: Channel<GnssFix>,
    imu: Channel<ImuSample>,
    tracker: Channel<ObjectFix>,
    cfg: config::SensorsConfig,
    /// Where the world frame's origin is on the globe.
    datum: geodesy::LocalDatum,
    imu_fault: Option<ImuFault>,
    last_imu: Option<ImuSample>,
    /// The truth of the last `keep_ns`, for the sensors with a latency.
    past: VecDeque<Past>,
    keep_ns: u64,
}

fn diag(a: f64, b: f64, c: f64) -> [f64; 9] {
    [a, 0.0, 0.0, 0.0, b, 0.0, 0.0, 0.0, c]
}

impl Sensors {
    pub fn new(cfg: &Config) -> Self {
        let s = &cfg.sensors;
        let seed = cfg.sim.seed;
        Sensors {
            gnss: Channel::new(s.gnss.rate_hz, s.gnss.dropout_probability, rng_for(seed, 2)),
            imu: Channel::new(s.imu.rate_hz, s.imu.dropout_probability, rng_for(seed, 3)),
            tracker: Channel::new(
                s.tracker.rate_hz,
                s.tracker.dropout_probability,
                rng_for(seed, 4),
            ),
            cfg: s.clone(),
            datum: geodesy::LocalDatum::from_config(&s.gnss.datum),
            imu_fault: None,
            last_imu: None,
            past: VecDeque::new(),
            keep_ns: Timestamp::from_secs_f64(s.gnss.latency_s.max(s.tracker.latency_s)).as_nanos(),
        }
    }

    /// Whether the world must hand every step's truth to [`Sensors::remember`].
    pub fn keeps_history(&self) -> bool {
        self.keep_ns > 0
    }

    pub fn remember(&mut self, p: Past) {
        while self
            .past
            .front()
            .is_some_and(|f| p.t_ns.saturating_sub(f.t_ns) > self.keep_ns + 50_000_000)
        {
            self.past.pop_front();
        }
        self.past.push_back(p);
    }

    /// The truth `latency_s` before `now` (the oldest kept, early on).
    fn as_it_was(&self, now: &Truth, latency_s: f64) -> Past {
        if latency_s <= 0.0 {
            return Past::of(now);
        }
        let then = now
            .t_ns
            .saturating_sub(Timestamp::from_secs_f64(latency_s).as_nanos());
        self.past
            .iter()
            .rev()
            .find(|p| p.t_ns <= then)
            .or(self.past.front())
            .copied()
            .unwrap_or_else(|| Past::of(now))
    }

    pub fn set_imu_fault(&mut self, fault: Option<ImuFault>) {
        self.imu_fault = fault;
    }

    pub fn any_due(&self, t_ns: u64) -> bool {
        self.gnss.due(t_ns) || self.imu.due(t_ns) || self.tracker.due(t_ns)
    }

    pub fn sample(&mut self, truth: &Truth) {
        let stamp = Timestamp::from_nanos(truth.t_ns);
        if self.gnss.tick(truth.t_ns) {
            let g = &self.cfg.gnss;
            let then = self.as_it_was(truth, g.latency_s).usv;
            // The antenna, not the boat's reference point, is what is measured.
            let (sy, cy) = then.yaw_rad.sin_cos();
            let [ax, ay] = g.antenna_m;
            let e = then.x_m + cy * ax - sy * ay + self.gnss.normal(g.horizontal_std_m);
            let n = then.y_m + sy * ax + cy * ay + self.gnss.normal(g.horizontal_std_m);
            let u = self.gnss.normal(g.vertical_std_m);
            let position = self.datum.to_geodetic(EnuPoint::new(e, n, u));
            let h2 = g.horizontal_std_m * g.horizontal_std_m;
            self.gnss.push(GnssFix {
                stamp,
                position,
                covariance_enu_m2: diag(h2, h2, g.vertical_std_m * g.vertical_std_m),
                status: GnssStatus::Fix,
            });
        }
        if self.imu.tick(truth.t_ns) {
            let c = &self.cfg.imu;
            let so = c.orientation_std_rad;
            let roll = self.imu.normal(so);
            let pitch = self.imu.normal(so);
            let yaw = truth.usv.yaw_rad + c.heading_bias_rad + self.imu.normal(so);
            let sg = c.gyro_std_rad_s;
            let sa = c.accel_std_m_s2;
            let w = [
                self.imu.normal(sg),
                self.imu.normal(sg),
                truth.usv.r_rad_s + c.gyro_bias_rad_s + self.imu.normal(sg),
            ];
            let f = truth.usv_specific_force;
            let a = [
                f[0] + self.imu.normal(sa),
                f[1] + self.imu.normal(sa),
                f[2] + self.imu.normal(sa),
            ];
            let good = ImuSample {
                stamp,
                orientation: Quaternion::from_euler(roll, pitch, yaw),
                orientation_covariance: diag(so * so, so * so, so * so),
                angular_velocity_rad_s: w,
                angular_velocity_covariance: diag(sg * sg, sg * sg, sg * sg),
                linear_acceleration_m_s2: a,
                linear_acceleration_covariance: diag(sa * sa, sa * sa, sa * sa),
            };
            let sample = match (self.imu_fault, self.last_imu) {
                (None, _) => {
                    self.last_imu = Some(good);
                    good
                }
                (Some(ImuFault::Frozen), Some(last)) => ImuSample { stamp, ..last },
                (Some(_), _) => {
                    let nan = f64::NAN;
                    ImuSample {
                        stamp,
                        orientation: Quaternion {
                            x: nan,
                            y: nan,
                            z: nan,
                            w: nan,
                        },
                        angular_velocity_rad_s: [nan; 3],
                        linear_acceleration_m_s2: [nan; 3],
                        ..good
                    }
                }
            };
            self.imu.push(sample);
        }
        if self.tracker.tick(truth.t_ns) {
            let then = self.as_it_was(truth, self.cfg.tracker.latency_s);
            let s = self.cfg.tracker.position_std_m;
            let p = EnuPoint::new(
                then.object.x + self.tracker.normal(s),
                then.object.y + self.tracker.normal(s),
                then.object.z + self.tracker.normal(s),
            );
            let sv = self.cfg.tracker.velocity_std_m_s;
            let velocity = (sv > 0.0).then(|| {
                let v = then.object_velocity;
                hal::EnuVector::new(
                    v.x + self.tracker.normal(sv),
                    v.y + self.tracker.normal(sv),
                    v.z + self.tracker.normal(sv),
                )
            });
            self.tracker.push(ObjectFix {
                stamp,
                position: p,
                covariance_m2: diag(s * s, s * s, s * s),
                velocity,
                velocity_variance_m2_s2: sv * sv,
            });
        }
    }

    pub fn take_gnss(&mut self) -> Option<GnssFix> {
        self.gnss.queue.pop_front()
    }
    pub fn take_imu(&mut self) -> Option<ImuSample> {
        self.imu.queue.pop_front()
    }
    pub fn take_tracker(&mut self) -> Option<ObjectFix> {
        self.tracker.queue.pop_front()
    }

    /// Readings lost so far (gnss, imu, tracker).
    pub fn lost(&self) -> (u64, u64, u64) {
        (self.gnss.lost, self.imu.lost, self.tracker.lost)
    }

    /// Turns a sensor off or on (fault injection).
    pub(crate) fn set_enabled(&mut self, which: SensorId, on: bool) {
        match which {
            SensorId::Gnss => self.gnss.enabled = on,
            SensorId::Imu => self.imu.enabled = on,
            SensorId::Tracker => self.tracker.enabled = on,
        }
    }
}

/// Names a simulated sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorId {
    Gnss,
    Imu,
    Tracker,
}
