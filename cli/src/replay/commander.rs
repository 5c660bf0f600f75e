//! The commander's record through `CommanderCore`: the UAV's setpoints,
//! the boat's thrust plans and the events compared with the recorded.

use std::path::{Path, PathBuf};

use anyhow::Context;
use config::Config;
use drivers::ros::commander::core::{CommanderCore, CoreParams, Request, Step};
use drivers::ros::commander::field_log::FieldRecord;
use drivers::ros::commander::record::{self, CommanderRecord, CoreItem, SetpointRecord, UavCall};
use drivers::ros::commander::recorded_uav::ReplayUav;
use drivers::ros::commander::{params, plan_messages};
use drivers::ros::convert::Odom;
use drivers::ros::msgs::trajectory_msgs::JointTrajectory;
use hal::Timestamp;
use mission::{Mode, Reference};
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
    pub setpoints_recorded: u64,
    pub setpoints_replayed: u64,
    pub setpoints_equal: u64,
    /// Largest distance between a recorded and a replayed setpoint, m.
    pub setpoint_max_diff_m: f64,
    pub thrust_plans_recorded: u64,
    pub thrust_plans_replayed: u64,
    pub thrust_plans_equal: u64,
    pub events_recorded: u64,
    pub events_replayed: u64,
    pub events_equal: u64,
    /// Replayed calls on the UAV the record did not have, and recorded
    /// ones the replay did not make.
    pub uav_calls_unmatched: u64,
    pub first_difference: Option<Difference>,
    pub from_s: f64,
    pub until_s: Option<f64>,
    /// The replayed day's summary (from the commander's estimates, as the
    /// field record's), when the mission started.
    pub summary: Option<::record::Summary>,
    #[serde(skip)]
    series: Traces,
}

/// Each output over time, recorded and replayed.
#[derive(Debug, Default)]
struct Traces {
    setpoints: [Vec<(f64, SetpointRecord)>; 2],
    /// The first thrust of each plan (port, starboard), N.
    thrust: [Vec<(f64, [f64; 2])>; 2],
}

/// What the replay made, in order, with its times (s after the first cycle).
#[derive(Debug, Default)]
struct Replayed {
    plans: Vec<(f64, Vec<u8>)>,
    events: Vec<(f64, String)>,
}

pub fn run(
    cfg: &Config,
    config_path: Option<&Path>,
    args: &ReplayArgs,
    bytes: &[u8],
) -> anyhow::Result<()> {
    let rec = record::read(bytes).with_context(|| args.file.display().to_string())?;
    let cfg = super::config(cfg, config_path, rec.metadata.get("config"))?;
    let core_params: CoreParams = serde_json::from_str(
        rec.metadata
            .get("core")
            .context("the record has no core parameters (recorded by an older build)")?,
    )
    .context("the record's core parameters")?;
    let mission = params::mission_of(rec.metadata.get("mission_toml").map(String::as_str))?;
    let reference = Reference {
        path: mission.path.clone(),
        speed_m_s: mission.speed_m_s,
    };
    let frame = rec
        .metadata
        .get("world_frame")
        .map_or("map", String::as_str);
    let (core_period_s, nominal_s) = (cfg.mpc.dt_s, reference.duration_s());
    let mut core = CommanderCore::new(cfg, reference, core_params).map_err(anyhow::Error::msg)?;
    let window = (args.from.unwrap_or(0.0), args.until);
    let team = rec.metadata.get("mode").map(String::as_str) == Some(mission::Mode::Team.name());
    let out = super::out_dir(args);
    let mut day = Day {
        out: Some(out.clone()),
        mission: mission.name.clone(),
        mode: if team { Mode::Team } else { Mode::UsvOnly },
        period_s: core_period_s,
        nominal_s,
        record: None,
    };
    let mut c = compare(&mut core, &rec, (frame, team), window, &mut day);
    c.config = super::config_name(config_path);
    c.summary = day.finish(&out)?;
    draw(&out, &c)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        print_table(&c, &out);
    }
    Ok(())
}

/// The replayed day's own record (`run.mcap`, `summary.json` and `sim`'s
/// plots in `out`), made as the node makes its record.
struct Day {
    out: Option<PathBuf>,
    mission: String,
    mode: Mode,
    period_s: f64,
    nominal_s: f64,
    record: Option<FieldRecord>,
}

impl Day {
    fn step(&mut self, now: Timestamp, s: &Step, core: &CommanderCore) {
        if let (true, Some(out)) = (s.started, &self.out) {
            let r = FieldRecord::create(
                out.clone(),
                &self.mission,
                self.mode,
                self.period_s,
                self.nominal_s,
            );
            match r {
                Ok(r) => self.record = Some(r),
                Err(e) => tracing::error!(error = %e, "the replayed day's record not made"),
            }
        }
        if let Some(r) = self.record.as_mut() {
            r.step(now, s, core);
        }
    }

    /// The replayed day's summary, its plots drawn.
    fn finish(self, out: &Path) -> anyhow::Result<Option<::record::Summary>> {
        let Some(r) = self.record else {
            return Ok(None);
        };
        crate::sim::write_plots(out, r.samples())?;
        Ok(Some(r.finish(None)?))
    }
}

/// The cycles of the record: each a `Cycle` or `End` with what followed it.
fn cycles(items: &[(Timestamp, CoreItem)]) -> Vec<&[(Timestamp, CoreItem)]> {
    let starts: Vec<usize> = items
        .iter()
        .enumerate()
        .filter(|(_, (_, i))| matches!(i, CoreItem::Cycle { .. } | CoreItem::End { .. }))
        .map(|(k, _)| k)
        .chain(std::iter::once(items.len()))
        .collect();
    starts.windows(2).map(|w| &items[w[0]..w[1]]).collect()
}

/// Feeds every cycle's inputs to `core`, runs it on the recorded clock and
/// compares its outputs within `[from_s, until_s]` (s after the first cycle).
fn compare(
    core: &mut CommanderCore,
    rec: &CommanderRecord,
    (frame, team): (&str, bool),
    (from_s, until_s): (f64, Option<f64>),
    day: &mut Day,
) -> Comparison {
    let mut c = Comparison {
        from_s,
        until_s,
        ..Comparison::default()
    };
    let Some(t0) = rec.items.first().map(|(t, _)| *t) else {
        return c;
    };
    let secs = |t: Timestamp| t.saturating_since(t0).as_secs_f64();
    let mut replay_uav = ReplayUav::default();
    let mut recorded_sp = Vec::new();
    let mut out = Replayed::default();
    let mut odom: Option<Odom> = None;
    for cycle in cycles(&rec.items) {
        let now = cycle[0].0;
        if until_s.is_some_and(|u| secs(now) > u) {
            break;
        }
        let (request, calls) = feed(core, cycle, &mut odom, &mut c.inputs);
        recorded_sp.extend(calls.iter().filter_map(|k| match k {
            UavCall::SendSetpoint(sp, _) => Some((now, sp.clone())),
            _ => None,
        }));
        c.uav_calls_unmatched += replay_uav.cycle(now, calls).len() as u64;
        c.cycles += 1;
        // The node hands the core no UAV in usv-only mode.
        let uav = team.then_some(&mut replay_uav);
        let step = match &cycle[0].1 {
            CoreItem::End { why, .. } => core.end(why, uav),
            _ => match core.cycle(now, request, odom, uav) {
                Ok(s) => Some(s),
                Err(e) => {
                    c.differ(secs(now), "start", "started".into(), e);
                    None
                }
            },
        };
        if let Some(s) = step {
            collect(core, &s, secs(now), frame, &mut out);
            day.step(now, &s, core);
        }
    }
    let left = replay_uav.cycle(Timestamp::ZERO, Vec::new()).len() + replay_uav.unmatched.len();
    c.uav_calls_unmatched += left as u64;
    let inside = |t: f64| t >= from_s && until_s.is_none_or(|u| t <= u);
    let replayed_sp: Vec<_> = replay_uav
        .sent
        .iter()
        .map(|(t, s)| (secs(*t), s.clone()))
        .collect();
    let recorded_sp: Vec<_> = recorded_sp.into_iter().map(|(t, s)| (secs(t), s)).collect();
    c.setpoints(&recorded_sp, &replayed_sp, &inside);
    let recorded_plans: Vec<_> = rec
        .thrust_plans
        .iter()
        .map(|(t, b)| (secs(*t), b.clone()))
        .collect();
    c.plans(&recorded_plans, &out.plans, &inside);
    let recorded_events: Vec<_> = rec
        .events
        .iter()
        .map(|(t, e)| (secs(*t), e.clone()))
        .collect();
    c.events(&recorded_events, &out.events, &inside);
    c.identical = c.first_difference.is_none() && c.uav_calls_unmatched == 0;
    c
}

/// A cycle's inputs folded into `core` (fixes) or kept (the request, the
/// odometry): the request and the UAV's recorded calls.
fn feed(
    core: &mut CommanderCore,
    cycle: &[(Timestamp, CoreItem)],
    odom: &mut Option<Odom>,
    inputs: &mut u64,
) -> (Request, Vec<UavCall>) {
    let mut request = Request::None;
    let mut calls = Vec::new();
    for (_, item) in &cycle[1..] {
        *inputs += 1;
        match item {
            CoreItem::Fix { fix } => core.fix(&fix.into()),
            CoreItem::Request { request: r } => request = Request::from_name(r),
            CoreItem::Odom { odom: o } => *odom = Some(o.into()),
            CoreItem::Uav { call } => calls.push(call.clone()),
            CoreItem::Cycle { .. } | CoreItem::End { .. } => {}
        }
    }
    (request, calls)
}

/// What a step published: its events and, when the MPC ran, the plan.
fn collect(core: &CommanderCore, s: &Step, t_s: f64, frame: &str, out: &mut Replayed) {
    out.events
        .extend(s.events.iter().map(|(_, e)| (t_s, e.text())));
    let Some(tick) = s.tick.as_ref().filter(|t| t.report.mpc_ran && !t.stopped) else {
        return;
    };
    if let Some((at, plan)) = core.commander().and_then(|c| c.usv_plan()) {
        let (thrust, _) = plan_messages(at, &tick.report.state.usv, plan, frame);
        if let Ok(b) = drivers::ros::recording::encode(&thrust) {
            out.plans.push((t_s, b));
        }
    }
}

fn first_thrust(bytes: &[u8]) -> Option<[f64; 2]> {
    let m: JointTrajectory = drivers::ros::recording::decode(bytes).ok()?;
    match m.points.first()?.effort.as_slice() {
        [p, s] => Some([*p, *s]),
        _ => None,
    }
}

fn distance(a: &SetpointRecord, b: &SetpointRecord) -> f64 {
    let d: f64 = (0..3)
        .map(|k| (a.position[k] - b.position[k]).powi(2))
        .sum();
    d.sqrt()
}

impl Comparison {
    fn differ(&mut self, t_s: f64, topic: &'static str, recorded: String, replayed: String) {
        Difference::keep_first(&mut self.first_difference, t_s, topic, recorded, replayed);
    }

    /// Pairs recorded and replayed in order; counts and the first that differ.
    fn pair<T: PartialEq>(
        &mut self,
        topic: &'static str,
        recorded: &[(f64, T)],
        replayed: &[(f64, T)],
        inside: &dyn Fn(f64) -> bool,
        show: impl Fn(&T) -> String,
    ) -> (u64, u64, u64) {
        let (mut n_rec, mut n_rep, mut equal) = (0, 0, 0);
        for k in 0..recorded.len().max(replayed.len()) {
            let (a, b) = (recorded.get(k), replayed.get(k));
            let t = a.or(b).map_or(0.0, |(t, _)| *t);
            if !inside(t) {
                continue;
            }
            n_rec += u64::from(a.is_some());
            n_rep += u64::from(b.is_some());
            match (a, b) {
                (Some((_, x)), Some((_, y))) if x == y => equal += 1,
                _ => {
                    let s =
                        |v: Option<&(f64, T)>| v.map_or_else(|| "nothing".into(), |(_, v)| show(v));
                    self.differ(t, topic, s(a), s(b));
                }
            }
        }
        (n_rec, n_rep, equal)
    }

    fn setpoints(
        &mut self,
        rec: &[(f64, SetpointRecord)],
        rep: &[(f64, SetpointRecord)],
        inside: &dyn Fn(f64) -> bool,
    ) {
        let show = |s: &SetpointRecord| format!("{:?}", s.position);
        (
            self.setpoints_recorded,
            self.setpoints_replayed,
            self.setpoints_equal,
        ) = self.pair("UAV setpoint", rec, rep, inside, show);
        self.setpoint_max_diff_m = rec
            .iter()
            .zip(rep)
            .filter(|((t, _), _)| inside(*t))
            .map(|((_, a), (_, b))| distance(a, b))
            .fold(0.0, f64::max);
        let keep =
            |v: &[(f64, SetpointRecord)]| v.iter().filter(|(t, _)| inside(*t)).cloned().collect();
        self.series.setpoints = [keep(rec), keep(rep)];
    }

    fn plans(
        &mut self,
        rec: &[(f64, Vec<u8>)],
        rep: &[(f64, Vec<u8>)],
        inside: &dyn Fn(f64) -> bool,
    ) {
        let show = |b: &Vec<u8>| format!("{:?} N first", first_thrust(b).unwrap_or_default());
        (
            self.thrust_plans_recorded,
            self.thrust_plans_replayed,
            self.thrust_plans_equal,
        ) = self.pair("boat's thrust plan", rec, rep, inside, show);
        let firsts = |v: &[(f64, Vec<u8>)]| {
            v.iter()
                .filter(|(t, _)| inside(*t))
                .filter_map(|(t, b)| Some((*t, first_thrust(b)?)))
                .collect()
        };
        self.series.thrust = [firsts(rec), firsts(rep)];
    }

    fn events(
        &mut self,
        rec: &[(f64, String)],
        rep: &[(f64, String)],
        inside: &dyn Fn(f64) -> bool,
    ) {
        (
            self.events_recorded,
            self.events_replayed,
            self.events_equal,
        ) = self.pair("event", rec, rep, inside, Clone::clone);
    }
}

fn draw(out: &Path, c: &Comparison) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
    let s = &c.series;
    let axis = |v: &[(f64, SetpointRecord)], k: usize| {
        v.iter().map(|(t, p)| (*t, p.position[k])).collect()
    };
    let side = |v: &[(f64, [f64; 2])], k: usize| v.iter().map(|(t, f)| (*t, f[k])).collect();
    let panel = |title, a, b| Panel {
        title,
        series: vec![("recorded", a), ("replayed", b)],
    };
    let panels = [
        panel(
            "UAV setpoint east, m",
            axis(&s.setpoints[0], 0),
            axis(&s.setpoints[1], 0),
        ),
        panel(
            "UAV setpoint north, m",
            axis(&s.setpoints[0], 1),
            axis(&s.setpoints[1], 1),
        ),
        panel(
            "UAV setpoint up, m",
            axis(&s.setpoints[0], 2),
            axis(&s.setpoints[1], 2),
        ),
        panel(
            "boat's planned port thrust, N",
            side(&s.thrust[0], 0),
            side(&s.thrust[1], 0),
        ),
        panel(
            "boat's planned starboard thrust, N",
            side(&s.thrust[0], 1),
            side(&s.thrust[1], 1),
        ),
    ];
    plot::time_series(&out.join("replay_commander.svg"), &panels)
}

fn print_table(c: &Comparison, out: &Path) {
    super::print_head(c.identical, c.cycles, c.inputs);
    println!(
        "  UAV setpoints          recorded {}, replayed {}, equal {}, largest difference {:.3} m",
        c.setpoints_recorded, c.setpoints_replayed, c.setpoints_equal, c.setpoint_max_diff_m
    );
    println!(
        "  boat's thrust plans    recorded {}, replayed {}, equal {}",
        c.thrust_plans_recorded, c.thrust_plans_replayed, c.thrust_plans_equal
    );
    println!(
        "  events                 recorded {}, replayed {}, equal {}",
        c.events_recorded, c.events_replayed, c.events_equal
    );
    println!("  UAV calls unmatched    {}", c.uav_calls_unmatched);
    if let Some(s) = &c.summary {
        println!(
            "  replayed day           mean distance {:.3} m (the commander's estimates), run.mcap, summary.json, plots in {}",
            s.mean_distance_m,
            out.display()
        );
    }
    if let Some(d) = &c.first_difference {
        d.print();
    }
    println!(
        "  plots                  {}",
        out.join("replay_commander.svg").display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivers::ros::commander::record::CoreLog;
    use drivers::ros::commander::recorded_uav::RecordedUav;
    use drivers::ros::convert;
    use drivers::ros::recording::RosRecord;
    use drivers::ros::topics;
    use hal::{EnuPoint, EnuVector, ErrorKind, UavLink, UavMode, UavSetpoint, UavState, UsvState};

    /// A PX4 hovering where its setpoints put it, OFFBOARD once asked.
    #[derive(Debug, Default)]
    struct Hover {
        at: Option<EnuPoint>,
        offboard: bool,
    }

    impl hal::ErrorType for Hover {
        type Error = ErrorKind;
    }

    impl hal::Uav for Hover {
        fn state(&mut self) -> Result<UavState, ErrorKind> {
            Ok(UavState {
                stamp: Timestamp::ZERO,
                position: self.at.unwrap_or(EnuPoint::new(-3.0, -20.0, 3.0)),
                velocity: EnuVector::new(0.0, 0.0, 0.0),
                yaw_rad: 0.0,
                armed: true,
                mode: if self.offboard {
                    UavMode::Offboard
                } else {
                    UavMode::Hold
                },
                link: UavLink::Up,
                landed: false,
                battery_fraction: None,
            })
        }
        fn arm(&mut self) -> Result<(), ErrorKind> {
            Ok(())
        }
        fn request_offboard(&mut self) -> Result<(), ErrorKind> {
            self.offboard = true;
            Ok(())
        }
        fn send_setpoint(&mut self, sp: &UavSetpoint) -> Result<(), ErrorKind> {
            self.at = Some(sp.position);
            Ok(())
        }
        fn hold(&mut self) -> Result<(), ErrorKind> {
            self.offboard = false;
            Ok(())
        }
        fn land(&mut self) -> Result<(), ErrorKind> {
            Err(ErrorKind::Rejected)
        }
    }

    fn core_params() -> CoreParams {
        CoreParams {
            mode: "team".into(),
            odom_timeout_s: 0.25,
            object_timeout_s: 1.0,
            object_accel_noise_m2_s3: 0.01,
            object_accel_noise_with_velocity_m2_s3: 0.3,
            object_default_std_m: 0.05,
            object_latency_s: 0.0,
        }
    }

    fn reference() -> Reference {
        let m = mission::Mission::paper_circle();
        Reference {
            path: m.path,
            speed_m_s: m.speed_m_s,
        }
    }

    /// 8 s of the paper's circle as `commander_node` records it (the core's
    /// inputs, the events and thrust plans it publishes), the boat and the
    /// object still: the record's bytes.
    fn day(dir: &Path) -> Vec<u8> {
        let cfg = Config::default();
        let meta = std::collections::BTreeMap::from([
            ("config".to_owned(), cfg.to_toml()),
            (
                "core".to_owned(),
                serde_json::to_string(&core_params()).unwrap(),
            ),
            ("mode".to_owned(), "team".to_owned()),
        ]);
        let rec = RosRecord::create(dir, "commander_node.mcap", record::NODE, meta).unwrap();
        let log = CoreLog::new(Some(&rec));
        let mut core = CommanderCore::new(cfg, reference(), core_params()).unwrap();
        let mut hover = Hover::default();
        for k in 0..800_u64 {
            let now = Timestamp::from_nanos(1_000_000_000 + k * 10_000_000);
            log.item(
                now,
                &CoreItem::Cycle {
                    now_ns: now.as_nanos(),
                },
            );
            if k % 10 == 0 {
                let fix = hal::ObjectFix {
                    stamp: now,
                    position: EnuPoint::new(0.0, -20.0, 0.0),
                    covariance_m2: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
                    velocity: None,
                    velocity_variance_m2_s2: 0.0,
                };
                log.item(now, &CoreItem::Fix { fix: (&fix).into() });
                core.fix(&fix);
            }
            let request = if k == 0 {
                Request::Start
            } else {
                Request::None
            };
            if k == 0 {
                log.item(
                    now,
                    &CoreItem::Request {
                        request: "start".into(),
                    },
                );
            }
            let odom = Odom {
                stamp: now,
                usv: UsvState {
                    position: EnuPoint::new(-6.0, -20.0, 0.0),
                    yaw_rad: 0.0,
                    surge_m_s: 0.0,
                    sway_m_s: 0.0,
                    yaw_rate_rad_s: 0.0,
                },
                position_variance_m2: 0.02,
            };
            log.item(
                now,
                &CoreItem::Odom {
                    odom: (&odom).into(),
                },
            );
            let mut uav = RecordedUav {
                uav: &mut hover,
                log: &log,
                now,
            };
            let step = core
                .cycle(now, request, Some(odom), Some(&mut uav))
                .unwrap();
            let mut out = Replayed::default();
            collect(&core, &step, 0.0, "map", &mut out);
            for (_, e) in out.events {
                rec.message(topics::EVENTS.name, now, &convert::text(e));
            }
            for (_, b) in out.plans {
                let m: JointTrajectory = drivers::ros::recording::decode(&b).unwrap();
                rec.message(topics::USV_THRUST_PLAN.name, now, &m);
            }
        }
        rec.finish();
        std::fs::read(dir.join("commander_node.mcap")).unwrap()
    }

    fn replayed(bytes: &[u8], cfg: Config) -> Comparison {
        let rec = record::read(bytes).unwrap();
        let mut core = CommanderCore::new(cfg, reference(), core_params()).unwrap();
        let mut day = Day {
            out: None,
            mission: String::new(),
            mode: Mode::Team,
            period_s: 0.1,
            nominal_s: 0.0,
            record: None,
        };
        compare(&mut core, &rec, ("map", true), (0.0, None), &mut day)
    }

    #[test]
    fn a_commander_record_replays_identically_and_a_changed_look_ahead_shows() {
        let dir = tempfile::tempdir().unwrap();
        let bytes = day(dir.path());
        let c = replayed(&bytes, Config::default());
        assert!(c.identical, "{c:?}");
        assert_eq!(c.cycles, 800);
        assert!(c.setpoints_recorded > 100, "{c:?}");
        assert_eq!(c.setpoints_equal, c.setpoints_recorded, "{c:?}");
        assert!(c.thrust_plans_recorded > 50, "{c:?}");
        assert_eq!(c.thrust_plans_equal, c.thrust_plans_recorded, "{c:?}");
        assert!(c.events_recorded >= 2, "{c:?}");
        assert_eq!(c.events_equal, c.events_recorded, "{c:?}");
        let mut cfg = Config::default();
        cfg.mpc.los_lookahead_m *= 3.0;
        let c = replayed(&bytes, cfg);
        assert!(!c.identical, "{c:?}");
        let d = c.first_difference.clone().unwrap();
        // The offboard sequence's hold points come first: the first
        // setpoint made from a plan differs.
        assert!(d.t_s < 2.0, "{d:?}");
        assert!(c.setpoints_equal < c.setpoints_recorded / 2, "{c:?}");
        assert!(c.setpoint_max_diff_m > 0.0, "{c:?}");
        assert!(c.thrust_plans_equal < c.thrust_plans_recorded / 2, "{c:?}");
        assert_eq!(c.thrust_plans_replayed, c.thrust_plans_recorded, "{c:?}");
    }
}
