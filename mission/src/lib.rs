//! Missions: paths of lines and arcs and the object's reference along them.
//!
//! Built so far: [`path`]. Not built yet (issue 4): mission files, the USV
//! reference controller, the team loop.
//!
//! Architecture invariant: generic over the `hal` traits; never names
//! `sim-backend` or `drivers`.

pub mod path;

pub use path::{Path, Piece, Reference, ReferenceSample, Segment};
