//! boomplan: planning, timing and simulation of large flexible hydraulic
//! booms (concrete pumps, inspection and crane arms).
//!
//! The pipeline, one module per stage:
//! [`config`] (the boom file) -> [`model`] (modes, kinematics, dynamics,
//! statics, modal analysis) ->
//! [`hydraulics`] and [`control`] -> [`plan`] (inverse kinematics on the
//! deflected tip) -> [`timing`] (time law) -> [`sim`] (coupled simulation) ->
//! [`report`] (CSV, JSON, SVG). [`cli`] is the thin command-line layer;
//! [`io`] (CSV reading, tables, whole-or-nothing output), [`units`] and
//! [`geometry`] (a cylinder's pin geometry, model.md 6, which the boom
//! file's validation needs) sit below them all, beside [`config`].
//!
//! The physics is specified in `docs/model.md` (a copy of the project's model
//! contract); section numbers in the doc comments refer to it.

// Index loops over coordinates mirror the matrix formulas of model.md
// (rows, columns, link blocks); iterator chains would hide them.
#![allow(clippy::needless_range_loop)]

pub mod cli;
pub mod config;
pub mod control;
pub mod error;
pub mod fit;
pub mod generate;
pub mod geometry;
pub mod hydraulics;
pub mod io;
pub mod model;
pub mod pipeline;
pub mod plan;
pub mod report;
pub mod sim;
pub mod timing;
pub mod units;

pub use error::{Error, Result};
