//! The hardware abstraction of tether-team: one small trait per capability.
//!
//! Architecture invariant: this crate does no I/O, spawns nothing and has no
//! dependencies. Drivers (`drivers`) and the simulator (`sim-backend`) implement
//! these traits; `mission` and `team-mpc` consume them.
//!
//! Conventions: SI units, `f64`, angles in radians, the world frame is ENU
//! (REP 103, x east, y north, z up), bodies are FLU (x forward, y left, z up),
//! yaw is measured from east, counter-clockwise. NED exists only at the PX4
//! edge, through [`frame`].
//!
//! All device traits are non-blocking: `poll_*` returns a reading that arrived
//! since the last call (or `None`); commands are requests whose outcome shows
//! in the next state read. This keeps one loop shape for the stepped
//! simulator and the real vessel.

pub mod clock;
pub mod error;
pub mod frame;
pub mod sensors;
pub mod state;
pub mod thrusters;
pub mod uav;

pub use clock::{Clock, Stopwatch, Timestamp};
pub use error::{Error, ErrorKind, ErrorType};
pub use frame::{Enu, EnuPoint, EnuVector, Ned, NedPoint, NedVector, Point3, Vector3};
pub use sensors::{
    AmslPosition, GeodeticPosition, Gnss, GnssFix, GnssStatus, Imu, ImuSample, ObjectFix,
    ObjectTracker, Quaternion,
};
pub use state::{TeamState, UavKinematics, UsvState};
pub use thrusters::{ThrustCommand, ThrustLimits, UsvThrusters};
pub use uav::{NoUav, Uav, UavLink, UavMode, UavParameters, UavSetpoint, UavState};
