//! Two-person motion data for duet: the datasets users own, the windows the network trains on,
//! and the embedded procedural sparring generator.

pub mod bvh_pairs;
pub mod cmu;
pub mod dataset;
pub mod error;
pub mod interhuman;
pub mod joint_map;
pub mod manifest;
pub mod mixamo;
pub mod normalisation;
pub mod npy;
pub mod remocap;
pub mod rng;
pub mod sparring;
pub mod split;
pub mod stats;
pub mod take;
pub mod windows;

pub use dataset::{Dataset, DatasetKind, PairDataset};
pub use error::DataError;
pub use joint_map::{BodyParts, JointMap};
pub use take::Take;
