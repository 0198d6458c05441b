//! `rig run`: a test on the in-process plant (or the rig's CAN drives), logged to MCAP.

use super::{EXIT_BAD_INPUT, EXIT_FAILURE};
use crate::run::{CanSummary, RunOptions, Summary, run, socket_path_for};
use rig_io::can::CanBackend;
use rig_plant::rig::RigPlant;
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendArg {
    /// The in-process plant model of the rig (virtual commissioning).
    Plant,
    /// The rig's drives over SocketCAN.
    Can,
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Rig file (default: the shipped BU300-type rig).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Test file (default: the loading sequence of thesis Figure 5.3).
    #[arg(long)]
    pub test: Option<PathBuf>,
    /// Where commands go (default: the rig file's backend).
    #[arg(long, value_enum)]
    pub backend: Option<BackendArg>,
    /// Run the same ticks as fast as possible (batch virtual test) instead of in real time.
    #[arg(long)]
    pub batch: bool,
    /// Stop after this long, s (default: the test's length plus a controlled stop).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Log file (default: the test file's `log`, else runs/<test>-<time>.mcap).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// With --backend can: SocketCAN interface to use instead of the rig file's, in the order
    /// of its [[backend.can.interfaces]] (repeat for two: --iface vcan0 --iface vcan1).
    #[arg(long = "iface")]
    pub ifaces: Vec<String>,
}

pub fn run_cmd(args: &RunArgs, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let test_path = args
        .test
        .clone()
        .unwrap_or_else(rig_config::default_test_path);
    let rig = match super::load_rig(args.rig.as_deref(), err) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let test = match rig_config::load_test(&test_path) {
        Ok(t) => t,
        Err(p) => {
            let _ = writeln!(err, "{p}");
            return EXIT_BAD_INPUT;
        }
    };
    if let Some(d) = args.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        let _ = writeln!(
            err,
            "--duration-s: {d} is not a positive number of seconds (allowed: > 0)"
        );
        return EXIT_BAD_INPUT;
    }
    let backend = args.backend.unwrap_or(match rig.config.backend.kind {
        rig_config::rig::BackendKind::Plant => BackendArg::Plant,
        rig_config::rig::BackendKind::Can => BackendArg::Can,
    });
    let log = args.log.clone();
    let socket = if args.batch {
        None
    } else {
        Some(socket_path_for(
            &log.clone()
                .or_else(|| test.config.test.log.clone())
                .unwrap_or_else(|| crate::run::default_log_path(&test)),
        ))
    };
    let opts = RunOptions {
        batch: args.batch,
        duration_s: args.duration_s,
        log,
        stdin_commands: !args.batch,
        socket,
        scripted: Vec::new(),
    };
    let result = if backend == BackendArg::Can {
        let mut rig = rig;
        let Some(can) = rig.config.backend.can.as_mut() else {
            let _ = writeln!(
                err,
                "{}: --backend can needs a [backend.can] section (the bus layout)",
                rig.path.display()
            );
            return EXIT_BAD_INPUT;
        };
        if let Err(e) = super::virtual_rig::rename_interfaces(can, &args.ifaces) {
            let _ = writeln!(err, "{e}");
            return EXIT_BAD_INPUT;
        }
        let can = can.clone();
        // In real time feedback is awaited for half the period at most (the rest is the
        // controller's); a batch run has no deadline and waits for the drives up to 1 s.
        let window = if args.batch {
            Duration::from_secs(1)
        } else {
            Duration::from_secs_f64(0.5 / rig.config.control_loop.rate_hz.max(1.0))
        };
        let mut drives = match CanBackend::open(&can, window) {
            Ok(b) => b,
            Err(e) => {
                let _ = writeln!(err, "{e}");
                return EXIT_FAILURE;
            }
        };
        if let Err(e) = drives.start() {
            let _ = writeln!(err, "{e}");
            return EXIT_FAILURE;
        }
        let r = run(&rig, &test, &mut drives, "can", &opts);
        // The run stopped the drives and logged the events; not so if it failed early.
        drives.stop();
        while let Some(e) = drives.pop_protocol_event() {
            let _ = writeln!(err, "CAN (not logged): {e}");
        }
        let s = *drives.protocol().stats();
        let _ = writeln!(
            err,
            "CAN: {} cycles, {} frames out, {} in, {} dropped on a full queue, {} missing feedback \
             PDOs, {} wrong length, {} unknown id, {} stale counter, {} EMCY, {} error frames",
            s.cycles,
            s.frames_tx,
            s.frames_rx,
            s.tx_dropped,
            s.feedback_missing.iter().sum::<u64>(),
            s.rx_wrong_length,
            s.rx_unknown_id,
            s.rx_stale_counter,
            s.emergencies,
            s.error_frames
        );
        r.map(|mut summary| {
            summary.can = Some(CanSummary::from(&s));
            summary
        })
    } else {
        let _ = writeln!(err, "building the plant (contact geometry table)...");
        let mut plant = match RigPlant::new(&rig) {
            Ok(p) => p,
            Err(e) => {
                let _ = writeln!(
                    err,
                    "{}: the plant cannot be built: {e}",
                    rig.path.display()
                );
                return EXIT_BAD_INPUT;
            }
        };
        run(&rig, &test, &mut plant, "plant", &opts)
    };
    let summary: Summary = match result {
        Ok(s) => s,
        Err(e) => {
            let _ = writeln!(err, "run failed: {e}");
            return EXIT_FAILURE;
        }
    };
    let _ = if args.json {
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&summary)
                .unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
        )
    } else {
        write!(out, "{}", summary.to_text())
    };
    0
}
