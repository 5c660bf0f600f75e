//! `sim-px4`: the simulated PX4 on its own, without ROS: the world's UAV on
//! its tether to a floating object, behind a MAVLink 2 endpoint, in real
//! time. For a ground station or an offboard program to be tried against
//! (`tether-team sim-px4 --link udpout:127.0.0.1:14540` is where PX4 SITL
//! would send); prints what it saw as JSON at the end.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Args;
use config::Config;
use hal::{EnuPoint, Timestamp};
use sim_backend::{InitialState, Presence, World};
use sim_link::px4::{SimPx4, VehicleConfig};

#[derive(Debug, Args)]
pub struct SimPx4Args {
    /// Where it sends: udpout:HOST:PORT (from --bind), udpin:HOST:PORT
    /// (answers the first sender), serial:PATH:BAUD.
    #[arg(long, default_value = "udpout:127.0.0.1:14540")]
    link: String,
    /// Local address for udpout (PX4 SITL's vehicle port).
    #[arg(long, default_value = sim_link::px4::SITL_VEHICLE_BIND)]
    bind: String,
    /// MAVLink 2 signing key file (32 bytes or 64 hex digits).
    #[arg(long)]
    key: Option<PathBuf>,
    /// How long to run, s.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Battery charge at the start, 0..1 (under 0.15 arming is refused).
    #[arg(long)]
    battery: Option<f64>,
    /// A PX4 parameter as flashed, NAME=VALUE (repeatable; others at PX4
    /// main's defaults, `sim_backend::autopilot::PARAMS`).
    #[arg(long = "px4-param", value_parser = name_value)]
    px4_params: Vec<(String, f64)>,
    /// A pilot's RC linked the whole run (PX4 then falls back to a manual
    /// mode on offboard loss, not NAV_RCL_ACT's action).
    #[arg(long)]
    rc: bool,
    /// The radio's latency each way, s (a telemetry radio: tens of ms).
    #[arg(long, default_value_t = 0.0, value_parser = latency)]
    radio_latency: f64,
}

fn latency(s: &str) -> Result<f64, String> {
    let v = s.parse::<f64>().map_err(|e| format!("{s}: {e}"))?;
    (0.0..=2.0)
        .contains(&v)
        .then_some(v)
        .ok_or_else(|| format!("{v} s: expected 0 to 2 s"))
}

fn name_value(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s.split_once('=').ok_or("expected NAME=VALUE")?;
    let v = value.parse::<f64>().map_err(|e| format!("{value}: {e}"))?;
    Ok((name.to_owned(), v))
}

pub fn run(cfg: &Config, a: &SimPx4Args) -> anyhow::Result<()> {
    let mut cfg = cfg.clone();
    if let Some(b) = a.battery {
        cfg.uav.battery_start_fraction = b;
    }
    cfg.uav.autopilot.rc_connected |= a.rc;
    cfg.uav
        .autopilot
        .parameters
        .extend(a.px4_params.iter().cloned());
    let presence = Presence {
        object: true,
        usv: false,
        uav: true,
    };
    let height = 0.5 * (cfg.tethers.uav.length_m + 1.0);
    let init = InitialState::towing(&cfg, EnuPoint::origin(), 0.0, height, 0.05);
    let mut world = World::new(&cfg, presence, &init)?;
    let datum = geodesy::LocalDatum::from_config(&cfg.sensors.gnss.datum).origin;
    let mut v = VehicleConfig::new(a.link.parse()?, datum);
    v.geoid_height_m = cfg.uav.autopilot.geoid_height_m;
    v.radio_latency_s = a.radio_latency;
    if v.bind.is_some() {
        v.bind = Some(a.bind.clone());
    }
    if let Some(k) = &a.key {
        v.signing_key = Some(drivers::mavlink::load_key(k)?);
    }
    let mut px4 = SimPx4::start(v, &world)?;
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < a.seconds {
        let t = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        world.advance_to(Timestamp::from_nanos(t));
        px4.service(&mut world);
        std::thread::sleep(Duration::from_millis(2));
    }
    println!("{}", serde_json::to_string(&px4.report())?);
    Ok(())
}
