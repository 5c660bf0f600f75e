//! The run's MCAP log: ROS 1 messages where a standard one fits (poses,
//! distance, the boat's plan as a path, sensors, thrust and tensions as
//! joint efforts, events), JSON with its type's JSON schema for the MPC's
//! status and the estimate. Opens in Foxglove and the mcap CLI.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::records::MessageHeader;
use serde::Serialize;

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
        let ros = |name, schema| (name, "ros1msg", schema, "ros1");
        match self {
            Topic::ObjectPose
            | Topic::ObjectReference
            | Topic::UsvPose
            | Topic::UavPose
            | Topic::UavSetpoint => ros("geometry_msgs/PoseStamped", ros1::pose_stamped_schema()),
            Topic::UsvPlan => ros("nav_msgs/Path", ros1::path_schema()),
            Topic::Distance => ros("std_msgs/Float64", ros1::FLOAT64_SCHEMA.into()),
            Topic::Events => ros("std_msgs/String", ros1::STRING_SCHEMA.into()),
            Topic::Tensions | Topic::Thrust => {
                ros("sensor_msgs/JointState", ros1::joint_state_schema())
            }
            Topic::Gnss => ros("sensor_msgs/NavSatFix", ros1::nav_sat_fix_schema()),
            Topic::Imu => ros("sensor_msgs/Imu", ros1::imu_schema()),
            Topic::Tracker => ros(
                "geometry_msgs/PoseWithCovarianceStamped",
                ros1::pose_with_covariance_stamped_schema(),
            ),
            // No ROS type holds these: JSON with the schema of their type.
            Topic::MpcStatus => json_schema::<MpcRecord<'static>>("tether_team/MpcStatus"),
            Topic::Estimate => json_schema::<EstimateRecord>("tether_team/Estimate"),
        }
    }
}

fn json_schema<T: schemars::JsonSchema>(
    name: &'static str,
) -> (&'static str, &'static str, String, &'static str) {
    let schema = serde_json::to_string(&schemars::schema_for!(T)).unwrap_or_default();
    (name, "jsonschema", schema, "json")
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
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct MpcRecord<'a> {
    pub mode: &'a str,
    pub status: String,
    pub solver_status: &'a str,
    pub iterations: u32,
    pub solve_time_us: f64,
    pub max_slack: f64,
}

/// What the estimators made of the sensors, and how far off the truth.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct EstimateRecord {
    pub object_position: [f64; 3],
    pub object_velocity: [f64; 3],
    pub usv_position: [f64; 3],
    pub usv_yaw_rad: f64,
    pub usv_surge_m_s: f64,
    pub usv_yaw_rate_rad_s: f64,
    /// Where the boat's estimate came from (GNSS, dead reckoning, ...).
    pub usv_source: String,
    pub object_fix_age_s: f64,
    pub object_held_by_tether: bool,
    pub object_error_m: f64,
    pub usv_error_m: f64,
}

/// A tether's pull and how far it is stretched past its length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePull {
    pub tension_n: f64,
    pub stretch_m: f64,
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

    /// The UAV's setpoint, as the commander publishes it (its position
    /// and heading; the velocity and acceleration are in the node's record).
    pub fn uav_setpoint(&mut self, t_ns: u64, sp: &hal::UavSetpoint) -> Result<(), LogError> {
        let p = sp.position.to_array();
        self.pose(Topic::UavSetpoint, t_ns, p, sp.yaw_rad.unwrap_or(0.0))
    }

    pub fn gnss(&mut self, f: &hal::GnssFix) -> Result<(), LogError> {
        let b = ros1::nav_sat_fix(self.seq, "gps", f);
        self.write(Topic::Gnss, f.stamp.as_nanos(), &b)
    }

    pub fn imu(&mut self, s: &hal::ImuSample) -> Result<(), LogError> {
        let b = ros1::imu(self.seq, "imu", s);
        self.write(Topic::Imu, s.stamp.as_nanos(), &b)
    }

    pub fn tracker(&mut self, f: &hal::ObjectFix) -> Result<(), LogError> {
        let t = f.stamp.as_nanos();
        let p = f.position.to_array();
        let b = ros1::position_with_covariance(self.seq, t, "map", p, &f.covariance_m2);
        self.write(Topic::Tracker, t, &b)
    }

    /// Both thrusters' commands, N, as joint efforts.
    pub fn thrust(&mut self, t_ns: u64, t: &hal::ThrustCommand) -> Result<(), LogError> {
        let joints = [("port", 0.0, t.port_n), ("starboard", 0.0, t.starboard_n)];
        self.write(
            Topic::Thrust,
            t_ns,
            &ros1::joint_state(self.seq, t_ns, &joints),
        )
    }

    /// Both lines' pulls, N, as joint efforts (their stretch, m, as positions).
    pub fn tensions(&mut self, t_ns: u64, usv: LinePull, uav: LinePull) -> Result<(), LogError> {
        let joints = [
            ("usv_tether", usv.stretch_m, usv.tension_n),
            ("uav_tether", uav.stretch_m, uav.tension_n),
        ];
        self.write(
            Topic::Tensions,
            t_ns,
            &ros1::joint_state(self.seq, t_ns, &joints),
        )
    }

    pub fn event(&mut self, t_ns: u64, text: &str) -> Result<(), LogError> {
        self.write(Topic::Events, t_ns, &ros1::string_msg(text))
    }

    pub fn estimate(&mut self, t_ns: u64, e: &EstimateRecord) -> Result<(), LogError> {
        self.json(Topic::Estimate, t_ns, e)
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

    fn json<T: Serialize>(&mut self, topic: Topic, t_ns: u64, v: &T) -> Result<(), LogError> {
        let b = serde_json::to_vec(v)?;
        self.write(topic, t_ns, &b)
    }

    pub fn finish(mut self) -> Result<(), LogError> {
        self.writer.finish()?;
        Ok(())
    }
}
