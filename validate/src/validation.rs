//! `gait validate`: the plan checked against the floor, replayed in every mode, the drift attributed, and the
//! verdict — the content of `feasibility.json` and `replay_closed_loop.csv`.

use crate::config::ValidationConfig;
use crate::error::ValidateError;
use crate::metrics::{ModeReport, mode_report, time_series_csv};
use crate::plan::{Plan, PlanCheck, plan_check};
use crate::replay::{Control, RunRecord, Sim, replay};
use crate::support::{CopCheck, cop_check, foot_supports};
use gait_mjcf::MujocoConfig;
use serde::Serialize;
use std::collections::BTreeMap;

/// Names of the replay modes in `feasibility.json`.
pub mod mode {
    /// τ = τ*.
    pub const OPEN_LOOP: &str = "open_loop";
    /// τ = τ* − K (x ⊖ x*).
    pub const CLOSED_LOOP: &str = "closed_loop";
    /// The joint PD baseline.
    pub const PD: &str = "pd";
    /// The closed loop with stiffer contacts.
    pub const STIFF: &str = "closed_loop_stiff_contacts";
    /// The closed loop with the plan's contact forces applied and MuJoCo's contacts disabled.
    pub const PLAN_FORCES: &str = "closed_loop_plan_forces";
    /// The closed loop with the plan's contacts as bilateral constraints (the optimizer's contact model).
    pub const RIGID: &str = "closed_loop_rigid_contacts";
}

/// The separation of the closed loop's drift into contact softness and torque error.
#[derive(Clone, Debug, Serialize)]
pub struct Attribution {
    /// Closed loop with the configured soft contacts: CoM RMS (cm).
    pub closed_loop_com_rms_cm: f64,
    /// The same with the contact time constant `stiff_time_constant` (cm).
    pub stiff_contacts_com_rms_cm: f64,
    /// The same with no contacts and the plan's contact wrenches applied: what the torques and the integration
    /// alone leave (cm); null if not run.
    pub plan_forces_com_rms_cm: Option<f64>,
    /// Soft-contact time constant of the closed loop (s).
    pub soft_time_constant: f64,
    /// Time constant of the stiff run (s).
    pub stiff_time_constant: f64,
    /// `closed_loop − plan_forces` CoM RMS (cm, ≥ 0): the part due to the contact model.
    pub contact_share_cm: Option<f64>,
    /// One line of reading.
    pub reading: String,
}

/// The settings a validation ran with.
#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    /// The validation settings' source.
    pub validation: String,
    /// The MuJoCo settings' source.
    pub mujoco: String,
    /// Closed-loop and PD reference interpolated between nodes.
    pub interpolate_reference: bool,
    /// MuJoCo's time step (s).
    pub timestep: f64,
    /// Floor height (m).
    pub floor_height: f64,
    /// Soft-contact solref.
    pub solref: [f64; 2],
    /// Friction of the contacts.
    pub friction: f64,
    /// Verdict thresholds: CoM RMS (cm), swing-foot RMS (cm), landing error (cm), stance slip (cm).
    pub thresholds_cm: [f64; 4],
}

/// The content of `feasibility.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Feasibility {
    /// `feasible` or `not_feasible`.
    pub verdict: &'static str,
    /// Why not (empty when feasible).
    pub verdict_reasons: Vec<String>,
    /// Wall-clock µs per MuJoCo step (mj_step1 + mj_step2) of the closed loop.
    pub mj_step_us: f64,
    /// Simulated time per wall-clock time of MuJoCo in the closed loop.
    pub realtime_factor: f64,
    /// Running nodes of the plan.
    pub nodes: usize,
    /// Duration of the plan (s).
    pub duration: f64,
    /// Mass of the model (kg).
    pub mass_kg: f64,
    /// The plan-vs-floor check.
    pub plan_check: PlanCheck,
    /// The flat-foot centres of pressure against the MuJoCo feet.
    pub cop_check: CopCheck,
    /// The replays.
    pub modes: BTreeMap<String, ModeReport>,
    /// Contact softness vs torque error.
    pub attribution: Attribution,
    /// Settings.
    pub settings: Settings,
}

/// A finished validation: the report and the closed loop's time series (`replay_closed_loop.csv`).
#[derive(Clone, Debug)]
pub struct Validation {
    /// `feasibility.json`.
    pub report: Feasibility,
    /// `replay_closed_loop.csv`.
    pub closed_loop_csv: String,
}

impl Validation {
    /// The JSON text of the report.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(&self.report).expect("the report serializes") + "\n"
    }
}

/// Validates a plan: plan check, open loop, closed loop, PD, the attribution runs, the verdict. `names` are the
/// sources of the two configurations (for the report).
pub fn validate(
    plan: &Plan,
    vcfg: &ValidationConfig,
    mcfg: &MujocoConfig,
    names: (&str, &str),
) -> Result<Validation, ValidateError> {
    let floor = mcfg.floor.height;
    let check = plan_check(plan, floor, &vcfg.plan_check);
    let cop = cop_check(
        plan,
        &foot_supports(plan, mcfg)?,
        vcfg.plan_check.cop_tolerance_mm,
        vcfg.plan_check.active_force_n,
    );
    let sim = Sim::new(plan, mcfg)?;
    let g = plan.model.gravity.linear.norm();
    let weight = plan.model.total_mass() * g;
    let report = |rec: &RunRecord| {
        mode_report(
            plan,
            rec,
            floor,
            weight,
            vcfg.plan_check.active_force_n,
            vcfg.metrics.com_drift_limit_cm,
            vcfg.metrics.cop_min_vertical_bw,
        )
    };
    let mut modes = BTreeMap::new();
    let open = replay(plan, &sim, &Control::OpenLoop, vcfg, false)?;
    modes.insert(mode::OPEN_LOOP.to_string(), report(&open));
    let closed = replay(plan, &sim, &Control::ClosedLoop, vcfg, false)?;
    let closed_report = report(&closed);
    let closed_loop_csv = time_series_csv(plan, &closed);
    let pd = replay(plan, &sim, &Control::pd(plan, &vcfg.pd), vcfg, false)?;
    modes.insert(mode::PD.to_string(), report(&pd));

    let mut stiff_cfg = mcfg.clone();
    stiff_cfg.contact.solref[0] = vcfg.attribution.stiff_time_constant;
    let stiff_sim = Sim::new(plan, &stiff_cfg)?;
    let stiff = report(&replay(
        plan,
        &stiff_sim,
        &Control::ClosedLoop,
        vcfg,
        false,
    )?);
    let plan_forces = if vcfg.attribution.plan_forces {
        let mut s = Sim::new(plan, mcfg)?;
        s.mj.set_contacts_enabled(false);
        Some(report(&replay(plan, &s, &Control::ClosedLoop, vcfg, true)?))
    } else {
        None
    };
    let rigid = if vcfg.attribution.rigid_contacts {
        let mut s = Sim::with_rigid_contacts(
            plan,
            mcfg,
            vcfg.attribution.rigid_baumgarte,
            vcfg.plan_check.active_force_n,
        )?;
        s.mj.set_contacts_enabled(false);
        Some(report(&replay(
            plan,
            &s,
            &Control::ClosedLoop,
            vcfg,
            false,
        )?))
    } else {
        None
    };
    let c = closed_report.com_rms_cm;
    let pf = plan_forces.as_ref().map(|m| m.com_rms_cm);
    let reading = format!(
        "CoM RMS: soft contacts {c:.2} cm, stiffer contacts ({} s) {:.2} cm{}",
        vcfg.attribution.stiff_time_constant,
        stiff.com_rms_cm,
        match pf {
            Some(pf) if pf < c => format!(
                ", plan forces applied without contacts {pf:.2} cm: the contact model accounts for {:.2} cm",
                c - pf
            ),
            Some(pf) => format!(
                ", plan forces applied without contacts {pf:.2} cm: the drift is not the contact model's \
                 (torque and integration error alone give as much)"
            ),
            None => String::new(),
        }
    ) + &rigid.as_ref().map_or(String::new(), |m| {
        format!(
            "; in the optimizer's contact model (bilateral, any centre of pressure) {} (CoM RMS {:.2} cm, within \
             5 cm for {:.3} s)",
            m.fall_time
                .map_or("it completes the cycle".to_string(), |t| format!("it falls at {t:.3} s")),
            m.com_rms_cm,
            m.time_within_5cm
        )
    }) + &plan_forces.as_ref().map_or(String::new(), |m| {
        format!(
            " (with the plan's forces imposed the CoM follows them by construction, m c'' = sum f + m g: read \
             that run's joints, RMS {:.1} deg{})",
            m.joint_rms_deg,
            m.fall_time
                .map_or(String::new(), |t| format!(", fell at {t:.3} s"))
        )
    });
    let attribution = Attribution {
        closed_loop_com_rms_cm: c,
        stiff_contacts_com_rms_cm: stiff.com_rms_cm,
        plan_forces_com_rms_cm: pf,
        soft_time_constant: mcfg.contact.solref[0],
        stiff_time_constant: vcfg.attribution.stiff_time_constant,
        contact_share_cm: pf.map(|pf| (c - pf).max(0.0)),
        reading,
    };
    modes.insert(mode::STIFF.to_string(), stiff);
    if let Some(pf) = plan_forces {
        modes.insert(mode::PLAN_FORCES.to_string(), pf);
    }
    if let Some(r) = rigid {
        modes.insert(mode::RIGID.to_string(), r);
    }

    // The verdict, on the closed loop.
    let v = &vcfg.verdict;
    let mut reasons = Vec::new();
    let cl = &closed_report;
    if cl.fell {
        reasons.push(format!(
            "closed loop fell at t = {:.3} s{}",
            cl.fall_time.unwrap_or(f64::NAN),
            if cl.unstable {
                " (MuJoCo: unstable state)"
            } else {
                ""
            }
        ));
    }
    if cl.com_rms_cm > v.com_rms_cm {
        reasons.push(format!(
            "closed-loop CoM RMS {:.2} cm > {} cm",
            cl.com_rms_cm, v.com_rms_cm
        ));
    }
    if let Some(s) = cl.swing_foot_rms_cm
        && s > v.swing_foot_rms_cm
    {
        reasons.push(format!(
            "closed-loop swing-foot RMS {s:.2} cm > {} cm",
            v.swing_foot_rms_cm
        ));
    }
    if let Some(l) = cl.landing_max_cm
        && l > v.landing_cm
    {
        reasons.push(format!(
            "closed-loop foot placement error {l:.2} cm > {} cm where a foot lands",
            v.landing_cm
        ));
    }
    if cl.stance_slip_cm > v.stance_slip_cm {
        reasons.push(format!(
            "closed-loop stance slip {:.2} cm > {} cm",
            cl.stance_slip_cm, v.stance_slip_cm
        ));
    }
    for (kind, n) in &cl.warnings {
        if *n > 0 && kind != "INERTIA" {
            reasons.push(format!("MuJoCo warning {kind} × {n} in the closed loop"));
        }
    }
    if v.require_plan_check && !check.ok {
        reasons.push(format!(
            "plan check failed ({} violation(s) listed)",
            check.violations.len()
        ));
    }
    if v.require_plan_check && !cop.ok {
        reasons.push(format!(
            "plan centre of pressure outside the MuJoCo foot ({} node(s); worst {})",
            cop.contacts.iter().map(|c| c.outside_nodes).sum::<usize>(),
            cop.contacts
                .iter()
                .filter_map(|c| c.min_margin_mm.map(|m| format!("{} {:.1} mm", c.frame, m)))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let dt = mcfg.timestep;
    let mj_step_us = cl.mj_step_us;
    modes.insert(mode::CLOSED_LOOP.to_string(), closed_report);
    let tr = &plan.traj;
    Ok(Validation {
        report: Feasibility {
            verdict: if reasons.is_empty() {
                "feasible"
            } else {
                "not_feasible"
            },
            verdict_reasons: reasons,
            mj_step_us,
            realtime_factor: if mj_step_us > 0.0 {
                dt / (mj_step_us * 1e-6)
            } else {
                0.0
            },
            nodes: plan.nodes(),
            duration: tr.time[tr.len() - 1] - tr.time[0],
            mass_kg: plan.model.total_mass(),
            plan_check: check,
            cop_check: cop,
            modes,
            attribution,
            settings: Settings {
                validation: names.0.to_string(),
                mujoco: names.1.to_string(),
                interpolate_reference: vcfg.replay.interpolate_reference,
                timestep: dt,
                floor_height: floor,
                solref: mcfg.contact.solref,
                friction: mcfg.contact.friction[0],
                thresholds_cm: [
                    v.com_rms_cm,
                    v.swing_foot_rms_cm,
                    v.landing_cm,
                    v.stance_slip_cm,
                ],
            },
        },
        closed_loop_csv,
    })
}
