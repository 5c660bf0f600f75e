//! Paths made of straight lines and circular arcs, and the object's
//! time-parametrised reference along them at constant speed.

use hal::{EnuPoint, EnuVector};

/// One piece of a path, in the horizontal plane (ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    Line {
        start: [f64; 2],
        /// Direction of travel, rad from east, counter-clockwise.
        heading_rad: f64,
        length_m: f64,
    },
    Arc {
        center: [f64; 2],
        radius_m: f64,
        /// Angle of the start point as seen from the centre, rad.
        start_angle_rad: f64,
        /// Signed sweep, rad: positive turns left (counter-clockwise).
        sweep_rad: f64,
    },
}

impl Segment {
    pub fn length_m(&self) -> f64 {
        match *self {
            Segment::Line { length_m, .. } => length_m,
            Segment::Arc {
                radius_m,
                sweep_rad,
                ..
            } => radius_m * sweep_rad.abs(),
        }
    }

    /// Position and unit tangent at arc length `s` from the segment's start.
    pub fn at(&self, s: f64) -> ([f64; 2], [f64; 2]) {
        match *self {
            Segment::Line {
                start, heading_rad, ..
            } => {
                let (sn, cs) = heading_rad.sin_cos();
                ([start[0] + s * cs, start[1] + s * sn], [cs, sn])
            }
            Segment::Arc {
                center,
                radius_m,
                start_angle_rad,
                sweep_rad,
            } => {
                let dir = sweep_rad.signum();
                let a = start_angle_rad + dir * s / radius_m;
                let (sn, cs) = a.sin_cos();
                (
                    [center[0] + radius_m * cs, center[1] + radius_m * sn],
                    [-dir * sn, dir * cs],
                )
            }
        }
    }

    /// Heading at the end, rad.
    pub fn end_heading_rad(&self) -> f64 {
        let (_, t) = self.at(self.length_m());
        t[1].atan2(t[0])
    }
}

/// A sequence of segments, each starting where the last ended.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Path {
    segments: Vec<Segment>,
    /// Arc length at the start of each segment.
    offsets: Vec<f64>,
    length_m: f64,
}

/// What to build a path from: pieces relative to the end of the previous one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    Line {
        length_m: f64,
    },
    /// Positive `angle_rad` turns left.
    Arc {
        radius_m: f64,
        angle_rad: f64,
    },
}

impl Path {
    /// Chains pieces from `start`, first heading `heading_rad`.
    pub fn from_pieces(start: [f64; 2], heading_rad: f64, pieces: &[Piece]) -> Path {
        let mut p = start;
        let mut h = heading_rad;
        let mut segments = Vec::with_capacity(pieces.len());
        for piece in pieces {
            let seg = match *piece {
                Piece::Line { length_m } => Segment::Line {
                    start: p,
                    heading_rad: h,
                    length_m,
                },
                Piece::Arc {
                    radius_m,
                    angle_rad,
                } => {
                    // The centre is to the left for a left turn.
                    let side = angle_rad.signum();
                    let (sn, cs) = h.sin_cos();
                    let center = [p[0] - side * radius_m * sn, p[1] + side * radius_m * cs];
                    Segment::Arc {
                        center,
                        radius_m,
                        start_angle_rad: (p[1] - center[1]).atan2(p[0] - center[0]),
                        sweep_rad: angle_rad,
                    }
                }
            };
            let (end, _) = seg.at(seg.length_m());
            p = end;
            h = seg.end_heading_rad();
            segments.push(seg);
        }
        Self::from_segments(segments)
    }

    /// Straight lines between waypoints, their corners rounded with arcs of
    /// `turn_radius_m` tangent to both lines (shrunk where a leg is too short).
    pub fn from_waypoints(points: &[[f64; 2]], turn_radius_m: f64) -> Path {
        if points.len() < 2 {
            return Path::default();
        }
        let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
        let dist = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]);
        let mut pieces = Vec::new();
        let mut cut_in = 0.0; // length taken off the start of the current leg
        for i in 0..points.len() - 1 {
            let leg = dist(points[i], points[i + 1]);
            let mut cut_out = 0.0;
            let mut turn = None;
            if i + 2 < points.len() {
                let h0 = heading(points[i], points[i + 1]);
                let h1 = heading(points[i + 1], points[i + 2]);
                let delta = hal::frame::wrap_angle(h1 - h0);
                if delta.abs() > 1e-9 {
                    let next = dist(points[i + 1], points[i + 2]);
                    // Tangent length of the fillet: what is left of this leg, half the next.
                    let want = turn_radius_m * (delta.abs() / 2.0).tan();
                    let t = want.min((leg - cut_in).max(0.0)).min(0.5 * next);
                    let r = if want > 0.0 {
                        turn_radius_m * t / want
                    } else {
                        0.0
                    };
                    cut_out = t;
                    if r > 1e-9 {
                        turn = Some((r, delta, t));
                    }
                }
            }
            let straight = (leg - cut_in - cut_out).max(0.0);
            if straight > 1e-9 {
                pieces.push(Piece::Line { length_m: straight });
            }
            match turn {
                Some((r, delta, t)) => {
                    pieces.push(Piece::Arc {
                        radius_m: r,
                        angle_rad: delta,
                    });
                    cut_in = t;
                }
                None => cut_in = 0.0,
            }
        }
        let h0 = heading(points[0], points[1]);
        Path::from_pieces(points[0], h0, &pieces)
    }

    pub fn from_segments(segments: Vec<Segment>) -> Path {
        let mut offsets = Vec::with_capacity(segments.len());
        let mut total = 0.0;
        for s in &segments {
            offsets.push(total);
            total += s.length_m();
        }
        Path {
            segments,
            offsets,
            length_m: total,
        }
    }

    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Position and unit tangent at arc length `s` (clamped to the path).
    pub fn at(&self, s: f64) -> Option<([f64; 2], [f64; 2])> {
        let s = s.clamp(0.0, self.length_m);
        let i = self.offsets.iter().rposition(|&o| o <= s)?;
        self.segments.get(i).map(|seg| seg.at(s - self.offsets[i]))
    }
}

/// The object's reference: the path at constant speed; it stops at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub path: Path,
    pub speed_m_s: f64,
}

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSample {
    pub position: EnuPoint,
    pub velocity: EnuVector,
    /// The path's direction here, rad (kept at the end, where velocity is zero).
    pub heading_rad: f64,
}

impl Reference {
    /// Time to travel the whole path, s.
    pub fn duration_s(&self) -> f64 {
        if self.speed_m_s > 0.0 {
            self.path.length_m() / self.speed_m_s
        } else {
            0.0
        }
    }

    /// As [`Reference::at`], but past the end it goes on straight along the
    /// last direction at speed (where the boat leads the object at the end).
    pub fn at_extended(&self, t_s: f64) -> ReferenceSample {
        let s = self.speed_m_s * t_s.max(0.0);
        let over = s - self.path.length_m();
        let end = self.at(t_s);
        if over <= 0.0 {
            return end;
        }
        let (sn, cs) = end.heading_rad.sin_cos();
        ReferenceSample {
            position: EnuPoint::new(end.position.x + over * cs, end.position.y + over * sn, 0.0),
            velocity: EnuVector::new(self.speed_m_s * cs, self.speed_m_s * sn, 0.0),
            heading_rad: end.heading_rad,
        }
    }

    pub fn at(&self, t_s: f64) -> ReferenceSample {
        let s = self.speed_m_s * t_s.max(0.0);
        let moving = s < self.path.length_m();
        match self.path.at(s) {
            Some((p, tan)) => {
                let v = if moving { self.speed_m_s } else { 0.0 };
                ReferenceSample {
                    position: EnuPoint::new(p[0], p[1], 0.0),
                    velocity: EnuVector::new(v * tan[0], v * tan[1], 0.0),
                    heading_rad: tan[1].atan2(tan[0]),
                }
            }
            None => ReferenceSample {
                position: EnuPoint::origin(),
                velocity: EnuVector::zero(),
                heading_rad: 0.0,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI, TAU};

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9
    }

    #[test]
    fn the_papers_circle_goes_round_counter_clockwise() {
        // From (0, -20) heading east, a left turn of radius 20: centre at the origin.
        let p = Path::from_pieces(
            [0.0, -20.0],
            0.0,
            &[Piece::Arc {
                radius_m: 20.0,
                angle_rad: TAU,
            }],
        );
        assert!((p.length_m() - TAU * 20.0).abs() < 1e-9);
        let (q, t) = p.at(0.25 * TAU * 20.0).expect("on path");
        assert!(close(q, [20.0, 0.0]), "{q:?}");
        assert!(close(t, [0.0, 1.0]), "{t:?}");
        let (end, _) = p.at(p.length_m()).expect("end");
        assert!(close(end, [0.0, -20.0]));
    }

    #[test]
    fn pieces_chain_with_continuous_position_and_heading() {
        let p = Path::from_pieces(
            [1.0, 2.0],
            0.3,
            &[
                Piece::Line { length_m: 10.0 },
                Piece::Arc {
                    radius_m: 5.0,
                    angle_rad: -FRAC_PI_2,
                },
                Piece::Line { length_m: 3.0 },
                Piece::Arc {
                    radius_m: 8.0,
                    angle_rad: PI,
                },
            ],
        );
        let mut s = 0.0;
        let (mut last, mut last_t) = p.at(0.0).expect("start");
        while s < p.length_m() {
            s += 0.01;
            let (q, t) = p.at(s).expect("on path");
            assert!((q[0] - last[0]).hypot(q[1] - last[1]) < 0.0101);
            assert!((t[0] - last_t[0]).hypot(t[1] - last_t[1]) < 0.01);
            (last, last_t) = (q, t);
        }
    }

    #[test]
    fn waypoints_get_tangent_fillets() {
        let p = Path::from_waypoints(&[[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]], 8.0);
        // Line 22, quarter circle r 8, line 22.
        let expect = 22.0 + 0.25 * TAU * 8.0 + 22.0;
        assert!((p.length_m() - expect).abs() < 1e-9, "{}", p.length_m());
        let (end, t) = p.at(p.length_m()).expect("end");
        assert!(close(end, [30.0, 30.0]), "{end:?}");
        assert!(close(t, [0.0, 1.0]));
    }

    #[test]
    fn reference_moves_at_constant_speed_then_stops() {
        let r = Reference {
            path: Path::from_pieces([0.0, 0.0], 0.0, &[Piece::Line { length_m: 60.0 }]),
            speed_m_s: 1.5,
        };
        assert!((r.duration_s() - 40.0).abs() < 1e-12);
        let a = r.at(10.0);
        assert!((a.position.x - 15.0).abs() < 1e-12);
        assert!((a.velocity.x - 1.5).abs() < 1e-12);
        let end = r.at(100.0);
        assert!((end.position.x - 60.0).abs() < 1e-12);
        assert_eq!(end.velocity, EnuVector::zero());
    }
}
