//! report stage: reading numeric CSV input, writing CSV tables and SVG plots
//! atomically, and comparing tip tracks.
pub mod csv_read;
