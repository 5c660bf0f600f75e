//! ROS 1 (rosrust) nodes: `usv_node`, `commander_node`, `sim_node`.
//!
//! Topics and services are declared once, typed, in [`topics`].

pub mod commander;
pub mod convert;
pub mod inbox;
pub mod msgs;
pub mod node;
pub mod recording;
pub mod thrusters;
pub mod topics;
pub mod usv_node;
