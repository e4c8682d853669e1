//! Evaluation metrics for motion in-betweening.
//!
//! Each metric follows a published definition; the doc comment of every public function names
//! its source and any place where we deliberately replicate a quirk of the reference code so
//! that our numbers stay comparable with published tables.
//!
//! Shapes: a position sequence is `&[Vec<Vec3>]` (frames x joints), a rotation sequence is
//! `&[Vec<Quat>]`, and a batch is a slice of sequences. Every function validates its input and
//! returns a [`MetricError`] instead of panicking on user data.

mod diversity;
mod eigen;
mod foot_sliding;
mod frechet;
mod npss;
mod reconstruction;

pub use diversity::diversity;
pub use eigen::{SymmetricEigen, symmetric_eigen};
pub use foot_sliding::{FOOT_CONTACT_HEIGHT, foot_contact_weight, foot_sliding};
pub use frechet::frechet_distance;
pub use npss::{npss, quaternion_features};
pub use reconstruction::{PositionStats, STD_FLOOR, l2p, l2q, mpjpe};

/// Why a metric could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    /// The input (or a required part of it) has no elements.
    #[error("{what}: empty input")]
    Empty {
        /// Which input was empty.
        what: &'static str,
    },
    /// Two inputs (or two parts of one input) that must agree in size do not.
    #[error("{what}: shape mismatch (expected {expected}, got {got})")]
    ShapeMismatch {
        /// Which dimension disagrees.
        what: &'static str,
        /// The size implied by the reference input.
        expected: usize,
        /// The size actually found.
        got: usize,
    },
    /// Fewer items than the metric is defined for (e.g. one sample for a pairwise metric).
    #[error("{what}: needs at least {needed}, got {got}")]
    TooFew {
        /// Which input is too short.
        what: &'static str,
        /// The minimum count.
        needed: usize,
        /// The count found.
        got: usize,
    },
    /// A NaN or infinity in the input, where it would silently poison the result.
    #[error("{what}: non-finite value")]
    NonFinite {
        /// Which input holds the value.
        what: &'static str,
    },
    /// A scalar parameter is out of its valid range.
    #[error("invalid parameter {what}: {value}")]
    InvalidParameter {
        /// The parameter's name.
        what: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("matrix is not symmetric")]
    NotSymmetric,
    /// NPSS is undefined: every ground-truth feature has zero power, yet the prediction differs.
    #[error("npss: every ground-truth feature has zero power but the prediction differs")]
    ZeroPower,
    /// The Jacobi eigensolver hit its sweep limit.
    #[error("eigensolver did not converge after {sweeps} sweeps")]
    NoConvergence {
        /// Sweeps performed.
        sweeps: usize,
    },
}

/// Checks that two slices have the same length, naming the dimension in the error.
fn same_len(what: &'static str, expected: usize, got: usize) -> Result<(), MetricError> {
    if expected == got {
        Ok(())
    } else {
        Err(MetricError::ShapeMismatch {
            what,
            expected,
            got,
        })
    }
}

/// Errors on NaN or infinity in a position.
fn finite_vec3(what: &'static str, v: glam::Vec3) -> Result<(), MetricError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(MetricError::NonFinite { what })
    }
}
