//! Residuals of the state, the control, the multibody kinematics and the contact forces.

mod basic;
mod contact;
mod gait;
mod multibody;

pub use basic::{ResidualControl, ResidualState};
pub use contact::{ResidualContactForce, ResidualContactFrictionCone};
pub use gait::{ResidualKneeImpact, ResidualSlipForce, ResidualVerticalForce, SlipLeg};
pub use multibody::{
    MotionPart, ResidualComPosition, ResidualFramePlacement, ResidualFrameTranslation,
    ResidualFrameVelocity,
};
