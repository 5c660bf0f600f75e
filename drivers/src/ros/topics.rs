//! Every topic and service the nodes use, declared once with its message
//! type. Names are relative (`wamv/...`, `tether_team/...`) so that `__ns`
//! moves them; the defaults resolve to VRX's names in the root namespace.

use std::marker::PhantomData;

use super::msgs::{
    geometry_msgs, nav_msgs, sensor_msgs, std_msgs, trajectory_msgs, visualization_msgs,
};
use super::node::{ros_err, NodeError, WallClock};
use super::recording::RosRecord;
use hal::Clock as _;

/// A topic name with its message type.
#[derive(Debug)]
pub struct Topic<M> {
    pub name: &'static str,
    _message: PhantomData<fn() -> M>,
}

impl<M> Clone for Topic<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Topic<M> {}

impl<M: rosrust::Message> Topic<M> {
    pub const fn new(name: &'static str) -> Self {
        Topic {
            name,
            _message: PhantomData,
        }
    }

    pub fn publish(&self, queue: usize) -> Result<rosrust::Publisher<M>, NodeError> {
        rosrust::publish::<M>(self.name, queue).map_err(ros_err)
    }

    /// Subscribes for the node's life (a subscriber is never dropped in a
    /// loop: rosrust#218).
    pub fn subscribe(
        &self,
        queue: usize,
        f: impl Fn(M) + Send + 'static,
    ) -> Result<rosrust::Subscriber, NodeError> {
        rosrust::subscribe(self.name, queue, f).map_err(ros_err)
    }
}

/// A publisher whose every message is recorded as it is sent, when the
/// node records.
pub struct Publisher<M: rosrust::Message> {
    inner: rosrust::Publisher<M>,
    name: &'static str,
    record: Option<RosRecord>,
}

impl<M: rosrust::Message> std::fmt::Debug for Publisher<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.name)
            .finish_non_exhaustive()
    }
}

impl<M: rosrust::Message> Publisher<M> {
    pub fn send(&self, m: M) -> Result<(), rosrust::error::Error> {
        if let Some(r) = &self.record {
            r.message(self.name, WallClock.now(), &m);
        }
        self.inner.send(m)
    }

    pub fn set_latching(&mut self, latching: bool) {
        self.inner.set_latching(latching);
    }
}

impl<M: rosrust::Message> Topic<M> {
    /// As [`Topic::publish`], each message also recorded into `record`.
    pub fn publish_recorded(
        &self,
        queue: usize,
        record: Option<&RosRecord>,
    ) -> Result<Publisher<M>, NodeError> {
        Ok(Publisher {
            inner: self.publish(queue)?,
            name: self.name,
            record: record.cloned(),
        })
    }

    /// As [`Topic::subscribe`], each message recorded as it arrives.
    pub fn subscribe_recorded(
        &self,
        queue: usize,
        record: Option<&RosRecord>,
        f: impl Fn(M) + Send + 'static,
    ) -> Result<rosrust::Subscriber, NodeError> {
        let (record, name) = (record.cloned(), self.name);
        self.subscribe(queue, move |m: M| {
            if let Some(r) = &record {
                r.message(name, WallClock.now(), &m);
            }
            f(m);
        })
    }
}

// The vessel, on VRX's names.
pub const GPS: Topic<sensor_msgs::NavSatFix> = Topic::new("wamv/sensors/gps/gps/fix");
pub const IMU: Topic<sensor_msgs::Imu> = Topic::new("wamv/sensors/imu/imu/data");
pub const LEFT_THRUST: Topic<std_msgs::Float32> = Topic::new("wamv/thrusters/left_thrust_cmd");
pub const RIGHT_THRUST: Topic<std_msgs::Float32> = Topic::new("wamv/thrusters/right_thrust_cmd");

// Between vessel and commander.
pub const USV_ODOM: Topic<nav_msgs::Odometry> = Topic::new("tether_team/usv/odom");
pub const USV_REFERENCE: Topic<nav_msgs::Path> = Topic::new("tether_team/usv/reference");
/// The planner's thrust along the reference (optional; paired by stamp).
pub const USV_THRUST_PLAN: Topic<trajectory_msgs::JointTrajectory> =
    Topic::new("tether_team/usv/thrust_plan");

// The object.
pub const OBJECT_POSITION: Topic<geometry_msgs::PointStamped> =
    Topic::new("tether_team/object/position");
pub const OBJECT_FIX: Topic<sensor_msgs::NavSatFix> = Topic::new("tether_team/object/fix");
/// The object's velocity (world ENU), as a GNSS receiver's Doppler; paired
/// with the fix nearest in time.
pub const OBJECT_VELOCITY: Topic<geometry_msgs::TwistStamped> =
    Topic::new("tether_team/object/velocity");
pub const OBJECT_REFERENCE: Topic<geometry_msgs::PoseStamped> =
    Topic::new("tether_team/object/reference");

// What the commander says.
pub const DISTANCE: Topic<std_msgs::Float64> = Topic::new("tether_team/tracking/distance");
pub const MARKERS: Topic<visualization_msgs::MarkerArray> = Topic::new("tether_team/markers");
pub const EVENTS: Topic<std_msgs::String> = Topic::new("tether_team/events");
/// The UAV as its autopilot reports it (pose and twist in the world frame).
pub const UAV_ODOM: Topic<nav_msgs::Odometry> = Topic::new("tether_team/uav/odom");
pub const UAV_SETPOINT: Topic<geometry_msgs::PoseStamped> = Topic::new("tether_team/uav/setpoint");

// The simulated world's ground truth.
pub const TRUTH_OBJECT: Topic<geometry_msgs::PointStamped> =
    Topic::new("tether_team/sim/truth/object");
pub const TRUTH_USV: Topic<nav_msgs::Odometry> = Topic::new("tether_team/sim/truth/usv");
pub const TRUTH_UAV: Topic<geometry_msgs::PointStamped> = Topic::new("tether_team/sim/truth/uav");

// Services (std_srvs/Trigger) of the commander.
pub const START_SERVICE: &str = "tether_team/start";
pub const STOP_SERVICE: &str = "tether_team/stop";
