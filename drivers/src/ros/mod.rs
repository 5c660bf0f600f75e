//! ROS 1 (rosrust) nodes: `usv_node`, `commander_node`, `sim_node`.
//!
//! Topic names are relative (`wamv/...`, `tether_team/...`) so that `__ns`
//! moves them; the defaults resolve to VRX's names in the root namespace.

pub mod commander_node;
pub mod convert;
pub mod inbox;
pub mod msgs;
pub mod node;
pub mod thrusters;
pub mod usv_node;
