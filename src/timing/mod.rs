//! timing stage.
