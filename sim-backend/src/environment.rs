//! Current, mean wind and gusts (a first-order random process per axis, as
//! VRX's wind plugin), sampled exactly at a fixed update period.

use config::EnvironmentConfig;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

#[derive(Debug, Clone)]
pub struct Environment {
    pub current_m_s: [f64; 2],
    pub mean_wind_m_s: [f64; 2],
    gust_m_s: [f64; 2],
    gust_std: f64,
    decay: f64,
    rng: ChaCha8Rng,
}

impl Environment {
    /// `update_period_s` is how often [`Environment::update`] is called.
    pub fn new(cfg: &EnvironmentConfig, update_period_s: f64, rng: ChaCha8Rng) -> Self {
        Environment {
            current_m_s: cfg.current_m_s,
            mean_wind_m_s: cfg.wind_m_s,
            gust_m_s: [0.0; 2],
            gust_std: cfg.gust_std_m_s,
            decay: (-update_period_s / cfg.gust_time_constant_s).exp(),
            rng,
        }
    }

    /// Advances the gusts by one update period (Ornstein-Uhlenbeck, exact).
    pub fn update(&mut self) {
        if self.gust_std <= 0.0 {
            return;
        }
        let spread = self.gust_std * (1.0 - self.decay * self.decay).sqrt();
        for g in &mut self.gust_m_s {
            let n: f64 = self.rng.sample(StandardNormal);
            *g = self.decay * *g + spread * n;
        }
    }

    pub fn wind_m_s(&self) -> [f64; 2] {
        [
            self.mean_wind_m_s[0] + self.gust_m_s[0],
            self.mean_wind_m_s[1] + self.gust_m_s[1],
        ]
    }
}
