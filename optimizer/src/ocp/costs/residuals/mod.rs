//! Residuals of the state, the control, the multibody kinematics and the contact forces.

mod basic;

pub use basic::{ResidualControl, ResidualState};
