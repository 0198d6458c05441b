//! `rig targets`: simulates a case of Table 6.1 with the track plant and writes the target time
//! histories of the correction engine (contact forces on both wheels, angle of attack) as CSV.

use super::{EXIT_BAD_INPUT, EXIT_FAILURE};
use crate::correction::targets::{
    Component, TargetOptions, Targets, TargetsError, VehicleKind, simulate_case,
};
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct TargetsArgs {
    /// Rig file (default: the shipped BU300-type rig): its wheelset, suspension and profiles run
    /// on the track.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Case of Table 6.1 (1-15).
    #[arg(long)]
    pub case: usize,
    /// Output CSV (default: targets-case<N>.csv).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Sample rate of the target time histories, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate_hz: f64,
    /// Vehicle around the wheelset: its half-bogie held by a yaw spring, or a whole bogie with
    /// a second wheelset (the targets are the leading wheelset's).
    #[arg(long, value_enum, default_value_t = VehicleKind::HalfBogie)]
    pub vehicle: VehicleKind,
}

pub fn run(args: &TargetsArgs, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let rig = match super::load_rig(args.rig.as_deref(), err) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let mut opts = TargetOptions::for_vehicle(&rig, args.vehicle);
    opts.sample_rate_hz = args.rate_hz;
    let targets = match simulate_case(&rig, None, args.case, &opts) {
        Ok(t) => t,
        Err(e @ (TargetsError::UnknownCase(_) | TargetsError::Option { .. })) => {
            let _ = writeln!(err, "{e}");
            return EXIT_BAD_INPUT;
        }
        Err(e) => {
            let _ = writeln!(err, "{e}");
            return EXIT_FAILURE;
        }
    };
    let path = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("targets-case{}.csv", args.case)));
    if let Err(e) = targets.write(&path) {
        let _ = writeln!(err, "{e}");
        return EXIT_FAILURE;
    }
    let _ = writeln!(out, "{}", summary(&targets, args.case, &path));
    0
}

/// One line per quantity: its mean over the full curve.
fn summary(t: &Targets, case: usize, path: &std::path::Path) -> String {
    let mut s = format!(
        "case {case}: {} samples, {:.2} s, written to {}",
        t.len(),
        t.time.last().copied().unwrap_or(0.0),
        path.display()
    );
    if let Some(w) = t.full_curve() {
        let (a, b) = (t.time[w.start], t.time[w.end - 1]);
        s.push_str(&format!("\n  full curve {a:.2} .. {b:.2} s, means:"));
        for c in Component::ALL {
            s.push_str(&format!(
                "\n    {:<19} {:>12.1} N",
                c.name(),
                Targets::mean(t.force(c), w.clone())
            ));
        }
        s.push_str(&format!(
            "\n    {:<19} {:>12.4} mrad",
            "angle_of_attack",
            1e3 * Targets::mean(&t.angle_of_attack, w)
        ));
    }
    s
}
