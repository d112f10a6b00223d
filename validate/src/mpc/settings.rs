//! The MPC's settings ([`MpcSettings`]) and its feedback law ([`Feedback`]), as the command line makes them and
//! `mpc.json` records them.

use super::StepAdjust;
use crate::error::ValidateError;
use serde::{Deserialize, Serialize};

/// The feedback law between ticks ([`MpcSettings::feedback`]): `u = u_i − K_i (x ⊖ x_i)` with the window's
/// solution `(x_i, u_i)` and one of three gains `K_i`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Feedback {
    /// The plan's periodic gains with every joint's own stiffness and damping floored at zero
    /// ([`make_passive`](gait_optimizer::gait::trajectory::make_passive)), once when the controller is made.
    /// A pushed walk leaves the plan's rigid stance, where a stance joint's anti-restoring own terms (which
    /// the plan's contacts never excite) roll the foot; floored, more pushes are survived at the same tick
    /// cost (docs/notes/session-24.md, session-25.md). The default.
    #[default]
    PlanFloored,
    /// The plan's periodic gains as solved (`--mpc-signed-gains`; the default before 2026-12-25).
    PlanSigned,
    /// The window solution's own Riccati gains (`--mpc-window-gains`), computed at the warm start, off the
    /// plan (docs/notes/mpcbody.md).
    Window,
}

/// The MPC's settings (`gait walk --mpc --horizon S --rate HZ --iters K [--latency]`). Written to and read
/// from `mpc.json` with the file's fields as they were before [`Feedback`]: the law as two flags,
/// `window_gains` and `passive_gains`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "SettingsJson", try_from = "SettingsJson")]
pub struct MpcSettings {
    /// Horizon (s).
    pub horizon_s: f64,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Box-FDDP iterations per tick.
    pub iters: usize,
    /// Apply each tick's solution one tick late.
    pub latency: bool,
    /// Threads of the node-parallel evaluation (1: serial).
    pub threads: usize,
    /// Express the measured state in the frame of the current contacts: moved horizontally so that the
    /// stance contacts' mean position is the plan's (the optimizer's Baumgarte contacts otherwise drag a
    /// stance foot that landed off its reference back onto it, in the model). Off by default: measured worse
    /// on s01 (docs/notes/mpc.md).
    pub anchor_feet: bool,
    /// Keep the plan's contact references in the window. Off by default: at each tick the references of
    /// every stance that has already landed (the current one and its nodes in the window) are moved
    /// horizontally by its landing error (the frame's measured position minus the plan's, at the first tick
    /// of that stance; zero on the plan, so an MPC on the plan still reproduces it), so that the
    /// optimizer's Baumgarte contacts (Kp = 100 s⁻²) do not drag an off-target landing back onto the plan's
    /// placement (docs/notes/mpcrt.md).
    pub plan_contacts: bool,
    /// Evaluate every window node at the start of each tick's solve. Off by default: the nodes shifted from
    /// the last tick keep their data (evaluated at the same state and control; same bits), and only the new
    /// nodes, the nodes whose contact references moved, and the terminal are evaluated.
    pub recalc_all: bool,
    /// Keep the plan's costates in the window (the formulation before 2026-12-24: the nodes' own costs and a
    /// terminal cost-to-go with the plan's gradient `V_x`). Off by default: every window node's cost is
    /// tilted by its gradient at the plan ([`Tilted`]) and the terminal cost-to-go has zero gradient, so that
    /// the plan is a stationary point of every window with zero costates. With the plan's costates, large
    /// near the end of a cycle closed by a stiff soft penalty (walking: 2e8), the window's Gauss–Newton model
    /// is not a local model of its cost and the MPC leaves the plan (docs/notes/mpcfix.md).
    ///
    /// [`Tilted`]: gait_optimizer::ocp::receding::Tilted
    pub plan_costate: bool,
    /// The gains fed back between ticks; the plan's, floored, by default.
    pub feedback: Feedback,
    /// A window of mixed node lengths: the plan's own nodes first, then coarse nodes spanning several plan
    /// nodes each, over the same horizon with fewer nodes. Off (`None`) by default: every node the plan's.
    pub mixed: Option<MixedWindow>,
    /// Tell the controller the floor (`--mpc-terrain`): the heights of the walk's floor (its offset and the
    /// patch of a floor step, [`FloorMap`](crate::walk::FloorMap)) are given to the MPC, as a robot that perceives the floor ahead
    /// would know them, and the window's contact references and the costs on the feet's heights see them
    /// ([`terrain`](super::terrain)). Off by default: the window has the plan's flat floor.
    pub terrain: bool,
    /// Move the coming footholds with the CoM's velocity error (`--mpc-step`): each foot's coming stance
    /// (its contact references, landing and drift costs, and the swing targets leading to it) is shifted
    /// horizontally by a clamped capture-point offset, and a landed stance's not yet loaded frames by the
    /// foot's landing error ([`stepping`](super::stepping)). Off (`None`) by default: the plan's footholds.
    pub step: Option<StepAdjust>,
    /// Start each tick's warm start at the measured state (`--mpc-measured-start`): the shifted solution's
    /// first state is replaced by the measured one (node 0 evaluated there), so the measured error enters
    /// as node 1's gap `f(x, u_0) ⊖ x_1` instead of node 0's. With `--mpc-step` it survives more pushes at one
    /// iteration per tick, where the solve from the shifted solution stalls, but tracks an undisturbed plan
    /// less closely (docs/notes/session-21.md). Off by default.
    pub measured_start: bool,
}

/// A window of mixed node lengths ([`MpcSettings::mixed`], `--mpc-fine S --mpc-coarse C`): at least
/// `fine_s` of the plan's own nodes, where the controls are applied, then coarse nodes of `coarse` plan nodes
/// each. The coarse grid is fixed on the chained plan (its nodes start at chained nodes that are multiples of
/// `coarse`), so that a window moved by a tick finds its coarse nodes where the last one had them: the head
/// has between `F` and `F + coarse − 1` fine nodes, the node count is fixed, and the horizon is the settings'
/// within `(coarse − 1)²` plan nodes (docs/notes/mpcmix.md).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MixedWindow {
    /// Least span of the window's head of plan nodes (s).
    pub fine_s: f64,
    /// Plan nodes per coarse node (2..=10).
    pub coarse: usize,
    /// Keep each coarse node's integration error at the plan. Off by default: a coarse node's step gets the
    /// constant drift that makes the plan its trajectory exactly ([`Retimed`]), so that the plan stays a
    /// stationary point of the window.
    ///
    /// [`Retimed`]: gait_optimizer::ocp::integrated::Retimed
    #[serde(default)]
    pub plain: bool,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon_s: 0.5,
            rate_hz: 100.0,
            iters: 1,
            latency: false,
            threads: 1,
            anchor_feet: false,
            plan_contacts: false,
            recalc_all: false,
            plan_costate: false,
            feedback: Feedback::default(),
            mixed: None,
            terrain: false,
            step: None,
            measured_start: false,
        }
    }
}

/// [`MpcSettings`] as `mpc.json` has it: the feedback law as the two flags of the files written before
/// [`Feedback`] (`window_gains`, and `passive_gains`, which a file written before the floor existed lacks and
/// so reads as off, as it then was).
#[derive(Serialize, Deserialize)]
struct SettingsJson {
    horizon_s: f64,
    rate_hz: f64,
    iters: usize,
    latency: bool,
    threads: usize,
    anchor_feet: bool,
    #[serde(default)]
    plan_contacts: bool,
    #[serde(default)]
    recalc_all: bool,
    #[serde(default)]
    plan_costate: bool,
    #[serde(default)]
    window_gains: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mixed: Option<MixedWindow>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    terrain: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    step: Option<StepAdjust>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    measured_start: bool,
    #[serde(default)]
    passive_gains: bool,
}

/// The two conversions between [`MpcSettings`] and [`SettingsJson`], given the fields they share (both struct
/// literals are exhaustive: a field added to one and not listed here does not compile).
macro_rules! settings_json {
    ($($field:ident),* $(,)?) => {
        impl From<MpcSettings> for SettingsJson {
            fn from(s: MpcSettings) -> Self {
                SettingsJson {
                    $($field: s.$field,)*
                    window_gains: s.feedback == Feedback::Window,
                    passive_gains: s.feedback == Feedback::PlanFloored,
                }
            }
        }

        impl TryFrom<SettingsJson> for MpcSettings {
            type Error = String;

            fn try_from(j: SettingsJson) -> Result<Self, String> {
                let feedback = match (j.window_gains, j.passive_gains) {
                    (false, true) => Feedback::PlanFloored,
                    (false, false) => Feedback::PlanSigned,
                    (true, false) => Feedback::Window,
                    (true, true) => {
                        return Err("passive_gains true with window_gains true: the floor applies to the \
                                    plan's gains, window_gains applies the window's own"
                            .into());
                    }
                };
                Ok(MpcSettings {
                    $($field: j.$field,)*
                    feedback,
                })
            }
        }
    };
}

settings_json!(
    horizon_s,
    rate_hz,
    iters,
    latency,
    threads,
    anchor_feet,
    plan_contacts,
    recalc_all,
    plan_costate,
    mixed,
    terrain,
    step,
    measured_start,
);

impl std::fmt::Display for MpcSettings {
    /// A line that names the controller for a reader: horizon, rate, iterations, the feedback law, then the
    /// options that are on (e.g. `H 0.5 s, 100 Hz, 1 iteration, floored plan gains, mixed 0.2 s + 2, step`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let plural = if self.iters == 1 { "" } else { "s" };
        write!(
            f,
            "H {} s, {} Hz, {} iteration{plural}, {}",
            self.horizon_s,
            self.rate_hz,
            self.iters,
            match self.feedback {
                Feedback::PlanFloored => "floored plan gains",
                Feedback::PlanSigned => "signed plan gains",
                Feedback::Window => "window gains",
            }
        )?;
        match &self.mixed {
            Some(m) => write!(f, ", mixed {} s + {}", m.fine_s, m.coarse)?,
            None => write!(f, ", plan nodes")?,
        }
        if self.mixed.is_some_and(|m| m.plain) {
            write!(f, " (plain)")?;
        }
        if let Some(st) = &self.step {
            let d = StepAdjust::default();
            if *st == d {
                write!(f, ", step")?;
            } else {
                write!(
                    f,
                    ", step (gain {}, out {} m, in {} m, fwd {} m)",
                    st.gain, st.outward_m, st.inward_m, st.forward_m
                )?;
            }
        }
        for (on, what) in [
            (self.terrain, "told the floor"),
            (self.measured_start, "measured start"),
            (self.latency, "one tick late"),
            (self.anchor_feet, "anchored feet"),
            (self.plan_contacts, "plan contacts"),
            (self.plan_costate, "plan costates"),
            (self.recalc_all, "every node evaluated"),
        ] {
            if on {
                write!(f, ", {what}")?;
            }
        }
        if self.threads > 1 {
            write!(f, ", {} threads", self.threads)?;
        }
        Ok(())
    }
}

impl MpcSettings {
    /// Refuses settings that make no controller, naming the field.
    pub fn check(&self, file: &str) -> Result<(), ValidateError> {
        let bad = |field: &str, value: String, reason: &str| ValidateError::Setting {
            file: file.into(),
            field: field.into(),
            value,
            reason: reason.into(),
        };
        if !(self.horizon_s > 0.0 && self.horizon_s.is_finite()) {
            return Err(bad(
                "horizon",
                self.horizon_s.to_string(),
                "must be a positive time (s)",
            ));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(bad(
                "rate",
                self.rate_hz.to_string(),
                "must be in (0, 1000] Hz",
            ));
        }
        if self.iters == 0 || self.iters > 100 {
            return Err(bad("iters", self.iters.to_string(), "must be in 1..=100"));
        }
        if self.threads == 0 || self.threads > 64 {
            return Err(bad(
                "threads",
                self.threads.to_string(),
                "must be in 1..=64",
            ));
        }
        if let Some(st) = &self.step {
            st.check(file)?;
            if self.plan_contacts {
                return Err(bad(
                    "mpc-step",
                    "true".into(),
                    "moves the window's contact references: not with mpc-plan-contacts",
                ));
            }
        }
        if let Some(mx) = &self.mixed {
            if !(2..=10).contains(&mx.coarse) {
                return Err(bad(
                    "mpc-coarse",
                    mx.coarse.to_string(),
                    "must be in 2..=10 plan nodes per coarse node (1: no coarse nodes, leave it out)",
                ));
            }
            if !(mx.fine_s > 0.0 && mx.fine_s < self.horizon_s) {
                return Err(bad(
                    "mpc-fine",
                    mx.fine_s.to_string(),
                    "must be a positive time (s) shorter than the horizon",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The settings with each law, as `mpc.json` writes and reads them.
    #[test]
    fn feedback_in_settings_json() {
        for (feedback, window, passive) in [
            (Feedback::PlanFloored, false, true),
            (Feedback::PlanSigned, false, false),
            (Feedback::Window, true, false),
        ] {
            let s = MpcSettings {
                feedback,
                ..MpcSettings::default()
            };
            let v = serde_json::to_value(&s).unwrap();
            assert_eq!(v["window_gains"], window, "{feedback:?}");
            assert_eq!(v["passive_gains"], passive, "{feedback:?}");
            assert!(v.get("feedback").is_none(), "{feedback:?}: {v}");
            let back: MpcSettings = serde_json::from_value(v).unwrap();
            assert_eq!(back, s);
        }
        // The file's key order is the one before `Feedback`: window_gains after plan_costate, passive_gains last.
        let text = serde_json::to_string(&MpcSettings::default()).unwrap();
        assert_eq!(
            text,
            "{\"horizon_s\":0.5,\"rate_hz\":100.0,\"iters\":1,\"latency\":false,\"threads\":1,\
             \"anchor_feet\":false,\"plan_contacts\":false,\"recalc_all\":false,\"plan_costate\":false,\
             \"window_gains\":false,\"passive_gains\":true}"
        );
        // A file written before the floor existed has no passive_gains: the gains as solved, as then.
        let old = r#"{"horizon_s":0.5,"rate_hz":100.0,"iters":1,"latency":false,"threads":1,"anchor_feet":false}"#;
        let s: MpcSettings = serde_json::from_str(old).unwrap();
        assert_eq!(s.feedback, Feedback::PlanSigned);
        // The reader's line names the law and every option that is on.
        assert_eq!(
            MpcSettings::default().to_string(),
            "H 0.5 s, 100 Hz, 1 iteration, floored plan gains, plan nodes"
        );
        let all = MpcSettings {
            iters: 2,
            latency: true,
            threads: 2,
            feedback: Feedback::Window,
            mixed: Some(MixedWindow {
                fine_s: 0.2,
                coarse: 3,
                plain: true,
            }),
            terrain: true,
            step: Some(StepAdjust {
                gain: 2.0,
                ..StepAdjust::default()
            }),
            measured_start: true,
            ..MpcSettings::default()
        };
        assert_eq!(
            all.to_string(),
            "H 0.5 s, 100 Hz, 2 iterations, window gains, mixed 0.2 s + 3 (plain), step (gain 2, out 0.15 m, \
             in 0.05 m, fwd 0.05 m), told the floor, measured start, one tick late, 2 threads"
        );
        // Both flags on is no law: refused, naming both.
        let both = old.replace("}", r#","window_gains":true,"passive_gains":true}"#);
        let e = serde_json::from_str::<MpcSettings>(&both)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("passive_gains") && e.contains("window_gains"),
            "{e}"
        );
    }
}
