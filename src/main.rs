//! The `boomplan` binary: a thin wrapper over [`boomplan::cli`]. A panic is
//! never shown as a Rust panic: it is reported as an internal error (exit 4).

fn main() {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!("boomplan: internal error{at}: {msg} (please report this)");
    }));
    let code = std::panic::catch_unwind(boomplan::cli::main_exit_code).unwrap_or(4);
    std::process::exit(code);
}
