//! The team MPC (issue 3). Not built yet: this crate is an empty placeholder.
