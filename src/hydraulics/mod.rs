//! hydraulics stage.
pub mod actuator;
pub mod cylinder;
