//! The `rig` command.

fn main() {
    // Not locked for the whole run: worker threads (`rig correct`'s cases and virtual tests)
    // write their progress lines to stderr meanwhile.
    let mut out = std::io::stdout();
    let mut err = std::io::stderr();
    let code = rig_controller::cli::run(std::env::args_os(), &mut out, &mut err);
    std::process::exit(code);
}
