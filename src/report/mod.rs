//! report stage: reading numeric CSV input, writing CSV tables and SVG plots
//! atomically, and comparing tip tracks.
pub mod atomic;
pub mod csv_read;
pub mod table;

pub use atomic::{OutputDir, atomic_write, atomic_write_with};
pub use table::Table;
pub mod compare;
pub mod plot;
