//! The vessel's record (or a bag of its topics) through `VesselCore`.

use std::path::Path;

use anyhow::Context;
use config::Config;
use drivers::ros::usv_node::core::{
    datum_msg, Received, Settings, VesselCore, VesselInput, VesselParams,
};
use drivers::ros::usv_node::record::{self, Item};
use hal::Timestamp;
use serde::Serialize;

use super::{Difference, ReplayArgs};
use crate::plot::{self, Panel};

#[derive(Debug, Default, Serialize)]
pub struct Comparison {
    pub identical: bool,
    /// `recorded`, or the file that replaced the recorded configuration.
    pub config: String,
    pub cycles: u64,
    pub inputs: u64,
    pub thrust_recorded: u64,
    pub thrust_replayed: u64,
    pub thrust_equal: u64,
    /// Largest difference of a normalised thrust command (-1..1).
    pub thrust_max_diff: f64,
    /// Root mean square of those differences.
    pub thrust_rms_diff: f64,
    /// The commands within 0.05 of the recorded (5 % of full scale).
    pub thrust_within_5pct: u64,
    pub odom_recorded: u64,
    pub odom_replayed: u64,
    pub odom_equal: u64,
    pub first_difference: Option<Difference>,
    pub from_s: f64,
    pub until_s: Option<f64>,
    #[serde(skip)]
    series: Traces,
}

/// Port and starboard commands over time, recorded and replayed.
#[derive(Default)]
struct Traces {
    recorded: [Vec<(f64, f64)>; 2],
    replayed: [Vec<(f64, f64)>; 2],
}

impl std::fmt::Debug for Traces {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (a, b) = (self.recorded[0].len(), self.replayed[0].len());
        write!(f, "Traces({a} recorded, {b} replayed)")
    }
}

/// What the replay made in one cycle, waiting for the record's outputs.
#[derive(Debug, Default)]
struct Pending {
    t_s: f64,
    thrust: [Option<f32>; 2],
    odom: Option<Vec<u8>>,
}

const SIDES: [&str; 2] = ["port (left)", "starboard (right)"];

impl Comparison {
    fn differ(&mut self, t_s: f64, topic: &'static str, recorded: String, replayed: String) {
        Difference::keep_first(&mut self.first_difference, t_s, topic, recorded, replayed);
    }

    /// The record's outputs of a cycle the replay left unmatched.
    fn close(&mut self, p: &mut Pending) {
        for (side, v) in p.thrust.iter_mut().enumerate() {
            if let Some(v) = v.take() {
                self.differ(p.t_s, SIDES[side], "nothing".into(), v.to_string());
            }
        }
        if p.odom.take().is_some() {
            self.differ(p.t_s, "odometry", "nothing".into(), "a message".into());
        }
    }

    fn thrust(&mut self, p: &mut Pending, side: usize, v: f32) {
        self.thrust_recorded += 1;
        self.series.recorded[side].push((p.t_s, f64::from(v)));
        match p.thrust[side].take() {
            Some(r) => {
                let d = (f64::from(r) - f64::from(v)).abs();
                self.thrust_max_diff = self.thrust_max_diff.max(d);
                self.thrust_rms_diff += d * d;
                self.thrust_within_5pct += u64::from(d <= 0.05);
                if r.to_bits() == v.to_bits() {
                    self.thrust_equal += 1;
                } else {
                    self.differ(p.t_s, SIDES[side], v.to_string(), r.to_string());
                }
            }
            None => self.differ(p.t_s, SIDES[side], v.to_string(), "nothing".into()),
        }
    }

    fn odom(&mut self, p: &mut Pending, bytes: &[u8]) {
        self.odom_recorded += 1;
        match p.odom.take() {
            Some(r) if r == bytes => self.odom_equal += 1,
            Some(_) => self.differ(p.t_s, "odometry", "a message".into(), "another".into()),
            None => self.differ(p.t_s, "odometry", "a message".into(), "nothing".into()),
        }
    }
}

/// `config_path`: the global `--config`, when given (`cfg` is it loaded).
pub fn run(cfg: &Config, config_path: Option<&Path>, args: &ReplayArgs) -> anyhow::Result<()> {
    let rec = read(args)?;
    let cfg = super::config(cfg, config_path, rec.metadata.get("config"))?;
    let params: VesselParams = match rec.metadata.get("params") {
        Some(p) => serde_json::from_str(p).context("the record's node parameters")?,
        None => VesselParams::default(),
    };
    let mut items = rec.items;
    let has_datum = items
        .iter()
        .any(|i| matches!(i, Item::Input(r) if matches!(r.input, VesselInput::Datum(_))));
    if !has_datum || args.datum.is_some() {
        items.insert(0, datum_input(args, &cfg, &items)?);
    }
    let mut core = VesselCore::new(Settings::new(cfg, params));
    let mut c = compare(&mut core, &items, args.from.unwrap_or(0.0), args.until);
    c.config = super::config_name(config_path);
    let out = super::out_dir(args);
    draw(&out, &c)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        print_table(&c, &out);
    }
    Ok(())
}

fn read(args: &ReplayArgs) -> anyhow::Result<record::VesselRecord> {
    let name = args.file.display().to_string();
    if args.file.extension().is_some_and(|e| e == "bag") {
        return Ok(record::read_bag(&args.file)?);
    }
    let bytes = std::fs::read(&args.file).with_context(|| name.clone())?;
    record::read(&bytes).with_context(|| name)
}

/// A datum for a record without one (a bag), or `--datum` over the
/// recorded one: given or the configuration's, as the vessel's first input.
fn datum_input(args: &ReplayArgs, cfg: &Config, items: &[Item]) -> anyhow::Result<Item> {
    let origin = match &args.datum {
        Some(v) => hal::GeodeticPosition::from_slice(v)
            .context("--datum: latitude in [-90, 90], longitude in [-180, 180]")?,
        None => geodesy::LocalDatum::from_config(&cfg.sensors.gnss.datum).origin,
    };
    let at = items.iter().find_map(|i| match i {
        Item::Input(r) => Some(r.at),
        _ => None,
    });
    Ok(Item::Input(Box::new(Received {
        at: at.unwrap_or(Timestamp::from_nanos(0)),
        input: VesselInput::Datum(datum_msg(&origin)),
    })))
}

fn secs(t: Timestamp, t0: Timestamp) -> f64 {
    t.saturating_since(t0).as_secs_f64()
}

/// Feeds every input, runs every recorded cycle, compares within
/// `[from_s, until_s]` (s after the first cycle).
fn compare(core: &mut VesselCore, items: &[Item], from_s: f64, until_s: Option<f64>) -> Comparison {
    let mut c = Comparison {
        from_s,
        until_s,
        ..Comparison::default()
    };
    let t0 = items.iter().find_map(|i| match i {
        Item::Cycle(t) => Some(*t),
        _ => None,
    });
    let Some(t0) = t0 else {
        return c;
    };
    let inside = |t: f64| t >= from_s && until_s.is_none_or(|u| t <= u);
    let mut p = Pending::default();
    for item in items {
        match item {
            Item::Input(r) => {
                if until_s.is_some_and(|u| secs(r.at, t0) > u) {
                    break;
                }
                c.inputs += 1;
                core.apply(r);
            }
            Item::Cycle(t) => {
                c.close(&mut p);
                let t_s = secs(*t, t0);
                if until_s.is_some_and(|u| t_s > u) {
                    break;
                }
                let out = core.cycle(*t);
                p = Pending {
                    t_s,
                    ..Pending::default()
                };
                if !inside(t_s) {
                    continue;
                }
                c.cycles += 1;
                if let Ok((l, r)) = &out.thrust {
                    c.thrust_replayed += 2;
                    p.thrust = [Some(l.data), Some(r.data)];
                    c.series.replayed[0].push((t_s, f64::from(l.data)));
                    c.series.replayed[1].push((t_s, f64::from(r.data)));
                }
                if let Some(o) = &out.odom {
                    c.odom_replayed += 1;
                    p.odom = drivers::ros::recording::encode(o).ok();
                }
            }
            Item::Left(t, v) if inside(secs(*t, t0)) => c.thrust(&mut p, 0, *v),
            Item::Right(t, v) if inside(secs(*t, t0)) => c.thrust(&mut p, 1, *v),
            Item::Odom(t, b) if inside(secs(*t, t0)) => c.odom(&mut p, b),
            Item::Left(..) | Item::Right(..) | Item::Odom(..) => {}
        }
    }
    c.close(&mut p);
    #[allow(clippy::cast_precision_loss)]
    let n = c.thrust_recorded.max(1) as f64;
    c.thrust_rms_diff = (c.thrust_rms_diff / n).sqrt();
    c.identical = c.first_difference.is_none()
        && c.thrust_recorded == c.thrust_replayed
        && c.odom_recorded == c.odom_replayed;
    c
}

fn draw(out: &Path, c: &Comparison) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
    let s = &c.series;
    let panels = [
        Panel {
            title: "port thrust command (VRX left, -1..1)",
            series: vec![
                ("recorded", s.recorded[0].clone()),
                ("replayed", s.replayed[0].clone()),
            ],
        },
        Panel {
            title: "starboard thrust command (VRX right, -1..1)",
            series: vec![
                ("recorded", s.recorded[1].clone()),
                ("replayed", s.replayed[1].clone()),
            ],
        },
    ];
    plot::time_series(&out.join("replay_thrust.svg"), &panels)
}

fn print_table(c: &Comparison, out: &Path) {
    super::print_head(c.identical, c.cycles, c.inputs);
    println!(
        "  thrust commands        recorded {}, replayed {}, equal {}, within 0.05 {}",
        c.thrust_recorded, c.thrust_replayed, c.thrust_equal, c.thrust_within_5pct
    );
    println!(
        "  thrust difference      rms {:.3e}, largest {:.3e} (commands -1..1)",
        c.thrust_rms_diff, c.thrust_max_diff
    );
    println!(
        "  odometry               recorded {}, replayed {}, equal {}",
        c.odom_recorded, c.odom_replayed, c.odom_equal
    );
    if let Some(d) = &c.first_difference {
        d.print();
    }
    println!(
        "  plots                  {}",
        out.join("replay_thrust.svg").display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivers::ros::convert;

    /// A short record made by running a core: a datum, GNSS at 10 Hz, IMU
    /// at 100 Hz, a plan at 10 Hz, a cycle after each IMU sample with what
    /// it sent, for 6 s.
    fn record() -> Vec<Item> {
        let mut core = VesselCore::new(Settings::new(Config::default(), VesselParams::default()));
        let datum = hal::GeodeticPosition {
            latitude_deg: -33.724223,
            longitude_deg: 150.679736,
            altitude_m: 0.0,
        };
        let mut items = Vec::new();
        let feed = |core: &mut VesselCore, items: &mut Vec<Item>, at, input| {
            let r = Received { at, input };
            core.apply(&r);
            items.push(Item::Input(Box::new(r)));
        };
        let t0 = Timestamp::from_nanos(1_000_000_000);
        feed(
            &mut core,
            &mut items,
            t0,
            VesselInput::Datum(datum_msg(&datum)),
        );
        for k in 0..600_u64 {
            let at = Timestamp::from_nanos(t0.as_nanos() + k * 10_000_000);
            if k % 10 == 0 {
                let fix = hal::GnssFix {
                    stamp: at,
                    position: datum,
                    covariance_enu_m2: [0.09, 0.0, 0.0, 0.0, 0.09, 0.0, 0.0, 0.0, 0.25],
                    status: hal::GnssStatus::Fix,
                };
                feed(
                    &mut core,
                    &mut items,
                    at,
                    VesselInput::Gnss(convert::navsatfix(&fix, "gps")),
                );
            }
            let imu = hal::ImuSample {
                stamp: at,
                orientation: hal::Quaternion::IDENTITY,
                orientation_covariance: [0.0; 9],
                // A live IMU never repeats itself (the frozen-sensor check).
                #[allow(clippy::cast_precision_loss)]
                angular_velocity_rad_s: [0.0, 0.0, 1e-4 * (k % 7) as f64],
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration_m_s2: [0.0, 0.0, 9.81],
                linear_acceleration_covariance: [0.0; 9],
            };
            feed(
                &mut core,
                &mut items,
                at,
                VesselInput::Imu(convert::imu_msg(&imu, "imu")),
            );
            if k % 10 == 5 {
                let track: Vec<_> = (0..21_u32)
                    .map(|i| mission::vessel::TrackPose {
                        stamp: Timestamp::from_nanos(at.as_nanos() + u64::from(i) * 100_000_000),
                        x_m: 0.1 * f64::from(i),
                        y_m: 0.0,
                        yaw_rad: 0.0,
                    })
                    .collect();
                let m = convert::path_msg(at, &track, "map");
                feed(&mut core, &mut items, at, VesselInput::Track(m));
            }
            let out = core.cycle(at);
            items.push(Item::Cycle(at));
            if let Ok((l, r)) = out.thrust {
                items.push(Item::Left(at, l.data));
                items.push(Item::Right(at, r.data));
            }
            if let Some(o) = out.odom {
                items.push(Item::Odom(
                    at,
                    drivers::ros::recording::encode(&o).expect("encode"),
                ));
            }
        }
        items
    }

    fn replayed(items: &[Item]) -> Comparison {
        let mut core = VesselCore::new(Settings::new(Config::default(), VesselParams::default()));
        compare(&mut core, items, 0.0, None)
    }

    #[test]
    fn a_record_replays_identically_and_a_changed_command_is_named() {
        let items = record();
        let c = replayed(&items);
        assert!(c.identical, "{c:?}");
        assert_eq!(c.cycles, 600);
        assert_eq!(c.thrust_equal, 1200);
        assert!(c.odom_recorded > 20, "{c:?}");
        assert_eq!(c.odom_equal, c.odom_recorded, "{c:?}");
        let moving = c.series.recorded[0]
            .iter()
            .filter(|(_, v)| *v != 0.0)
            .count();
        assert!(moving > 100, "{moving} commands not zero: {c:?}");
        let mut changed = items.clone();
        let k = changed
            .iter()
            .rposition(|i| matches!(i, Item::Right(..)))
            .expect("a command");
        if let Item::Right(t, v) = changed[k] {
            changed[k] = Item::Right(t, v + 0.25);
        }
        let c = replayed(&changed);
        assert!(!c.identical);
        let d = c.first_difference.clone().expect("a difference");
        assert_eq!(d.topic, SIDES[1]);
        assert!((d.t_s - 5.99).abs() < 1e-9, "{d:?}");
        assert!((c.thrust_max_diff - 0.25).abs() < 1e-6, "{c:?}");
        // A record missing a cycle's commands is not identical either.
        let mut missing = items;
        missing.retain(|i| !matches!(i, Item::Left(t, _) if t.as_nanos() == 1_500_000_000));
        assert!(!replayed(&missing).identical);
    }
}
