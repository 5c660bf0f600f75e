//! The UAV's own state estimate, as its autopilot reports it: the truth a
//! little while ago, a slowly wandering bias and white noise (the figures
//! and their sources are on `config::UavEstimateConfig`).

use std::collections::VecDeque;

use config::UavEstimateConfig;
use hal::{EnuPoint, EnuVector, Timestamp};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// What the autopilot says of itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavEstimate {
    /// When the truth it reports was true.
    pub stamp: Timestamp,
    /// When the autopilot made it (PX4 stamps LOCAL_POSITION_NED with its
    /// publication time; the truth in it is `stamp`, older by the delay).
    pub published: Timestamp,
    pub position: EnuPoint,
    pub velocity: EnuVector,
}

#[derive(Debug)]
pub(crate) struct UavEstimator {
    cfg: UavEstimateConfig,
    period_ns: u64,
    next_ns: u64,
    rng: ChaCha8Rng,
    bias_m: [f64; 3],
    /// Truth at each physics step, newest last, kept for the delay.
    history: VecDeque<(u64, [f64; 3], [f64; 3])>,
    latest: UavEstimate,
    /// Estimates made so far (each a new LOCAL_POSITION_NED).
    pub count: u64,
    /// Without GNSS since (ns), and the horizontal acceleration error the
    /// estimate integrates meanwhile (dead reckoning on the IMU).
    dead_reckoning: Option<(u64, [f64; 2])>,
}

/// The residual accelerometer error EKF2 integrates without GNSS, m/s^2
/// per axis. *Assumed*: a MEMS IMU's bias left after EKF2's own bias
/// estimate (a few mg), so that 5 s without aiding drift ~0.5 m.
pub const DEAD_RECKONING_ACCEL_STD_M_S2: f64 = 0.04;

impl UavEstimator {
    pub fn new(cfg: &UavEstimateConfig, mut rng: ChaCha8Rng, p: [f64; 3], v: [f64; 3]) -> Self {
        let b = cfg.position_bias_std_m;
        let mut normal = || -> f64 { rng.sample(StandardNormal) };
        // The bias starts from its stationary spread.
        let bias_m = [b[0] * normal(), b[0] * normal(), b[1] * normal()];
        let period_ns = Timestamp::from_secs_f64(1.0 / cfg.rate_hz)
            .as_nanos()
            .max(1);
        let mut e = UavEstimator {
            cfg: cfg.clone(),
            period_ns,
            next_ns: period_ns,
            rng,
            bias_m,
            history: VecDeque::new(),
            latest: UavEstimate {
                stamp: Timestamp::ZERO,
                published: Timestamp::ZERO,
                position: EnuPoint::from_array(p),
                velocity: EnuVector::from_array(v),
            },
            count: 0,
            dead_reckoning: None,
        };
        e.latest = e.measure(0, p, v, 0.0);
        e
    }

    pub fn exact(&self) -> bool {
        self.cfg.is_exact()
    }

    pub fn latest(&self) -> UavEstimate {
        self.latest
    }

    /// The GNSS fix lost (`false`) or back at `t_ns`.
    pub fn set_gnss(&mut self, up: bool, t_ns: u64) {
        if up {
            self.dead_reckoning = None;
        } else if self.dead_reckoning.is_none() {
            let a = [
                self.normal(DEAD_RECKONING_ACCEL_STD_M_S2),
                self.normal(DEAD_RECKONING_ACCEL_STD_M_S2),
            ];
            self.dead_reckoning = Some((t_ns, a));
        }
    }

    /// How long the estimate has dead reckoned at `t_ns`, s.
    pub fn without_gnss_s(&self, t_ns: u64) -> Option<f64> {
        self.dead_reckoning
            .map(|(since, _)| t_ns.saturating_sub(since) as f64 * 1e-9)
    }

    fn normal(&mut self, std: f64) -> f64 {
        let n: f64 = self.rng.sample(StandardNormal);
        std * n
    }

    /// How far the autopilot's own estimate is off the truth now, position
    /// and velocity: its slow errors (the bias, the drift while dead
    /// reckoning; with a rangefinder, the height over the water under it).
    /// PX4 flies on its estimate (EKF2's output, predicted to now and
    /// smooth), so the simulated controller flies on truth plus this; the
    /// reports' delay and white noise are the messages', not the EKF's.
    pub fn slow_error(&self, t_ns: u64, surface_m: f64) -> ([f64; 3], [f64; 3]) {
        if self.exact() {
            return ([0.0; 3], [0.0; 3]);
        }
        let b = self.bias_m;
        let (dp, dv) = self.drift(t_ns);
        let z = if self.cfg.rangefinder_std_m > 0.0 {
            -surface_m
        } else {
            b[2]
        };
        ([b[0] + dp[0], b[1] + dp[1], z], [dv[0], dv[1], 0.0])
    }

    /// The dead-reckoning drift at `t_ns`: horizontal position and velocity.
    fn drift(&self, t_ns: u64) -> ([f64; 2], [f64; 2]) {
        match self.dead_reckoning {
            Some((since, a)) => {
                let s = t_ns.saturating_sub(since) as f64 * 1e-9;
                (a.map(|a| 0.5 * a * s * s), a.map(|a| a * s))
            }
            None => ([0.0; 2], [0.0; 2]),
        }
    }

    /// The estimate of the truth (p, v); `surface_m` is the water's height
    /// under the UAV, which a rangefinder measures against.
    fn measure(&mut self, t_ns: u64, p: [f64; 3], v: [f64; 3], surface_m: f64) -> UavEstimate {
        let [nh, nv] = self.cfg.position_noise_std_m;
        let nvel = self.cfg.velocity_noise_std_m_s;
        let b = self.bias_m;
        let x = p[0] + b[0] + self.normal(nh);
        let y = p[1] + b[1] + self.normal(nh);
        let rangefinder = self.cfg.rangefinder_std_m;
        let z = if rangefinder > 0.0 {
            p[2] - surface_m + self.normal(rangefinder)
        } else {
            p[2] + b[2] + self.normal(nv)
        };
        let (dp, dv) = self.drift(t_ns);
        let position = EnuPoint::new(x + dp[0], y + dp[1], z);
        let velocity = EnuVector::new(
            v[0] + dv[0] + self.normal(nvel),
            v[1] + dv[1] + self.normal(nvel),
            v[2] + self.normal(nvel),
        );
        UavEstimate {
            stamp: Timestamp::from_nanos(t_ns),
            published: Timestamp::from_nanos(t_ns),
            position,
            velocity,
        }
    }

    /// Records the truth at `t_ns` and, when due, makes a new estimate;
    /// `surface` gives the water's height at (x, y) now.
    pub fn step(
        &mut self,
        t_ns: u64,
        p: [f64; 3],
        v: [f64; 3],
        surface: impl FnOnce(f64, f64) -> f64,
    ) {
        if self.exact() {
            return;
        }
        let delay_ns = Timestamp::from_secs_f64(self.cfg.delay_s).as_nanos();
        self.history.push_back((t_ns, p, v));
        while self
            .history
            .get(1)
            .is_some_and(|(t, _, _)| t.saturating_add(delay_ns) <= t_ns)
        {
            self.history.pop_front();
        }
        if t_ns < self.next_ns {
            return;
        }
        while self.next_ns <= t_ns {
            self.next_ns += self.period_ns;
        }
        self.walk_bias();
        let Some(&(t, p, v)) = self.history.front() else {
            return;
        };
        let surface_m = if self.cfg.rangefinder_std_m > 0.0 {
            surface(p[0], p[1])
        } else {
            0.0
        };
        self.latest = self.measure(t, p, v, surface_m);
        self.latest.published = Timestamp::from_nanos(t_ns);
        self.count += 1;
    }

    /// One step of the first-order Gauss-Markov bias, exact in distribution.
    fn walk_bias(&mut self) {
        let dt = self.period_ns as f64 * 1e-9;
        let a = (-dt / self.cfg.bias_time_constant_s).exp();
        let s = (1.0 - a * a).sqrt();
        let [bh, bv] = self.cfg.position_bias_std_m;
        for (i, std) in [(0, bh), (1, bh), (2, bv)] {
            let w = self.normal(std * s);
            self.bias_m[i] = a * self.bias_m[i] + w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::rng_for;

    fn run(cfg: &UavEstimateConfig, secs: u64) -> Vec<(UavEstimate, [f64; 3])> {
        run_over(cfg, secs, |_, _| 0.0)
    }

    /// Flies east at 1 m/s and 3 m over a surface of height `surface(x, t)`.
    fn run_over(
        cfg: &UavEstimateConfig,
        secs: u64,
        surface: impl Fn(f64, f64) -> f64,
    ) -> Vec<(UavEstimate, [f64; 3])> {
        let mut e = UavEstimator::new(cfg, rng_for(7, 5), [0.0; 3], [1.0, 0.0, 0.0]);
        let mut out = Vec::new();
        let step = 5_000_000;
        let mut last = e.count;
        for k in 1..=secs * 200 {
            let t = k * step;
            let p = [t as f64 * 1e-9, 0.0, 3.0];
            e.step(t, p, [1.0, 0.0, 0.0], |x, _| surface(x, t as f64 * 1e-9));
            if e.count != last {
                last = e.count;
                out.push((e.latest(), p));
            }
        }
        out
    }

    #[test]
    fn the_estimate_is_late_by_its_delay_and_keeps_its_rate() {
        let cfg = UavEstimateConfig {
            position_noise_std_m: [0.0; 2],
            position_bias_std_m: [0.0; 2],
            velocity_noise_std_m_s: 0.0,
            ..UavEstimateConfig::rtk()
        };
        let out = run(&cfg, 10);
        assert!(
            (out.len() as f64 - 10.0 * cfg.rate_hz).abs() <= 1.0,
            "{}",
            out.len()
        );
        for (est, truth_now) in out.iter().skip(5) {
            let lag_m = truth_now[0] - est.position.x;
            assert!(
                (lag_m - cfg.delay_s).abs() < 0.006,
                "lag {lag_m} m at 1 m/s"
            );
        }
    }

    /// With a rangefinder the height is the range to the water under the
    /// UAV: the waves' height is in it, the GNSS's vertical bias is not.
    #[test]
    fn a_rangefinder_height_follows_the_water_not_the_gnss_bias() {
        let swell = |x: f64, t: f64| 0.1 * (2.0 * x - 3.0 * t).sin();
        let cfg = UavEstimateConfig::rtk_rangefinder();
        let out = run_over(&cfg, 60, swell);
        let worst = out
            .iter()
            .skip(5)
            .map(|(e, p)| {
                // Measured where the UAV was at its stamp (x = t), over the
                // water now (t = the UAV's x now).
                (e.position.z - (p[2] - swell(e.stamp.as_secs_f64(), p[0]))).abs()
            })
            .fold(0.0, f64::max);
        assert!(
            worst < 6.0 * cfg.rangefinder_std_m,
            "height off the range to the water by {worst} m"
        );
        let plain = run_over(&UavEstimateConfig::gnss(), 60, swell);
        let mean_z = plain.iter().map(|(e, _)| e.position.z).sum::<f64>() / plain.len() as f64;
        assert!(
            (mean_z - 3.0).abs() > 0.01,
            "without a rangefinder the height carries the GNSS's bias: {mean_z}"
        );
    }

    #[test]
    fn the_slow_error_is_the_estimates_error_less_its_white_noise() {
        let cfg = UavEstimateConfig::gnss();
        let mut e = UavEstimator::new(&cfg, rng_for(3, 5), [0.0, 0.0, 3.0], [1.0, 0.0, 0.0]);
        let mut worst: f64 = 0.0;
        let mut largest: f64 = 0.0;
        for k in 1..=20_000_u64 {
            let t = k * 5_000_000;
            let x = t as f64 * 1e-9;
            e.step(t, [x, 0.0, 3.0], [1.0, 0.0, 0.0], |_, _| 0.0);
            let (ep, ev) = e.slow_error(t, 0.0);
            let l = e.latest();
            // The estimate is of the truth at its stamp (x = its time).
            let off = [
                l.position.x - l.stamp.as_secs_f64(),
                l.position.y,
                l.position.z - 3.0,
            ];
            for i in 0..3 {
                worst = worst.max((off[i] - ep[i]).abs());
            }
            largest = largest.max(ep[0].hypot(ep[1]));
            assert_eq!(ev, [0.0; 3]);
        }
        let noise = cfg.position_noise_std_m[1];
        assert!(worst < 6.0 * noise, "{worst} m beyond the slow error");
        assert!(largest > 0.1, "a bias of {largest} m only");
        let exact = UavEstimator::new(
            &UavEstimateConfig::exact(),
            rng_for(3, 5),
            [0.0; 3],
            [0.0; 3],
        );
        assert_eq!(exact.slow_error(0, 0.5), ([0.0; 3], [0.0; 3]));
    }

    #[test]
    fn the_bias_wanders_with_its_configured_spread() {
        let cfg = UavEstimateConfig::gnss();
        let out = run(&cfg, 600);
        let err: Vec<f64> = out
            .iter()
            .map(|(e, _)| e.position.y) // the truth's y is 0
            .collect();
        let sd = (err.iter().map(|x| x * x).sum::<f64>() / err.len() as f64).sqrt();
        let want = cfg.position_bias_std_m[0].hypot(cfg.position_noise_std_m[0]);
        assert!(
            sd > 0.4 * want && sd < 2.0 * want,
            "sd {sd} m, want ~{want}"
        );
        // Slow: consecutive estimates differ by about the white noise only.
        let step: f64 = err.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / err.len() as f64;
        assert!(step < 3.0 * cfg.position_noise_std_m[0], "step {step}");
    }
}
