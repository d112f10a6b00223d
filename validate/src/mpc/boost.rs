//! More iterations in a disturbed tick ([`MpcSettings::boost`](super::MpcSettings::boost), `--mpc-boost`):
//! after a push, one Box-FDDP iteration per tick stalls (its line search takes steps of 1/16 to 1/256, the
//! window's gaps grow tick after tick) and the controls of that infeasible window can tip the stance foot.
//! A tick whose line search did not take the full step (its window still has gaps) iterates again, up to
//! [`Boost::iters`], if its capture-point error (the CoM's horizontal velocity error against the chained
//! plan times `√(z_com / g)`) is at least [`Boost::threshold_m`]. A tick whose iterations take the full step
//! is the one without the option.

use super::MpcPlan;
use super::stepping::ComVelocity;
use crate::error::ValidateError;
use gait_optimizer::multibody::Model;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// The disturbed ticks' iterations and the capture-point error that makes a tick disturbed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Boost {
    /// Most Box-FDDP iterations of a disturbed tick (more than
    /// [`MpcSettings::iters`](super::MpcSettings::iters)).
    pub iters: usize,
    /// The capture-point error (m) from which a tick may iterate more (0: every tick).
    pub threshold_m: f64,
}

impl Default for Boost {
    fn default() -> Self {
        Boost {
            iters: 2,
            threshold_m: 0.0,
        }
    }
}

impl Boost {
    /// Refuses a boost that adds no iteration (`iters`: the undisturbed ticks') or a threshold that is no
    /// length, naming the flag.
    pub fn check(&self, file: &str, iters: usize) -> Result<(), ValidateError> {
        let bad = |field: &str, value: String, reason: String| ValidateError::Setting {
            file: file.into(),
            field: field.into(),
            value,
            reason,
        };
        if self.iters <= iters || self.iters > 100 {
            return Err(bad(
                "mpc-boost-iters",
                self.iters.to_string(),
                format!("must be more than the ticks' iterations ({iters}) and at most 100"),
            ));
        }
        if !(0.0..=1.0).contains(&self.threshold_m) {
            return Err(bad(
                "mpc-boost-threshold",
                self.threshold_m.to_string(),
                "must be a length in [0, 1] m".into(),
            ));
        }
        Ok(())
    }
}

/// The boost's state in an [`Mpc`](super::Mpc): its settings and the CoM velocity error's buffers.
pub(super) struct Boosting {
    pub(super) settings: Boost,
    com: ComVelocity,
}

impl Boosting {
    /// The boost for `plan`.
    pub(super) fn new(plan: &MpcPlan, settings: Boost) -> Boosting {
        Boosting {
            settings,
            com: ComVelocity::new(plan),
        }
    }

    /// The capture-point error (m) of the measured state `x` at cycle node `j`. No allocation.
    pub(super) fn error(&mut self, model: &Model, x: &DVector<f64>, j: usize) -> f64 {
        let (dv, tc) = self.com.error(model, x, j);
        dv.norm() * tc
    }
}
