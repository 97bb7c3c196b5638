//! io layer, at the bottom of the pipeline: reading numeric CSV input with
//! exact error locations, writing numeric CSV tables, and whole-or-nothing
//! file output. Every stage above (`plan`, `sim`, `report`) reads and writes
//! through it; it imports no stage.
pub mod atomic;
pub mod budget;
pub mod csv_read;
pub mod input;
pub mod table;

pub use atomic::{OutputDir, atomic_write, atomic_write_with};
pub use budget::bound_output;
pub use csv_read::NumericCsv;
pub use input::{check_regular, open_regular, read_regular_to_string};
pub use table::Table;
