//! The reference's progress along its path. The paper's reference runs with
//! the mission clock whatever the object does; ours waits for the object
//! (`config::CaptureConfig`): the team first brings it to the path (the
//! capture), then the reference runs at full speed while the object keeps
//! up, and stands while it is far behind.

use config::CaptureConfig;
use hal::{EnuPoint, EnuVector};

use crate::path::{Reference, ReferenceSample};

/// Where the mission is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Bringing the object to the path: the reference waits or is speeding up.
    Capturing,
    /// The reference at full speed with the object on it.
    Tracking,
}

/// The reference's time along the path (`tau`, s at the path's speed) and
/// its rate against the mission clock.
#[derive(Debug, Clone)]
pub struct Progress {
    cfg: CaptureConfig,
    tau: f64,
    rate: f64,
    /// The rate it is heading for (from the last object seen).
    target: f64,
    last_t: Option<f64>,
    phase: Phase,
}

impl Progress {
    pub fn new(cfg: &CaptureConfig) -> Progress {
        let on = cfg.enabled;
        Progress {
            cfg: cfg.clone(),
            tau: 0.0,
            rate: if on { cfg.min_rate } else { 1.0 },
            target: if on { cfg.min_rate } else { 1.0 },
            last_t: None,
            phase: if on {
                Phase::Capturing
            } else {
                Phase::Tracking
            },
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }
    /// The reference's time, s.
    pub fn tau(&self) -> f64 {
        self.tau
    }
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// To mission time `t`, with the object where it is now (`None`: not
    /// known, the reference waits). Returns the new phase when it changed.
    pub fn update(&mut self, t: f64, object: Option<EnuPoint>, r: &Reference) -> Option<Phase> {
        let dt = self.last_t.map_or(0.0, |l| (t - l).max(0.0));
        self.last_t = Some(t);
        if !self.cfg.enabled {
            self.tau = t.max(0.0);
            return None;
        }
        let (advance, rate) = ramp(self.rate, self.target, self.cfg.ramp_s, dt);
        self.tau += advance;
        self.rate = rate;
        let locked = self.phase == Phase::Tracking && !self.cfg.after_capture;
        self.target = match object {
            _ if locked => 1.0,
            Some(p) => self.wanted_rate(p, &r.at(self.tau)),
            None => self.cfg.min_rate,
        };
        let at = r.at(self.tau).position;
        let near = object.is_some_and(|p| p.horizontal_distance(at) <= self.cfg.near_m);
        // The capture ends once: a hit later is a recovery, not a capture.
        if self.phase == Phase::Capturing && self.rate >= 1.0 && near {
            self.phase = Phase::Tracking;
            return Some(Phase::Tracking);
        }
        None
    }

    /// Full speed within `near_m`, standing from `far_m`, linear between;
    /// the object ahead of the reference counts only sideways.
    fn wanted_rate(&self, object: EnuPoint, at: &ReferenceSample) -> f64 {
        let (s, c) = at.heading_rad.sin_cos();
        let (dx, dy) = (object.x - at.position.x, object.y - at.position.y);
        let along = dx * c + dy * s;
        let across = -dx * s + dy * c;
        let d = across.hypot(along.min(0.0));
        let (near, far) = (self.cfg.near_m, self.cfg.far_m);
        ((far - d) / (far - near)).clamp(self.cfg.min_rate, 1.0)
    }

    /// The reference `dt` s from now, its rate heading for the current
    /// target: what the MPC's stages track.
    pub fn ahead(&self, r: &Reference, dt: f64) -> ReferenceSample {
        let (tau, rate) = self.stage(dt);
        scaled(r.at(tau), rate)
    }

    /// The reference time and rate `dt` s from now, as [`Progress::ahead`]
    /// has them.
    pub fn stage(&self, dt: f64) -> (f64, f64) {
        let (advance, rate) = ramp(self.rate, self.target, self.cfg.ramp_s, dt.max(0.0));
        (self.tau + advance, rate)
    }

    /// The reference now.
    pub fn now(&self, r: &Reference) -> ReferenceSample {
        scaled(r.at(self.tau), self.rate)
    }
}

/// The reference's velocity at `rate` times the path's speed.
fn scaled(mut s: ReferenceSample, rate: f64) -> ReferenceSample {
    s.velocity = EnuVector::new(s.velocity.x * rate, s.velocity.y * rate, 0.0);
    s
}

/// A rate moving from `rate` towards `target` at 1 / `ramp_s` per second
/// for `dt`: the reference time it covers, and the rate at the end.
fn ramp(rate: f64, target: f64, ramp_s: f64, dt: f64) -> (f64, f64) {
    let gap = target - rate;
    if ramp_s <= 0.0 || gap == 0.0 {
        return (target * dt, target);
    }
    let slope = gap.signum() / ramp_s;
    let t_reach = (gap.abs() * ramp_s).min(dt);
    let end = rate + slope * t_reach;
    let advance = 0.5 * (rate + end) * t_reach + target * (dt - t_reach).max(0.0);
    let end = if t_reach < dt { target } else { end };
    (advance, end)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::{Path, Piece};

    fn line() -> Reference {
        Reference {
            path: Path::from_pieces([0.0, 0.0], 0.0, &[Piece::Line { length_m: 100.0 }]),
            speed_m_s: 1.0,
        }
    }

    /// On, and standing when far (the shipped default is off).
    fn cfg() -> CaptureConfig {
        CaptureConfig {
            enabled: true,
            min_rate: 0.0,
            ..CaptureConfig::default()
        }
    }

    #[test]
    fn the_ramp_covers_the_area_under_the_rate() {
        let (a, r) = ramp(0.0, 1.0, 5.0, 2.0);
        assert!((a - 0.4).abs() < 1e-12 && (r - 0.4).abs() < 1e-12);
        let (a, r) = ramp(0.0, 1.0, 5.0, 7.0);
        assert!((a - (2.5 + 2.0)).abs() < 1e-12 && r == 1.0, "{a} {r}");
        let (a, r) = ramp(1.0, 0.0, 5.0, 10.0);
        assert!((a - 2.5).abs() < 1e-12 && r == 0.0, "{a} {r}");
        assert_eq!(ramp(0.3, 0.3, 5.0, 1.0), (0.3, 0.3));
    }

    /// Ticks of 10 ms over [from, until] cs with the object where
    /// `object(t, tau)` puts it.
    fn run_from(
        p: &mut Progress,
        from_cs: u32,
        until_cs: u32,
        object: impl Fn(f64, f64) -> EnuPoint,
    ) -> Vec<Phase> {
        let r = line();
        let mut changes = Vec::new();
        for k in from_cs..=until_cs {
            let t = f64::from(k) * 0.01;
            let o = object(t, p.tau());
            changes.extend(p.update(t, Some(o), &r));
        }
        changes
    }

    fn run(p: &mut Progress, until_cs: u32, object: impl Fn(f64, f64) -> EnuPoint) -> Vec<Phase> {
        run_from(p, 0, until_cs, object)
    }

    #[test]
    fn the_reference_waits_for_an_object_far_off_the_path() {
        let mut p = Progress::new(&cfg());
        let changes = run(&mut p, 3000, |_, _| EnuPoint::new(0.0, 3.0, 0.0));
        assert!(p.tau() < 1e-9 && changes.is_empty(), "{}", p.tau());
        assert_eq!(p.phase(), Phase::Capturing);
    }

    #[test]
    fn far_off_the_reference_crawls_at_its_least_rate() {
        let mut p = Progress::new(&CaptureConfig {
            min_rate: 0.3,
            ..cfg()
        });
        run(&mut p, 1000, |_, _| EnuPoint::new(0.0, 3.0, 0.0));
        assert!((p.tau() - 3.0).abs() < 0.01, "{}", p.tau());
    }

    #[test]
    fn an_object_on_the_reference_is_captured_once_at_full_speed() {
        let mut p = Progress::new(&cfg());
        let changes = run(&mut p, 2000, |_, tau| EnuPoint::new(tau, 0.1, 0.0));
        assert_eq!(changes, vec![Phase::Tracking]);
        assert!((p.rate() - 1.0).abs() < 1e-12);
        // 5 s of ramp cover 2.5 s of path: 20 s of clock are 17.5 s of path.
        assert!((p.tau() - 17.5).abs() < 0.02, "{}", p.tau());
    }

    #[test]
    fn an_object_ahead_of_the_reference_does_not_hold_it() {
        let mut p = Progress::new(&cfg());
        run(&mut p, 1000, |_, tau| EnuPoint::new(tau + 5.0, 0.0, 0.0));
        assert!((p.rate() - 1.0).abs() < 1e-12, "{}", p.rate());
    }

    #[test]
    fn after_a_hit_it_waits_again_unless_told_to_run_on() {
        for after in [true, false] {
            let mut p = Progress::new(&CaptureConfig {
                after_capture: after,
                ..cfg()
            });
            run(&mut p, 1000, |_, tau| EnuPoint::new(tau, 0.0, 0.0));
            let before = p.tau();
            // Thrown 4 m sideways and left there for 20 s.
            run_from(&mut p, 1001, 3000, |_, tau| EnuPoint::new(tau, 4.0, 0.0));
            let gained = p.tau() - before;
            if after {
                assert!(gained < 3.0, "{gained}");
            } else {
                assert!(gained > 19.0, "{gained}");
                assert_eq!(p.phase(), Phase::Tracking);
            }
        }
    }

    #[test]
    fn disabled_it_is_the_mission_clock() {
        let mut p = Progress::new(&CaptureConfig {
            enabled: false,
            ..cfg()
        });
        let changes = run(&mut p, 1200, |_, _| EnuPoint::new(0.0, 9.0, 0.0));
        assert!((p.tau() - 12.0).abs() < 1e-9 && changes.is_empty());
        let r = line();
        assert!((p.ahead(&r, 2.0).position.x - 14.0).abs() < 1e-9);
        assert!((p.now(&r).velocity.x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_stages_see_the_rate_ramping() {
        let mut p = Progress::new(&cfg());
        let r = line();
        p.update(0.0, Some(EnuPoint::origin()), &r);
        // Standing, heading for full speed: 1 s ahead is 0.1 m on.
        let a = p.ahead(&r, 1.0);
        assert!((a.position.x - 0.1).abs() < 1e-9, "{:?}", a.position);
        assert!((a.velocity.x - 0.2).abs() < 1e-9);
        assert!(p.now(&r).velocity.x.abs() < 1e-12);
    }
}
