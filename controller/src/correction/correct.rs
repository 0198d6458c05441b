//! The correction methods of thesis section 6.3 on an [`Engine`]: none (the physical-based
//! references of 5.4.1 as they are), partial correction (6.3)-(6.4) of the vertical, lateral and
//! yaw references, and optimal correction (6.5) of all five factors (Levenberg-Marquardt).
//!
//! # Partial correction (6.3)-(6.4)
//!
//! Iteration j runs the references R_{i,1} F_i (6.2), F_i the product of the factors so far, and
//! multiplies the vertical left, vertical right, lateral and yaw factors (i = 1..4 here; the
//! differential gear's factor stays at its no-correction value: partial correction is the method
//! for the standard rig) by `exp(dx_i)`, the step `dx` in ln F taken from a linear model `M` of
//! the four deviations Delta E_1..Delta E_4 (6.1) (vertical and lateral, left and right) in the
//! four ln F_i:
//!
//! `M_AA dx_A = -Delta E_A`, `dx_i = 0` for i not in A
//! (the least-squares solution where `M_AA` is singular),
//!
//! A the factors (6.3) changes: a vertical factor while its own |Delta E| > epsilon, the lateral
//! and yaw factors while either lateral |Delta E| > epsilon (the `max(Delta E_3, Delta E_4)` of
//! (6.4)). The whole step is shortened so that no |dx_i| exceeds [`MAX_LN_STEP`], and halved
//! while the supervisor stops its virtual test (`MAX_BACKTRACKS` = 4 times at most). It ends when
//! |Delta E_k| <= epsilon for k = 1..4, or after [`CorrectionOptions::max_iterations`].
//!
//! With a diagonal M this is (6.3): `F_{i,j+1} = exp(-Delta E_i / c_i)` with `a = e`,
//! `b = 1/e` and `c = d = c_i = M_ii`. (6.3) as printed gives a factor above 1 on both branches
//! (`a > 1` with `Delta E > 0`, and `b < 1` with `Delta E < 0`); a rig force above its target
//! (Delta E > 0) must lower its reference, so the first branch is read as `a^(-Delta E / c)`.
//! The c, d that the thesis leaves to trial and error are made automatic, and multi-dimensional
//! where the actuators act together:
//!
//! * The first model reads section 6.3.1's account of which actuator controls what: each
//!   vertical force is proportional to its own reference (`M_11 = M_22 = 100 %`); "only the sum
//!   of the lateral contact forces ... can be directly controlled by the lateral actuation
//!   system ... the distribution ... by adjusting the yaw angle": the sum Y_l + Y_r is
//!   proportional to the lateral reference and the difference Y_l - Y_r to the yaw reference,
//!   written for the two lateral deviations themselves (`partial_model`). Its first step is
//!   that of (6.3) on the deviations of the sum and the difference.
//! * After every iteration Broyden's rank-one update makes M map the step taken onto the change
//!   of the four deviations seen (the secant `c_i = (Delta E_{i,j} - Delta E_{i,j-1}) /
//!   ln(F_{i,j} / F_{i,j-1})` where one factor moved alone), so that the model learns how
//!   strongly each factor acts and on which force, couplings included.
//!
//! Why the two lateral deviations and not the sum and difference as drivers of separate scalar
//! secants: the lateral actuator reproduces the sum without correction, so the absolute
//! deviations of the two wheels are equal and opposite, and the deviation of the difference is
//! the deviation of one wheel over the difference of the targets. On a curve in hard flange
//! contact (Table 6.1, case 10: lateral targets 1.1 kN inner, 63.3 kN outer) the outer wheel's
//! flange target makes that 2.9 % where the inner wheel's own deviation is -78.6 %; with
//! scalar secants (each factor's response measured with the other factor moving too) the
//! inner deviation fell by about 1.5 points per iteration, -24.8 % after 20. On the deviations
//! themselves the step is Newton's on the pair, and the model measures the yaw factor's real
//! (weak) effect on the inner wheel: case 10 converges in 9 iterations, at most
//! [`MAX_LN_STEP`] per iteration on a yaw factor that ends near 0.32.
//!
//! A limit: every factor is `exp(...) > 0`, as (6.3)'s powers are, so no reference changes its
//! sign. On the shipped rig (rollers rigidly coupled) cases 1 and 11 of Table 6.1 need the yaw
//! reference of the other sign (optimal correction over the four factors ends on yaw factors
//! -2.53 and -0.56), and partial correction stops after its 20 iterations with the yaw factor
//! near 0.03 and the inner lateral deviation at -41.8 % and -19.4 %; the other 13 cases
//! converge (1 to 15 iterations).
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
//!   tests in parallel; a backward one where the forward probe's J jumps far above the point's
//!   (`jumps`: a change of regime within the step), a quarter step where both do;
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
use nalgebra::{DMatrix, DVector, Matrix4, Vector4};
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

/// Singular values of the partial correction's model below this fraction of its largest entry
/// count as 0 (the step is then the least-squares one in the remaining directions).
const SINGULAR_FRACTION: f64 = 1e-9;

/// Steps of the optimal correction's finite differences (vertical left, right, lateral, yaw,
/// differential): a few per cent of each reference, well above the deviations' numerical noise
/// (the runs are deterministic) and small enough for their near-linear range; the
/// differential's 0.2 is a fifth of the physical-based speed difference (5.4.1).
pub const JACOBIAN_STEPS: [f64; 5] = [0.02, 0.02, 0.05, 0.05, 0.2];

/// Whether a difference probe's J (`probe`, %) has left the neighbourhood of J `at` (%): more
/// than [`JUMP_RATIO`] times it and [`JUMP_MIN_PCT`] above it. Near the optimum the deviations
/// can change regime within one step (case 12 of Table 6.1: +2 % on the left vertical
/// reference at J = 1.8 % gives J = 29.8 %, the rig's wheelset settling in another contact
/// state), and a difference across that edge is no model of either side: the backward
/// difference is taken instead, and where that jumps too, one of [`JUMP_STEP`] of the step
/// forward or backward; if every probe jumps, the nearest.
fn jumps(at: f64, probe: f64) -> bool {
    probe > JUMP_RATIO * at && probe > at + JUMP_MIN_PCT
}

/// See [`jumps`].
const JUMP_RATIO: f64 = 4.0;
const JUMP_MIN_PCT: f64 = 5.0;
/// Where both full difference steps jump, the steps tried next, as a fraction of the full ones.
const JUMP_STEP: f64 = 0.25;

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

/// The four deviations the partial correction drives to zero: Delta E_1..Delta E_4 (6.1),
/// vertical and lateral, left and right, %.
fn partial_residuals(ev: &Evaluation) -> Vector4<f64> {
    Vector4::from_fn(|k, _| ev.deviations[k].percent)
}

/// The partial correction's model of the response before any iteration (module doc):
/// `M[k][i] = d(Delta E_k) / d(ln F_i)`, %, for the vertical left and right, lateral and yaw
/// factors. Each vertical deviation is proportional to its own reference (100 %); the sum of
/// the lateral forces (6.4) is proportional to the lateral reference and their difference to
/// the yaw reference (100 % of their targets' sum `S` and difference `D`), which for the two
/// lateral deviations themselves, `Delta E_3 = (s S + d D) / (2 Y_l)` and
/// `Delta E_4 = (s S - d D) / (2 Y_r)` (s, d the deviations of the sum and difference, Y_l,
/// Y_r the target means), gives the lateral block `50 [S / Y_l, D / Y_l; S / Y_r, -D / Y_r]`.
/// Entries that are not finite (a lateral target of mean 0) are 0.
fn partial_model(ev: &Evaluation) -> Matrix4<f64> {
    let yl = ev.deviations[Component::LateralLeft.index()].mean_target;
    let yr = ev.deviations[Component::LateralRight.index()].mean_target;
    let (sum, diff) = (yl + yr, yl - yr);
    let mut m = Matrix4::zeros();
    m[(0, 0)] = 100.0;
    m[(1, 1)] = 100.0;
    m[(2, 2)] = 50.0 * sum / yl;
    m[(2, 3)] = 50.0 * diff / yl;
    m[(3, 2)] = 50.0 * sum / yr;
    m[(3, 3)] = -50.0 * diff / yr;
    m.iter_mut().for_each(|x| {
        if !x.is_finite() {
            *x = 0.0;
        }
    });
    m
}

/// Which factors an iteration changes ((6.3): a factor is 1 while its deviation is within
/// epsilon; (6.4): the lateral and yaw factors while either lateral deviation is outside).
fn partial_active(r: &Vector4<f64>, eps: f64) -> [bool; 4] {
    let lateral = r[2].abs() > eps || r[3].abs() > eps;
    [r[0].abs() > eps, r[1].abs() > eps, lateral, lateral]
}

/// The partial correction's step in ln F (module doc): the Newton step `M_AA dx_A = -r_A` on
/// the active factors A of the current model `m` (least squares, by the singular value
/// decomposition, where `M_AA` is singular), the others 0; shortened as a whole so that no
/// factor changes by more than [`MAX_LN_STEP`] in ln F.
fn partial_step(m: &Matrix4<f64>, r: &Vector4<f64>, active: [bool; 4]) -> Vector4<f64> {
    let idx: Vec<usize> = (0..4).filter(|&i| active[i]).collect();
    let mut dx = Vector4::zeros();
    if idx.is_empty() {
        return dx;
    }
    let n = idx.len();
    let a = DMatrix::from_fn(n, n, |p, q| m[(idx[p], idx[q])]);
    let b = DVector::from_fn(n, |p, _| -r[idx[p]]);
    let scale = a.amax();
    if !(scale.is_finite() && scale > 0.0) {
        return dx;
    }
    let Ok(x) = a.svd(true, true).solve(&b, SINGULAR_FRACTION * scale) else {
        return dx;
    };
    for (p, &i) in idx.iter().enumerate() {
        dx[i] = x[p];
    }
    if !dx.iter().all(|d| d.is_finite()) {
        return Vector4::zeros();
    }
    let longest = dx.amax();
    if longest > MAX_LN_STEP {
        dx *= MAX_LN_STEP / longest;
    }
    dx
}

/// Broyden's rank-one update of the model `m` after the step `dx` (in ln F) changed the
/// deviations by `dr`: the least change of `m` that maps `dx` onto `dr` (the secant of (6.3)'s
/// c_i, made multi-dimensional).
fn broyden_update(m: &mut Matrix4<f64>, dx: &Vector4<f64>, dr: &Vector4<f64>) {
    let dx2 = dx.norm_squared();
    if dx2 > 0.0 {
        let u = (dr - *m * dx) / dx2;
        let next = *m + u * dx.transpose();
        if next.iter().all(|x| x.is_finite()) {
            *m = next;
        }
    }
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

/// Partial correction (6.3)-(6.4) on an engine (module doc). Returns iterations, the last
/// evaluation and whether it converged.
fn partial(
    engine: &Engine,
    start: &Evaluation,
    opts: &CorrectionOptions,
) -> Result<(usize, Evaluation, bool), EngineError> {
    partial_with(
        |f| engine.evaluate(f),
        |what, ev| progress(opts, engine, what, ev),
        start,
        opts,
    )
}

/// Partial correction (6.3)-(6.4) (module doc) with the virtual test `evaluate` and a
/// `report` of every iteration's evaluation.
fn partial_with(
    mut evaluate: impl FnMut(&CorrectionFactors) -> Result<Evaluation, EngineError>,
    mut report: impl FnMut(&str, &Evaluation),
    start: &Evaluation,
    opts: &CorrectionOptions,
) -> Result<(usize, Evaluation, bool), EngineError> {
    let eps = opts.epsilon_pct;
    let mut model = partial_model(start);
    let mut ev = start.clone();
    for j in 1..=opts.max_iterations {
        if within(&ev, eps, &VERTICAL) && within(&ev, eps, &LATERAL) {
            return Ok((j - 1, ev, true));
        }
        let r = partial_residuals(&ev);
        let mut step = partial_step(&model, &r, partial_active(&r, eps));
        // Halved while the supervisor stops the run.
        let mut tries = 0;
        let next = loop {
            let mut f = ev.factors.clone();
            for (i, s) in step.iter().enumerate() {
                // (6.2): R_{j+1} = R_j F_j, F_j = exp(step).
                let v = get(&f, i) * s.exp();
                set(&mut f, i, v);
            }
            match evaluate(&f) {
                Ok(next) => break next,
                Err(EngineError::EndedEarly { t, cause }) if tries < MAX_BACKTRACKS => {
                    if let Some(label) = &opts.progress {
                        eprintln!("{label}: run stopped at {t:.2} s ({cause}): half the step");
                    }
                    tries += 1;
                    step *= 0.5;
                }
                Err(e) => return Err(e),
            }
        };
        // The step actually taken, from the factors themselves.
        let dx = Vector4::from_fn(|i, _| (get(&next.factors, i) / get(&ev.factors, i)).ln());
        broyden_update(&mut model, &dx, &(partial_residuals(&next) - r));
        ev = next;
        report(&format!("partial iteration {j}"), &ev);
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
            // The nearest probe that jumped, kept in case every one does.
            let mut jumped: Option<(DVector<f64>, Evaluation)> = None;
            let h = JACOBIAN_STEPS[i];
            for (k, step) in [h, -h, JUMP_STEP * h, -JUMP_STEP * h]
                .into_iter()
                .enumerate()
            {
                // the shorter steps only where both full ones jumped
                if k >= 2 && (jumped.is_none() || last.is_some()) {
                    break;
                }
                let mut x = x0.clone();
                x[i] += step;
                match engine.evaluate(&with_params(&x)) {
                    Ok(ev) => {
                        progress(opts, engine, &format!("optimal, d/dF{}", i + 1), &ev);
                        let column = (residuals(&ev) - &r0) / step;
                        if !jumps(at.j_pct, ev.j_pct) {
                            return Ok((column, ev));
                        }
                        if jumped.as_ref().is_none_or(|j| ev.j_pct < j.1.j_pct) {
                            jumped = Some((column, ev));
                        }
                    }
                    Err(EngineError::EndedEarly { t, cause }) => last = Some((t, cause)),
                    Err(e) => return Err(e),
                }
            }
            if let Some(nearest) = jumped {
                return Ok(nearest);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::virtual_test::{Deviation, Response};

    /// An evaluation with these target means and mean errors (N) for the six components.
    fn evaluation(f: &CorrectionFactors, target: [f64; 6], error: [f64; 6]) -> Evaluation {
        let deviations = std::array::from_fn(|k| Deviation {
            component: Component::ALL[k],
            mean_target: target[k],
            mean_error: error[k],
            percent: 100.0 * error[k] / target[k],
        });
        Evaluation {
            factors: f.clone(),
            j_pct: super::super::engine::figure_of_merit(&deviations),
            deviations,
            response: Response::with_capacity(0),
        }
    }

    fn ln_factors(f: &CorrectionFactors) -> [f64; 4] {
        std::array::from_fn(|i| get(f, i).ln())
    }

    /// The first model's step is (6.3) with c = 100 %: `-Delta E_i / 100` for each vertical
    /// factor, and for the lateral and yaw factors `-s / 100` and `-d / 100`, s and d the
    /// deviations (6.1) of the sum and the difference of the two lateral forces; a vertical
    /// factor whose deviation is within epsilon is left alone.
    #[test]
    fn first_step_is_6_3_on_the_sum_and_the_difference() {
        let target = [4.1e4, 1.8e5, -3.0e3, 9.0e3, -2.0e4, 2.0e4];
        let error = [-2.0e3, 9.0e2, 4.0e2, -1.5e2, 0.0, 0.0];
        let ev = evaluation(&NO_CORRECTION, target, error);
        let r = partial_residuals(&ev);
        let active = partial_active(&r, 1.0);
        assert_eq!(active, [true, false, true, true], "{r}");
        let dx = partial_step(&partial_model(&ev), &r, active);
        let s = 100.0 * (error[2] + error[3]) / (target[2] + target[3]);
        let d = 100.0 * (error[2] - error[3]) / (target[2] - target[3]);
        let want = [-r[0] / 100.0, 0.0, -s / 100.0, -d / 100.0];
        assert!(dx.amax() < MAX_LN_STEP, "{dx}");
        for i in 0..4 {
            assert!(
                (dx[i] - want[i]).abs() < 1e-12,
                "{i}: {} vs {}",
                dx[i],
                want[i]
            );
        }
    }

    /// A linear rig modelled on Table 6.1's case 10 (hard flange contact on the outer, right,
    /// wheel; the measured deviations without correction; the lateral reference moving the sum
    /// of the lateral forces, 2 % of it on the inner wheel, and the yaw reference moving the
    /// inner wheel's force by only 0.69 of its target per unit of ln F, the outer's by the
    /// opposite; each vertical force more than proportional to its reference, with cross terms):
    /// the partial correction brings all four vertical and lateral deviations within epsilon
    /// = 1 %. The first model's yaw entry for the inner wheel, `50 D / Y_l`, is 40 times the
    /// rig's, so a correction that does not learn the model moves the inner deviation by a few
    /// points per iteration and leaves it at -46 % after 20.
    #[test]
    fn partial_correction_converges_on_a_linear_case_10() {
        let target = [41_304.0, 181_547.0, 1_142.5, 63_254.0, -20_177.0, 19_546.0];
        let e0 = [
            -0.1155 * 41_304.0,
            0.0263 * 181_547.0,
            -898.0,
            888.0,
            0.0,
            0.0,
        ];
        let sum = target[2] + target[3];
        // d(error_k)/d(ln F_i), N.
        let g = [
            [1.82 * 41_304.0, -0.2 * 41_304.0, 0.0, 0.0],
            [-0.1 * 181_547.0, 1.09 * 181_547.0, 0.0, 0.0],
            [0.3 * 1_142.5, 0.0, 0.02 * sum, -0.69 * 1_142.5],
            [-0.3 * 1_142.5, 0.0, 0.98 * sum, 0.69 * 1_142.5],
        ];
        let rig = |f: &CorrectionFactors| {
            let x = ln_factors(f);
            let mut error = e0;
            for k in 0..4 {
                error[k] += (0..4).map(|i| g[k][i] * x[i]).sum::<f64>();
            }
            Ok(evaluation(f, target, error))
        };
        let start = rig(&NO_CORRECTION).expect("start");
        let opts = CorrectionOptions::default();
        let mut seen = Vec::new();
        let (iterations, last, converged) =
            partial_with(rig, |_, ev| seen.push(ev.clone()), &start, &opts).expect("runs");
        let d: Vec<f64> = last.deviations.iter().map(|d| d.percent).collect();
        assert!(converged, "after {iterations}: {d:?}");
        assert!(iterations < opts.max_iterations, "{iterations}");
        assert!(d[..4].iter().all(|x| x.abs() <= opts.epsilon_pct), "{d:?}");
        assert_eq!(seen.len(), iterations);
        assert_eq!(last.factors.differential, 0.0);
        // No factor moved by more than MAX_LN_STEP in one iteration.
        let mut prev = ln_factors(&start.factors);
        for ev in &seen {
            let x = ln_factors(&ev.factors);
            for i in 0..4 {
                assert!(
                    (x[i] - prev[i]).abs() <= MAX_LN_STEP + 1e-12,
                    "{x:?} {prev:?}"
                );
            }
            prev = x;
        }
    }
}
