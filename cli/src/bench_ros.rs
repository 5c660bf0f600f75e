//! `bench ros`: the vessel node's path from sensor to thrust over a real
//! roscore (`tether-team bench ros --duration 60`).
//!
//! Starts a private roscore and the sibling `usv_node` binary, then acts as
//! the peer: IMU at 100 Hz, GNSS at 15 Hz, a reference at 10 Hz, and times
//! each IMU message to the first thrust message after it. Prints JSON:
//! latency p50/p99/max (ms), missed periods (an IMU message with no thrust
//! reply before the next one), thrust gaps over 15 ms (these follow gaps in
//! the peer's own stream: the node's fallback timer fills them), thrust rate.
//! With `--record`, the same with the node recording (`~out`) beside it,
//! in alternating segments of one run: `off`, `on` and their p99 difference.

use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::Args;
use drivers::ros::convert;
use drivers::ros::msgs::{sensor_msgs, std_msgs};
use drivers::ros::{msgs::nav_msgs, topics};
use hal::Clock;
use mission::vessel::TrackPose;

#[derive(Args, Debug)]
pub struct RosBenchArgs {
    /// Seconds of measurement.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Also measure the node recording every input (`~out`), alternating
    /// with it off in four segments; the JSON then has `off` and `on`.
    #[arg(long)]
    record: bool,
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.0.id().to_string()])
            .status();
        std::thread::sleep(Duration::from_millis(500));
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn run(args: &RosBenchArgs) -> anyhow::Result<()> {
    let _core = start_roscore()?;
    rosrust::loop_init("ros_bench", 200);
    let arrivals: Arc<Mutex<Vec<Instant>>> = Arc::default();
    let _sub = {
        let a = arrivals.clone();
        rosrust::subscribe(
            topics::LEFT_THRUST.name,
            100,
            move |_m: std_msgs::Float32| {
                if let Ok(mut v) = a.lock() {
                    v.push(Instant::now());
                }
            },
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?
    };
    let peer = Peer::advertise()?;
    let out = tempfile::tempdir()?;
    let report = if args.record {
        let mut lat: [Vec<f64>; 2] = Default::default();
        let mut parts: [Vec<serde_json::Value>; 2] = Default::default();
        for segment in 0..4 {
            let on = segment % 2;
            let dir = out.path().join(format!("segment-{segment}"));
            let (r, l) = segment_run(
                &peer,
                &arrivals,
                args.duration / 4.0,
                (on == 1).then_some(dir.as_path()),
            )?;
            lat[on].extend(l);
            parts[on].push(r);
        }
        let (off, on) = (
            summary(&mut lat[0], &parts[0]),
            summary(&mut lat[1], &parts[1]),
        );
        let diff = on["latency_ms_p99"].as_f64().unwrap_or(f64::NAN)
            - off["latency_ms_p99"].as_f64().unwrap_or(f64::NAN);
        serde_json::json!({
            "benchmark": "ros_sensor_to_thrust",
            "duration_s": args.duration,
            "off": off, "on": on,
            "p99_on_minus_off_ms": diff,
        })
    } else {
        let (mut r, _) = segment_run(&peer, &arrivals, args.duration, None)?;
        r["duration_s"] = serde_json::json!(args.duration);
        r
    };
    println!("{report}");
    rosrust::shutdown();
    Ok(())
}

/// One node run for `duration` s after a 2 s warm-up, recording into
/// `record` when given: its figures and its latencies, ms.
fn segment_run(
    peer: &Peer,
    arrivals: &Arc<Mutex<Vec<Instant>>>,
    duration: f64,
    record: Option<&std::path::Path>,
) -> anyhow::Result<(serde_json::Value, Vec<f64>)> {
    let node = start_node(record)?;
    peer.wait_for_node();
    if let Ok(mut v) = arrivals.lock() {
        v.clear();
    }
    let warmup = 200; // 2 s before measuring
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (duration * 100.0) as usize + warmup;
    let sent = peer.stream(n);
    std::thread::sleep(Duration::from_millis(100));
    let got = arrivals.lock().map(|v| v.clone()).unwrap_or_default();
    drop(node);
    let (mut report, lat) = analyse(&sent, &got, warmup);
    if let Some(dir) = record {
        let file = dir.join(drivers::ros::usv_node::record::FILE);
        let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
        report["record_bytes"] = serde_json::json!(bytes);
    }
    Ok((report, lat))
}

/// The segments of one condition together: latencies pooled, counts summed.
fn summary(lat_ms: &mut [f64], parts: &[serde_json::Value]) -> serde_json::Value {
    lat_ms.sort_by(f64::total_cmp);
    let sum = |k: &str| parts.iter().filter_map(|p| p[k].as_u64()).sum::<u64>();
    let max = |k: &str| {
        parts
            .iter()
            .filter_map(|p| p[k].as_f64())
            .fold(0.0, f64::max)
    };
    serde_json::json!({
        "segments": parts.len(),
        "imu_messages": sum("imu_messages"),
        "latency_ms_p50": record::percentile(lat_ms, 500),
        "latency_ms_p99": record::percentile(lat_ms, 990),
        "latency_ms_max": lat_ms.last().copied().unwrap_or(f64::NAN),
        "missed_periods": sum("missed_periods"),
        "thrust_gaps_over_15ms": sum("thrust_gaps_over_15ms"),
        "max_thrust_gap_ms": max("max_thrust_gap_ms"),
        "record_bytes": sum("record_bytes"),
    })
}

/// A private roscore, stopped when dropped.
fn start_roscore() -> anyhow::Result<Kill> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let uri = format!("http://127.0.0.1:{port}");
    let log_dir = std::env::temp_dir().join(format!("ros_bench_{port}"));
    std::fs::create_dir_all(&log_dir)?;
    for (k, v) in [
        ("ROS_MASTER_URI", uri.as_str()),
        ("ROS_IP", "127.0.0.1"),
        ("ROS_HOSTNAME", "127.0.0.1"),
    ] {
        // Single-threaded here: nothing else reads the environment yet.
        std::env::set_var(k, v);
    }
    std::env::set_var("ROS_LOG_DIR", &log_dir);
    let core = Kill(
        Command::new("roscore")
            .args(["-p", &port.to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| anyhow::anyhow!("roscore: {e} (install Debian's ros-core)"))?,
    );
    std::thread::sleep(Duration::from_secs(3));
    Ok(core)
}

/// The sibling `usv_node`, recording into `record` when given; stopped
/// (SIGINT, so that it closes its record) when dropped.
fn start_node(record: Option<&std::path::Path>) -> anyhow::Result<Kill> {
    let node_bin = std::env::current_exe()?.with_file_name("usv_node");
    let mut c = Command::new(&node_bin);
    c.arg("_datum:=[-33.724223, 150.679736]");
    if let Some(dir) = record {
        c.arg(format!("_out:={}", dir.display()));
    }
    let child = c
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| anyhow::anyhow!("{}: {e}", node_bin.display()))?;
    Ok(Kill(child))
}

/// The node's sensors and planner, played by the benchmark.
struct Peer {
    imu: rosrust::Publisher<sensor_msgs::Imu>,
    gps: rosrust::Publisher<sensor_msgs::NavSatFix>,
    path: rosrust::Publisher<nav_msgs::Path>,
}

impl Peer {
    fn advertise() -> anyhow::Result<Peer> {
        let err = |e: rosrust::error::Error| anyhow::anyhow!("{e}");
        Ok(Peer {
            imu: rosrust::publish(topics::IMU.name, 10).map_err(err)?,
            gps: rosrust::publish(topics::GPS.name, 10).map_err(err)?,
            path: rosrust::publish(topics::USV_REFERENCE.name, 2).map_err(err)?,
        })
    }

    /// Waits (up to 20 s) for one node to subscribe to every topic.
    fn wait_for_node(&self) {
        let t_wait = Instant::now();
        while (self.imu.subscriber_count() != 1
            || self.gps.subscriber_count() != 1
            || self.path.subscriber_count() != 1)
            && t_wait.elapsed() < Duration::from_secs(20)
        {
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// `n` IMU messages at 100 Hz, a GNSS fix every 7th, a reference every
    /// 10th; returns when each IMU message was sent.
    fn stream(&self, n: usize) -> Vec<Instant> {
        let clock = drivers::ros::node::WallClock;
        let period = Duration::from_millis(10);
        let mut sent: Vec<Instant> = Vec::with_capacity(n);
        let start = Instant::now();
        for k in 0..n {
            let due = start + period * u32::try_from(k).unwrap_or(u32::MAX);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            let now = clock.now();
            if k % 10 == 0 {
                let _ = self
                    .path
                    .send(convert::path_msg(now, &straight_track(now), "map"));
            }
            if k % 7 == 0 {
                let _ = self.gps.send(convert::navsatfix(&fix(now), "gps"));
            }
            let s = hal::ImuSample {
                stamp: now,
                orientation: hal::Quaternion::IDENTITY,
                orientation_covariance: [0.0; 9],
                angular_velocity_rad_s: [0.0; 3],
                angular_velocity_covariance: [0.0; 9],
                linear_acceleration_m_s2: [0.0, 0.0, 9.81],
                linear_acceleration_covariance: [0.0; 9],
            };
            sent.push(Instant::now());
            let _ = self.imu.send(convert::imu_msg(&s, "imu"));
        }
        sent
    }
}

/// 2 s of track east at 1 m/s from now.
fn straight_track(now: hal::Timestamp) -> Vec<TrackPose> {
    (0..21)
        .map(|i| TrackPose {
            stamp: now.saturating_add(Duration::from_millis(100 * i)),
            x_m: 0.1 * f64::from(u32::try_from(i).unwrap_or(0)),
            y_m: 0.0,
            yaw_rad: 0.0,
        })
        .collect()
}

fn fix(now: hal::Timestamp) -> hal::GnssFix {
    hal::GnssFix {
        stamp: now,
        position: hal::GeodeticPosition {
            latitude_deg: -33.724223,
            longitude_deg: 150.679736,
            altitude_m: 0.0,
        },
        covariance_enu_m2: [0.09, 0.0, 0.0, 0.0, 0.09, 0.0, 0.0, 0.0, 0.25],
        status: hal::GnssStatus::Fix,
    }
}

/// Each IMU message -> the first thrust message after it, before the next
/// IMU; the thrust stream's gaps and rate after the warm-up.
fn analyse(sent: &[Instant], got: &[Instant], warmup: usize) -> (serde_json::Value, Vec<f64>) {
    let mut lat_ms = Vec::new();
    let mut missed = 0u64;
    let mut j = 0;
    for k in warmup..sent.len().saturating_sub(1) {
        while j < got.len() && got[j] < sent[k] {
            j += 1;
        }
        if j < got.len() && got[j] < sent[k + 1] {
            lat_ms.push(got[j].duration_since(sent[k]).as_secs_f64() * 1e3);
        } else {
            missed += 1;
        }
    }
    lat_ms.sort_by(f64::total_cmp);
    let latencies = lat_ms.clone();
    let from = sent.get(warmup.min(sent.len().saturating_sub(1))).copied();
    let span: Vec<&Instant> = got
        .iter()
        .filter(|t| from.is_some_and(|f| **t >= f))
        .collect();
    // A missed period: a gap between thrust messages over 1.5 periods.
    let gaps_missed = span
        .windows(2)
        .filter(|w| w[1].duration_since(*w[0]) > Duration::from_millis(15))
        .count();
    let max_gap_ms = span
        .windows(2)
        .map(|w| w[1].duration_since(*w[0]).as_secs_f64() * 1e3)
        .fold(0.0, f64::max);
    let rate = if span.len() > 1 {
        (span.len() - 1) as f64 / span[span.len() - 1].duration_since(*span[0]).as_secs_f64()
    } else {
        0.0
    };
    let report = serde_json::json!({
        "benchmark": "ros_sensor_to_thrust",
        "imu_messages": sent.len().saturating_sub(warmup),
        "thrust_messages": span.len(),
        "thrust_rate_hz": rate,
        "latency_ms_p50": record::percentile(&mut lat_ms, 500),
        "latency_ms_p99": record::percentile(&mut lat_ms, 990),
        "latency_ms_max": lat_ms.last().copied().unwrap_or(f64::NAN),
        "missed_periods": missed,
        "thrust_gaps_over_15ms": gaps_missed,
        "max_thrust_gap_ms": max_gap_ms,
    });
    (report, latencies)
}
