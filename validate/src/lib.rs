//! Replay of optimized gaits in MuJoCo 2.2 and the feasibility report.
//!
//! The MuJoCo bindings and the replay are the subject of the MJCF/validation issue; this crate is the place they
//! live, above the optimizer and mjcf crates.
