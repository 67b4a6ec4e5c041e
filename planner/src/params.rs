//! Hyperparameters, with the paper's Table 2 as defaults.

use serde::{Deserialize, Serialize};

use crate::error::PlannerError;

/// The three numbers of Q-learning's update and selection (paper, equation 2 and section 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QParams {
    /// Learning rate α.
    pub alpha: f64,
    /// Discount factor γ.
    pub gamma: f64,
    /// Exploration ε of the ε-greedy selection.
    pub epsilon: f64,
}

impl QParams {
    /// Table 2, phase 1 (the DT agent): deterministic twin, no exploration, no discount.
    pub const PHASE1: QParams = QParams { alpha: 1.0, gamma: 1.0, epsilon: 0.0 };
    /// Table 2, phases 2a and 2b (the PT agent and the DT agent's second rule, on one ET table).
    pub const PHASE2: QParams = QParams { alpha: 0.88, gamma: 0.68, epsilon: 0.01 };

    /// `(1 - α) q + α target`: with α = 1 exactly the target.
    pub fn update(&self, q: f64, target: f64) -> f64 {
        (1.0 - self.alpha) * q + self.alpha * target
    }

    fn check(&self, phase: &str) -> Result<(), PlannerError> {
        let bad = |name: &str, value: f64, range: &str| PlannerError::InvalidParameter {
            name: format!("{phase} {name}"),
            value,
            expected: range.to_string(),
        };
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(bad("alpha", self.alpha, "in (0, 1]"));
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(bad("gamma", self.gamma, "in [0, 1]"));
        }
        if !(0.0..=1.0).contains(&self.epsilon) {
            return Err(bad("epsilon", self.epsilon, "in [0, 1]"));
        }
        Ok(())
    }
}

/// How a phase-1 episode treats a failed skill.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase1Variant {
    /// The episode ends at the first failed skill, whose target is `-w` (terminal): the reading of the paper that
    /// reproduces its figures, and the default.
    Terminal,
    /// The episode goes on from the same state after a failure (target `-w + γ max Q(s, ·)`) and ends when the
    /// assembly is complete or every skill of the state is known to fail.
    Continue,
}

/// Every parameter of the paper's learning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hyperparameters {
    pub phase1: QParams,
    pub phase2: QParams,
    /// The weight `w` of a mistake (every mistake weighs the same, as in the paper). Phase 1 only needs it
    /// positive; the combined reward of the no-pre-training variant needs it larger than any complete assembly's
    /// time (`Hyperparameters::for_assembly_time` chooses such a value).
    pub mistake_weight: f64,
    pub phase1_variant: Phase1Variant,
    /// Twin episodes the DT agent runs per physical episode in phase 2b (a fixed number, not "as fast as
    /// it can"). The paper's twin simulated a sequence in about 50 s and its robot took about 3 minutes: about 4.
    pub twin_episodes_per_physical: usize,
}

impl Default for Hyperparameters {
    fn default() -> Hyperparameters {
        Hyperparameters {
            phase1: QParams::PHASE1,
            phase2: QParams::PHASE2,
            mistake_weight: 1000.0,
            phase1_variant: Phase1Variant::Terminal,
            twin_episodes_per_physical: 4,
        }
    }
}

impl Hyperparameters {
    /// The defaults, with a mistake weight twice `bound_s`, an upper bound of any complete assembly's time: then a
    /// mistake costs more than any complete assembly, discounted or not.
    pub fn for_assembly_time(bound_s: f64) -> Hyperparameters {
        Hyperparameters { mistake_weight: (2.0 * bound_s).ceil().max(1.0), ..Hyperparameters::default() }
    }

    pub fn check(&self) -> Result<(), PlannerError> {
        self.phase1.check("phase 1")?;
        self.phase2.check("phase 2")?;
        if !(self.mistake_weight.is_finite() && self.mistake_weight > 0.0) {
            return Err(PlannerError::InvalidParameter {
                name: "mistake weight".into(),
                value: self.mistake_weight,
                expected: "positive".into(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_2() {
        let h = Hyperparameters::default();
        assert_eq!((h.phase1.alpha, h.phase1.gamma, h.phase1.epsilon), (1.0, 1.0, 0.0));
        assert_eq!((h.phase2.alpha, h.phase2.gamma, h.phase2.epsilon), (0.88, 0.68, 0.01));
        assert_eq!(h.phase1_variant, Phase1Variant::Terminal);
        assert!(h.check().is_ok());
    }

    #[test]
    fn alpha_one_overwrites_exactly() {
        assert_eq!(QParams::PHASE1.update(-0.3, -1.0), -1.0);
        assert!((QParams::PHASE2.update(0.0, -10.0) + 8.8).abs() < 1e-12);
    }

    #[test]
    fn out_of_range_values_are_refused() {
        let mut h = Hyperparameters::default();
        h.phase2.gamma = 1.5;
        assert!(h.check().is_err());
        let h = Hyperparameters { mistake_weight: 0.0, ..Hyperparameters::default() };
        assert!(h.check().is_err());
        assert_eq!(Hyperparameters::for_assembly_time(40.2).mistake_weight, 81.0);
    }
}
