//! State estimation on the `hal` sensor types (local ENU from `geodesy`): the
//! USV from GNSS + IMU, the object from tracker fixes.
//!
//! Invariant: no I/O, no clocks of its own. Callers feed readings with their
//! stamps and ask for the state at a time; the filters predict to it.

pub mod cv;
pub mod object;
pub mod team;
pub mod usv;

pub use cv::{CvFilter, Update};
pub use object::{ObjectEstimator, ObjectEstimatorConfig};
pub use team::{Health, TeamEstimator, TeamEstimatorConfig, TeamNotReady};
pub use usv::{NotReady, UsvEstimator, UsvEstimatorConfig, UsvSource};
