//! Faults a mission file can schedule: what breaks, when, for how
//! long. Who injects them (the simulator) and who responds (the loop and the
//! estimators) live elsewhere; this is the vocabulary.

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub at_s: f64,
    pub duration_s: f64,
    pub kind: FaultKind,
}

impl Fault {
    pub fn end_s(&self) -> f64 {
        self.at_s + self.duration_s
    }
    /// Active over [at_s, at_s + duration_s).
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.at_s && t_s < self.end_s()
    }
}

/// What breaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The UAV's MAVLink link drops, both ways or one (the vehicle's
    /// failsafe decides what it does, as PX4's does).
    UavLost(LinkLoss),
    /// The UAV's own GNSS loses its fix (the link stays up): PX4 dead
    /// reckons, then its position is invalid and its failsafe takes over.
    UavGnssLost,
    GnssDropout,
    ImuInvalid(ImuFailure),
    TrackerDropout,
    /// One thruster delivers nothing.
    ThrusterFailure(Side),
    /// The USV's plan reaches its controller late.
    LinkDelay {
        delay_s: f64,
    },
    /// A push on the UAV towards the object, N: its tether goes slack.
    TetherSlack {
        force_n: f64,
    },
    /// Extra wind, m/s ENU.
    Gust {
        wind_m_s: [f64; 2],
    },
}

/// Which way a lost link no longer carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinkLoss {
    #[default]
    Both,
    /// Commands and setpoints lost; the vehicle still heard.
    Uplink,
    /// The vehicle unheard; what is sent still reaches it.
    Downlink,
}

impl LinkLoss {
    /// (uplink up, downlink up) while the fault lasts.
    pub fn ways_up(self) -> (bool, bool) {
        match self {
            LinkLoss::Both => (false, false),
            LinkLoss::Uplink => (false, true),
            LinkLoss::Downlink => (true, false),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImuFailure {
    NotANumber,
    Frozen,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Port,
    Starboard,
}

impl FaultKind {
    /// The name used in mission files and reports.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::UavLost(_) => "uav_lost",
            FaultKind::UavGnssLost => "uav_gnss_lost",
            FaultKind::GnssDropout => "gnss_dropout",
            FaultKind::ImuInvalid(_) => "imu_invalid",
            FaultKind::TrackerDropout => "tracker_dropout",
            FaultKind::ThrusterFailure(_) => "thruster_failure",
            FaultKind::LinkDelay { .. } => "link_delay",
            FaultKind::TetherSlack { .. } => "tether_slack",
            FaultKind::Gust { .. } => "gust",
        }
    }

    pub const NAMES: [&'static str; 9] = [
        "uav_lost",
        "uav_gnss_lost",
        "gnss_dropout",
        "imu_invalid",
        "tracker_dropout",
        "thruster_failure",
        "link_delay",
        "tether_slack",
        "gust",
    ];
}
