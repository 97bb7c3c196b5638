//! plan stage: the tip path (reading, resampling) and the flexure-aware
//! inverse kinematics along it.
pub mod ik;
pub mod path;
