//! hydraulics stage.
pub mod cylinder;
