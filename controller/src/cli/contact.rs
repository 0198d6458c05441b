//! `rig contact`: one wheel-rail or wheel-roller contact case from flags, or many from a CSV
//! (`--cases FILE.csv`), each evaluated by the contact core and printed as text or JSON.

use super::EXIT_BAD_INPUT;
use rayon::prelude::*;
use rig_plant::contact::case::{CaseInput, ContactContext};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The normal model of a case that names none: the EKP. `rig contact` is for looking at a
/// contact as closely as the core can; a plant's model (the rig file's `contact.normal_model`,
/// Hertz in the shipped rigs for the 1 ms tick) is a choice for speed.
pub const DEFAULT_MODEL: &str = "ekp";

#[derive(Debug, clap::Args)]
pub struct ContactArgs {
    /// Rig file (default: the shipped BU300-type rig).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Many cases, one per CSV line; the header names any of side, dy_mm, yaw_mrad, fn_kn,
    /// roll_mrad, surface, roller_radius_m, model, mu, speed_kmh, xi_x, xi_y, phi_per_m. Flags
    /// given as well are the defaults of columns the file lacks. Prints one JSON object per line.
    #[arg(long)]
    pub cases: Option<PathBuf>,
    /// Lateral displacement of the wheelset, mm; positive towards the right rail.
    #[arg(long, allow_hyphen_values = true)]
    pub dy_mm: Option<f64>,
    /// Yaw angle (angle of attack) of the wheelset, mrad.
    #[arg(long, allow_hyphen_values = true)]
    pub yaw_mrad: Option<f64>,
    /// Normal force on the wheel, kN.
    #[arg(long)]
    pub fn_kn: Option<f64>,
    /// Roll angle of the wheelset, mrad (default: the rigid-contact equilibrium of both wheels).
    #[arg(long, allow_hyphen_values = true)]
    pub roll_mrad: Option<f64>,
    /// Which wheel: right or left.
    #[arg(long)]
    pub side: Option<String>,
    /// What the wheel runs on: rail or roller.
    #[arg(long)]
    pub surface: Option<String>,
    /// Roller radius, m (default: the rig file's).
    #[arg(long)]
    pub roller_radius_m: Option<f64>,
    /// Normal-contact model: hertz, kp or ekp (default: ekp, the contact core's most accurate;
    /// the plants use the rig file's `contact.normal_model`).
    #[arg(long)]
    pub model: Option<String>,
    /// Friction coefficient (default: the rig file's).
    #[arg(long)]
    pub mu: Option<f64>,
    /// Rolling speed, km/h.
    #[arg(long)]
    pub speed_kmh: Option<f64>,
    /// Longitudinal creepage (with --xi-y and --phi-per-m, overrides the kinematics).
    #[arg(long, allow_hyphen_values = true)]
    pub xi_x: Option<f64>,
    /// Lateral creepage.
    #[arg(long, allow_hyphen_values = true)]
    pub xi_y: Option<f64>,
    /// Spin creepage, 1/m.
    #[arg(long, allow_hyphen_values = true)]
    pub phi_per_m: Option<f64>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw the patch outline(s) and the pressure map to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

impl ContactArgs {
    /// The flags as named inputs, in the names the CSV header uses.
    fn named(&self) -> Vec<(&'static str, String)> {
        let mut v = Vec::new();
        let mut num = |k: &'static str, x: Option<f64>| {
            if let Some(x) = x {
                v.push((k, x.to_string()));
            }
        };
        num("dy_mm", self.dy_mm);
        num("yaw_mrad", self.yaw_mrad);
        num("fn_kn", self.fn_kn);
        num("roll_mrad", self.roll_mrad);
        num("roller_radius_m", self.roller_radius_m);
        num("mu", self.mu);
        num("speed_kmh", self.speed_kmh);
        num("xi_x", self.xi_x);
        num("xi_y", self.xi_y);
        num("phi_per_m", self.phi_per_m);
        for (k, s) in [("side", &self.side), ("surface", &self.surface)] {
            if let Some(s) = s {
                v.push((k, s.clone()));
            }
        }
        v.push((
            "model",
            self.model.clone().unwrap_or_else(|| DEFAULT_MODEL.into()),
        ));
        v
    }
}

pub fn run(args: &ContactArgs, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let rig = match super::load_rig(args.rig.as_deref(), err) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let ctx = match ContactContext::from_rig(&rig) {
        Ok(c) => c,
        Err(problems) => {
            let _ = writeln!(err, "{problems}");
            return EXIT_BAD_INPUT;
        }
    };
    match &args.cases {
        Some(file) => run_cases(&ctx, args, file, out, err),
        None => run_one(&ctx, args, out, err),
    }
}

fn run_one(
    ctx: &ContactContext,
    args: &ContactArgs,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let named = args.named();
    let input = match CaseInput::from_named(named.iter().map(|(k, v)| (*k, v.as_str()))) {
        Ok(i) => i,
        Err(msgs) => {
            for m in msgs {
                let _ = writeln!(err, "--{}: {}", m.field.replace('_', "-"), m.text());
            }
            return EXIT_BAD_INPUT;
        }
    };
    let report = match ctx.evaluate(&input) {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(err, "contact case failed: {e}");
            return super::EXIT_FAILURE;
        }
    };
    if let Some(png) = &args.png
        && let Err(e) = super::contact_png::draw(png, &report)
    {
        let _ = writeln!(err, "{}: cannot draw: {e}", png.display());
        return super::EXIT_FAILURE;
    }
    let _ = if args.json {
        writeln!(out, "{}", report.to_json())
    } else {
        write!(out, "{}", report.to_text())
    };
    0
}

fn run_cases(
    ctx: &ContactContext,
    args: &ContactArgs,
    file: &Path,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let text = match std::fs::read_to_string(file) {
        Ok(t) => t,
        Err(e) => {
            let _ = writeln!(err, "{}:0:0: cannot read: {e}", file.display());
            return EXIT_BAD_INPUT;
        }
    };
    let defaults = args.named();
    let mut reader = rig_config::time_history::csv_reader(&text);
    let headers = match reader.headers() {
        Ok(h) => h.clone(),
        Err(e) => {
            let _ = writeln!(err, "{}:1:1: cannot read the header: {e}", file.display());
            return EXIT_BAD_INPUT;
        }
    };
    let header_line = rig_config::time_history::header_line(&text);
    let mut bad_header = false;
    for (i, h) in headers.iter().enumerate() {
        if !CaseInput::FIELDS.contains(&h) {
            let _ = writeln!(
                err,
                "{}:{}:{}: {h}: unknown column (allowed: {})",
                file.display(),
                header_line,
                i + 1,
                CaseInput::FIELDS.join(", ")
            );
            bad_header = true;
        }
    }
    if bad_header {
        return EXIT_BAD_INPUT;
    }
    // Each line read and validated in order, the good ones evaluated in parallel (a solve with
    // the EKP's refinement takes 10-150 ms), everything reported in the file's order.
    enum Line {
        Bad(Vec<String>),
        Case(usize, CaseInput),
    }
    let mut lines = Vec::new();
    for rec in reader.records() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line() as usize);
                lines.push(Line::Bad(vec![format!(
                    "{}:{line}:1: unreadable line: {e}",
                    file.display()
                )]));
                continue;
            }
        };
        let line = rec.position().map_or(0, |p| p.line() as usize);
        if rec.len() != headers.len() {
            lines.push(Line::Bad(vec![format!(
                "{}:{line}:1: {} fields, the header has {}",
                file.display(),
                rec.len(),
                headers.len()
            )]));
            continue;
        }
        let row = headers
            .iter()
            .zip(rec.iter())
            .filter(|(_, v)| !v.is_empty());
        let named = defaults
            .iter()
            .map(|(k, v)| (*k, v.as_str()))
            .filter(|(k, _)| !headers.iter().any(|h| h == *k))
            .chain(row);
        match CaseInput::from_named(named) {
            Ok(input) => lines.push(Line::Case(line, input)),
            Err(msgs) => lines.push(Line::Bad(
                msgs.iter()
                    .map(|m| {
                        let col = headers
                            .iter()
                            .position(|h| h == m.field)
                            .map_or(1, |i| i + 1);
                        format!("{}:{line}:{col}: {}: {}", file.display(), m.field, m.text())
                    })
                    .collect(),
            )),
        }
    }
    let reports: Vec<Option<Result<String, String>>> = lines
        .par_iter()
        .map(|l| match l {
            Line::Bad(_) => None,
            Line::Case(line, input) => Some(
                ctx.evaluate(input)
                    .map(|r| r.to_json())
                    .map_err(|e| format!("{}:{line}:1: case failed: {e}", file.display())),
            ),
        })
        .collect();
    let cases = lines.len();
    let mut failures = 0usize;
    for (l, report) in lines.iter().zip(reports) {
        match (l, report) {
            (Line::Bad(msgs), _) => {
                for m in msgs {
                    let _ = writeln!(err, "{m}");
                }
                failures += 1;
            }
            (_, Some(Ok(json))) => {
                let _ = writeln!(out, "{json}");
            }
            (_, Some(Err(msg))) => {
                let _ = writeln!(err, "{msg}");
                failures += 1;
            }
            (Line::Case(..), None) => unreachable!("every case line is evaluated"),
        }
    }
    if failures > 0 {
        let _ = writeln!(err, "{failures} of {cases} case(s) failed");
        EXIT_BAD_INPUT
    } else {
        0
    }
}
