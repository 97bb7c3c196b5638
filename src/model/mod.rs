//! The boom model (model.md sections 1-5).
pub mod boom;
