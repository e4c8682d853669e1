//! Two-person motion data for duet: the datasets users own, the windows the network trains on,
//! and the embedded procedural sparring generator.

pub mod cmu;
pub mod mixamo;
