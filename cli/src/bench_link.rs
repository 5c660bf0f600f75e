//! `bench uav-link`: the UAV's setpoint stream as it arrives at the
//! (simulated) PX4 while the whole field stack runs: a private roscore,
//! `sim_node` (the world, its UAV behind MAVLink), `usv_node` and
//! `commander_node` in team mode, as separate processes. The vehicle
//! stamps each SET_POSITION_TARGET_LOCAL_NED on arrival; the figures come
//! from its record (`truth.json`) and the commander's `summary.json`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;

#[derive(Debug, Args)]
pub struct LinkBenchArgs {
    /// Seconds of mission (real time): a straight line at 1 m/s.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Where to keep the run's records (default: a temporary directory).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

fn free_udp_port() -> anyhow::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// The ROS environment of a private master on loopback.
fn ros(cmd: &mut Command, port: u16, log: &Path) {
    cmd.env("ROS_MASTER_URI", format!("http://127.0.0.1:{port}"))
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOSTNAME", "127.0.0.1")
        .env("ROS_LOG_DIR", log)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
}

/// Children stopped with SIGINT (so that they write their records) on drop.
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = Command::new("kill")
                .args(["-INT", &c.id().to_string()])
                .status();
        }
        for c in &mut self.0 {
            let t = Instant::now();
            while t.elapsed() < Duration::from_secs(5) {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn node(dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let p = dir.join(name);
    anyhow::ensure!(
        p.is_file(),
        "{} missing: cargo build --release --bins",
        p.display()
    );
    Ok(p)
}

pub fn run(a: &LinkBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.seconds >= 5.0, "--seconds must be at least 5");
    let tmp = tempdir()?;
    let out = a.out.clone().unwrap_or_else(|| tmp.join("out"));
    std::fs::create_dir_all(&out)?;
    let mission = tmp.join("line.toml");
    std::fs::write(
        &mission,
        format!(
            "name = \"bench-line\"\n[path]\nstart = [0.0, 0.0]\nheading_deg = 0.0\nspeed = 1.0\nsegments = [{{ line = {{ length = {} }} }}]\n",
            a.seconds
        ),
    )?;
    let bins = std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .context("no directory for the binaries")?;
    let (port, to, from) = (free_port()?, free_udp_port()?, free_udp_port()?);
    let mut children = Children(Vec::new());
    let mut c = Command::new("roscore");
    ros(&mut c, port, &tmp);
    c.args(["-p", &port.to_string()]);
    children
        .0
        .push(c.spawn().context("roscore (Debian's ros-core)")?);
    wait_for_master(port, &tmp)?;
    let m = format!("_mission:={}", mission.display());
    let o = format!("_out:={}", out.display());
    let mut sim = Command::new(node(&bins, "sim_node")?);
    ros(&mut sim, port, &tmp);
    sim.args([m.as_str(), "_mode:=team", o.as_str()])
        .arg(format!("_uav_link:=udpout:127.0.0.1:{to}"))
        .arg(format!("_uav_bind:=127.0.0.1:{from}"));
    children.0.push(sim.spawn()?);
    let mut usv = Command::new(node(&bins, "usv_node")?);
    ros(&mut usv, port, &tmp);
    children.0.push(usv.spawn()?);
    let mut cmd = Command::new(node(&bins, "commander_node")?);
    ros(&mut cmd, port, &tmp);
    cmd.args([m.as_str(), "_mode:=team", "_autostart:=true", o.as_str()])
        .arg(format!("_uav_link:=udpin:127.0.0.1:{to}"));
    let status = cmd.status()?;
    anyhow::ensure!(status.success(), "commander_node: {status}");
    drop(children);
    report(&out, a.seconds)
}

fn wait_for_master(port: u16, log: &Path) -> anyhow::Result<()> {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(30) {
        let mut c = Command::new("rosparam");
        ros(&mut c, port, log);
        if c.args(["get", "/rosdistro"])
            .status()
            .is_ok_and(|s| s.success())
        {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    anyhow::bail!("roscore did not come up on port {port}")
}

fn tempdir() -> anyhow::Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("tether-team-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}

fn report(out: &Path, seconds: f64) -> anyhow::Result<()> {
    let read = |f: &str| -> anyhow::Result<serde_json::Value> {
        let p = out.join(f);
        let text = std::fs::read_to_string(&p).with_context(|| p.display().to_string())?;
        Ok(serde_json::from_str(&text)?)
    };
    let truth = read("truth.json")?;
    let summary = read("summary.json")?;
    let s = &truth["vehicle"]["stream"];
    println!(
        "{}",
        serde_json::json!({
            "benchmark": "uav_link_setpoint_period",
            "mission_s": seconds,
            "setpoints": s["setpoints"],
            "period_ms_p50": s["period_ms_p50"],
            "period_ms_p99": s["period_ms_p99"],
            "jitter_ms_p50": s["jitter_ms_p50"],
            "jitter_ms_p99": s["jitter_ms_p99"],
            "jitter_ms_max": s["jitter_ms_max"],
            "mpc_median_us": summary["mpc_median_us"],
            "mpc_p99_us": summary["mpc_p99_us"],
            "uav_link": summary["uav_link"],
            "truth_mean_distance_m": truth["summary"]["mean_distance_m"],
        })
    );
    Ok(())
}
