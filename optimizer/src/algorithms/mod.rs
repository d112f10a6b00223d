//! Rigid-body algorithms on a [`Model`](crate::multibody::Model) / [`Data`](crate::multibody::Data) pair
//! (Featherstone's recursive algorithms in Pinocchio's local-frame formulation). None of them allocates.

mod aba;
mod centroidal;
pub mod configuration;
pub mod contact;
mod crba;
pub mod derivatives;
pub mod factorization;
mod jacobians;
mod kinematics;
pub mod kinematics_derivatives;
mod rnea;

pub use aba::aba;
pub use centroidal::{center_of_mass, center_of_mass_velocity, com_jacobian};
pub use crba::crba;
pub use jacobians::{ReferenceFrame, compute_joint_jacobians, frame_jacobian};
pub use kinematics::{
    forward_kinematics, forward_kinematics_acc, forward_kinematics_vel, frame_acceleration,
    frame_classical_acceleration, frame_velocity, update_frame_placements,
};
pub use rnea::{generalized_gravity, nonlinear_effects, rnea};
