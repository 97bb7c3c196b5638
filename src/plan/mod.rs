//! plan stage.
pub mod path;
