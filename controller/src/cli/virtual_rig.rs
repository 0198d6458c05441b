//! `rig virtual-rig`: the plant model behind SocketCAN, answering the controller as the rig's
//! drives would (`rig_io::virtual_rig`), with fault injection. One socket per interface of the
//! rig file (`--iface` renames them in order, e.g. to vcan0 and vcan1).

use super::{EXIT_BAD_INPUT, EXIT_FAILURE};
use rig_config::rig::CanConfig;
use rig_io::can::{CanPort, PortRx, TxBuf, wait_readable};
use rig_io::virtual_rig::{Fault, VirtualRig};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Frames read from one socket before the others get a turn.
const BATCH: usize = 64;

#[derive(Debug, clap::Args)]
pub struct VirtualRigArgs {
    /// Rig file (default: the shipped BU300-type rig); its [backend.can] is the bus layout.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// SocketCAN interface to use instead of the rig file's, in the order of its
    /// [[backend.can.interfaces]] (repeat for a two-interface layout: --iface vcan0 --iface vcan1).
    #[arg(long = "iface")]
    pub ifaces: Vec<String>,
    /// Inject a fault (repeatable): silent:DRIVE@T, emcy:DRIVE:CODE@T, corrupt:DRIVE@T,
    /// no-heartbeat:DRIVE@T; T in s from the NMT start, DRIVE a key of [backend.can.drives];
    /// ending in #N: in the Nth test only (from 1), else in every test.
    #[arg(long = "fault")]
    pub faults: Vec<Fault>,
    /// Exit once a test has ended (the drives were started and then stopped by NMT): --tests 1.
    #[arg(long, conflicts_with = "tests")]
    pub once: bool,
    /// Exit once this many tests have ended.
    #[arg(long)]
    pub tests: Option<u32>,
    /// Exit after this long, s.
    #[arg(long)]
    pub duration_s: Option<f64>,
}

/// Gives the rig file's interfaces the names in `names` (in order), and the drives wired to
/// them too.
pub(super) fn rename_interfaces(can: &mut CanConfig, names: &[String]) -> Result<(), String> {
    if names.is_empty() {
        return Ok(());
    }
    if names.len() != can.interfaces.len() {
        return Err(format!(
            "--iface given {} times; the rig file's bus layout has {} interface(s) (allowed: none \
             or one per [[backend.can.interfaces]], in order)",
            names.len(),
            can.interfaces.len()
        ));
    }
    for d in rig_config::rig::Drive::ALL {
        let plan = can.plan(d);
        if let Some(i) = plan.interface {
            let drive = match d {
                rig_config::rig::Drive::VerticalLeft => &mut can.drives.vertical_left,
                rig_config::rig::Drive::VerticalRight => &mut can.drives.vertical_right,
                rig_config::rig::Drive::Lateral => &mut can.drives.lateral,
                rig_config::rig::Drive::Yaw => &mut can.drives.yaw,
                rig_config::rig::Drive::Traction => &mut can.drives.traction,
                rig_config::rig::Drive::Differential => &mut can.drives.differential,
            };
            drive.interface = names[i].clone();
        }
    }
    for (itf, n) in can.interfaces.iter_mut().zip(names) {
        itf.name = n.clone();
    }
    Ok(())
}

pub fn run(args: &VirtualRigArgs, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let mut rig = match super::load_rig(args.rig.as_deref(), err) {
        Ok(r) => r,
        Err(code) => return code,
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
    if args.tests == Some(0) {
        let _ = writeln!(err, "--tests: 0 tests (allowed: 1 or more)");
        return EXIT_BAD_INPUT;
    }
    let end_after = if args.once { Some(1) } else { args.tests };
    let Some(can) = rig.config.backend.can.as_mut() else {
        let _ = writeln!(
            err,
            "{}: no [backend.can] section: the virtual rig needs the bus layout",
            rig.path.display()
        );
        return EXIT_BAD_INPUT;
    };
    if let Err(e) = rename_interfaces(can, &args.ifaces) {
        let _ = writeln!(err, "{e}");
        return EXIT_BAD_INPUT;
    }
    let can = can.clone();
    let mut ports = Vec::new();
    for itf in &can.interfaces {
        match CanPort::open(itf) {
            Ok(p) => ports.push(p),
            Err(e) => {
                let _ = writeln!(err, "{e}");
                return EXIT_FAILURE;
            }
        }
    }
    let _ = writeln!(err, "building the plant (contact geometry table)...");
    let mut vr = match VirtualRig::new(&rig, &args.faults) {
        Ok(v) => v,
        Err(e) => {
            let _ = writeln!(err, "{}: {e}", rig.path.display());
            return EXIT_BAD_INPUT;
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, stop.clone()) {
            let _ = writeln!(err, "cannot watch for signal {sig}: {e}");
        }
    }
    let names: Vec<&str> = ports.iter().map(|p| p.name()).collect();
    let faults: Vec<String> = args.faults.iter().map(|f| f.to_string()).collect();
    let _ = writeln!(
        err,
        "virtual rig ready on {} (faults: {})",
        names.join(", "),
        if faults.is_empty() {
            "none".to_string()
        } else {
            faults.join(", ")
        }
    );
    let _ = err.flush();

    let epoch = Instant::now();
    let now_ns = || epoch.elapsed().as_nanos() as u64;
    let mut tx = TxBuf::default();
    let mut send_errors = 0u64;
    let mut flush = |tx: &mut TxBuf, ports: &[CanPort]| {
        for t in tx.as_slice() {
            if let Some(p) = ports.get(usize::from(t.iface))
                && p.send(&t.frame).is_err()
            {
                send_errors += 1;
            }
        }
        tx.clear();
    };
    vr.boot(now_ns(), &mut tx);
    flush(&mut tx, &ports);
    let mut was_running = false;
    let mut ended = 0u32;
    let mut failure = None;
    while !stop.load(Ordering::Relaxed) {
        if let Some(d) = args.duration_s
            && epoch.elapsed().as_secs_f64() >= d
        {
            break;
        }
        wait_readable(&ports, Duration::from_millis(2));
        for (i, p) in ports.iter().enumerate() {
            for _ in 0..BATCH {
                match p.recv() {
                    Ok(PortRx::Data(f)) => {
                        vr.on_frame(i as u8, &f, now_ns(), &mut tx);
                        flush(&mut tx, &ports);
                    }
                    Ok(PortRx::Empty) => break,
                    Ok(PortRx::Error(..) | PortRx::Malformed) => {}
                    Err(e) => {
                        failure = Some(format!("receive on {}: {e}", p.name()));
                        break;
                    }
                }
            }
        }
        if failure.is_some() {
            break;
        }
        vr.poll(now_ns(), &mut tx);
        flush(&mut tx, &ports);
        let running = rig_config::rig::Drive::ALL
            .iter()
            .any(|&d| vr.state(d) == rig_io::can::codec::NmtState::Operational);
        if was_running && !running {
            ended += 1;
            if end_after.is_some_and(|n| ended >= n) {
                break;
            }
        }
        was_running = running;
    }
    let s = *vr.stats();
    let _ = writeln!(
        out,
        "virtual rig: {} SYNCs, {} plant steps, {} commands applied, {} ignored, {} frames in, \
         {} out, {} send errors, {} EMCY and {} corrupt frames injected",
        s.syncs,
        s.steps,
        s.commands_applied,
        s.commands_ignored,
        s.frames_rx,
        s.frames_tx,
        send_errors,
        s.emergencies_sent,
        s.corrupt_sent
    );
    match failure {
        Some(f) => {
            let _ = writeln!(err, "{f}");
            EXIT_FAILURE
        }
        None => 0,
    }
}
