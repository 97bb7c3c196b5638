//! Command-line layer: one module per subcommand.

/// Parse the command line, run, and map the result to an exit code.
pub fn main_exit_code() -> i32 {
    0
}
