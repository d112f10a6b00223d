//! The shooting problem: an initial state, one action model per node and a terminal model, with their data.

use super::action::{ActionData, ActionModel};
use nalgebra::DVector;
use rayon::prelude::*;
use std::sync::Arc;

/// `min Σ l_t(x_t, u_t) + l_T(x_T)` subject to `x_{t+1} = f_t(x_t, u_t)`, `x_0` given.
pub struct ShootingProblem {
    /// Initial state.
    pub x0: DVector<f64>,
    /// Running models, one per node.
    pub running: Vec<Arc<dyn ActionModel>>,
    /// Terminal model.
    pub terminal: Arc<dyn ActionModel>,
    /// Data of the running models.
    pub running_data: Vec<ActionData>,
    /// Data of the terminal model.
    pub terminal_data: ActionData,
    /// Evaluate the nodes in parallel (rayon). Results are identical to the serial ones: nodes are independent
    /// and the total cost is summed in node order afterwards.
    pub parallel: bool,
}

impl ShootingProblem {
    /// A problem over `running.len()` nodes.
    pub fn new(
        x0: DVector<f64>,
        running: Vec<Arc<dyn ActionModel>>,
        terminal: Arc<dyn ActionModel>,
    ) -> Self {
        let running_data = running.iter().map(|m| m.create_data()).collect();
        let terminal_data = terminal.create_data();
        ShootingProblem {
            x0,
            running,
            terminal,
            running_data,
            terminal_data,
            parallel: false,
        }
    }

    /// Number of running nodes T.
    pub fn horizon(&self) -> usize {
        self.running.len()
    }

    /// Applies `f` to every running node (serially or with rayon), then `terminal` to the terminal node.
    fn each_node(
        &mut self,
        xs: &[DVector<f64>],
        us: &[DVector<f64>],
        f: impl Fn(&dyn ActionModel, &mut ActionData, &DVector<f64>, Option<&DVector<f64>>) + Sync,
    ) {
        let t = self.horizon();
        let node = |k: usize, m: &Arc<dyn ActionModel>, d: &mut ActionData| {
            f(m.as_ref(), d, &xs[k], Some(&us[k]))
        };
        if self.parallel {
            self.running_data
                .par_iter_mut()
                .zip(self.running.par_iter())
                .enumerate()
                .for_each(|(k, (d, m))| node(k, m, d));
        } else {
            for (k, (d, m)) in self
                .running_data
                .iter_mut()
                .zip(self.running.iter())
                .enumerate()
            {
                node(k, m, d);
            }
        }
        f(
            self.terminal.as_ref(),
            &mut self.terminal_data,
            &xs[t],
            None,
        );
    }

    /// Evaluates every node at `(xs, us)` and returns the total cost.
    pub fn calc(&mut self, xs: &[DVector<f64>], us: &[DVector<f64>]) -> f64 {
        self.each_node(xs, us, |m, d, x, u| m.calc(d, x, u));
        self.total_cost()
    }

    /// The sum of the node costs of the last evaluation, in node order.
    pub fn total_cost(&self) -> f64 {
        self.running_data.iter().map(|d| d.cost).sum::<f64>() + self.terminal_data.cost
    }

    /// Evaluates every node's derivatives at `(xs, us)` (after [`calc`](Self::calc) at the same point).
    pub fn calc_diff(&mut self, xs: &[DVector<f64>], us: &[DVector<f64>]) {
        self.each_node(xs, us, |m, d, x, u| m.calc_diff(d, x, u));
    }

    /// Integrates the dynamics from `x0` under `us` into `xs` (which must hold T + 1 states).
    pub fn rollout(&mut self, us: &[DVector<f64>], xs: &mut [DVector<f64>]) {
        xs[0].copy_from(&self.x0);
        for k in 0..self.horizon() {
            self.running[k].calc(&mut self.running_data[k], &xs[k], Some(&us[k]));
            xs[k + 1].copy_from(&self.running_data[k].xnext);
        }
        let t = self.horizon();
        self.terminal.calc(&mut self.terminal_data, &xs[t], None);
    }

    /// Quasi-static controls along `xs` (e.g. gravity compensation with the node's contacts).
    pub fn quasi_static(&mut self, xs: &[DVector<f64>]) -> Vec<DVector<f64>> {
        (0..self.horizon())
            .map(|k| {
                let mut u = DVector::zeros(self.running[k].nu());
                self.running[k].quasi_static(&mut self.running_data[k], &xs[k], &mut u);
                u
            })
            .collect()
    }
}
