//! The `rig` command line: parses arguments and dispatches to the subcommands.
//!
//! Exit codes: 0 success, 1 a failure while running, 2 bad input (arguments or files).

mod bench_loop;
mod check_config;
mod contact;
mod contact_png;
mod correct;
mod correction_png;
mod fonts;
mod log;
mod run_cmd;
mod targets;
mod virtual_rig;

use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Exit code for bad input: a bad flag, a bad rig, test or data file.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a failure while running.
pub const EXIT_FAILURE: i32 = 1;

/// Loads the rig file at `path` (the shipped one when `None`), or writes what is wrong with it
/// to `err` and gives the exit code for a bad input.
pub(crate) fn load_rig(
    path: Option<&Path>,
    err: &mut dyn Write,
) -> Result<rig_config::LoadedRig, i32> {
    let path = path.map_or_else(rig_config::default_rig_path, Path::to_path_buf);
    rig_config::load_rig(&path).map_err(|problems| {
        let _ = writeln!(err, "{problems}");
        EXIT_BAD_INPUT
    })
}

#[derive(Debug, Parser)]
#[command(
    name = "rig",
    version,
    about = "Controller of full-scale single-wheelset roller rigs",
    long_about = "Controller of full-scale single-wheelset roller rigs (BU300, RaSSP, KRRI, CARS \
                  type): real-time PI control of the vertical, lateral, yaw, traction and \
                  differential-gear actuators, on the rig's drives over SocketCAN or on an \
                  in-process plant model for virtual commissioning."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate rig and test files: one summary line per good file, one line per problem
    /// (FILE:LINE:COL: field: what is wrong (allowed: ...)); exit 2 on any problem.
    CheckConfig {
        /// Rig or test files (TOML); the kind is told by content unless --kind is given.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Treat every file as this kind.
        #[arg(long, value_enum)]
        kind: Option<KindArg>,
    },
    /// Solve one wheel-rail or wheel-roller contact case (geometry, normal problem, creepages,
    /// FASTSIM), or many from a CSV with --cases.
    Contact(Box<contact::ContactArgs>),
    /// Run cyclictest, then the rig loop with an empty tick, at the rig file's period and
    /// priority, and print both wake-latency p99 and their ratio.
    BenchLoop(bench_loop::BenchLoopArgs),
    /// Read a run's MCAP log back: `summary FILE`, `export FILE --csv DIR`,
    /// `plot FILE --png OUT [--channels a,b,...]`.
    Log(log::LogArgs),
    /// Run a test: with no arguments, the default rig and the default test (the loading
    /// sequence of Figure 5.3) on the in-process plant, in real time, logged under runs/.
    Run(Box<run_cmd::RunArgs>),
    /// The plant model behind SocketCAN as the rig's drives (answers SYNC with feedback,
    /// applies commands, heartbeats), with --fault injection, for virtual commissioning.
    VirtualRig(Box<virtual_rig::VirtualRigArgs>),
    /// Simulate a case of Table 6.1 on track and write the correction engine's targets (contact
    /// forces on both wheels, angle of attack) as CSV.
    Targets(targets::TargetsArgs),
    /// Correct the physical-based references of a case of Table 6.1 (or many, in parallel, or
    /// targets from a CSV) by the partial or optimal method of thesis chapter 6 in batch virtual
    /// tests; write them as a time-history test, a PNG and a JSON report; --fit the deviation
    /// estimate (6.6)-(6.8) on a no-correction sweep.
    Correct(Box<correct::CorrectArgs>),
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum KindArg {
    Rig,
    Test,
}

impl From<KindArg> for rig_config::FileKind {
    fn from(k: KindArg) -> Self {
        match k {
            KindArg::Rig => rig_config::FileKind::Rig,
            KindArg::Test => rig_config::FileKind::Test,
        }
    }
}

/// Runs the command line with `args` (the first is the program name), writing to `out` and
/// `err`; returns the process exit code.
pub fn run<I, T>(args: I, out: &mut dyn Write, err: &mut dyn Write) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let text = e.render().to_string();
            let _ = if e.use_stderr() {
                err.write_all(text.as_bytes())
            } else {
                out.write_all(text.as_bytes())
            };
            return code;
        }
    };
    match cli.command {
        Command::CheckConfig { files, kind } => {
            check_config::run(&files, kind.map(Into::into), out, err)
        }
        Command::Contact(args) => contact::run(&args, out, err),
        Command::BenchLoop(args) => bench_loop::run(&args, out, err),
        Command::Run(args) => run_cmd::run_cmd(&args, out, err),
        Command::Log(args) => log::run(&args, out, err),
        Command::VirtualRig(args) => virtual_rig::run(&args, out, err),
        Command::Targets(args) => targets::run(&args, out, err),
        Command::Correct(args) => correct::run(&args, out, err),
    }
}
