//! The correction methods of thesis section 6.3 on an [`Engine`]: none (the physical-based
//! references of 5.4.1 as they are), partial correction (6.3)-(6.4) of the vertical, lateral and
//! yaw references, and optimal correction (6.5) of all five factors (Levenberg-Marquardt).
//!
//! # Partial correction (6.3)-(6.4)
//!
//! Iteration j runs the references R_{i,1} F_i (6.2), F_i the product of the factors so far, and
//! multiplies each F_i by
//!
//! `F_{i,j+1} = exp(-Delta E_i / c_i)` if `|Delta E_i| > epsilon`, else 1,
//!
//! which is (6.3) with `a = e`, `b = 1/e` and `c = d = c_i`. (6.3) as printed gives a factor
//! above 1 on both branches (`a > 1` with `Delta E > 0`, and `b < 1` with `Delta E < 0`); a rig
//! force above its target (Delta E > 0) must lower its reference, so the first branch is read as
//! `a^(-Delta E / c)`. The c_i are the trial and error the thesis leaves to the engineer, made
//! automatic: 100 % on the first iteration (exact if a force is proportional to its reference),
//! then the secant `c_i = (Delta E_{i,j} - Delta E_{i,j-1}) / ln(F_{i,j} / F_{i,j-1})` of the last two
//! iterations, kept within [`C_RANGE`] (else the previous c_i).
//!
//! The deviations Delta E_i that drive the four factors, with (6.4)'s reading of which actuator
//! controls what (section 6.3.1: "only the sum of the lateral contact forces ... can be directly
//! controlled by the lateral actuation system ... the distribution ... by adjusting the yaw
//! angle"):
//! * vertical left, right: Delta E_1, Delta E_2 of (6.1);
//! * lateral: the deviation (6.1) of the sum Y_l + Y_r;
//! * yaw: the deviation (6.1) of the difference Y_l - Y_r;
//!
//! the last two left alone only when both lateral deviations are within epsilon (the
//! `max(Delta E_3, Delta E_4)` of (6.4)). It ends when |Delta E_k| <= epsilon for k = 1..4, or
//! after [`CorrectionOptions::max_iterations`]. The differential gear's factor stays at its
//! no-correction value: partial correction is the method for the standard rig.
//!
//! # Optimal correction (6.5)
//!
//! J(F_1..F_5) minimised from the thesis' start [1, 1, 1, 1, 0] (no correction, the rollers
//! turning together); on a rig without a differential gear over the first four. J is the norm of
//! the six deviations, so its minimum is the least-squares solution of Delta E_k(F) = 0, found by
//! Levenberg-Marquardt (the thesis uses MATLAB's `fminsearch`, Nelder-Mead; it needed about 100
//! virtual tests per case here, where the deviations' near-linear dependence on the factors lets
//! this one converge in tens):
//! * the Jacobian d(Delta E_k)/dF_i by forward differences of [`JACOBIAN_STEPS`], its n virtual
//!   tests in parallel;
//! * the step `(J^T J + lambda diag(J^T J)) dx = -J^T Delta E`, each factor's change within
//!   [`MAX_STEPS`];
//! * an accepted step (J lower) updates the Jacobian by Broyden's rank-one formula and lowers
//!   lambda; a rejected one (J not lower, or a run the supervisor stops) raises it, and after two
//!   in a row the Jacobian is measured again at the best point.
//!
//! It ends when J <= [`CorrectionOptions::j_target_pct`], after
//! [`CorrectionOptions::max_plant_runs`] virtual tests, or when lambda has grown so large that no
//! step is left; the best evaluation stands.

use super::engine::{Engine, EngineError, Evaluation, NO_CORRECTION};
use super::references::References;
use super::targets::Component;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use rig_config::test_file::CorrectionFactors;
use serde::Serialize;
use std::time::Instant;

/// The correction methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The physical-based references as they are.
    None,
    /// (6.3)-(6.4): vertical, lateral and yaw, until vertical and lateral are within epsilon.
    Partial,
    /// (6.5): J minimised over the five factors (Levenberg-Marquardt on the deviations).
    Optimal,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::None => "none",
            Method::Partial => "partial",
            Method::Optimal => "optimal",
        }
    }
}

/// Largest |ln F_{i,j}| of one partial-correction iteration (a factor of 1.22 or 1/1.22).
pub const MAX_LN_STEP: f64 = 0.2;

/// Times a partial-correction step is halved when the supervisor stops its virtual test.
const MAX_BACKTRACKS: usize = 4;

/// Secant estimates of c_i outside this range (%) are not used.
pub const C_RANGE: (f64, f64) = (5.0, 1000.0);

/// Steps of the optimal correction's finite differences (vertical left, right, lateral, yaw,
/// differential): a few per cent of each reference, well above the deviations' numerical noise
/// (the runs are deterministic) and small enough for their near-linear range; the
/// differential's 0.2 is a fifth of the physical-based speed difference (5.4.1).
pub const JACOBIAN_STEPS: [f64; 5] = [0.02, 0.02, 0.05, 0.05, 0.2];

/// Largest change of each factor in one step of the optimal correction (the whole step is
/// shortened in proportion): the model is linear only near the point it was measured at.
pub const MAX_STEPS: [f64; 5] = [0.2, 0.2, 0.5, 0.5, 1.0];

/// How a correction runs.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrectionOptions {
    /// epsilon of (6.3): tolerance of the partial correction on |Delta E_k|, k = 1..4, %.
    pub epsilon_pct: f64,
    /// Most iterations of the partial correction.
    pub max_iterations: usize,
    /// The optimal correction ends at this J, %.
    pub j_target_pct: f64,
    /// Most virtual tests of the optimal correction.
    pub max_plant_runs: usize,
    /// Progress lines on stderr, with this label (None: quiet).
    pub progress: Option<String>,
}

impl Default for CorrectionOptions {
    fn default() -> Self {
        CorrectionOptions {
            epsilon_pct: 1.0,
            max_iterations: 20,
            j_target_pct: 1.0,
            max_plant_runs: 150,
            progress: None,
        }
    }
}

/// What a correction found.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub method: Method,
    /// Iterations of Figure 6.2 (partial) or steps of the optimal method tried; 0 for none.
    pub iterations: usize,
    /// Batch runs on the plant, the shared preparation counted once.
    pub plant_runs: u64,
    /// The virtual test of the references without correction.
    pub before: Evaluation,
    /// The virtual test of the corrected references (the best found).
    pub after: Evaluation,
    /// Whether the method's goal was met (none: always).
    pub converged: bool,
    /// Wall time of the correction (the engine's preparation not included), s.
    pub wall_s: f64,
}

impl Outcome {
    /// The corrected references (the test file `rig correct` writes).
    pub fn references(&self, engine: &Engine) -> References {
        engine.first_references().corrected(&self.after.factors)
    }
}

fn progress(opts: &CorrectionOptions, engine: &Engine, what: &str, ev: &Evaluation) {
    if let Some(label) = &opts.progress {
        let d: Vec<String> = ev
            .deviations
            .iter()
            .map(|d| format!("{:+.2}", d.percent))
            .collect();
        eprintln!(
            "{label}: run {:>3} {what}: J {:.3} %  Delta E [{}] %",
            engine.plant_runs(),
            ev.j_pct,
            d.join(", ")
        );
    }
}

/// Runs `method` on `engine`.
pub fn correct(
    engine: &Engine,
    method: Method,
    opts: &CorrectionOptions,
) -> Result<Outcome, EngineError> {
    let wall = Instant::now();
    let before = engine.evaluate(&NO_CORRECTION)?;
    progress(opts, engine, "no correction", &before);
    let (iterations, after, converged) = match method {
        Method::None => (0, before.clone(), true),
        Method::Partial => partial(engine, &before, opts)?,
        Method::Optimal => optimal(engine, &before, opts)?,
    };
    Ok(Outcome {
        method,
        iterations,
        plant_runs: engine.plant_runs(),
        before,
        after,
        converged,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

/// Deviation (6.1) of a combination `w_l y_l + w_r y_r` of the two lateral forces over the
/// window, %.
fn lateral_combination(ev: &Evaluation, w_r: f64) -> f64 {
    let (l, r) = (
        &ev.deviations[Component::LateralLeft.index()],
        &ev.deviations[Component::LateralRight.index()],
    );
    let target = l.mean_target + w_r * r.mean_target;
    let error = l.mean_error + w_r * r.mean_error;
    if target != 0.0 {
        100.0 * error / target
    } else {
        0.0
    }
}

/// The four deviations that drive the partial correction's factors (module doc), %.
fn partial_drivers(ev: &Evaluation) -> [f64; 4] {
    [
        ev.pct(Component::VerticalLeft),
        ev.pct(Component::VerticalRight),
        lateral_combination(ev, 1.0),
        lateral_combination(ev, -1.0),
    ]
}

fn within(ev: &Evaluation, eps: f64, ks: &[Component]) -> bool {
    ks.iter().all(|c| ev.pct(*c).abs() <= eps)
}

const VERTICAL: [Component; 2] = [Component::VerticalLeft, Component::VerticalRight];
const LATERAL: [Component; 2] = [Component::LateralLeft, Component::LateralRight];

fn get(f: &CorrectionFactors, i: usize) -> f64 {
    [
        f.vertical_left,
        f.vertical_right,
        f.lateral,
        f.yaw,
        f.differential,
    ][i]
}

fn set(f: &mut CorrectionFactors, i: usize, v: f64) {
    match i {
        0 => f.vertical_left = v,
        1 => f.vertical_right = v,
        2 => f.lateral = v,
        3 => f.yaw = v,
        _ => f.differential = v,
    }
}

/// Partial correction (6.3)-(6.4) (module doc). Returns iterations, the last evaluation and
/// whether it converged.
fn partial(
    engine: &Engine,
    start: &Evaluation,
    opts: &CorrectionOptions,
) -> Result<(usize, Evaluation, bool), EngineError> {
    let eps = opts.epsilon_pct;
    let mut c = [100.0; 4];
    let mut ev = start.clone();
    let mut prev: Option<([f64; 4], CorrectionFactors)> = None;
    for j in 1..=opts.max_iterations {
        let ok_v = within(&ev, eps, &VERTICAL);
        let ok_l = within(&ev, eps, &LATERAL);
        if ok_v && ok_l {
            return Ok((j - 1, ev, true));
        }
        let de = partial_drivers(&ev);
        if let Some((de0, f0)) = &prev {
            for i in 0..4 {
                let dl = (get(&ev.factors, i) / get(f0, i)).ln();
                if dl.abs() > 1e-9 {
                    let s = (de[i] - de0[i]) / dl;
                    if s.is_finite() && (C_RANGE.0..=C_RANGE.1).contains(&s) {
                        c[i] = s;
                    }
                }
            }
        }
        // ln F_{i,j} by (6.3), at most MAX_LN_STEP; halved while the supervisor stops the run.
        let mut step = [0.0; 4];
        for (i, s) in step.iter_mut().enumerate() {
            let active = if i < 2 {
                ev.pct(VERTICAL[i]).abs() > eps
            } else {
                !ok_l
            };
            if active {
                *s = (-de[i] / c[i]).clamp(-MAX_LN_STEP, MAX_LN_STEP);
            }
        }
        prev = Some((de, ev.factors.clone()));
        let mut tries = 0;
        ev = loop {
            let mut f = ev.factors.clone();
            for (i, s) in step.iter().enumerate() {
                // (6.2): R_{j+1} = R_j F_j.
                let v = get(&f, i) * s.exp();
                set(&mut f, i, v);
            }
            match engine.evaluate(&f) {
                Ok(next) => break next,
                Err(EngineError::EndedEarly { t, cause }) if tries < MAX_BACKTRACKS => {
                    if let Some(label) = &opts.progress {
                        eprintln!("{label}: run stopped at {t:.2} s ({cause}): half the step");
                    }
                    tries += 1;
                    step.iter_mut().for_each(|s| *s *= 0.5);
                }
                Err(e) => return Err(e),
            }
        };
        progress(opts, engine, &format!("partial iteration {j}"), &ev);
    }
    let ok = within(&ev, eps, &VERTICAL) && within(&ev, eps, &LATERAL);
    Ok((opts.max_iterations, ev, ok))
}

/// Optimal correction (6.5) (module doc).
fn optimal(
    engine: &Engine,
    before: &Evaluation,
    opts: &CorrectionOptions,
) -> Result<(usize, Evaluation, bool), EngineError> {
    let target = opts.j_target_pct;
    let n = if engine.differential() { 5 } else { 4 };
    let (k, ev) = optimise(engine, before.clone(), n, opts)?;
    let ok = ev.j_pct <= target;
    Ok((k, ev, ok))
}

/// Levenberg-Marquardt on the six deviations from `start` over the first `n` factors (module
/// doc). Returns the iterations and the best evaluation.
fn optimise(
    engine: &Engine,
    start: Evaluation,
    n: usize,
    opts: &CorrectionOptions,
) -> Result<(usize, Evaluation), EngineError> {
    let target = opts.j_target_pct;
    let budget = opts.max_plant_runs as u64;
    let mut best = start;
    let measured_at = best.factors.clone();
    let Some(mut jac) = jacobian(engine, &mut best, n, opts)? else {
        return Ok((0, best));
    };
    // The Jacobian was measured at the best point (not when a probe became the best).
    let mut fresh = best.factors == measured_at;
    let mut lambda = LM_LAMBDA0;
    let mut fails = 0;
    let mut iterations = 0;
    while best.j_pct > target && engine.plant_runs() < budget {
        let r = residuals(&best);
        let Some(dx) = lm_step(&jac, &r, lambda) else {
            lambda *= LM_LAMBDA_UP;
            if lambda > LM_LAMBDA_MAX {
                break;
            }
            continue;
        };
        iterations += 1;
        let x = params(&best.factors, n);
        let f = with_params(
            &x.iter()
                .zip(dx.iter())
                .map(|(a, d)| a + d)
                .collect::<Vec<_>>(),
        );
        let tried = match engine.evaluate(&f) {
            Ok(ev) => {
                progress(
                    opts,
                    engine,
                    &format!("optimal iteration {iterations}"),
                    &ev,
                );
                Some(ev)
            }
            // References the supervisor stops (a limit, an interlock) are no candidate.
            Err(EngineError::EndedEarly { t, cause }) => {
                if let Some(label) = &opts.progress {
                    eprintln!("{label}: run stopped at {t:.2} s ({cause}): a shorter step");
                }
                None
            }
            Err(e) => return Err(e),
        };
        match tried {
            Some(ev) if ev.j_pct < best.j_pct => {
                // Broyden's rank-one update: the Jacobian now maps dx onto the change seen.
                let dr = residuals(&ev) - &r;
                let dx_norm2 = dx.norm_squared();
                if dx_norm2 > 0.0 {
                    jac += (dr - &jac * &dx) * dx.transpose() / dx_norm2;
                }
                best = ev;
                fresh = false;
                lambda = (lambda / LM_LAMBDA_DOWN).max(LM_LAMBDA0);
                fails = 0;
            }
            _ => {
                lambda *= LM_LAMBDA_UP;
                fails += 1;
                if fresh {
                    // Even the measured model finds no lower J: the minimum is reached.
                    if lambda > LM_LAMBDA_MAX {
                        break;
                    }
                } else if fails == 2 {
                    // An updated model that failed twice in a row is measured again.
                    let measured_at = best.factors.clone();
                    match jacobian(engine, &mut best, n, opts)? {
                        Some(j) => jac = j,
                        None => break,
                    }
                    fresh = best.factors == measured_at;
                    lambda = LM_LAMBDA0;
                    fails = 0;
                }
            }
        }
    }
    Ok((iterations, best))
}

/// The first LM damping, relative to the diagonal of J^T J (a Gauss-Newton step).
const LM_LAMBDA0: f64 = 1e-3;
/// The damping's factors after a rejected and an accepted step, and where the search ends on a
/// freshly measured Jacobian (with Marquardt's scaling a step of about 1/100 of the gradient's
/// Gauss-Newton length in each factor: no lower J near the best point).
const LM_LAMBDA_UP: f64 = 8.0;
const LM_LAMBDA_DOWN: f64 = 4.0;
const LM_LAMBDA_MAX: f64 = 100.0;

/// The six deviations Delta E_k (6.1) of an evaluation, %: J (6.5) is their norm.
fn residuals(ev: &Evaluation) -> DVector<f64> {
    DVector::from_iterator(6, ev.deviations.iter().map(|d| d.percent))
}

fn params(f: &CorrectionFactors, n: usize) -> Vec<f64> {
    (0..n).map(|i| get(f, i)).collect()
}

fn with_params(x: &[f64]) -> CorrectionFactors {
    let mut f = NO_CORRECTION;
    for (i, v) in x.iter().enumerate() {
        set(&mut f, i, *v);
    }
    f
}

/// d(Delta E_k)/dF_i at `at` by forward differences of [`JACOBIAN_STEPS`], the n virtual tests
/// in parallel (a backward difference where the forward run is stopped by the supervisor); a
/// probe with a lower J than `at` takes its place. `None` when the budget of runs cannot pay
/// for it.
fn jacobian(
    engine: &Engine,
    at: &mut Evaluation,
    n: usize,
    opts: &CorrectionOptions,
) -> Result<Option<DMatrix<f64>>, EngineError> {
    if engine.plant_runs() + n as u64 > opts.max_plant_runs as u64 {
        return Ok(None);
    }
    let x0 = params(&at.factors, n);
    let r0 = residuals(at);
    let probes = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut last = None;
            for h in [JACOBIAN_STEPS[i], -JACOBIAN_STEPS[i]] {
                let mut x = x0.clone();
                x[i] += h;
                match engine.evaluate(&with_params(&x)) {
                    Ok(ev) => {
                        progress(opts, engine, &format!("optimal, d/dF{}", i + 1), &ev);
                        return Ok(((residuals(&ev) - &r0) / h, ev));
                    }
                    Err(EngineError::EndedEarly { t, cause }) => last = Some((t, cause)),
                    Err(e) => return Err(e),
                }
            }
            let (t, cause) = last.expect("two tries");
            Err(EngineError::EndedEarly { t, cause })
        })
        .collect::<Result<Vec<(DVector<f64>, Evaluation)>, EngineError>>()?;
    let columns: Vec<DVector<f64>> = probes.iter().map(|p| p.0.clone()).collect();
    // The lowest J, the first of equals (the order of i, not of the threads).
    if let Some((_, ev)) = probes
        .into_iter()
        .filter(|p| p.1.j_pct < at.j_pct)
        .min_by(|a, b| a.1.j_pct.total_cmp(&b.1.j_pct))
    {
        *at = ev;
    }
    Ok(Some(DMatrix::from_columns(&columns)))
}

/// The damped Gauss-Newton step: `(J^T J + lambda diag(J^T J)) dx = -J^T r` (Marquardt's
/// scaling, so the factors' different units do not matter), each factor's step kept within
/// [`MAX_STEPS`]; `None` if the system is singular.
fn lm_step(jac: &DMatrix<f64>, r: &DVector<f64>, lambda: f64) -> Option<DVector<f64>> {
    let jt = jac.transpose();
    let mut a = &jt * jac;
    for i in 0..a.nrows() {
        let d = a[(i, i)];
        a[(i, i)] = d + lambda * d.max(f64::MIN_POSITIVE);
    }
    let g = -(&jt * r);
    let mut dx = a.cholesky()?.solve(&g);
    let scale = dx
        .iter()
        .zip(MAX_STEPS)
        .map(|(d, m)| d.abs() / m)
        .fold(1.0, f64::max);
    dx /= scale;
    dx.iter().all(|d| d.is_finite()).then_some(dx)
}
