//! `bench uav-link`: the setpoint stream's period at the vehicle while the
//! whole team loop (MPC included) runs in the same process, in real time.
//!
//! The vehicle is emulated here on a loopback UDP socket (a PX4 heartbeat in
//! OFFBOARD, LOCAL_POSITION_NED at 20 Hz); it timestamps each
//! SET_POSITION_TARGET_LOCAL_NED on arrival. The commander side is the real
//! path: `runner::run_mission_with_uav` with `drivers::mavlink::MavlinkUav`.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::Args;
use config::Config;
use drivers::mavlink::framing::{encode, Deframer};
use drivers::mavlink::{LinkUrl, MavlinkConfig, MavlinkUav};
use mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA,
};
use mavlink::MavHeader;
use mission::{Mission, Mode, Piece};

#[derive(Debug, Args)]
pub struct LinkBenchArgs {
    /// Seconds of mission (real time).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    #[arg(long)]
    json: bool,
    /// Internal: be the emulated vehicle on this UDP port (a child process,
    /// so that its timing is not the commander's), for --seconds + 10 s.
    #[arg(long, hide = true)]
    as_vehicle: Option<u16>,
}

fn vehicle(sock: UdpSocket, stop: Arc<AtomicBool>, arrivals: Arc<Mutex<Vec<Instant>>>) {
    let _ = sock.set_read_timeout(Some(Duration::from_millis(5)));
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let mut peer = None;
    let mut d = Deframer::default();
    let mut buf = [0u8; 2048];
    let (mut last_hb, mut last_pos) = (Instant::now(), Instant::now());
    let t0 = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        if let Ok((n, from)) = sock.recv_from(&mut buf) {
            peer = Some(from);
            let now = Instant::now();
            d.push(buf.get(..n).unwrap_or(&[]));
            while let Some((_, m)) = d.next(None) {
                if matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)) {
                    if let Ok(mut a) = arrivals.lock() {
                        a.push(now);
                    }
                }
            }
        }
        let Some(to) = peer else { continue };
        if last_hb.elapsed() >= Duration::from_millis(500) {
            last_hb = Instant::now();
            let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0x60000,
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            });
            let _ = sock.send_to(&encode(header, &hb, None), to);
        }
        if last_pos.elapsed() >= Duration::from_millis(50) {
            last_pos = Instant::now();
            #[allow(clippy::cast_possible_truncation)]
            let p = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: t0.elapsed().as_millis() as u32,
                x: 0.0,
                y: -8.0,
                z: -3.0,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
            });
            let _ = sock.send_to(&encode(header, &p, None), to);
        }
    }
}

/// Records when the loop hands each setpoint to the driver.
struct Timed<'a> {
    inner: &'a mut MavlinkUav,
    calls: Vec<Instant>,
}

impl hal::ErrorType for Timed<'_> {
    type Error = drivers::mavlink::MavlinkError;
}

impl hal::Uav for Timed<'_> {
    fn state(&mut self) -> Result<hal::UavState, Self::Error> {
        self.inner.state()
    }
    fn arm(&mut self) -> Result<(), Self::Error> {
        self.inner.arm()
    }
    fn request_offboard(&mut self) -> Result<(), Self::Error> {
        self.inner.request_offboard()
    }
    fn send_setpoint(&mut self, sp: &hal::UavSetpoint) -> Result<(), Self::Error> {
        self.calls.push(Instant::now());
        self.inner.send_setpoint(sp)
    }
    fn hold(&mut self) -> Result<(), Self::Error> {
        self.inner.hold()
    }
    fn land(&mut self) -> Result<(), Self::Error> {
        self.inner.land()
    }
}

fn as_vehicle(port: u16, secs: f64) -> anyhow::Result<()> {
    let sock = UdpSocket::bind(("127.0.0.1", port))?;
    let stop = Arc::new(AtomicBool::new(false));
    let arrivals: Arc<Mutex<Vec<Instant>>> = Arc::default();
    let th = {
        let (stop, arrivals) = (stop.clone(), arrivals.clone());
        std::thread::spawn(move || vehicle(sock, stop, arrivals))
    };
    // Until stdin closes (the parent is done) or the time is up.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::stdin().read_line(&mut s);
        let _ = tx.send(());
    });
    let _ = rx.recv_timeout(Duration::from_secs_f64(secs + 10.0));
    stop.store(true, Ordering::Relaxed);
    let _ = th.join();
    let t = arrivals.lock().map(|v| v.clone()).unwrap_or_default();
    let t0 = t.first().copied();
    let ms: Vec<f64> = t
        .iter()
        .map(|x| t0.map_or(0.0, |t0| x.duration_since(t0).as_secs_f64() * 1e3))
        .collect();
    println!("{}", serde_json::to_string(&ms)?);
    Ok(())
}

pub fn run(cfg: &Config, a: &LinkBenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.seconds >= 5.0, "--seconds must be at least 5");
    if let Some(port) = a.as_vehicle {
        return as_vehicle(port, a.seconds);
    }
    let _ = a.json;
    let port = UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port();
    let mut child = std::process::Command::new(std::env::current_exe()?)
        .args([
            "bench",
            "uav-link",
            "--seconds",
            &a.seconds.to_string(),
            "--as-vehicle",
            &port.to_string(),
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()?;
    std::thread::sleep(Duration::from_millis(300));
    let mut uav = MavlinkUav::connect(MavlinkConfig::new(
        format!("udpout:127.0.0.1:{port}").parse::<LinkUrl>()?,
    ))?;
    let mission = Mission::from_pieces(
        "bench-line",
        [0.0, 0.0],
        0.0,
        1.0,
        &[Piece::Line {
            length_m: a.seconds,
        }],
    );
    let mut timed = Timed {
        inner: &mut uav,
        calls: Vec::new(),
    };
    let r = runner::run_mission_with_uav(
        cfg,
        &mission,
        &runner::RunOptions::new(Mode::Team, 1),
        &mut timed,
    )?;
    let calls = std::mem::take(&mut timed.calls);
    let mut call_jitter: Vec<f64> = calls
        .windows(2)
        .skip(40)
        .map(|w| (w[1].duration_since(w[0]).as_secs_f64() * 1e3 - 50.0).abs())
        .collect();
    call_jitter.sort_by(f64::total_cmp);
    drop(child.stdin.take());
    let out = child.wait_with_output()?;
    let t: Vec<f64> = serde_json::from_slice(&out.stdout)?;
    // Skip the first 2 s (link set-up, hold stream).
    let t: Vec<f64> = t.into_iter().filter(|x| *x > 2000.0).collect();
    let mut periods: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mut jitter: Vec<f64> = periods.iter().map(|p| (p - 50.0).abs()).collect();
    periods.sort_by(f64::total_cmp);
    jitter.sort_by(f64::total_cmp);
    let mpc_p99 = r.summary.mpc_p99_us;
    println!(
        "{}",
        serde_json::json!({
            "benchmark": "uav_link_setpoint_period",
            "mission_s": a.seconds,
            "setpoints": t.len(),
            "period_ms_p01": runner::percentile(&mut periods, 10),
            "period_ms_p50": runner::percentile(&mut periods, 500),
            "period_ms_p99": runner::percentile(&mut periods, 990),
            "jitter_ms_p50": runner::percentile(&mut jitter, 500),
            "jitter_ms_p99": runner::percentile(&mut jitter, 990),
            "jitter_ms_max": jitter.last().copied().unwrap_or(f64::NAN),
            "mpc_p99_us": mpc_p99,
            "call_jitter_ms_p50": runner::percentile(&mut call_jitter, 500),
            "call_jitter_ms_p99": runner::percentile(&mut call_jitter, 990),
            "link": format!("{:?}", uav.stats()),
        })
    );
    Ok(())
}
