//! The boom file (`boom.toml`, interface.md "boom.toml"): its serde schema
//! ([`schema`]), the default of every optional key ([`defaults`]), parsing
//! with error locations ([`parse`], [`locate`]) and the value checks
//! ([`validate`]).
//!
//! Units are SI unless the key names another (`_mm`, `_l`, `_lpm`, `_bar`).
//! The physics built from a file lives in [`crate::model`].

pub mod defaults;
pub mod locate;
pub mod parse;
pub mod schema;
pub mod validate;

pub use parse::{
    DEFAULT_BOOM_TOML, annotated_example, default_boom, load_boom, parse_boom,
    parse_boom_unvalidated,
};
pub use schema::*;

/// Largest number of links a boom file may have.
pub const MAX_LINKS: usize = 100;
/// Largest number of cantilever modes per link (model.md section 1).
pub const MAX_MODES: usize = 6;
/// m, tolerance when comparing a stroke at a joint limit with `length_range`.
pub const STROKE_TOLERANCE: f64 = 1e-9;

#[cfg(test)]
mod tests;
