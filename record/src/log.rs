//! The run's MCAP log: ROS 1 messages where a standard one fits (poses,
//! distance, the boat's plan as a path), JSON with a JSON schema for the rest. Opens in Foxglove and
//! the mcap CLI.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::MessageHeader;
use serde::Serialize;
use serde_json::json;

use crate::ros1;

/// Every channel the log has, declared once.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Topic {
    ObjectPose,
    ObjectReference,
    UsvPose,
    UavPose,
    Distance,
    Tensions,
    Thrust,
    UavSetpoint,
    MpcStatus,
    UsvPlan,
    Gnss,
    Imu,
    Tracker,
    /// What the estimators made of the sensors (absent with ideal state).
    Estimate,
    Events,
}

impl Topic {
    pub const ALL: [Topic; 15] = [
        Topic::ObjectPose,
        Topic::ObjectReference,
        Topic::UsvPose,
        Topic::UavPose,
        Topic::Distance,
        Topic::Tensions,
        Topic::Thrust,
        Topic::UavSetpoint,
        Topic::MpcStatus,
        Topic::UsvPlan,
        Topic::Gnss,
        Topic::Imu,
        Topic::Tracker,
        Topic::Estimate,
        Topic::Events,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Topic::ObjectPose => "/tether_team/object/pose",
            Topic::ObjectReference => "/tether_team/object/reference",
            Topic::UsvPose => "/tether_team/usv/pose",
            Topic::UavPose => "/tether_team/uav/pose",
            Topic::Distance => "/tether_team/tracking/distance",
            Topic::Tensions => "/tether_team/tethers",
            Topic::Thrust => "/tether_team/usv/thrust",
            Topic::UavSetpoint => "/tether_team/uav/setpoint",
            Topic::MpcStatus => "/tether_team/mpc/status",
            Topic::UsvPlan => "/tether_team/usv/plan",
            Topic::Gnss => "/wamv/sensors/gps/gps/fix",
            Topic::Imu => "/wamv/sensors/imu/imu/data",
            Topic::Tracker => "/tether_team/object/fix",
            Topic::Estimate => "/tether_team/estimate",
            Topic::Events => "/tether_team/events",
        }
    }

    /// (schema name, schema encoding, schema, message encoding)
    fn schema(self) -> (&'static str, &'static str, String, &'static str) {
        match self {
            Topic::ObjectPose | Topic::ObjectReference | Topic::UsvPose | Topic::UavPose => (
                "geometry_msgs/PoseStamped",
                "ros1msg",
                ros1::pose_stamped_schema(),
                "ros1",
            ),
            Topic::UsvPlan => ("nav_msgs/Path", "ros1msg", ros1::path_schema(), "ros1"),
            Topic::Distance => (
                "std_msgs/Float64",
                "ros1msg",
                ros1::FLOAT64_SCHEMA.into(),
                "ros1",
            ),
            _ => (
                self.name().trim_start_matches('/'),
                "jsonschema",
                r#"{"type":"object"}"#.into(),
                "json",
            ),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

/// The MPC's status on the log.
#[derive(Debug, Clone, Serialize)]
pub struct MpcRecord<'a> {
    pub mode: &'a str,
    pub status: String,
    pub solver_status: &'a str,
    pub iterations: u32,
    pub solve_time_us: f64,
    pub max_slack: f64,
}

pub struct RunLog {
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<Topic, u16>,
    seq: u32,
}

impl std::fmt::Debug for RunLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunLog")
            .field("seq", &self.seq)
            .finish_non_exhaustive()
    }
}

impl RunLog {
    pub fn create(path: &Path) -> Result<RunLog, LogError> {
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut writer = mcap::Writer::new(BufWriter::new(file))?;
        let mut channels = BTreeMap::new();
        for t in Topic::ALL {
            let (name, enc, schema, msg_enc) = t.schema();
            let sid = writer.add_schema(name, enc, schema.as_bytes())?;
            let cid = writer.add_channel(sid, t.name(), msg_enc, &BTreeMap::new())?;
            channels.insert(t, cid);
        }
        Ok(RunLog {
            writer,
            channels,
            seq: 0,
        })
    }

    fn write(&mut self, topic: Topic, t_ns: u64, data: &[u8]) -> Result<(), LogError> {
        let Some(&channel_id) = self.channels.get(&topic) else {
            return Ok(());
        };
        self.seq = self.seq.wrapping_add(1);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence: self.seq,
                log_time: t_ns,
                publish_time: t_ns,
            },
            data,
        )?;
        Ok(())
    }

    pub fn pose(
        &mut self,
        topic: Topic,
        t_ns: u64,
        p: [f64; 3],
        yaw_rad: f64,
    ) -> Result<(), LogError> {
        let seq = self.seq;
        let b = ros1::pose_stamped(seq, t_ns, "map", p, yaw_rad);
        self.write(topic, t_ns, &b)
    }

    /// A nav_msgs/Path of (time, position, heading) waypoints.
    pub fn path(
        &mut self,
        topic: Topic,
        t_ns: u64,
        poses: impl ExactSizeIterator<Item = (u64, [f64; 3], f64)>,
    ) -> Result<(), LogError> {
        let b = ros1::path(self.seq, t_ns, "map", poses);
        self.write(topic, t_ns, &b)
    }

    pub fn float(&mut self, topic: Topic, t_ns: u64, v: f64) -> Result<(), LogError> {
        self.write(topic, t_ns, &ros1::float64(v))
    }

    /// The UAV's setpoint (world ENU; velocity and acceleration when given).
    pub fn uav_setpoint(&mut self, t_ns: u64, sp: &hal::UavSetpoint) -> Result<(), LogError> {
        let v = json!({
            "position": sp.position.to_array(),
            "velocity": sp.velocity.map(|v| v.to_array()),
            "acceleration": sp.acceleration.map(|a| a.to_array()),
        });
        self.json(Topic::UavSetpoint, t_ns, &v)
    }

    pub fn gnss(&mut self, f: &hal::GnssFix) -> Result<(), LogError> {
        let p = &f.position;
        let v = json!({
            "latitude": p.latitude_deg, "longitude": p.longitude_deg,
            "altitude": p.altitude_m, "position_covariance": f.covariance_enu_m2,
        });
        self.json(Topic::Gnss, f.stamp.as_nanos(), &v)
    }

    pub fn imu(&mut self, s: &hal::ImuSample) -> Result<(), LogError> {
        let q = s.orientation;
        let v = json!({
            "orientation": [q.x, q.y, q.z, q.w],
            "angular_velocity": s.angular_velocity_rad_s,
            "linear_acceleration": s.linear_acceleration_m_s2,
        });
        self.json(Topic::Imu, s.stamp.as_nanos(), &v)
    }

    pub fn tracker(&mut self, f: &hal::ObjectFix) -> Result<(), LogError> {
        let v = json!({"position": f.position.to_array(), "covariance": f.covariance_m2});
        self.json(Topic::Tracker, f.stamp.as_nanos(), &v)
    }

    pub fn thrust(&mut self, t_ns: u64, t: &hal::ThrustCommand) -> Result<(), LogError> {
        let v = json!({"port_n": t.port_n, "starboard_n": t.starboard_n});
        self.json(Topic::Thrust, t_ns, &v)
    }

    pub fn event(&mut self, t_ns: u64, text: &str) -> Result<(), LogError> {
        self.json(Topic::Events, t_ns, &json!({ "event": text }))
    }

    /// One tick of the MPC: its status and the boat's planned track.
    pub fn mpc(
        &mut self,
        t_ns: u64,
        status: &MpcRecord<'_>,
        track: impl ExactSizeIterator<Item = (u64, [f64; 3], f64)>,
    ) -> Result<(), LogError> {
        self.json(Topic::MpcStatus, t_ns, status)?;
        self.path(Topic::UsvPlan, t_ns, track)
    }

    pub fn json<T: Serialize>(&mut self, topic: Topic, t_ns: u64, v: &T) -> Result<(), LogError> {
        let b = serde_json::to_vec(v)?;
        self.write(topic, t_ns, &b)
    }

    pub fn finish(mut self) -> Result<(), LogError> {
        self.writer.finish()?;
        Ok(())
    }
}
