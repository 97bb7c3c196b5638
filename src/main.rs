fn main() {
    std::process::exit(boomplan::cli::main_exit_code());
}
