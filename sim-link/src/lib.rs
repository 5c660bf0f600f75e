//! The simulated world behind real links, for the field stack to run
//! against without the boat and the drone: [`px4`], the world's UAV as a
//! PX4 over MAVLink 2, and [`node`], `sim_node`, the world on the vessel's
//! ROS topics.
//!
//! Architecture invariant: the field stack (`drivers`) never depends on
//! this crate; it depends on `drivers` for the wire formats only.

// The simulated PX4 runs in real time, paced on the host's clock.
#![allow(clippy::disallowed_methods)]

pub mod node;
pub mod px4;
