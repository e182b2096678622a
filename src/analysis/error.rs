//! Why an analysis could not be computed.
//!
//! Every analysis in [`super`] returns `Result<_, AnalysisError>` when its input can be
//! unusable (too few points, mismatched lengths, a parameter out of range, an index that names
//! no body). Non-finite samples are skipped where a function says so, and reported here only
//! when skipping them leaves too little.

/// Why an analysis could not be computed. Variants carry the offending values.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// Fewer usable points than the analysis needs.
    #[error("{what}: needs at least {needed} usable points, got {got}")]
    TooFewPoints {
        /// What was being computed, and what counts as a point.
        what: &'static str,
        /// How many are needed.
        needed: usize,
        /// How many there were (after skipping non-finite ones).
        got: usize,
    },
    /// Two inputs that must be paired have different lengths.
    #[error("{what}: lengths differ ({left} vs {right})")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// Length of the first.
        left: usize,
        /// Length of the second.
        right: usize,
    },
    /// A parameter is out of its range.
    #[error("{name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What the parameter must satisfy.
        reason: &'static str,
    },
    /// An index (body, sphere, shape) is outside the table it indexes.
    #[error("{what} index {index} is out of range (length {len})")]
    IndexOutOfRange {
        /// What the index names.
        what: &'static str,
        /// The index given.
        index: usize,
        /// The length of the table.
        len: usize,
    },
    /// An input value that must be finite (and, for a direction, non-zero) is not.
    #[error("{what} {index} is not finite or is degenerate")]
    NonFinite {
        /// What the value is.
        what: &'static str,
        /// Its index in the input.
        index: usize,
    },
    /// The least-squares problem has no unique solution (e.g. all x equal after centring).
    #[error("{what}: the least-squares system is singular")]
    Singular {
        /// What was being fitted.
        what: &'static str,
    },
}
