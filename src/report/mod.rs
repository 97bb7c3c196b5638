//! report stage: writing SVG plots whole-or-nothing, the output tables and
//! metrics, and comparing tip tracks. Files are read and written through
//! [`crate::io`].
pub mod compare;
pub mod html;
pub mod plot;

pub use crate::io::{OutputDir, Table, atomic_write, atomic_write_with};
pub use compare::{Comparison, Track, compare, read_track};
pub use plot::{BoomSnapshot, ErrorPlot, TipPlot, error_svg, tip_svg};
pub mod judge;
pub mod metrics;
pub mod outputs;
pub mod pose;
