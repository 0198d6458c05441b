//! `rig correct`: the correction engine of thesis chapter 6 on a case of Table 6.1 (or many, in
//! parallel) or on targets from a CSV: the physical-based references (5.4.1), corrected by the
//! partial (6.3)-(6.4) or optimal (6.5) method in batch virtual tests, written as a time-history
//! test file (mode 4), with a PNG of the contact forces before and after and a JSON report;
//! `--fit` fits the deviation estimate (6.6)-(6.8) on a no-correction sweep.

use super::{EXIT_BAD_INPUT, EXIT_FAILURE};
use crate::correction::correct::{CorrectionOptions, Method, Outcome, correct};
use crate::correction::engine::{Engine, Evaluation};
use crate::correction::estimate::{self, Conditions, SweepPoint};
use crate::correction::targets::{Component, TargetOptions, Targets, VehicleKind, simulate};
use rayon::prelude::*;
use rig_config::LoadedRig;
use rig_plant::contact::Surface;
use rig_plant::geometry::{GeometryTable, TableGrid};
use rig_plant::rig::RigOptions;
use rig_plant::track::TrackCase;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct CorrectArgs {
    /// Rig file (default: the shipped rig, whose rollers are rigidly coupled; the optimal method
    /// with the differential gear needs config/rigs/bu300-differential.toml or the like).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Case(s) of Table 6.1: N, a range N-M, or a list of both (e.g. 1,5,9-10).
    #[arg(long, conflicts_with_all = ["targets", "all"])]
    pub case: Option<String>,
    /// Every case of Table 6.1 (1-15).
    #[arg(long, conflicts_with = "targets")]
    pub all: bool,
    /// Targets from another MBS tool (CSV, see `rig targets`).
    #[arg(long)]
    pub targets: Option<PathBuf>,
    /// Vehicle the cases' targets are simulated with (as `rig targets --vehicle`).
    #[arg(long, value_enum, default_value_t = VehicleKind::HalfBogie, conflicts_with = "targets")]
    pub vehicle: VehicleKind,
    /// Correction method.
    #[arg(long, value_enum)]
    pub method: Method,
    /// Time-history CSV of the corrected references; the test file replaying it (mode 4) is
    /// written beside it with the extension .toml. With several cases the name must hold
    /// `{case}`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// PNG of the contact forces, target vs rig before and after. With several cases the name
    /// must hold `{case}`.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// One JSON report per case on stdout (one line each).
    #[arg(long)]
    pub json: bool,
    /// epsilon of the partial correction: tolerance on |Delta E| of the vertical and lateral
    /// forces, % (0 < epsilon <= 50).
    #[arg(long, default_value_t = 1.0)]
    pub epsilon: f64,
    /// Most iterations of the partial correction (1-1000).
    #[arg(long, default_value_t = 20)]
    pub max_iterations: usize,
    /// J at which the optimal correction stops, % (0 < J <= 100).
    #[arg(long, default_value_t = 1.0)]
    pub j_target: f64,
    /// Most virtual tests per case (3-10000).
    #[arg(long, default_value_t = 150)]
    pub max_runs: usize,
    /// Fit the deviation estimate (6.6)-(6.8) on the cases' no-correction deviations (needs
    /// --method none and two cases or more).
    #[arg(long)]
    pub fit: bool,
    /// No progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// A flag's problem: flag, value, what is allowed.
fn bad(flag: &str, value: impl std::fmt::Display, allowed: &str) -> String {
    format!("{flag} {value}: {allowed}")
}

/// Parses `N`, `N-M` and comma-separated lists of both into case numbers of Table 6.1.
pub fn parse_cases(spec: &str) -> Result<Vec<usize>, String> {
    let allowed = "case numbers 1-15 of Table 6.1: N, N-M or a comma-separated list of both";
    let n_cases = TrackCase::TABLE_6_1.len();
    let num = |s: &str| -> Result<usize, String> {
        match s.trim().parse::<usize>() {
            Ok(n) if (1..=n_cases).contains(&n) => Ok(n),
            _ => Err(bad("--case", spec, allowed)),
        }
    };
    let mut out = Vec::new();
    for part in spec.split(',') {
        let range = match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    return Err(bad("--case", spec, allowed));
                }
                a..=b
            }
            None => {
                let a = num(part)?;
                a..=a
            }
        };
        for n in range {
            if !out.contains(&n) {
                out.push(n);
            }
        }
    }
    Ok(out)
}

/// The validated arguments.
struct Plan {
    cases: Vec<usize>,
    options: CorrectionOptions,
}

fn check(args: &CorrectArgs) -> Result<Plan, String> {
    let cases = match (&args.case, args.all, &args.targets) {
        (Some(spec), _, _) => parse_cases(spec)?,
        (None, true, _) => (1..=TrackCase::TABLE_6_1.len()).collect(),
        (None, false, Some(_)) => Vec::new(),
        (None, false, None) => {
            return Err("give --case N, --all or --targets FILE.csv".to_string());
        }
    };
    let in_range = |flag: &str, v: f64, lo: f64, hi: f64| {
        if v.is_finite() && v > lo && v <= hi {
            Ok(v)
        } else {
            Err(bad(flag, v, &format!("must be > {lo} and <= {hi}")))
        }
    };
    in_range("--epsilon", args.epsilon, 0.0, 50.0)?;
    in_range("--j-target", args.j_target, 0.0, 100.0)?;
    if !(1..=1000).contains(&args.max_iterations) {
        return Err(bad(
            "--max-iterations",
            args.max_iterations,
            "must be 1-1000",
        ));
    }
    if !(3..=10_000).contains(&args.max_runs) {
        return Err(bad("--max-runs", args.max_runs, "must be 3-10000"));
    }
    let several = cases.len() > 1;
    for (flag, path, ext) in [("--out", &args.out, "csv"), ("--png", &args.png, "png")] {
        if let Some(p) = path {
            let s = p.to_string_lossy();
            if p.extension().is_none_or(|e| !e.eq_ignore_ascii_case(ext)) {
                return Err(bad(flag, p.display(), &format!("must end in .{ext}")));
            }
            if several && !s.contains("{case}") {
                return Err(bad(
                    flag,
                    p.display(),
                    "with several cases the name must hold {case} (replaced by the case number)",
                ));
            }
        }
    }
    if args.fit {
        if args.method != Method::None {
            return Err(bad(
                "--fit with --method",
                args.method.name(),
                "the estimate (6.6)-(6.8) is fitted on the no-correction deviations: --method none",
            ));
        }
        if cases.len() < 2 {
            return Err(bad(
                "--fit with cases",
                cases.len(),
                "needs two cases of Table 6.1 or more (e.g. --all)",
            ));
        }
    }
    Ok(Plan {
        cases,
        options: CorrectionOptions {
            epsilon_pct: args.epsilon,
            max_iterations: args.max_iterations,
            j_target_pct: args.j_target,
            max_plant_runs: args.max_runs,
            progress: None,
        },
    })
}

/// The five factors as the report names them.
#[derive(Debug, Serialize)]
struct FactorsReport {
    vertical_left: f64,
    vertical_right: f64,
    lateral: f64,
    yaw: f64,
    differential: f64,
}

/// Delta E_k (6.1), %.
#[derive(Debug, Serialize)]
struct DeviationReport {
    vertical_left: f64,
    vertical_right: f64,
    lateral_left: f64,
    lateral_right: f64,
    longitudinal_left: f64,
    longitudinal_right: f64,
}

impl DeviationReport {
    fn of(ev: &Evaluation) -> DeviationReport {
        let p = |c| ev.pct(c);
        DeviationReport {
            vertical_left: p(Component::VerticalLeft),
            vertical_right: p(Component::VerticalRight),
            lateral_left: p(Component::LateralLeft),
            lateral_right: p(Component::LateralRight),
            longitudinal_left: p(Component::LongitudinalLeft),
            longitudinal_right: p(Component::LongitudinalRight),
        }
    }
}

#[derive(Debug, Serialize)]
struct Before {
    deviation_pct: DeviationReport,
    j_pct: f64,
}

/// `rig correct --json`: one per case.
#[derive(Debug, Serialize)]
struct Report {
    case: Option<usize>,
    rig: String,
    method: &'static str,
    converged: bool,
    iterations: usize,
    plant_runs: u64,
    factors: FactorsReport,
    deviation_pct: DeviationReport,
    j_pct: f64,
    no_correction: Before,
    /// The case's wall time: targets, preparation and correction (the geometry tables, built
    /// once for all cases, not included), s.
    wall_s: f64,
    out: Option<PathBuf>,
    test_file: Option<PathBuf>,
    png: Option<PathBuf>,
}

/// What one case came to.
struct CaseResult {
    case: Option<usize>,
    outcome: Outcome,
    wall_s: f64,
    out: Option<PathBuf>,
    test_file: Option<PathBuf>,
    png: Option<PathBuf>,
}

fn named(p: &Option<PathBuf>, case: Option<usize>) -> Option<PathBuf> {
    p.as_ref().map(|p| match case {
        Some(n) => PathBuf::from(p.to_string_lossy().replace("{case}", &n.to_string())),
        None => p.clone(),
    })
}

struct Tables {
    rail: GeometryTable,
    roller: GeometryTable,
}

fn tables(rig: &LoadedRig) -> Result<Tables, String> {
    let g = rig_plant::setup::contact_geometry(rig).map_err(|e| e.to_string())?;
    let grid = TableGrid::default();
    let (rail, roller) = rayon::join(
        || GeometryTable::build(&g, Surface::Rail, grid),
        || {
            GeometryTable::build(
                &g,
                Surface::Roller {
                    radius: rig.config.geometry.roller_radius_m,
                },
                grid,
            )
        },
    );
    Ok(Tables {
        rail: rail.map_err(|e| e.to_string())?,
        roller: roller.map_err(|e| e.to_string())?,
    })
}

fn run_case(
    rig: &LoadedRig,
    tables: &Tables,
    case: Option<usize>,
    file_targets: Option<&Targets>,
    args: &CorrectArgs,
    options: &CorrectionOptions,
) -> Result<CaseResult, String> {
    let wall = Instant::now();
    let label = case.map_or_else(|| "targets".to_string(), |n| format!("case {n}"));
    let say = |what: &str| {
        if !args.quiet {
            eprintln!("{label}: {what}");
        }
    };
    let targets = match (case, file_targets) {
        (Some(n), _) => {
            say("targets on track");
            let (c, run) =
                crate::correction::targets::case(n).map_err(|e| format!("{label}: {e}"))?;
            simulate(
                rig,
                Some(tables.rail.clone()),
                run,
                c.duration(),
                &TargetOptions::for_vehicle(rig, args.vehicle),
                |_, _| {},
            )
            .map_err(|e| format!("{label}: {e}"))?
        }
        (None, Some(t)) => t.clone(),
        (None, None) => return Err("no targets".to_string()),
    };
    say("preparation run (once for all iterations)");
    let engine = Engine::new(rig, targets, tables.roller.clone(), RigOptions::default())
        .map_err(|e| format!("{label}: {e}"))?;
    let mut opts = options.clone();
    if !args.quiet {
        opts.progress = Some(label.clone());
    }
    let outcome = correct(&engine, args.method, &opts).map_err(|e| format!("{label}: {e}"))?;
    let out = named(&args.out, case);
    let mut test_file = None;
    if let Some(csv) = &out {
        let toml = csv.with_extension("toml");
        let refs = outcome.references(&engine);
        let name = format!(
            "{label}, {} correction ({})",
            args.method.name(),
            rig.config.rig.name
        );
        refs.write_test(&toml, &name, &factors_comment(&outcome))
            .map_err(|e| format!("{label}: {e}"))?;
        test_file = Some(toml);
    }
    let png = named(&args.png, case);
    if let Some(p) = &png {
        super::correction_png::draw(p, &label, &engine, &outcome)
            .map_err(|e| format!("{label}: {}: {e}", p.display()))?;
    }
    Ok(CaseResult {
        case,
        outcome,
        wall_s: wall.elapsed().as_secs_f64(),
        out,
        test_file,
        png,
    })
}

/// The factors and deviations as comment lines of the written test file.
fn factors_comment(o: &Outcome) -> String {
    let f = &o.after.factors;
    let d: Vec<String> = o
        .after
        .deviations
        .iter()
        .map(|d| format!("{} {:+.2}", d.component.name(), d.percent))
        .collect();
    format!(
        "{} correction: factors F_i (6.2) applied in the CSV: vertical_left {}, vertical_right {}, \
         lateral {}, yaw {}, differential {}\nDelta E_k (6.1) in the virtual test, %: {}; J (6.5) \
         {:.3} %",
        o.method.name(),
        f.vertical_left,
        f.vertical_right,
        f.lateral,
        f.yaw,
        f.differential,
        d.join(", "),
        o.after.j_pct
    )
}

fn report(rig: &LoadedRig, r: &CaseResult) -> Report {
    let o = &r.outcome;
    let f = &o.after.factors;
    Report {
        case: r.case,
        rig: rig.config.rig.name.clone(),
        method: o.method.name(),
        converged: o.converged,
        iterations: o.iterations,
        plant_runs: o.plant_runs,
        factors: FactorsReport {
            vertical_left: f.vertical_left,
            vertical_right: f.vertical_right,
            lateral: f.lateral,
            yaw: f.yaw,
            differential: f.differential,
        },
        deviation_pct: DeviationReport::of(&o.after),
        j_pct: o.after.j_pct,
        no_correction: Before {
            deviation_pct: DeviationReport::of(&o.before),
            j_pct: o.before.j_pct,
        },
        wall_s: r.wall_s,
        out: r.out.clone(),
        test_file: r.test_file.clone(),
        png: r.png.clone(),
    }
}

fn text_line(r: &CaseResult) -> String {
    let o = &r.outcome;
    let label = r
        .case
        .map_or_else(|| "targets".to_string(), |n| format!("case {n}"));
    let d: Vec<String> = o
        .after
        .deviations
        .iter()
        .map(|d| format!("{:+.2}", d.percent))
        .collect();
    let f = &o.after.factors;
    let mut s = format!(
        "{label}: {} correction{}, {} iterations, {} virtual tests, {:.1} s; J {:.3} % (no \
         correction {:.3} %); Delta E [{}] %; F [{:.4}, {:.4}, {:.4}, {:.4}, {:.4}]",
        o.method.name(),
        if o.converged { "" } else { " NOT converged" },
        o.iterations,
        o.plant_runs,
        r.wall_s,
        o.after.j_pct,
        o.before.j_pct,
        d.join(", "),
        f.vertical_left,
        f.vertical_right,
        f.lateral,
        f.yaw,
        f.differential
    );
    if let Some(p) = &r.test_file {
        s.push_str(&format!("; test file {}", p.display()));
    }
    s
}

pub fn run(args: &CorrectArgs, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let plan = match check(args) {
        Ok(p) => p,
        Err(e) => {
            let _ = writeln!(err, "{e}");
            return EXIT_BAD_INPUT;
        }
    };
    let rig = match super::load_rig(args.rig.as_deref(), err) {
        Ok(r) => r,
        Err(code) => return code,
    };
    let file_targets = match &args.targets {
        Some(p) => match Targets::load(p) {
            Ok(t) => Some(t),
            Err(e) => {
                let _ = writeln!(err, "{e}");
                return EXIT_BAD_INPUT;
            }
        },
        None => None,
    };
    if args.method == Method::Optimal
        && !matches!(
            rig.config.rollers.coupling,
            rig_config::rig::RollerCoupling::Differential
        )
        && !args.quiet
    {
        let _ = writeln!(
            err,
            "note: {} has rigidly coupled rollers: the optimal correction runs over four \
             factors (no differential gear; see config/rigs/bu300-differential.toml)",
            rig.path.display()
        );
    }
    let t0 = Instant::now();
    let tables = match tables(&rig) {
        Ok(t) => t,
        Err(e) => {
            let _ = writeln!(err, "{e}");
            return EXIT_FAILURE;
        }
    };
    if !args.quiet {
        eprintln!(
            "geometry tables built in {:.1} s",
            t0.elapsed().as_secs_f64()
        );
    }
    let inputs: Vec<Option<usize>> = if plan.cases.is_empty() {
        vec![None]
    } else {
        plan.cases.iter().map(|n| Some(*n)).collect()
    };
    // Cases in parallel; each one's line is printed as it finishes.
    let (tx, rx) = std::sync::mpsc::channel::<Result<CaseResult, String>>();
    let mut code = 0;
    let mut sweep = Vec::new();
    std::thread::scope(|s| {
        let (rig, tables, file_targets, opts) =
            (&rig, &tables, file_targets.as_ref(), &plan.options);
        let inputs = &inputs;
        s.spawn(move || {
            inputs.par_iter().for_each_with(tx, |tx, c| {
                let _ = tx.send(run_case(rig, tables, *c, file_targets, args, opts));
            });
        });
        for r in rx {
            match r {
                Ok(r) => {
                    let line = if args.json {
                        serde_json::to_string(&report(rig, &r)).unwrap_or_default()
                    } else {
                        text_line(&r)
                    };
                    let _ = writeln!(out, "{line}");
                    let _ = out.flush();
                    if !r.outcome.converged {
                        let _ = writeln!(
                            err,
                            "{}: the {} correction did not reach its goal",
                            r.case
                                .map_or("targets".to_string(), |n| format!("case {n}")),
                            r.outcome.method.name()
                        );
                        code = EXIT_FAILURE;
                    }
                    if let Some(n) = r.case
                        && let Some(c) = TrackCase::table_6_1(n)
                    {
                        sweep.push(SweepPoint {
                            conditions: Conditions::of_case(&c),
                            longitudinal_pct: r.outcome.before.pct(Component::LongitudinalRight),
                            lateral_pct: r.outcome.before.pct(Component::LateralRight),
                        });
                    }
                }
                Err(e) => {
                    let _ = writeln!(err, "{e}");
                    code = EXIT_FAILURE;
                }
            }
        }
    });
    if args.fit {
        match estimate::fit(&sweep) {
            Some(e) if args.json => {
                let _ = writeln!(
                    out,
                    "{}",
                    serde_json::json!({ "estimate": e, "equations": "(6.6)-(6.8)", "units": "V m/s, R m, h mm" })
                );
            }
            Some(e) => {
                let _ = writeln!(
                    out,
                    "estimate (6.6)-(6.8) over {} cases (V m/s, R m, h mm): |Delta E_x| = {:.4} K_x \
                     + {:.3} (R^2 {:.3}); |Delta E_y| = {:.4} K_y + {:.3} (R^2 {:.3})",
                    e.cases, e.m_x, e.n_x, e.r2_x, e.m_y, e.n_y, e.r2_y
                );
            }
            None => {
                let _ = writeln!(err, "the estimate needs two cases of distinct K or more");
                code = EXIT_FAILURE;
            }
        }
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case_lists() {
        assert_eq!(parse_cases("5").unwrap(), vec![5]);
        assert_eq!(parse_cases("1-3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_cases("1,5,9-10").unwrap(), vec![1, 5, 9, 10]);
        assert_eq!(parse_cases("5,5").unwrap(), vec![5]);
        for bad in ["0", "16", "3-1", "a", "", "1-", "1,,2"] {
            let e = parse_cases(bad).unwrap_err();
            assert!(e.starts_with(&format!("--case {bad}:")), "{e}");
            assert!(e.contains("1-15"), "{e}");
        }
    }
}
