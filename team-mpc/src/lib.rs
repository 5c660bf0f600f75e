//! The team MPC of the paper: a linear model of object, USV and UAV in the
//! vessel-parallel frame, a QP with the UAV's tether band and soft state
//! bounds, solved every tick by the configured back-end ([`backend`]),
//! set up once and updated in place.
//!
//! Architecture invariant: this crate knows nothing of ROS, MAVLink, the
//! simulator or the mission; it takes a [`hal::TeamState`] and an object
//! reference and returns commands and predicted trajectories in world ENU.
//!
//! ## The no-lift condition as an altitude band
//! The paper asks that the UAV tether's vertical pull stay below the
//! object's weight: `T sin(theta) < m_o g`, with `theta` the tether's
//! elevation. The UAV cannot hold more tension than its spare thrust,
//! `T <= F_max - m_u g`, so keeping `sin(theta) <= f m_o g / (F_max - m_u g)`
//! (with the margin `f = mpc.no_lift_fraction`) satisfies the condition at
//! any tension the UAV can produce. With a taut tether of length `l`, that is
//! the altitude band `z_o + min_alt <= z_u <= z_o + l sin(theta_max)`
//! (2.9 m above the object with the defaults), a soft constraint like every
//! state bound.

// Index loops read better than iterator chains in matrix assembly.
#![allow(clippy::needless_range_loop)]

pub mod backend;
mod disturbance;
mod fallback;
mod frame;
mod horizon;
mod model;
mod mpc;
pub mod ocp;
mod output;
pub mod qp;
mod reference;
mod sparse;
mod tethers;

pub use backend::clarabel::QpSnapshot;
pub use model::{continuous, discretise, ix, Dims, ModelParams, THRUST_UNIT_N};
pub use mpc::TeamMpc;
pub use output::{
    FallbackKind, MpcError, MpcOutput, MpcStats, MpcStatus, ReferencePoint, UavWaypoint,
    UsvWaypoint,
};
pub use tethers::altitude_band;
