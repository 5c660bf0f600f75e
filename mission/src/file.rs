//! Mission files (TOML), written by hand: a path, disturbances, environment.
//!
//! Every error names the file, the line and the key, and says what is allowed.

use std::path::Path as FsPath;

use serde::Deserialize;
use toml::Spanned;

use crate::fault::{Fault, FaultKind, ImuFailure, LinkLoss, Side};
use crate::path::{Path, Piece};

/// A parsed and checked mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    pub name: String,
    pub path: Path,
    pub speed_m_s: f64,
    pub start: [f64; 2],
    pub heading_rad: f64,
    pub disturbances: Vec<Disturbance>,
    pub environment: Option<Environment>,
    /// Where the object starts, when not at the path's start.
    pub object_start: Option<[f64; 2]>,
    /// Boat heading at the start, when not along the path.
    pub usv_heading_rad: Option<f64>,
    pub faults: Vec<Fault>,
}

/// A push on the object (the paper's 1 kN for 0.5 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    pub at_s: f64,
    pub force_n: f64,
    pub duration_s: f64,
    pub direction: Direction,
}

/// Which way a disturbance pushes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Direction {
    /// Perpendicular to the reference's direction at `at_s`, to its left.
    Left,
    Right,
    /// A fixed direction, rad from east counter-clockwise.
    Enu(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Environment {
    pub current_m_s: [f64; 2],
    pub wind_m_s: [f64; 2],
    pub gust_std_m_s: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    #[error(transparent)]
    Io(#[from] config::ReadError),
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}, line {line}: `{key}` {problem}")]
    Invalid {
        file: String,
        line: usize,
        key: String,
        problem: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    name: Option<String>,
    path: Spanned<PathSpec>,
    #[serde(default)]
    disturbance: Vec<Spanned<DisturbanceSpec>>,
    environment: Option<Spanned<EnvironmentSpec>>,
    start: Option<Spanned<StartSpec>>,
    #[serde(default)]
    fault: Vec<Spanned<FaultSpec>>,
}

/// One `[[fault]]`: the keys beyond `kind`, `at_s` and `duration_s` belong
/// to one kind each; a key given to the wrong kind is an error.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultSpec {
    kind: String,
    at_s: f64,
    duration_s: f64,
    imu: Option<String>,
    side: Option<String>,
    delay_ms: Option<f64>,
    force_n: Option<f64>,
    speed_m_s: Option<f64>,
    direction_deg: Option<f64>,
    lost: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathSpec {
    start: Option<Spanned<[f64; 2]>>,
    heading_deg: Option<Spanned<f64>>,
    speed: Spanned<f64>,
    segments: Option<Vec<Spanned<SegmentSpec>>>,
    waypoints: Option<Spanned<Vec<[f64; 2]>>>,
    turn_radius: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
enum SegmentSpec {
    Line { length: f64 },
    Arc { radius: f64, angle_deg: f64 },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DisturbanceSpec {
    at_s: f64,
    force_n: f64,
    duration_s: f64,
    direction: DirectionSpec,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum DirectionSpec {
    Side(String),
    Degrees(f64),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvironmentSpec {
    #[serde(default)]
    current: [f64; 2],
    #[serde(default)]
    wind: [f64; 2],
    gust_std: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StartSpec {
    object: Option<[f64; 2]>,
    usv_heading_deg: Option<f64>,
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.get(..offset.min(text.len()))
        .map_or(1, |t| t.bytes().filter(|&b| b == b'\n').count() + 1)
}

struct Ctx<'a> {
    text: &'a str,
    file: &'a str,
}

impl Ctx<'_> {
    fn err<T>(
        &self,
        span: std::ops::Range<usize>,
        key: &str,
        problem: impl Into<String>,
    ) -> Result<T, MissionError> {
        Err(MissionError::Invalid {
            file: self.file.to_string(),
            line: line_of(self.text, span.start),
            key: key.to_string(),
            problem: problem.into(),
        })
    }
}

impl Ctx<'_> {
    /// The path's start, first heading (rad) and speed.
    fn path_start(&self, p: &PathSpec) -> Result<([f64; 2], f64, f64), MissionError> {
        let start = match &p.start {
            Some(s) => {
                let v = *s.get_ref();
                if !(v[0].is_finite() && v[1].is_finite() && v[0].abs() < 1e6 && v[1].abs() < 1e6) {
                    return self.err(
                        s.span(),
                        "path.start",
                        "must be two finite numbers (m, ENU) within 1000 km",
                    );
                }
                v
            }
            None => [0.0, 0.0],
        };
        let heading = p.heading_deg.as_ref().map_or(0.0, |h| *h.get_ref());
        if let Some(h) = p.heading_deg.as_ref().filter(|_| !heading.is_finite()) {
            return self.err(
                h.span(),
                "path.heading_deg",
                "must be a finite number of degrees",
            );
        }
        let speed = *p.speed.get_ref();
        if !(speed.is_finite() && speed > 0.0 && speed <= 3.0) {
            return self.err(
                p.speed.span(),
                "path.speed",
                format!("= {speed} must be in (0, 3] m/s"),
            );
        }
        Ok((start, heading.to_radians(), speed))
    }

    fn piece(&self, i: usize, s: &Spanned<SegmentSpec>) -> Result<Piece, MissionError> {
        match *s.get_ref() {
            SegmentSpec::Line { length } => {
                if !(length.is_finite() && length > 0.0 && length <= 1e5) {
                    return self.err(
                        s.span(),
                        &format!("path.segments[{i}].line.length"),
                        format!("= {length} must be in (0, 100000] m"),
                    );
                }
                Ok(Piece::Line { length_m: length })
            }
            SegmentSpec::Arc { radius, angle_deg } => {
                if !(radius.is_finite() && (1.0..=1e4).contains(&radius)) {
                    return self.err(
                        s.span(),
                        &format!("path.segments[{i}].arc.radius"),
                        format!("= {radius} must be in [1, 10000] m"),
                    );
                }
                if !(angle_deg.is_finite() && angle_deg != 0.0 && angle_deg.abs() <= 3600.0) {
                    return self.err(
                        s.span(),
                        &format!("path.segments[{i}].arc.angle_deg"),
                        format!(
                            "= {angle_deg} must be non-zero, within +-3600 (positive turns left)"
                        ),
                    );
                }
                Ok(Piece::Arc {
                    radius_m: radius,
                    angle_rad: angle_deg.to_radians(),
                })
            }
        }
    }

    fn waypoints(
        &self,
        w: &Spanned<Vec<[f64; 2]>>,
        turn_radius: Option<&Spanned<f64>>,
    ) -> Result<Path, MissionError> {
        let pts = w.get_ref();
        if pts.len() < 2 {
            return self.err(w.span(), "path.waypoints", "needs at least two points");
        }
        if pts.iter().any(|q| !(q[0].is_finite() && q[1].is_finite())) {
            return self.err(w.span(), "path.waypoints", "must all be finite");
        }
        if pts
            .windows(2)
            .any(|q| (q[1][0] - q[0][0]).hypot(q[1][1] - q[0][1]) < 0.1)
        {
            return self.err(
                w.span(),
                "path.waypoints",
                "has two consecutive points closer than 0.1 m",
            );
        }
        let Some(r) = turn_radius else {
            return self.err(w.span(), "path.turn_radius", "is required with waypoints");
        };
        let v = *r.get_ref();
        if !(v.is_finite() && v > 0.0 && v <= 1e4) {
            return self.err(
                r.span(),
                "path.turn_radius",
                format!("= {v} must be in (0, 10000] m"),
            );
        }
        Ok(Path::from_waypoints(pts, v))
    }

    fn disturbance(
        &self,
        i: usize,
        d: &Spanned<DisturbanceSpec>,
    ) -> Result<Disturbance, MissionError> {
        let span = d.span();
        let d = d.get_ref();
        let key = |k: &str| format!("disturbance[{i}].{k}");
        if !(d.at_s.is_finite() && d.at_s >= 0.0) {
            return self.err(span, &key("at_s"), "must be a time >= 0 s");
        }
        if !(d.force_n.is_finite() && d.force_n >= 0.0 && d.force_n <= 1e5) {
            return self.err(span, &key("force_n"), "must be in [0, 100000] N");
        }
        if !(d.duration_s.is_finite() && d.duration_s > 0.0 && d.duration_s <= 3600.0) {
            return self.err(span, &key("duration_s"), "must be in (0, 3600] s");
        }
        let direction = match &d.direction {
            DirectionSpec::Side(s) if s == "left" => Direction::Left,
            DirectionSpec::Side(s) if s == "right" => Direction::Right,
            DirectionSpec::Side(s) => {
                return self.err(
                    span,
                    &key("direction"),
                    format!("= {s:?}: must be \"left\", \"right\" or degrees in ENU"),
                )
            }
            DirectionSpec::Degrees(deg) if deg.is_finite() => Direction::Enu(deg.to_radians()),
            DirectionSpec::Degrees(_) => {
                return self.err(span, &key("direction"), "must be finite")
            }
        };
        Ok(Disturbance {
            at_s: d.at_s,
            force_n: d.force_n,
            duration_s: d.duration_s,
            direction,
        })
    }

    fn environment(&self, e: &Spanned<EnvironmentSpec>) -> Result<Environment, MissionError> {
        let span = e.span();
        let e = e.get_ref();
        if e.current.iter().any(|c| !(c.is_finite() && c.abs() <= 5.0)) {
            return self.err(
                span,
                "environment.current",
                "must be two numbers within +-5 m/s",
            );
        }
        if e.wind.iter().any(|c| !(c.is_finite() && c.abs() <= 40.0)) {
            return self.err(
                span,
                "environment.wind",
                "must be two numbers within +-40 m/s",
            );
        }
        if let Some(g) = e.gust_std {
            if !(g.is_finite() && (0.0..=20.0).contains(&g)) {
                return self.err(span, "environment.gust_std", "must be in [0, 20] m/s");
            }
        }
        Ok(Environment {
            current_m_s: e.current,
            wind_m_s: e.wind,
            gust_std_m_s: e.gust_std,
        })
    }

    /// Where the object starts and the boat's heading, when given.
    fn start_posture(
        &self,
        s: &Spanned<StartSpec>,
    ) -> Result<(Option<[f64; 2]>, Option<f64>), MissionError> {
        let span = s.span();
        let s = s.get_ref();
        if let Some(o) = s.object {
            if !(o[0].is_finite() && o[1].is_finite()) {
                return self.err(span, "start.object", "must be two finite numbers (m, ENU)");
            }
        }
        if let Some(h) = s.usv_heading_deg {
            if !h.is_finite() {
                return self.err(span, "start.usv_heading_deg", "must be finite");
            }
        }
        Ok((s.object, s.usv_heading_deg.map(f64::to_radians)))
    }
}

impl Mission {
    pub fn load(path: &FsPath) -> Result<Mission, MissionError> {
        let (file, text) = config::read_text(path)?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "mission".into());
        Self::from_toml_str(&text, &file, &stem)
    }

    /// Parses and checks mission text; `file` names it in errors.
    pub fn from_toml_str(
        text: &str,
        file: &str,
        default_name: &str,
    ) -> Result<Mission, MissionError> {
        let spec: FileSpec = toml::from_str(text).map_err(|e| MissionError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let cx = Ctx { text, file };
        let path_span = spec.path.span();
        let p = spec.path.into_inner();
        let (start, heading_rad, speed) = cx.path_start(&p)?;
        let path = match (&p.segments, &p.waypoints) {
            (Some(_), Some(w)) => {
                return cx.err(
                    w.span(),
                    "path.waypoints",
                    "cannot be given together with path.segments: choose one",
                );
            }
            (None, None) => return cx.err(path_span, "path", "needs `segments` or `waypoints`"),
            (Some(segs), None) => {
                if segs.is_empty() {
                    return cx.err(path_span, "path.segments", "must not be empty");
                }
                let pieces = segs
                    .iter()
                    .enumerate()
                    .map(|(i, s)| cx.piece(i, s))
                    .collect::<Result<Vec<_>, _>>()?;
                Path::from_pieces(start, heading_rad, &pieces)
            }
            (None, Some(w)) => cx.waypoints(w, p.turn_radius.as_ref())?,
        };
        let disturbances = spec
            .disturbance
            .iter()
            .enumerate()
            .map(|(i, d)| cx.disturbance(i, d))
            .collect::<Result<Vec<_>, _>>()?;
        let environment = spec
            .environment
            .as_ref()
            .map(|e| cx.environment(e))
            .transpose()?;
        let (object_start, usv_heading_rad) = match &spec.start {
            Some(s) => cx.start_posture(s)?,
            None => (None, None),
        };
        let faults = spec
            .fault
            .iter()
            .enumerate()
            .map(|(i, f)| parse_fault(&cx, i, f))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Mission {
            faults,
            name: spec.name.unwrap_or_else(|| default_name.to_string()),
            path,
            speed_m_s: speed,
            start,
            heading_rad,
            disturbances,
            environment,
            object_start,
            usv_heading_rad,
        })
    }

    /// A mission of `pieces` from `start`, first heading `heading_rad`, at
    /// `speed_m_s`; no disturbance, calm water, the default start posture.
    pub fn from_pieces(
        name: &str,
        start: [f64; 2],
        heading_rad: f64,
        speed_m_s: f64,
        pieces: &[Piece],
    ) -> Mission {
        Mission {
            name: name.into(),
            path: Path::from_pieces(start, heading_rad, pieces),
            speed_m_s,
            start,
            heading_rad,
            disturbances: Vec::new(),
            environment: None,
            object_start: None,
            usv_heading_rad: None,
            faults: Vec::new(),
        }
    }

    /// The paper's circle: radius 20 m about the origin from (0, -20),
    /// counter-clockwise, one lap at 1 m/s.
    pub fn paper_circle() -> Mission {
        let lap = Piece::Arc {
            radius_m: 20.0,
            angle_rad: std::f64::consts::TAU,
        };
        Self::from_pieces("paper-circle", [0.0, -20.0], 0.0, 1.0, &[lap])
    }

    /// The paper's straight line: 60 m east from the origin at 1 m/s.
    pub fn paper_line() -> Mission {
        Self::from_pieces(
            "paper-line",
            [0.0, 0.0],
            0.0,
            1.0,
            &[Piece::Line { length_m: 60.0 }],
        )
    }
}

fn parse_fault(cx: &Ctx<'_>, i: usize, f: &Spanned<FaultSpec>) -> Result<Fault, MissionError> {
    let span = f.span();
    let f = f.get_ref();
    let key = |k: &str| format!("fault[{i}].{k}");
    if !(f.at_s.is_finite() && f.at_s >= 0.0) {
        return cx.err(span, &key("at_s"), "must be a time >= 0 s");
    }
    if !(f.duration_s.is_finite() && f.duration_s > 0.0 && f.duration_s <= 1e5) {
        return cx.err(span, &key("duration_s"), "must be in (0, 100000] s");
    }
    // Each optional key with the kind it belongs to.
    let given: [(&str, bool, &str); 7] = [
        ("lost", f.lost.is_some(), "uav_lost"),
        ("imu", f.imu.is_some(), "imu_invalid"),
        ("side", f.side.is_some(), "thruster_failure"),
        ("delay_ms", f.delay_ms.is_some(), "link_delay"),
        ("force_n", f.force_n.is_some(), "tether_slack"),
        ("speed_m_s", f.speed_m_s.is_some(), "gust"),
        ("direction_deg", f.direction_deg.is_some(), "gust"),
    ];
    if !FaultKind::NAMES.contains(&f.kind.as_str()) {
        return cx.err(
            span,
            &key("kind"),
            format!(
                "= {:?}: must be one of {}",
                f.kind,
                FaultKind::NAMES.join(", ")
            ),
        );
    }
    if let Some((k, _, owner)) = given.iter().find(|(_, g, owner)| *g && *owner != f.kind) {
        return cx.err(span, &key(k), format!("belongs to kind \"{owner}\" only"));
    }
    let kind = match f.kind.as_str() {
        "uav_lost" => FaultKind::UavLost(match f.lost.as_deref() {
            None | Some("both") => LinkLoss::Both,
            Some("uplink") => LinkLoss::Uplink,
            Some("downlink") => LinkLoss::Downlink,
            Some(o) => {
                return cx.err(
                    span,
                    &key("lost"),
                    format!("= {o:?}: must be \"both\", \"uplink\" or \"downlink\""),
                )
            }
        }),
        "uav_gnss_lost" => FaultKind::UavGnssLost,
        "gnss_dropout" => FaultKind::GnssDropout,
        "tracker_dropout" => FaultKind::TrackerDropout,
        "imu_invalid" => FaultKind::ImuInvalid(match f.imu.as_deref() {
            None | Some("nan") => ImuFailure::NotANumber,
            Some("frozen") => ImuFailure::Frozen,
            Some(o) => {
                return cx.err(
                    span,
                    &key("imu"),
                    format!("= {o:?}: must be \"nan\" or \"frozen\""),
                )
            }
        }),
        "thruster_failure" => FaultKind::ThrusterFailure(match f.side.as_deref() {
            Some("port") => Side::Port,
            Some("starboard") => Side::Starboard,
            Some(o) => {
                return cx.err(
                    span,
                    &key("side"),
                    format!("= {o:?}: must be \"port\" or \"starboard\""),
                )
            }
            None => return cx.err(span, &key("side"), "is required: \"port\" or \"starboard\""),
        }),
        "link_delay" => {
            let d = f.delay_ms.unwrap_or(f64::NAN);
            if !(d.is_finite() && d > 0.0 && d <= 10_000.0) {
                return cx.err(span, &key("delay_ms"), "is required, in (0, 10000] ms");
            }
            FaultKind::LinkDelay { delay_s: d * 1e-3 }
        }
        "tether_slack" => {
            let n = f.force_n.unwrap_or(30.0);
            if !(n.is_finite() && n > 0.0 && n <= 1000.0) {
                return cx.err(span, &key("force_n"), "must be in (0, 1000] N");
            }
            FaultKind::TetherSlack { force_n: n }
        }
        _ => {
            let v = f.speed_m_s.unwrap_or(f64::NAN);
            if !(v.is_finite() && v > 0.0 && v <= 40.0) {
                return cx.err(span, &key("speed_m_s"), "is required, in (0, 40] m/s");
            }
            let d = f.direction_deg.unwrap_or(f64::NAN);
            if !d.is_finite() {
                return cx.err(
                    span,
                    &key("direction_deg"),
                    "is required: where the gust blows to, degrees from east, counter-clockwise",
                );
            }
            let (s, c) = d.to_radians().sin_cos();
            FaultKind::Gust {
                wind_m_s: [v * c, v * s],
            }
        }
    };
    Ok(Fault {
        at_s: f.at_s,
        duration_s: f.duration_s,
        kind,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const CIRCLE: &str = r#"
[path]
start = [0.0, -20.0]     # m, ENU
heading_deg = 0.0
speed = 1.0
segments = [
  { arc = { radius = 20.0, angle_deg = 360.0 } },
  { line = { length = 30.0 } },
]

[[disturbance]]
at_s = 40.0
force_n = 1000.0
duration_s = 0.5
direction = "left"

[environment]
current = [0.1, 0.0]
wind = [0.0, 2.0]
"#;

    #[test]
    fn the_documented_example_parses() {
        let m = Mission::from_toml_str(CIRCLE, "c.toml", "c").expect("parses");
        assert!((m.path.length_m() - (40.0 * std::f64::consts::PI + 30.0)).abs() < 1e-9);
        assert_eq!(m.disturbances.len(), 1);
        assert_eq!(m.disturbances[0].direction, Direction::Left);
        assert_eq!(m.environment.map(|e| e.wind_m_s), Some([0.0, 2.0]));
    }

    #[test]
    fn waypoints_parse() {
        let t = "[path]\nspeed = 1.0\nwaypoints = [[0,0],[30,0],[30,30]]\nturn_radius = 8.0\n";
        let m = Mission::from_toml_str(t, "w.toml", "w").expect("parses");
        assert!(m.path.length_m() > 55.0);
    }

    fn error_of(text: &str) -> String {
        match Mission::from_toml_str(text, "bad.toml", "bad") {
            Ok(_) => String::from("no error"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn errors_name_file_line_key_and_what_is_allowed() {
        let e = error_of("[path]\nspeed = 1.0\nsegments = [\n  { arc = { radius = -5.0, angle_deg = 90.0 } },\n]\n");
        assert!(
            e.contains("bad.toml")
                && e.contains("line 4")
                && e.contains("segments[0].arc.radius")
                && e.contains("[1, 10000]"),
            "{e}"
        );
        let e = error_of("[path]\nspeed = 9.0\nsegments = [{ line = { length = 5.0 } }]\n");
        assert!(
            e.contains("line 2") && e.contains("path.speed") && e.contains("(0, 3]"),
            "{e}"
        );
        let e = error_of("[path]\nsped = 1.0\n");
        assert!(
            e.contains("bad.toml") && e.contains("sped") && e.contains("line 2"),
            "{e}"
        );
        let e = error_of("[path]\nspeed = 1.0\nsegments = [{ spiral = { turns = 2 } }]\n");
        assert!(e.contains("spiral"), "{e}");
        let e = error_of("[path]\nspeed = 1.0\nsegments = [{ line = { length = 5.0 } }]\n[[disturbance]]\nat_s = 1.0\nforce_n = 10.0\nduration_s = 0.5\ndirection = \"up\"\n");
        assert!(
            e.contains("line 4") && e.contains("disturbance[0].direction") && e.contains("left"),
            "{e}"
        );
        let e = error_of("[path]\nspeed = 1.0\n");
        assert!(e.contains("segments") && e.contains("waypoints"), "{e}");
    }

    const LINE: &str = "[path]\nspeed = 1.0\nsegments = [{ line = { length = 50.0 } }]\n";

    #[test]
    fn faults_parse_with_their_own_keys() {
        let t = format!("{LINE}[[fault]]\nkind = \"gust\"\nat_s = 10\nduration_s = 5\nspeed_m_s = 8\ndirection_deg = 90\n[[fault]]\nkind = \"thruster_failure\"\nat_s = 20\nduration_s = 3\nside = \"port\"\n[[fault]]\nkind = \"imu_invalid\"\nat_s = 1\nduration_s = 1\nimu = \"frozen\"\n");
        let m = Mission::from_toml_str(&t, "f.toml", "f").expect("parses");
        assert_eq!(m.faults.len(), 3);
        match m.faults[0].kind {
            FaultKind::Gust { wind_m_s } => {
                assert!(wind_m_s[0].abs() < 1e-9 && (wind_m_s[1] - 8.0).abs() < 1e-9)
            }
            k => panic!("{k:?}"),
        }
        assert_eq!(m.faults[1].kind, FaultKind::ThrusterFailure(Side::Port));
        assert_eq!(m.faults[2].kind, FaultKind::ImuInvalid(ImuFailure::Frozen));
        assert!(m.faults[1].active(22.9) && !m.faults[1].active(23.0));
    }

    #[test]
    fn fault_errors_name_the_key_and_the_choices() {
        let e = error_of(&format!(
            "{LINE}[[fault]]\nkind = \"meteor\"\nat_s = 1\nduration_s = 1\n"
        ));
        assert!(
            e.contains("line 4") && e.contains("fault[0].kind") && e.contains("gnss_dropout"),
            "{e}"
        );
        let e = error_of(&format!(
            "{LINE}[[fault]]\nkind = \"gnss_dropout\"\nat_s = 1\nduration_s = 1\nside = \"port\"\n"
        ));
        assert!(
            e.contains("fault[0].side") && e.contains("thruster_failure"),
            "{e}"
        );
        let e = error_of(&format!(
            "{LINE}[[fault]]\nkind = \"link_delay\"\nat_s = 1\nduration_s = 1\n"
        ));
        assert!(
            e.contains("fault[0].delay_ms") && e.contains("required"),
            "{e}"
        );
        let e = error_of(&format!(
            "{LINE}[[fault]]\nkind = \"uav_lost\"\nat_s = -1\nduration_s = 1\n"
        ));
        assert!(e.contains("fault[0].at_s"), "{e}");
    }
}
