//! Command-line layer: one module per subcommand.

pub mod compare;

/// Parse the command line, run, and map the result to an exit code.
pub fn main_exit_code() -> i32 {
    0
}
