//! MAVLink 2 to the PX4 UAV: `hal::Uav` over UDP, TCP or serial, signed.

pub mod clock;
pub mod framing;
pub mod link;
pub mod origin;
pub mod params;
pub mod vehicle;
pub mod wire;

pub use link::LinkUrl;
pub use origin::{Placed, VehicleOrigin};
pub use vehicle::{load_key, LinkStats, MavlinkConfig, MavlinkError, MavlinkUav, ReleaseAction};
