//! The MPC's pool of window nodes: two cycles of the plan, tilted and shifted, on the told floor.

use super::terrain::{FloorPool, on_floor};
use super::{MpcPlan, MpcSettings};
use crate::error::ValidateError;
use gait_optimizer::ocp::ActionModel;
use gait_optimizer::ocp::receding::{Shifted, Tilted};
use std::sync::Arc;

/// A window node.
type Node = Arc<dyn ActionModel>;

/// The pool of window nodes, two cycles of `plan` (the second [`Shifted`] one stride ahead): each node
/// tilted by its cost gradient at the plan unless the plan's costates are kept, and on the told floor with
/// [`MpcSettings::terrain`] (then also returned as the [`FloorPool`]'s fine nodes; `pool_t`: the nodes' times).
pub(super) fn window_pool(
    plan: &MpcPlan,
    settings: &MpcSettings,
    pool_t: &[f64],
) -> Result<(Vec<Node>, Option<FloorPool>), ValidateError> {
    let n = plan.nodes();
    let cycle: Vec<Arc<dyn ActionModel>> = if settings.plan_costate {
        plan.models.clone()
    } else {
        (0..n)
            .map(|i| {
                Arc::new(Tilted::new(
                    plan.models[i].clone(),
                    (plan.xs[i].clone(), plan.us[i].clone()),
                    plan.cost_gradients[i].clone(),
                )) as Arc<dyn ActionModel>
            })
            .collect()
    };
    let mut pool: Vec<Arc<dyn ActionModel>> = cycle.clone();
    for m in &cycle {
        pool.push(Arc::new(Shifted::new(m.clone(), plan.stride)));
    }
    if !settings.terrain && settings.step.is_none() {
        return Ok((pool, None));
    }
    let fine = on_floor(plan, &pool, pool_t, 1)?;
    let pool = fine
        .iter()
        .map(|m| m.clone() as Arc<dyn ActionModel>)
        .collect();
    Ok((
        pool,
        Some(FloorPool {
            fine,
            coarse: Vec::new(),
        }),
    ))
}
