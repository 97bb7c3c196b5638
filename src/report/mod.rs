//! report stage: reading numeric CSV input with exact error locations,
//! writing CSV tables and SVG plots whole-or-nothing, and comparing tip
//! tracks.
pub mod atomic;
pub mod compare;
pub mod csv_read;
pub mod plot;
pub mod table;

pub use atomic::{OutputDir, atomic_write, atomic_write_with};
pub use compare::{Comparison, Track, compare, read_track};
pub use plot::{BoomSnapshot, ErrorPlot, TipPlot, error_svg, tip_svg};
pub use table::Table;
pub mod metrics;
pub mod outputs;
pub mod pose;
