//! The gait problem's inputs: gait events and the gait pattern.
//!
//! - [`events`]: heel strike, foot flat, heel off and toe off per side, from heel/toe marker trajectories or
//!   from a contact schedule.
//! - [`pattern`]: the gait cycle of the paper (Boukheddimi et al. 2020, Sec. III): two steps of four contact
//!   phases, with discrete targets at the end of each phase (CoM, swing heel and toe, posture), the initial
//!   state, the contact placements; read/written as TOML (`models/gaits/*.toml`), validated, scaled to a
//!   subject, and extracted from a motion-capture trial.

pub mod events;
pub mod pattern;
