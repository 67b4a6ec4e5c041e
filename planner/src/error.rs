//! The planner's errors.

/// Why the planner refused a request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerError {
    /// A hyperparameter or experiment setting is out of range.
    #[error("{name} must be {expected}, not {value}")]
    InvalidParameter { name: String, value: f64, expected: String },
    /// An experiment setting that is not a number is wrong.
    #[error("{0}")]
    InvalidSetting(String),
}
