//! State estimation on the `hal` sensor types: geodetic to local ENU, the
//! USV from GNSS + IMU, the object from tracker fixes.
//!
//! Invariant: no I/O, no clocks of its own. Callers feed readings with their
//! stamps and ask for the state at a time; the filters predict to it.

pub mod cv;
pub mod geodesy;
pub mod object;
pub mod team;
pub mod usv;

pub use cv::{CvFilter, Update};
pub use geodesy::LocalDatum;
pub use object::{ObjectEstimator, ObjectEstimatorConfig};
pub use team::{Health, TeamEstimator, TeamEstimatorConfig, TeamNotReady};
pub use usv::{NotReady, UsvEstimator, UsvEstimatorConfig, UsvSource};
