//! The errors of `gait validate`: every one names the file or the setting at fault.

use crate::config::ValidationConfigError;
use crate::mujoco::MujocoError;
use gait_mjcf::MjcfError;
use gait_optimizer::gait::trajectory::TrajectoryError;
use gait_optimizer::multibody::UrdfError;

/// Why an output directory could not be validated.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ValidateError {
    /// A file or directory could not be read.
    #[error("{file}: cannot read")]
    Io {
        /// The file.
        file: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The model could not be read.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// `trajectory.csv` or `gains.bin` does not follow the format.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The plan's parts do not fit each other or the model.
    #[error("{file}: {message}")]
    Plan {
        /// The file at fault.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The MJCF export failed.
    #[error(transparent)]
    Mjcf(#[from] MjcfError),
    /// MuJoCo failed.
    #[error(transparent)]
    Mujoco(#[from] MujocoError),
    /// The validation settings are invalid.
    #[error(transparent)]
    Config(#[from] ValidationConfigError),
    /// A setting of `gait walk` or `gait robustness` (a `[disturbance]` field) makes no run.
    #[error("{file}: {field} = {value}: {reason}")]
    Setting {
        /// The file (or `command line`).
        file: String,
        /// The field.
        field: String,
        /// Its value.
        value: String,
        /// Why.
        reason: String,
    },
}
