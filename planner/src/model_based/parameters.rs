//! The model-based learner's settings.

use serde::{Deserialize, Serialize};

/// What the learner does once its stopping rule has fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterStop {
    /// Follow the greedy plan from then on (it still refines the times of what it executes).
    Exploit,
    /// Keep exploring optimistically; the rule only reports.
    Explore,
}

/// How an exploring episode chooses its plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExploreRule {
    /// The plan whose measurement is expected to improve the chosen plan the most (with the twin's prior; without
    /// it, optimism).
    KnowledgeGradient,
    /// The plan of least `mean - beta * sd`.
    Optimism,
}

/// The model-based learner's settings (a snapshot from before a setting existed takes its default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelParams {
    pub explore: ExploreRule,
    /// Optimism: an optimistic episode follows the plan of least `mean - beta * sd`.
    pub beta: f64,
    /// The stopping rule's tolerance, relative (the convergence tolerance of `experiment`, 0.5 %).
    pub tolerance: f64,
    /// Exploration stops once the posterior probability that the greedy plan is within the tolerance of the best
    /// reaches this.
    pub confidence: f64,
    /// Posterior draws per check of the stopping rule.
    pub samples: usize,
    pub after_stop: AfterStop,
    /// Relative spread of a pair's own term, of its skill's nominal motion (the hidden per-pair effects:
    /// docs/controller.md allows up to 10 % of a skill's nominal time; without the twin, of the skill's mean, a
    /// prior the measurements revise).
    pub prior_spread: f64,
    /// Prior spread of the factor shared by every skill's motion, and of the transit factor, around 1; without the
    /// twin, of a skill never measured around the mean of those measured.
    pub prior_offset_spread: f64,
    /// Prior spread of each skill's own factor around the shared one.
    pub prior_skill_spread: f64,
    /// Knowledge gradient: posterior draws whose best plans are the candidates.
    pub candidate_draws: usize,
    /// Knowledge gradient: what-if outcomes each candidate is scored on.
    pub outcome_draws: usize,
    /// Prior relative standard deviation of one measurement (the learner estimates it from repeats).
    pub prior_noise: f64,
}

impl Default for ModelParams {
    fn default() -> ModelParams {
        ModelParams {
            explore: ExploreRule::KnowledgeGradient,
            beta: 1.0,
            tolerance: 0.005,
            confidence: 0.95,
            samples: 256,
            after_stop: AfterStop::Exploit,
            prior_spread: 0.03,
            prior_offset_spread: 0.05,
            prior_skill_spread: 0.03,
            candidate_draws: 32,
            outcome_draws: 16,
            prior_noise: 0.03,
        }
    }
}

impl ModelParams {
    pub fn check(&self) -> Result<(), crate::PlannerError> {
        let bad = |name: &str, value: f64, expected: &str| crate::PlannerError::InvalidParameter {
            name: format!("model {name}"),
            value,
            expected: expected.to_string(),
        };
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(bad("beta", self.beta, "at least 0"));
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(bad("tolerance", self.tolerance, "at least 0"));
        }
        if !(self.confidence > 0.0 && self.confidence <= 1.0) {
            return Err(bad("confidence", self.confidence, "in (0, 1]"));
        }
        if self.samples == 0 {
            return Err(bad("samples", 0.0, "at least 1"));
        }
        for (name, v) in [
            ("prior spread", self.prior_spread),
            ("prior offset spread", self.prior_offset_spread),
            ("prior skill spread", self.prior_skill_spread),
            ("prior noise", self.prior_noise),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(bad(name, v, "in (0, 1)"));
            }
        }
        Ok(())
    }
}
