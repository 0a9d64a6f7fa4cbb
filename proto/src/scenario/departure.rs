//! The departures from the paper that can be switched off, for the ablation
//! (`dom suite --ablation`): each is on by default, and `planner.off` / `control.off` list
//! those a scenario switches off. docs/choices.md gives each one's reason.

use serde::{Deserialize, Serialize};

/// Which pipeline stage a departure belongs to: its switch sits in that stage's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Planner and transfer (`[planner] off`).
    Planning,
    /// Regulation (`[control] off`).
    Control,
}

/// One departure from the paper; off means the paper's behaviour.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Departure {
    /// After a narrow passage σ_p* runs straight on before it turns (dom-transfer `exit`);
    /// off: no exit run.
    ExitRuns,
    /// The compression of a passage is held from its line to its exit; off: at the line
    /// only (eq. 22–23).
    HeldCompression,
    /// Obstacle–wall gaps are passages too; off: obstacle–obstacle passages only (§III-B).
    WallPassages,
    /// Transferred points take part in a passage they cross exactly, with the tangent-line
    /// estimate as a fallback; off: the tangent-line estimate only (the paper).
    ExactCrossings,
    /// A single grasp is carried along the pivot path (dom-planner `carry`); off: the pivot
    /// alone.
    CarriedGrasp,
    /// A clamped cable's head goes into its port along the port's axis (the pivot path's
    /// last stretch, `derive::insertion_approach`); off: the path ends however RRT* finds.
    InsertionApproach,
    /// The pivot path of transfer assumption 1 keeps the pivot's δ as well as δ_p
    /// (`derive::assumption_clearance_px`); off: δ_p alone (§IV-A).
    AssumptionKeepsDelta,
    /// Two grasps never pull the object apart (regulation's stretch guard); off: no guard.
    StretchGuard,
    /// J_d starts from, and its Broyden updates leak towards, the rigid-carry prior; off:
    /// exploration and plain Broyden updates.
    RigidCarryPrior,
    /// σ_EE's cost counts the object it drags; off: the end-effector alone (§V-C).
    EePathCarriedCost,
    /// σ_EE is given up when it stalls; off: followed until its deadline.
    EePathStallGiveUp,
    /// The fine phase weights each feature row by its tolerance; off: eq. 34 unweighted.
    WeightedFine,
    /// Gaps narrower than 2·c₁ on the pivot path are risky segments (c₁ relaxed there);
    /// off: risky segments at the path set's narrow passages only (eq. 25).
    C1InfeasibleRisk,
    /// Regulation stops at 0.8 × the run's tolerance, so that the truth is within it; off:
    /// at the tolerance.
    SuccessMargin,
}

impl Departure {
    /// Every departure, in the order of the ablation table.
    pub const ALL: [Departure; 14] = [
        Departure::ExitRuns,
        Departure::HeldCompression,
        Departure::WallPassages,
        Departure::ExactCrossings,
        Departure::CarriedGrasp,
        Departure::InsertionApproach,
        Departure::AssumptionKeepsDelta,
        Departure::StretchGuard,
        Departure::RigidCarryPrior,
        Departure::EePathCarriedCost,
        Departure::EePathStallGiveUp,
        Departure::WeightedFine,
        Departure::C1InfeasibleRisk,
        Departure::SuccessMargin,
    ];

    /// The stage whose parameters hold its switch.
    pub fn stage(self) -> Stage {
        match self {
            Departure::ExitRuns
            | Departure::HeldCompression
            | Departure::WallPassages
            | Departure::ExactCrossings
            | Departure::CarriedGrasp
            | Departure::InsertionApproach
            | Departure::AssumptionKeepsDelta => Stage::Planning,
            _ => Stage::Control,
        }
    }

    /// The name in scenario files and tables (snake case).
    pub fn as_str(self) -> &'static str {
        match self {
            Departure::ExitRuns => "exit_runs",
            Departure::HeldCompression => "held_compression",
            Departure::WallPassages => "wall_passages",
            Departure::ExactCrossings => "exact_crossings",
            Departure::CarriedGrasp => "carried_grasp",
            Departure::InsertionApproach => "insertion_approach",
            Departure::AssumptionKeepsDelta => "assumption_keeps_delta",
            Departure::StretchGuard => "stretch_guard",
            Departure::RigidCarryPrior => "rigid_carry_prior",
            Departure::EePathCarriedCost => "ee_path_carried_cost",
            Departure::EePathStallGiveUp => "ee_path_stall_give_up",
            Departure::WeightedFine => "weighted_fine",
            Departure::C1InfeasibleRisk => "c1_infeasible_risk",
            Departure::SuccessMargin => "success_margin",
        }
    }
}

impl std::fmt::Display for Departure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_the_serde_names_and_unique() {
        let mut seen = std::collections::BTreeSet::new();
        for d in Departure::ALL {
            let json = serde_json::to_string(&d).unwrap();
            assert_eq!(json, format!("\"{}\"", d.as_str()));
            assert!(seen.insert(d.as_str()), "{d} twice");
        }
    }
}
