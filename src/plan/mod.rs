//! plan stage.
pub mod ik;
