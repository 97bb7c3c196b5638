//! control stage.
