//! Linear (Airy) deep-water waves from a standard spectrum: components with
//! random phases, frequencies and directions, as VRX's wavefield sums its
//! components (`config::WaveConfig` has the sources).
//!
//! A body in the sea sees the surface's height and the water's orbital
//! velocity and acceleration where it floats; the world turns those into
//! buoyancy, drag on the relative velocity and the Froude-Krylov force.
//! Deep water (depth over half the longest wavelength, ~10 m here) is
//! assumed. The object (0.5 m across) takes the water's motion at its
//! centre; the boat takes it averaged over its waterplane
//! ([`Waves::over_hull`]): a wave shorter than the hull pushes one end
//! while it pulls the other (Faltinsen, *Sea Loads on Ships and Offshore
//! Structures*, 1990, ch. 3: the Froude-Krylov force is the pressure
//! integrated over the hull). At the harbour's 1.3 s peak the waves are
//! 2.8 m long against the 4.9 m hull; at the centre alone, a hull running at
//! a component's phase speed saw its acceleration as a steady push and
//! surfed at 2-3 m/s on 11 cm waves.

use config::{WaveConfig, WaveSpectrum};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, Copy)]
struct Component {
    amplitude_m: f64,
    omega: f64,
    kx: f64,
    ky: f64,
    phase: f64,
    dir: (f64, f64),
}

/// The water at a point on the surface: height, orbital velocity and acceleration (ENU).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WaterAt {
    pub elevation_m: f64,
    pub velocity_m_s: [f64; 3],
    pub acceleration_m_s2: [f64; 3],
}

#[derive(Debug, Clone)]
pub struct Waves {
    components: Vec<Component>,
    /// The direction the sea travels towards, (sin, cos).
    pub direction: (f64, f64),
    /// Mean drift force per metre of hull across the waves, N/m.
    pub drift_n_per_m: f64,
}

/// The spectral density S(omega), m^2 s/rad (DNV-RP-C205 3.5.5).
pub fn spectral_density(cfg: &WaveConfig, omega: f64) -> f64 {
    if omega <= 0.0 || cfg.significant_height_m <= 0.0 {
        return 0.0;
    }
    let hs = cfg.significant_height_m;
    let wp = 2.0 * std::f64::consts::PI / cfg.peak_period_s;
    let pm =
        5.0 / 16.0 * hs * hs * wp.powi(4) * omega.powi(-5) * (-1.25 * (omega / wp).powi(-4)).exp();
    match cfg.spectrum {
        WaveSpectrum::PiersonMoskowitz => pm,
        WaveSpectrum::Jonswap => {
            let gamma = cfg.peak_enhancement;
            let sigma = if omega <= wp { 0.07 } else { 0.09 };
            let e = (-0.5 * ((omega - wp) / (sigma * wp)).powi(2)).exp();
            (1.0 - 0.287 * gamma.ln()) * pm * gamma.powf(e)
        }
    }
}

/// The spectrum's integral over [lo, lo + width] (midpoint rule, 16 points):
/// a component carries its whole bin's energy, wherever in the bin its
/// frequency falls.
fn bin_energy(cfg: &WaveConfig, lo: f64, width: f64) -> f64 {
    let h = width / 16.0;
    (0..16)
        .map(|j| spectral_density(cfg, lo + (j as f64 + 0.5) * h) * h)
        .sum()
}

/// The band the components cover, as multiples of the peak frequency:
/// under 0.5 the spectrum holds e^-20 of its energy, over 3.5 about 1 %.
pub const BAND: [f64; 2] = [0.5, 3.5];

impl Waves {
    /// None for a flat sea. `rng` draws phases, frequencies within their
    /// bands and directions within the spread.
    pub fn new(
        cfg: &WaveConfig,
        gravity: f64,
        water_density: f64,
        mut rng: ChaCha8Rng,
    ) -> Option<Waves> {
        let hs = cfg.significant_height_m;
        if hs <= 0.0 || cfg.components == 0 {
            return None;
        }
        let wp = 2.0 * std::f64::consts::PI / cfg.peak_period_s;
        let n = cfg.components;
        let d_omega = (BAND[1] - BAND[0]) * wp / n as f64;
        let mut components: Vec<Component> = (0..n)
            .map(|i| {
                let lo = BAND[0] * wp + i as f64 * d_omega;
                let omega = lo + rng.random::<f64>() * d_omega;
                let dir = cfg.direction_rad + cfg.spread_rad * (2.0 * rng.random::<f64>() - 1.0);
                let k = omega * omega / gravity;
                let (s, c) = dir.sin_cos();
                Component {
                    amplitude_m: (2.0 * bin_energy(cfg, lo, d_omega)).sqrt(),
                    omega,
                    kx: k * c,
                    ky: k * s,
                    phase: rng.random::<f64>() * 2.0 * std::f64::consts::PI,
                    dir: (s, c),
                }
            })
            .collect();
        // The tails outside the band are folded back in: Hs is as configured.
        let m0: f64 = components
            .iter()
            .map(|c| 0.5 * c.amplitude_m * c.amplitude_m)
            .sum();
        let scale = (hs * hs / 16.0 / m0).sqrt();
        for c in &mut components {
            c.amplitude_m *= scale;
        }
        Some(Waves {
            components,
            direction: cfg.direction_rad.sin_cos(),
            drift_n_per_m: water_density * gravity * hs * hs / 16.0 * cfg.drift_coefficient,
        })
    }

    /// The water at (x, y) on the surface at time t.
    pub fn at(&self, x: f64, y: f64, t: f64) -> WaterAt {
        self.filtered(x, y, t, |_| 1.0)
    }

    /// The water's motion averaged over a rectangle of `length_m` along
    /// `yaw_rad` and `beam_m` across, centred at (x, y): each component
    /// weighted by the rectangle's mean of a plane wave, sinc(k_l L / 2)
    /// sinc(k_b B / 2).
    pub fn over_hull(
        &self,
        x: f64,
        y: f64,
        t: f64,
        yaw_rad: f64,
        length_m: f64,
        beam_m: f64,
    ) -> WaterAt {
        let (sy, cy) = yaw_rad.sin_cos();
        self.filtered(x, y, t, |c| {
            let along = c.kx * cy + c.ky * sy;
            let across = -c.kx * sy + c.ky * cy;
            sinc(0.5 * along * length_m) * sinc(0.5 * across * beam_m)
        })
    }

    fn filtered(&self, x: f64, y: f64, t: f64, weight: impl Fn(&Component) -> f64) -> WaterAt {
        let mut w = WaterAt::default();
        for c in &self.components {
            let (s, co) = (c.kx * x + c.ky * y - c.omega * t + c.phase).sin_cos();
            let f = weight(c);
            if f == 0.0 {
                continue;
            }
            let (s, co) = (f * s, f * co);
            let aw = c.amplitude_m * c.omega;
            let aw2 = aw * c.omega;
            w.elevation_m += c.amplitude_m * co;
            let (u, du) = (aw * co, aw2 * s);
            w.velocity_m_s[0] += u * c.dir.1;
            w.velocity_m_s[1] += u * c.dir.0;
            w.velocity_m_s[2] += aw * s;
            w.acceleration_m_s2[0] += du * c.dir.1;
            w.acceleration_m_s2[1] += du * c.dir.0;
            w.acceleration_m_s2[2] -= aw2 * co;
        }
        w
    }
}

/// sin(x) / x, 1 at 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-6 {
        1.0
    } else {
        x.sin() / x
    }
}

#[cfg(test)]
// Record lengths and frequency indices: small positive numbers.
#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
mod tests {
    use super::*;
    use crate::world::rng_for;

    fn sea(spectrum: WaveSpectrum) -> WaveConfig {
        WaveConfig {
            significant_height_m: 0.5,
            peak_period_s: 4.0,
            spectrum,
            ..WaveConfig::default()
        }
    }

    /// A record at one point: (dt, elevations, vertical velocities).
    fn record(cfg: &WaveConfig, seed: u64, seconds: f64) -> (f64, Vec<f64>, Vec<f64>) {
        let w = Waves::new(cfg, 9.81, 1000.0, rng_for(seed, 6)).expect("a sea");
        let dt = 0.2;
        let n = (seconds / dt) as usize;
        let at: Vec<WaterAt> = (0..n).map(|i| w.at(3.0, -2.0, i as f64 * dt)).collect();
        let eta = at.iter().map(|a| a.elevation_m).collect();
        let vz = at.iter().map(|a| a.velocity_m_s[2]).collect();
        (dt, eta, vz)
    }

    /// Over a 4.9 m hull a sea of 1 m waves averages out; a sea of 60 m
    /// waves passes (its surface nearly whole; its acceleration, which the short
    /// tail carries, in part).
    #[test]
    fn the_hull_averages_out_waves_shorter_than_itself() {
        let mut short = sea(WaveSpectrum::Jonswap);
        short.peak_period_s = 0.8; // 1 m long
        short.spread_rad = 0.0;
        let mut long = short.clone();
        long.peak_period_s = 6.2; // 60 m long
        let rms = |cfg: &WaveConfig, hull: bool, of: fn(&WaterAt) -> f64| {
            let w = Waves::new(cfg, 9.81, 1000.0, rng_for(3, 6)).expect("a sea");
            let a: Vec<f64> = (0..400)
                .map(|i| {
                    let t = f64::from(i) * 0.05;
                    let at = if hull {
                        w.over_hull(1.0, 2.0, t, 0.0, 4.9, 2.4)
                    } else {
                        w.at(1.0, 2.0, t)
                    };
                    of(&at)
                })
                .collect();
            variance(&a).sqrt()
        };
        let acc = |w: &WaterAt| w.acceleration_m_s2[0];
        let (s_point, s_hull) = (rms(&short, false, acc), rms(&short, true, acc));
        assert!(s_hull < 0.2 * s_point, "{s_hull} {s_point}");
        let eta = |w: &WaterAt| w.elevation_m;
        let (l_point, l_hull) = (rms(&long, false, eta), rms(&long, true, eta));
        assert!(l_hull > 0.85 * l_point, "{l_hull} {l_point}");
        let (a_point, a_hull) = (rms(&long, false, acc), rms(&long, true, acc));
        assert!(a_hull > 0.6 * a_point, "{a_hull} {a_point}");
    }

    fn variance(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
    }

    /// The periodogram's variance in [lo, hi) rad/s: a direct DFT (no FFT
    /// needed at this length).
    fn band_energy(dt: f64, x: &[f64], lo: f64, hi: f64) -> f64 {
        let n = x.len();
        let t = n as f64 * dt;
        let d_omega = 2.0 * std::f64::consts::PI / t;
        let mut e = 0.0;
        let mut k = (lo / d_omega).ceil() as usize;
        while (k as f64) * d_omega < hi {
            let w = k as f64 * d_omega;
            let (mut re, mut im) = (0.0, 0.0);
            for (i, v) in x.iter().enumerate() {
                let (s, c) = (w * i as f64 * dt).sin_cos();
                re += v * c;
                im -= v * s;
            }
            // One-sided: |X|^2 * 2 / n^2 is the variance at this frequency.
            e += 2.0 * (re * re + im * im) / (n * n) as f64;
            k += 1;
        }
        e
    }

    /// The spectrum's moment of order `j` over [lo, hi), normalised to the band.
    fn moment(cfg: &WaveConfig, j: i32, lo: f64, hi: f64) -> f64 {
        let n = 20_000;
        let h = (hi - lo) / n as f64;
        (0..n)
            .map(|i| {
                let w = lo + (i as f64 + 0.5) * h;
                w.powi(j) * spectral_density(cfg, w) * h
            })
            .sum()
    }

    #[test]
    fn the_elevation_has_the_spectrums_height_period_and_tail() {
        for spectrum in [WaveSpectrum::Jonswap, WaveSpectrum::PiersonMoskowitz] {
            let cfg = sea(spectrum);
            let wp = 2.0 * std::f64::consts::PI / cfg.peak_period_s;
            let (lo, hi) = (BAND[0] * wp, BAND[1] * wp);
            let m0 = moment(&cfg, 0, lo, hi);
            // Zero-crossing period 2 pi sqrt(m0 / m2), and the share of the
            // energy in the tail above 1.5 omega_p.
            let tz = 2.0 * std::f64::consts::PI * (m0 / moment(&cfg, 2, lo, hi)).sqrt();
            let tail = moment(&cfg, 0, 1.5 * wp, hi) / m0;
            for seed in 0..3 {
                let (dt, eta, vz) = record(&cfg, seed, 1200.0);
                let var = variance(&eta);
                let hs = 4.0 * var.sqrt();
                assert!((hs - 0.5).abs() < 0.05, "{spectrum:?} seed {seed}: Hs {hs}");
                // The surface's vertical speed is d(eta)/dt: its variance is m2.
                let got_tz = 2.0 * std::f64::consts::PI * (var / variance(&vz)).sqrt();
                assert!(
                    (got_tz / tz - 1.0).abs() < 0.05,
                    "{spectrum:?} seed {seed}: Tz {got_tz:.3} s vs {tz:.3} s"
                );
                let got_tail = band_energy(dt, &eta, 1.5 * wp, hi) / var;
                assert!(
                    (got_tail - tail).abs() < 0.03,
                    "{spectrum:?} seed {seed}: tail {got_tail:.3} vs {tail:.3}"
                );
            }
        }
    }

    #[test]
    fn the_orbital_motion_is_the_elevations_rate() {
        let cfg = sea(WaveSpectrum::Jonswap);
        let w = Waves::new(&cfg, 9.81, 1000.0, rng_for(1, 6)).expect("a sea");
        // At the surface, d(eta)/dt = w (linear theory), and the velocity's
        // rate is the acceleration.
        for t in [1.0, 17.3, 250.0] {
            let h = 1e-5;
            let (a, b) = (w.at(2.0, 1.0, t - h), w.at(2.0, 1.0, t + h));
            let deta = (b.elevation_m - a.elevation_m) / (2.0 * h);
            assert!((deta - w.at(2.0, 1.0, t).velocity_m_s[2]).abs() < 1e-6);
            for i in 0..3 {
                let dv = (b.velocity_m_s[i] - a.velocity_m_s[i]) / (2.0 * h);
                assert!((dv - w.at(2.0, 1.0, t).acceleration_m_s2[i]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn a_flat_sea_has_no_waves() {
        assert!(Waves::new(&WaveConfig::default(), 9.81, 1000.0, rng_for(0, 6)).is_none());
    }
}
