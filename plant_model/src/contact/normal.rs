//! The normal contact problem's entry point ([`solve_normal`]) and the small types and numerical
//! pieces the three models share: the material, the model choice, the error type, interpolation of
//! the lateral sections, the strip discretisation of a patch and the half-space relation between
//! the penetration and the pressure that the Kik-Piotrowski family uses (section 3.4.2).
//!
//! Everything here is allocation-free: fixed-size arrays on the stack only.
#![allow(clippy::needless_range_loop)]

use super::{ELEMENT_CENTRES, ELEMENTS, LocalSections, Patch, SECTION_SAMPLES, STRIPS};
use super::{ekp, hertz, kp};
use std::cell::Cell;
use std::f64::consts::PI;
use thiserror::Error;

/// Most patches one set of sections can produce (separate interpenetration intervals). When the
/// interpenetration splits into more intervals, the deepest `MAX_PATCHES` are kept.
pub const MAX_PATCHES: usize = 4;

/// Nodes of the quadrature along a strip of [`StripSet::influence_at`].
pub const INFLUENCE_NODES: usize = 10;

/// Gauss-Chebyshev's rule of the second kind on [`INFLUENCE_NODES`] nodes:
/// `int_-1^1 sqrt(1 - t^2) g(t) dt ~ sum_k w_k g(t_k)`, `t_k = cos(theta_k)`,
/// `w_k = pi / (K + 1) sin^2(theta_k)`, `theta_k = k pi / (K + 1)`, k = 1..K.
#[derive(Debug, Clone, Copy)]
pub struct InfluenceRule {
    t: [f64; INFLUENCE_NODES],
    w: [f64; INFLUENCE_NODES],
}

impl InfluenceRule {
    pub fn new() -> Self {
        const K: usize = INFLUENCE_NODES;
        let mut rule = InfluenceRule {
            t: [0.0; K],
            w: [0.0; K],
        };
        for k in 0..K {
            let theta = (k + 1) as f64 * PI / (K + 1) as f64;
            rule.t[k] = theta.cos();
            rule.w[k] = PI / (K + 1) as f64 * theta.sin().powi(2);
        }
        rule
    }
}

impl Default for InfluenceRule {
    fn default() -> Self {
        Self::new()
    }
}

/// Elastic constants of wheel and rail/roller (quasi-identical bodies: both of this material).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E, Pa (210 GPa for steel; Table 3.1 prints MPa by mistake).
    pub youngs_modulus: f64,
    /// Poisson's ratio nu (0.3, Table 3.1).
    pub poisson_ratio: f64,
}

impl Material {
    /// Wheel and rail steel of Table 3.1: E = 210 GPa, nu = 0.3.
    pub const STEEL: Material = Material {
        youngs_modulus: 210.0e9,
        poisson_ratio: 0.3,
    };

    /// Contact modulus E* = E / (2 (1 - nu^2)) of two bodies of this material, Pa
    /// (1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2).
    pub fn contact_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 - self.poisson_ratio * self.poisson_ratio))
    }

    /// Checks 0 < E < infinity and 0 <= nu < 0.5.
    pub fn validate(&self) -> Result<(), ContactError> {
        let e = self.youngs_modulus;
        let nu = self.poisson_ratio;
        if !(e.is_finite() && e > 0.0) {
            return Err(ContactError::InvalidMaterial(
                "Young's modulus must be finite and positive",
            ));
        }
        if !(nu.is_finite() && (0.0..0.5).contains(&nu)) {
            return Err(ContactError::InvalidMaterial(
                "Poisson's ratio must lie in [0, 0.5)",
            ));
        }
        Ok(())
    }
}

/// Which solution of the normal problem to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormalModel {
    /// Hertz: ellipse from the curvatures at O, complete elliptic integrals.
    Hertz,
    /// Kik-Piotrowski, epsilon = 0.55, (3.2), (3.3), (3.11).
    Kp,
    /// Extended Kik-Piotrowski, (3.1)-(3.24).
    Ekp,
}

/// Why the normal problem could not be solved.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ContactError {
    #[error("normal force must be finite and not negative, got {0} N")]
    InvalidNormalForce(f64),
    #[error("invalid material: {0}")]
    InvalidMaterial(&'static str),
    #[error("invalid lateral sections: {0}")]
    InvalidSections(&'static str),
    #[error(
        "Hertz needs positive curvature sums at the contact point, got A = {a} 1/m, B = {b} 1/m"
    )]
    NonHertzian { a: f64, b: f64 },
    #[error("the interpenetration reaches the end of the sampled lateral sections")]
    SectionsTooShort,
    #[error("no penetration found that carries the normal force {0} N")]
    NoConvergence(f64),
    #[error("elliptic integral evaluation failed: {0}")]
    Numerical(&'static str),
}

/// Solves the normal contact problem at one geometric point of contact: the patch(es) that carry
/// `normal_force` (N) between the sections' wheel and rail/roller, written to `out[..n]`; returns n.
///
/// A zero normal force gives no patch (`Ok(0)`); a negative or non-finite one is an error.
/// Hertz always gives one patch; KP and EKP give one patch per separate interpenetration interval
/// ("separate patches stay separate"), their forces summing to `normal_force`.
pub fn solve_normal(
    model: NormalModel,
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    match model {
        NormalModel::Hertz => {
            if check_inputs(sections, normal_force, material)? {
                return Ok(0);
            }
            hertz::solve_into(sections, normal_force, material, STRIPS, &mut out[0])?;
            Ok(1)
        }
        NormalModel::Kp => kp::solve(sections, normal_force, material, out),
        NormalModel::Ekp => ekp::solve(sections, normal_force, material, out),
    }
}

/// How finely a patch is discretised (strips across it; each strip has [`ELEMENTS`] elements).
/// For Hertz only the patch handed to FASTSIM changes (area, p_max and the semi-axes are
/// analytic).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Discretisation {
    /// [`Discretisation::Full`] with the EKP's elastic refinement ([`Resolution::elastic`]):
    /// the default, and what `rig contact` uses. Allocates; not for the real-time plant.
    #[default]
    Analysis,
    /// [`STRIPS`] x [`ELEMENTS`] (50 x 50) per patch, the EKP as the thesis.
    Full,
    /// [`REALTIME_STRIPS`] strips of [`REALTIME_ELEMENTS`] elements per patch and the normal
    /// force to [`REALTIME_FORCE_TOL`], for the real-time plant, which evaluates both wheels
    /// every tick. Its error against [`Discretisation::Full`] on S1002/UIC60 cases is stated in
    /// this module's test `realtime_discretisation_error_against_50x50`: on those profiles it
    /// is of the size of the 50 x 50 EKP's own change from 50 to 45 strips (area ~3 %, p_max
    /// ~23 %, |F| ~1 % of mu N).
    /// The Hertzian ellipse on [`REALTIME_HERTZ_GRID`]: test
    /// `hertz::tests::realtime_grid_fastsim_error`.
    RealTime,
}

/// Strips per patch of [`Discretisation::RealTime`].
pub const REALTIME_STRIPS: usize = 25;
/// Elements per strip of the KP/EKP patches of [`Discretisation::RealTime`] (and so FASTSIM's
/// grid along x on them). 20, not the 30 of the Hertzian ellipse's [`REALTIME_HERTZ_GRID`]:
/// on these patches the strips set the error against [`Discretisation::Full`] (25 x 20 and
/// 25 x 30 within 0.07 % of area and 0.05 % of mu N of each other,
/// `tests::realtime_discretisation_error_against_50x50`), and the 1/r integrals of the search
/// for the approach and FASTSIM cost a third less (dy 5 mm / 25 mrad: 1.19 M instructions per
/// evaluation of both wheels against 1.31 M).
pub const REALTIME_ELEMENTS: usize = 20;

/// How finely a KP-family solve resolves its patches and the normal force: strips per patch
/// (2..=[`STRIPS`]), elements per strip (even, 2..=[`ELEMENTS`]) and the relative tolerance of
/// the force in the search for the approach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resolution {
    pub strips: usize,
    pub elements: usize,
    pub force_tol: f64,
    /// The EKP's elastic refinement of its patches (`ekp::refine`): their lateral extent
    /// from the contact condition on the half-space, the strips' pressure by collocation and,
    /// on a one-patch window's patch at least half as wide as long, the strips' lengths.
    /// Allocates (a dense solve over the strips): the plants refuse it
    /// (`rig::mechanics::CoreOptions::build`).
    pub elastic: bool,
}

impl Resolution {
    /// [`Discretisation::Analysis`]: [`Resolution::FULL`] with the elastic refinement.
    pub const ANALYSIS: Resolution = Resolution {
        elastic: true,
        ..Resolution::FULL
    };
    /// [`Discretisation::Full`]: 50 x 50, force to [`FORCE_TOL`].
    pub const FULL: Resolution = Resolution {
        strips: STRIPS,
        elements: ELEMENTS,
        force_tol: FORCE_TOL,
        elastic: false,
    };
    /// [`Discretisation::RealTime`].
    pub const REALTIME: Resolution = Resolution {
        strips: REALTIME_STRIPS,
        elements: REALTIME_ELEMENTS,
        force_tol: REALTIME_FORCE_TOL,
        elastic: false,
    };
}

/// Strips and elements per strip of the Hertzian ellipse of [`Discretisation::RealTime`]:
/// 600 elements (its KP/EKP patches have 25 x 20, [`Discretisation::Full`] 50 x 50); FASTSIM's
/// forces on it within 1 % of mu N of those on 50 x 50 and its small-creepage forces within
/// 0.2 % of Kalker's linear theory (test `hertz::tests::realtime_grid_fastsim_error`).
pub const REALTIME_HERTZ_GRID: (usize, usize) = (20, 30);

impl Discretisation {
    /// The resolution of its KP and EKP solves.
    pub fn resolution(self) -> Resolution {
        match self {
            Discretisation::Analysis => Resolution::ANALYSIS,
            Discretisation::Full => Resolution::FULL,
            Discretisation::RealTime => Resolution::REALTIME,
        }
    }

    /// Strips and elements per strip of the Hertzian ellipse handed to FASTSIM.
    pub fn hertz_grid(self) -> (usize, usize) {
        match self {
            Discretisation::Analysis | Discretisation::Full => (STRIPS, ELEMENTS),
            Discretisation::RealTime => REALTIME_HERTZ_GRID,
        }
    }
}

/// As [`solve_normal`] with a chosen [`Discretisation`] of the KP-family patches, their search
/// for the approach started from `warm` where given ([`WarmStart`]; Hertz is closed-form).
pub fn solve_normal_with(
    model: NormalModel,
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    discretisation: Discretisation,
    warm: Option<WarmStart>,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    match model {
        NormalModel::Hertz => {
            if check_inputs(sections, normal_force, material)? {
                return Ok(0);
            }
            let (strips, elements) = discretisation.hertz_grid();
            hertz::solve_checked_into(
                sections,
                normal_force,
                material,
                strips,
                elements,
                &mut out[0],
            )?;
            Ok(1)
        }
        NormalModel::Kp => kp::solve_with_epsilon_resolution(
            sections,
            normal_force,
            material,
            kp::EPSILON,
            discretisation.resolution(),
            warm,
            out,
        ),
        NormalModel::Ekp => ekp::solve_with_resolution(
            sections,
            normal_force,
            material,
            discretisation.resolution(),
            warm,
            out,
        ),
    }
}

/// Validates the inputs of every model. `Ok(true)` means "zero force: no contact".
pub(crate) fn check_inputs(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
) -> Result<bool, ContactError> {
    if !normal_force.is_finite() || normal_force < 0.0 {
        return Err(ContactError::InvalidNormalForce(normal_force));
    }
    material.validate()?;
    validate_sections(sections)?;
    Ok(normal_force == 0.0)
}

fn validate_sections(s: &LocalSections) -> Result<(), ContactError> {
    // every test at once without branches (valid sections, the usual case); which one fails
    // by the loop below
    let mut valid = true;
    for k in 0..SECTION_SAMPLES {
        valid &= s.y0[k].is_finite() & s.z_wheel[k].is_finite() & s.z_rail[k].is_finite();
        valid &= s.r_wheel[k].is_finite() & (s.r_wheel[k] > 0.0);
        valid &= !s.r_roller[k].is_nan() & (s.r_roller[k] > 0.0);
    }
    for k in 1..SECTION_SAMPLES {
        valid &= s.y0[k] > s.y0[k - 1];
    }
    if !valid {
        return validate_sections_each(s);
    }
    validate_angles(s)
}

/// [`validate_sections`] sample by sample, the first failing test's error.
#[cold]
#[inline(never)]
fn validate_sections_each(s: &LocalSections) -> Result<(), ContactError> {
    for k in 0..SECTION_SAMPLES {
        if !(s.y0[k].is_finite() && s.z_wheel[k].is_finite() && s.z_rail[k].is_finite()) {
            return Err(ContactError::InvalidSections(
                "y0, z_wheel and z_rail must be finite",
            ));
        }
        if k > 0 && s.y0[k] <= s.y0[k - 1] {
            return Err(ContactError::InvalidSections(
                "y0 must be strictly increasing",
            ));
        }
        if !(s.r_wheel[k].is_finite() && s.r_wheel[k] > 0.0) {
            return Err(ContactError::InvalidSections(
                "r_wheel must be finite and positive",
            ));
        }
        if s.r_roller[k].is_nan() || s.r_roller[k] <= 0.0 {
            return Err(ContactError::InvalidSections(
                "r_roller must be positive (infinite on the rail)",
            ));
        }
    }
    validate_angles(s)
}

/// The tests of [`validate_sections`] after the samples': the extent about O and the angles.
fn validate_angles(s: &LocalSections) -> Result<(), ContactError> {
    if !(s.y0[0] < 0.0 && s.y0[SECTION_SAMPLES - 1] > 0.0) {
        return Err(ContactError::InvalidSections(
            "the sections must extend on both sides of O (y0 = 0)",
        ));
    }
    if !(s.psi.is_finite() && s.psi.abs() < 0.5) {
        return Err(ContactError::InvalidSections(
            "yaw angle psi must be finite and below 0.5 rad",
        ));
    }
    if !s.contact_angle.is_finite() {
        return Err(ContactError::InvalidSections(
            "contact angle must be finite",
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Interpolation of sampled sections
// ---------------------------------------------------------------------------------------------

/// A sampled function of the lateral coordinate: cubic Hermite interpolation with three-point
/// (non-uniform) finite-difference slopes, and three-point second derivatives interpolated
/// linearly (exact for quadratic sections).
///
/// Lookups remember the last interval found and walk from it, so the nearby evaluations of a
/// solve (Newton steps, neighbouring strips) find their interval in a step or two; the interval
/// is always the one a binary search gives.
#[derive(Clone)]
pub(crate) struct Curve {
    pub y: [f64; SECTION_SAMPLES],
    pub v: [f64; SECTION_SAMPLES],
    pub d1: [f64; SECTION_SAMPLES],
    pub d2: [f64; SECTION_SAMPLES],
    hint: Cell<usize>,
}

impl Curve {
    pub fn new(y: &[f64; SECTION_SAMPLES], v: [f64; SECTION_SAMPLES]) -> Self {
        let mut d1 = [0.0; SECTION_SAMPLES];
        let mut d2 = [0.0; SECTION_SAMPLES];
        derivatives(y, &v, &mut d1, &mut d2);
        Curve {
            y: *y,
            v,
            d1,
            d2,
            hint: Cell::new(SECTION_SAMPLES / 2),
        }
    }

    /// The curve through the values `v` at the same samples, in place: what
    /// [`Curve::new`]`(&self.y, *v)` gives.
    pub fn set_values(&mut self, v: &[f64; SECTION_SAMPLES]) {
        self.v = *v;
        derivatives(&self.y, &self.v, &mut self.d1, &mut self.d2);
    }

    /// Index k with y[k] <= t < y[k+1], clamped to [0, n-2].
    #[inline(always)]
    pub fn index(&self, t: f64) -> usize {
        walk_index(&self.y, &self.hint, t)
    }

    /// Value and first derivative at t (linear extrapolation outside the samples).
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64) {
        self.eval_at(self.index(t), t)
    }

    /// [`Curve::eval`] with the interval k = [`Curve::index`]`(t)` already found (of this curve
    /// or of one sampled at the same y).
    #[inline(always)]
    pub fn eval_at(&self, k: usize, t: f64) -> (f64, f64) {
        let h = self.y[k + 1] - self.y[k];
        let s = (t - self.y[k]) / h;
        self.eval_at_position(k, t, h, s)
    }

    /// [`Curve::eval_at`] with the interval's length h and t's position s in it given.
    #[inline(always)]
    fn eval_at_position(&self, k: usize, t: f64, h: f64, s: f64) -> (f64, f64) {
        if !(0.0..=1.0).contains(&s) {
            let (yk, vk, dk) = if s < 0.0 {
                (self.y[0], self.v[0], self.d1[0])
            } else {
                let m = SECTION_SAMPLES - 1;
                (self.y[m], self.v[m], self.d1[m])
            };
            return (vk + dk * (t - yk), dk);
        }
        let (v0, v1) = (self.v[k], self.v[k + 1]);
        let (m0, m1) = (self.d1[k] * h, self.d1[k + 1] * h);
        // the Hermite cubic v0 h00 + m0 h10 + v1 h01 + m1 h11 in powers of s (Horner)
        let dv = v1 - v0;
        let c2 = 3.0 * dv - 2.0 * m0 - m1;
        let c3 = m0 + m1 - 2.0 * dv;
        let val = v0 + s * (m0 + s * (c2 + s * c3));
        let der = (m0 + s * (2.0 * c2 + 3.0 * s * c3)) / h;
        (val, der)
    }

    /// [`Curve::eval_at`] and `r`'s [`Radii::linear_at`] at t in the interval k (r sampled at
    /// the same y), the interval's position of t found once: the same values as the separate
    /// calls.
    #[inline(always)]
    pub fn eval_with_radius_at(&self, k: usize, t: f64, r: &Radii) -> (f64, f64, f64) {
        let h = self.y[k + 1] - self.y[k];
        let s = (t - self.y[k]) / h;
        let (val, der) = self.eval_at_position(k, t, h, s);
        (val, der, r.linear_at_position(k, s))
    }

    /// [`Curve::eval_with_radius_at`] and [`Curve::second_at`].
    #[inline(always)]
    pub fn eval_second_with_radius_at(&self, k: usize, t: f64, r: &Radii) -> (f64, f64, f64, f64) {
        let h = self.y[k + 1] - self.y[k];
        let s = (t - self.y[k]) / h;
        let (val, der) = self.eval_at_position(k, t, h, s);
        let sc = s.clamp(0.0, 1.0);
        let second = self.d2[k] * (1.0 - sc) + self.d2[k + 1] * sc;
        (val, der, second, r.linear_at_position(k, s))
    }

    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        self.eval(t).0
    }

    /// Second derivative at t (linear interpolation of the sampled three-point values).
    #[inline]
    pub fn second(&self, t: f64) -> f64 {
        self.second_at(self.index(t), t)
    }

    /// [`Curve::second`] with the interval k = [`Curve::index`]`(t)` already found.
    #[inline]
    pub fn second_at(&self, k: usize, t: f64) -> f64 {
        let s = ((t - self.y[k]) / (self.y[k + 1] - self.y[k])).clamp(0.0, 1.0);
        self.d2[k] * (1.0 - s) + self.d2[k + 1] * s
    }

    /// Where the curve crosses `level` between `a` (value below it) and `b` (value at or above
    /// it): regula falsi (Illinois) on the cubic interpolant.
    pub fn crossing(&self, mut a: f64, mut b: f64, level: f64) -> f64 {
        let mut fa = self.value(a) - level;
        let mut fb = self.value(b) - level;
        if fa >= 0.0 {
            return a;
        }
        if fb < 0.0 {
            return b;
        }
        let mut side = 0i8;
        for _ in 0..40 {
            let c = (a * fb - b * fa) / (fb - fa);
            let fc = self.value(c) - level;
            if fc.abs() < 1e-16 || (b - a).abs() < 1e-13 {
                return c;
            }
            if (fc < 0.0) == (fa < 0.0) {
                a = c;
                fa = fc;
                if side == -1 {
                    fb *= 0.5;
                }
                side = -1;
            } else {
                b = c;
                fb = fc;
                if side == 1 {
                    fa *= 0.5;
                }
                side = 1;
            }
        }
        0.5 * (a + b)
    }
}

/// Index k with `y[k] <= t < y[k+1]`, clamped to [0, n-2], walked from the last one found
/// (`hint`, updated): the interval a binary search gives.
#[inline(always)]
fn walk_index(y: &[f64; SECTION_SAMPLES], hint: &Cell<usize>, t: f64) -> usize {
    const LAST: usize = SECTION_SAMPLES - 2;
    const MAX_WALK: usize = 6;
    let mut k = hint.get();
    // the last interval again, or its neighbour (a NaN fails every test and walks)
    if k <= LAST {
        if y[k] <= t {
            if t < y[k + 1] {
                return k;
            }
            if k == LAST || k + 1 == LAST || t < y[k + 2] {
                // t >= y[LAST + 1] clamps to the last interval
                let up = (k + 1).min(LAST);
                hint.set(up);
                return up;
            }
        } else if t < y[k] && (k <= 1 || y[k - 1] <= t) {
            // t < y[0] clamps to the first interval
            let down = k.saturating_sub(1);
            hint.set(down);
            return down;
        }
    }
    let mut steps = 0;
    loop {
        if k > 0 && (y[k] > t || t.is_nan()) {
            k -= 1;
        } else if k < LAST && y[k + 1] <= t {
            k += 1;
        } else {
            break;
        }
        steps += 1;
        if steps > MAX_WALK {
            k = search_index(y, t);
            break;
        }
    }
    hint.set(k);
    k
}

/// [`walk_index`] by a binary search (far from the last interval).
#[cold]
#[inline(never)]
fn search_index(y: &[f64; SECTION_SAMPLES], t: f64) -> usize {
    y.partition_point(|&yy| yy <= t)
        .saturating_sub(1)
        .min(SECTION_SAMPLES - 2)
}

/// A sampled radius of the lateral coordinate (R_cw, R_cr), interpolated linearly, with the
/// interval search of [`Curve`].
#[derive(Clone)]
pub(crate) struct Radii {
    pub y: [f64; SECTION_SAMPLES],
    pub v: [f64; SECTION_SAMPLES],
    hint: Cell<usize>,
}

impl Radii {
    pub fn new(y: &[f64; SECTION_SAMPLES], v: [f64; SECTION_SAMPLES]) -> Self {
        Radii {
            y: *y,
            v,
            hint: Cell::new(SECTION_SAMPLES / 2),
        }
    }

    /// Index k with y[k] <= t < y[k+1], clamped to [0, n-2] (as [`Curve::index`]).
    #[inline(always)]
    pub fn index(&self, t: f64) -> usize {
        walk_index(&self.y, &self.hint, t)
    }

    /// Linear interpolation.
    #[inline]
    pub fn linear(&self, t: f64) -> f64 {
        self.linear_at(self.index(t), t)
    }

    /// [`Radii::linear`] with the interval k = [`Radii::index`]`(t)` already found (of these
    /// radii or of a curve sampled at the same y).
    #[inline]
    pub fn linear_at(&self, k: usize, t: f64) -> f64 {
        self.linear_at_position(k, (t - self.y[k]) / (self.y[k + 1] - self.y[k]))
    }

    /// [`Radii::linear_at`] with t's position s in the interval k given (unclamped).
    #[inline(always)]
    fn linear_at_position(&self, k: usize, s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        self.v[k] * (1.0 - s) + self.v[k + 1] * s
    }
}

/// The three-point slopes and second derivatives of [`Curve`] for the values v at the samples y.
fn derivatives(
    y: &[f64; SECTION_SAMPLES],
    v: &[f64; SECTION_SAMPLES],
    d1: &mut [f64; SECTION_SAMPLES],
    d2: &mut [f64; SECTION_SAMPLES],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::isa::has_avx2() {
        // SAFETY: the processor has AVX2 (checked just above).
        return unsafe { derivatives_avx2(y, v, d1, d2) };
    }
    derivatives_on_lanes(y, v, d1, d2)
}

/// [`derivatives`] compiled for AVX2 (its slopes four lanes wide); the same operations, so the
/// same results.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn derivatives_avx2(
    y: &[f64; SECTION_SAMPLES],
    v: &[f64; SECTION_SAMPLES],
    d1: &mut [f64; SECTION_SAMPLES],
    d2: &mut [f64; SECTION_SAMPLES],
) {
    derivatives_on_lanes(y, v, d1, d2)
}

#[inline(always)]
fn derivatives_on_lanes(
    y: &[f64; SECTION_SAMPLES],
    v: &[f64; SECTION_SAMPLES],
    d1: &mut [f64; SECTION_SAMPLES],
    d2: &mut [f64; SECTION_SAMPLES],
) {
    let n = SECTION_SAMPLES;
    for k in 1..n - 1 {
        let h0 = y[k] - y[k - 1];
        let h1 = y[k + 1] - y[k];
        let s0 = (v[k] - v[k - 1]) / h0;
        let s1 = (v[k + 1] - v[k]) / h1;
        d1[k] = (s0 * h1 + s1 * h0) / (h0 + h1);
        d2[k] = 2.0 * (s1 - s0) / (h0 + h1);
    }
    // At a profile's end (a neighbour at the geometry's far sentinel) the central difference
    // would take the cliff to the sentinel for a slope, and the cubic on the last defined
    // interval would overshoot by a fraction of that cliff (centimetres below the surface): the
    // slope there is the one-sided difference on the defined side (first order) and the second
    // derivative the defined neighbour's, as at the array's ends; a sample with no defined
    // neighbour gets neither.
    let end = |k: usize| v[k] >= PROFILE_END;
    // nothing to mend where no sample lies beyond a profile (tested without branches)
    let beyond = v.iter().fold(false, |b, &x| b | (x >= PROFILE_END));
    if beyond {
        for k in 1..n - 1 {
            if end(k) {
                continue;
            }
            match (end(k - 1), end(k + 1)) {
                (true, false) => {
                    d1[k] = (v[k + 1] - v[k]) / (y[k + 1] - y[k]);
                    d2[k] = if k + 2 < n && !end(k + 2) {
                        d2[k + 1]
                    } else {
                        0.0
                    };
                }
                (false, true) => {
                    d1[k] = (v[k] - v[k - 1]) / (y[k] - y[k - 1]);
                    d2[k] = if k >= 2 && !end(k - 2) {
                        d2[k - 1]
                    } else {
                        0.0
                    };
                }
                (true, true) => {
                    d1[k] = 0.0;
                    d2[k] = 0.0;
                }
                (false, false) => {}
            }
        }
    }
    // the array's ends, after the interior (their second derivatives are the neighbours')
    let (a, b) = (0, n - 1);
    d1[a] = if end(a + 1) {
        0.0
    } else {
        (v[a + 1] - v[a]) / (y[a + 1] - y[a])
    };
    d1[b] = if end(b - 1) {
        0.0
    } else {
        (v[b] - v[b - 1]) / (y[b] - y[b - 1])
    };
    d2[a] = if end(a + 1) { 0.0 } else { d2[a + 1] };
    d2[b] = if end(b - 1) { 0.0 } else { d2[b - 1] };
}

/// `a.max(b)` for a `b` that is neither NaN nor zero, by one comparison: b where a is NaN, as
/// `f64::max`, and no tie between zeros of two signs.
#[inline(always)]
pub(crate) fn max_nonzero(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// Section samples at or above this height lie beyond a profile (the geometry's far sentinel,
/// [`crate::geometry::FAR`], 1 m): no contact can reach them.
pub(crate) const PROFILE_END: f64 = 0.1;

/// Rolling radius at a lateral position as stored in the sections (R_cw or R_cr); an infinite
/// radius (rail) stays infinite.
#[inline]
pub(crate) fn radius_at(c: &Radii, rail: bool, t: f64) -> f64 {
    if rail { f64::INFINITY } else { c.linear(t) }
}

// ---------------------------------------------------------------------------------------------
// Strip discretisation and the half-space relation of the KP family
// ---------------------------------------------------------------------------------------------

/// One patch of the KP family in strips: strip `i` at `y[i]` spans `[x_trail[i], x_lead[i]]`,
/// centre `xc = (x_lead + x_trail)/2`, half-length `h`; the pressure per unit p0 is
/// `amp[i] * sqrt(h^2 - (x - xc)^2)` ((3.11), (3.13)). The first `n` strips are in use
/// ([`STRIPS`] by default, fewer for [`Discretisation::RealTime`]).
#[derive(Clone, Copy)]
pub(crate) struct StripSet {
    pub n: usize,
    /// Elements per strip (even, 2..=[`ELEMENTS`]).
    pub m: usize,
    pub y: [f64; STRIPS],
    pub dy: f64,
    pub x_lead: [f64; STRIPS],
    pub x_trail: [f64; STRIPS],
    pub amp: [f64; STRIPS],
    /// Reference point of the patch (initial point of contact of its interval), m.
    pub x_ref: f64,
    pub y_ref: f64,
    /// Approach of the bodies at the reference point, m: delta minus the undeformed gap there.
    pub delta_local: f64,
    /// Unit pressure at the reference point (1 without the EKP corrections).
    pub p_ref: f64,
}

impl StripSet {
    pub const EMPTY: StripSet = StripSet {
        n: STRIPS,
        m: ELEMENTS,
        y: [0.0; STRIPS],
        dy: 0.0,
        x_lead: [0.0; STRIPS],
        x_trail: [0.0; STRIPS],
        amp: [0.0; STRIPS],
        x_ref: 0.0,
        y_ref: 0.0,
        delta_local: 0.0,
        p_ref: 1.0,
    };

    /// Strip centres for the interval [ya, yb] (`grid.strips` equal strips, clamped to
    /// 2..=STRIPS, of `grid.elements` elements, rounded down to even and clamped to
    /// 2..=ELEMENTS).
    pub fn place(&mut self, ya: f64, yb: f64, grid: Resolution) {
        let n = grid.strips.clamp(2, STRIPS);
        self.n = n;
        self.m = (grid.elements & !1).clamp(2, ELEMENTS);
        self.dy = (yb - ya) / n as f64;
        for i in 0..n {
            self.y[i] = ya + (i as f64 + 0.5) * self.dy;
        }
        for i in n..STRIPS {
            self.y[i] = 0.0;
            self.x_lead[i] = 0.0;
            self.x_trail[i] = 0.0;
            self.amp[i] = 0.0;
        }
    }

    /// `(I_N, I_delta)`: the integral of the unit pressure over the patch and its integral
    /// weighted by 1/r about the reference point, over the element grid with the pressure
    /// constant on each element (section 3.4.2). The 1/r singularity is subtracted: with
    /// `c = p_ref`, `sum (p - c) dA / r` by the midpoint rule plus `c` times the exact integral
    /// of 1/r over each strip's rectangle, so the result varies smoothly with the patch.
    pub fn integrals(&self) -> (f64, f64) {
        #[cfg(target_arch = "x86_64")]
        if crate::isa::has_avx2() {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.integrals_avx2() };
        }
        self.integrals_on_lanes()
    }

    /// [`StripSet::integrals`] compiled for AVX2 (its element map four lanes wide); the same
    /// operations in the same order, so the same results.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn integrals_avx2(&self) -> (f64, f64) {
        self.integrals_on_lanes()
    }

    #[inline(always)]
    fn integrals_on_lanes(&self) -> (f64, f64) {
        // the real-time strips' element count as a constant, so their loops unroll (the same
        // operations)
        if self.m == REALTIME_ELEMENTS {
            self.integrals_of(REALTIME_ELEMENTS)
        } else {
            self.integrals_of(self.m)
        }
    }

    /// [`StripSet::integrals`] with m = `self.m` elements per strip.
    #[inline(always)]
    fn integrals_of(&self, m: usize) -> (f64, f64) {
        let mut i_n = 0.0;
        let mut i_d = 0.0;
        let dy = self.dy;
        let c = self.p_ref;
        let (shape, shape_sum) = element_shape(m);
        let mut q = [0.0; ELEMENTS];
        for i in 0..self.n {
            let len = self.x_lead[i] - self.x_trail[i];
            if len <= 0.0 || self.amp[i] <= 0.0 {
                continue;
            }
            let dx = len / m as f64;
            let ry = self.y[i] - self.y_ref;
            let ry2 = ry * ry;
            // element pressure amp sqrt(h^2 - u^2) = amp dx shape[j]
            let a = self.amp[i] * dx;
            // (p - c) / r per element: a branch-free map, so the square roots and divisions
            // run on vector lanes
            for j in 0..m {
                let rx = (self.x_trail[i] + ELEMENT_CENTRES[j] * dx) - self.x_ref;
                let r2 = rx * rx + ry2;
                let v = (a * shape[j] - c) / r2.sqrt();
                q[j] = if r2 > 0.0 { v } else { 0.0 };
            }
            // summed in two lanes (even and odd elements)
            let mut sd = [0.0; 2];
            for jj in 0..m / 2 {
                sd[0] += q[2 * jj];
                sd[1] += q[2 * jj + 1];
            }
            let sn = a * shape_sum;
            i_n += sn * dx * dy;
            i_d += (sd[0] + sd[1]) * dx * dy;
            if c != 0.0 {
                i_d += c * rect_inverse_r(
                    self.x_trail[i] - self.x_ref,
                    self.x_lead[i] - self.x_ref,
                    ry - 0.5 * dy,
                    ry + 0.5 * dy,
                );
            }
        }
        (i_n, i_d)
    }

    /// The 1/r integral about (x, y) of strip i's semi-elliptic pressure of peak 1,
    /// `sqrt(1 - t^2)` over `x = x_c + t l/2`: the element sum, an element within 1.5 strip
    /// widths and 2.5 element lengths of the point by the exact integral of 1/r over its
    /// rectangle (so (x, y) may lie on the strip), any other by its centre.
    pub fn strip_integral_at(&self, i: usize, x: f64, y: f64) -> f64 {
        let len = self.x_lead[i] - self.x_trail[i];
        if len <= 0.0 {
            return 0.0;
        }
        let m = self.m;
        let (shape, _) = element_shape(m);
        let dx = len / m as f64;
        let dy = self.dy;
        let ry = self.y[i] - y;
        let near_y = ry.abs() < 1.5 * dy;
        let mut sum = 0.0;
        for (j, sh) in shape.iter().enumerate().take(m) {
            let rx = (self.x_trail[i] + (j as f64 + 0.5) * dx) - x;
            let w = if near_y && rx.abs() < 2.5 * dx {
                rect_inverse_r(rx - 0.5 * dx, rx + 0.5 * dx, ry - 0.5 * dy, ry + 0.5 * dy)
            } else {
                dx * dy / (rx * rx + ry * ry).sqrt()
            };
            sum += sh * w;
        }
        // element_shape is sqrt(t (m - t)) = (m / 2) sqrt(1 - tau^2)
        sum * 2.0 / m as f64
    }

    /// The 1/r integral of the unit pressure about any point (x, y), on or off the patch:
    /// strip i's pressure peaks at `amp[i] l_i / 2` ([`StripSet::strip_integral_at`]). For a
    /// point well outside the patch [`StripSet::influence_at`] gives it on 10 nodes per strip
    /// (the real-time path's patches pressing on each other); [`StripSet::integrals`] gives it
    /// at the reference point with the singularity subtracted.
    pub fn displacement_integral_at(&self, x: f64, y: f64) -> f64 {
        (0..self.n)
            .filter(|&i| self.amp[i] > 0.0)
            .map(|i| {
                let half = 0.5 * (self.x_lead[i] - self.x_trail[i]);
                self.amp[i] * half * self.strip_integral_at(i, x, y)
            })
            .sum()
    }

    /// The integral of the unit pressure weighted by 1/r about the point (x, y) of another
    /// patch (outside this one): with `2 (1 - nu^2) / (pi E)` times p0 the approach this
    /// patch's pressure gives there. Along each strip the pressure is semi-elliptic,
    /// `amp (l/2)^2 sqrt(1 - t^2)` over `x = x_c + t l/2`, so the strip's integral is
    /// Gauss-Chebyshev's of the second kind on [`INFLUENCE_NODES`] nodes (exact where 1/r
    /// along the strip is a polynomial of degree up to 2 K - 1; the point lies outside the
    /// patch, where 1/r is smooth), r floored at half an element's diagonal.
    pub fn influence_at(&self, rule: &InfluenceRule, x: f64, y: f64) -> f64 {
        const K: usize = INFLUENCE_NODES;
        let (t, w) = (&rule.t, &rule.w);
        let mut sum = 0.0;
        for i in 0..self.n {
            let len = self.x_lead[i] - self.x_trail[i];
            if len <= 0.0 || self.amp[i] <= 0.0 {
                continue;
            }
            let half = 0.5 * len;
            let xc = self.x_trail[i] + half - x;
            let ry = self.y[i] - y;
            let ry2 = ry * ry;
            let dx = len / self.m as f64;
            let floor2 = 0.25 * (dx * dx + self.dy * self.dy);
            let mut s = 0.0;
            for k in 0..K {
                let rx = xc + half * t[k];
                s += w[k] / max_nonzero(rx * rx + ry2, floor2).sqrt();
            }
            sum += self.amp[i] * half * half * s;
        }
        sum * self.dy
    }

    /// Writes the strips and the pressure `p0 * amp * sqrt(...)` into `patch` and fills its
    /// derived fields. Returns the force carried.
    pub fn write_patch(&self, p0: f64, penetration: f64, patch: &mut Patch) -> f64 {
        // the real-time strips' element count as a constant (the same operations)
        if self.m == REALTIME_ELEMENTS {
            self.write_patch_of(REALTIME_ELEMENTS, p0, penetration, patch)
        } else {
            self.write_patch_of(self.m, p0, penetration, patch)
        }
    }

    /// [`StripSet::write_patch`] with m = `self.m` elements per strip.
    #[inline(always)]
    fn write_patch_of(&self, m: usize, p0: f64, penetration: f64, patch: &mut Patch) -> f64 {
        patch.n_strips = self.n;
        patch.n_elements = m;
        patch.dy = self.dy;
        patch.y = self.y;
        patch.x_lead = self.x_lead;
        patch.x_trail = self.x_trail;
        let (shape, _) = element_shape(m);
        for i in 0..STRIPS {
            let len = self.x_lead[i] - self.x_trail[i];
            let row = &mut patch.p[i];
            if i >= self.n || len <= 0.0 || self.amp[i] <= 0.0 {
                *row = [0.0; ELEMENTS];
                continue;
            }
            let dx = len / m as f64;
            let a = p0 * self.amp[i] * dx;
            for j in 0..m {
                row[j] = a * shape[j];
            }
            row[m..].fill(0.0);
        }
        patch.penetration = penetration;
        finish_patch(patch);
        patch.normal_force
    }
}

/// `shape[j] = sqrt((j + 1/2) (m - j - 1/2))` for `j < m`: the semi-ellipse `sqrt(h^2 - u^2)` of
/// a strip of half-length h at the centres of its m elements, in units of the element length
/// `2 h / m`; and its sum.
#[inline(always)]
fn element_shape(m: usize) -> ([f64; ELEMENTS], f64) {
    const { assert!(ELEMENTS.is_multiple_of(2), "the integrals run two lanes") };
    let mut shape = [0.0; ELEMENTS];
    let mut sum = 0.0;
    for (j, s) in shape.iter_mut().enumerate().take(m) {
        let t = j as f64 + 0.5;
        *s = (t * (m as f64 - t)).sqrt();
        sum += *s;
    }
    (shape, sum)
}

/// Exact integral of 1/sqrt(x^2 + y^2) over the rectangle [x1, x2] x [y1, y2] (x1 < x2,
/// y1 < y2). With the antiderivative `x asinh(y/|x|) + y asinh(x/|y|)` the four corners pair up
/// into differences of asinh along each edge,
/// `[x (asinh(y2/|x|) - asinh(y1/|x|))]_x1^x2 + [y (asinh(x2/|y|) - asinh(x1/|y|))]_y1^y2`,
/// and each difference is one logarithm ([`asinh_difference`]): four instead of eight.
fn rect_inverse_r(x1: f64, x2: f64, y1: f64, y2: f64) -> f64 {
    let r11 = (x1 * x1 + y1 * y1).sqrt();
    let r12 = (x1 * x1 + y2 * y2).sqrt();
    let r21 = (x2 * x2 + y1 * y1).sqrt();
    let r22 = (x2 * x2 + y2 * y2).sqrt();
    x2 * asinh_difference(y1, y2, x2.abs(), r21, r22)
        - x1 * asinh_difference(y1, y2, x1.abs(), r11, r12)
        + y2 * asinh_difference(x1, x2, y2.abs(), r12, r22)
        - y1 * asinh_difference(x1, x2, y1.abs(), r11, r21)
}

/// `asinh(b/u) - asinh(a/u)` for a < b, u = |c| >= 0, with `ra = sqrt(u^2 + a^2)`,
/// `rb = sqrt(u^2 + b^2)`; 0 for u = 0 (where its factor in [`rect_inverse_r`] is 0). One
/// logarithm, without cancellation: `asinh(t/u) = ln((t + r)/u)`; on one side of 0 (reflected
/// to a >= 0, asinh being odd) the ratio `(b + rb)/(a + ra)` is `1 + (b - a)(1 + (a + b)/(ra +
/// rb))/(a + ra)`; across 0 the difference is the sum `ln((b + rb)/u) + ln((|a| + ra)/u)`, the
/// logarithm of the product `(1 + s_b)(1 + s_a)` with `s_t = (t + t^2/(r + u))/u`; both by
/// `ln_1p`.
#[inline]
fn asinh_difference(a: f64, b: f64, u: f64, ra: f64, rb: f64) -> f64 {
    if u == 0.0 {
        return 0.0;
    }
    if a < 0.0 && b > 0.0 {
        // (t + r)/u = 1 + s with s = (t + t^2/(r + u))/u, for t = b and t = |a|
        let sb = (b + b * b / (rb + u)) / u;
        let sa = (a * a / (ra + u) - a) / u;
        return (sa + sb + sa * sb).ln_1p();
    }
    // reflected to 0 <= lo < hi
    let (lo, hi, r_lo, r_hi) = if a >= 0.0 {
        (a, b, ra, rb)
    } else {
        (-b, -a, rb, ra)
    };
    ((hi - lo) * (1.0 + (lo + hi) / (r_lo + r_hi)) / (lo + r_lo)).ln_1p()
}

/// The KP relation between the approach at the reference point and p0 (Kik and Piotrowski, the
/// method the thesis cites for p0 under (3.11)): the sum of both bodies' elastic half-space
/// displacements at the reference point equals the local approach,
/// `delta_local = 2 (1 - nu^2) / (pi E) * p0 * I_delta`, so
/// `p0 = pi E delta_local / (2 (1 - nu^2) I_delta)`.
pub(crate) fn kp_p0(material: &Material, delta_local: f64, i_delta: f64) -> f64 {
    if i_delta <= 0.0 || delta_local <= 0.0 {
        return 0.0;
    }
    let nu = material.poisson_ratio;
    PI * material.youngs_modulus * delta_local / (2.0 * (1.0 - nu * nu) * i_delta)
}

/// Area, largest pressure, normal force (the integral of p), centroid and equivalent-ellipse
/// semi-axes of a filled patch. The equivalent ellipse has the patch's area and the ratio of
/// semi-axes a/b of its largest strip length to its width.
pub(crate) fn finish_patch(patch: &mut Patch) {
    // the real-time strips' element count as a constant (the same operations)
    let ne = patch.elements();
    if ne == REALTIME_ELEMENTS {
        finish_patch_of(patch, REALTIME_ELEMENTS)
    } else {
        finish_patch_of(patch, ne)
    }
}

/// [`finish_patch`] with ne = `patch.elements()` elements per strip.
#[inline(always)]
fn finish_patch_of(patch: &mut Patch, ne: usize) {
    let mut area = 0.0;
    let mut force = 0.0;
    let mut p_max: f64 = 0.0;
    let mut cx = 0.0;
    let mut cy = 0.0;
    let mut l_max: f64 = 0.0;
    let mut y_lo = f64::INFINITY;
    let mut y_hi = f64::NEG_INFINITY;
    for i in 0..patch.n_strips.min(STRIPS) {
        let len = patch.x_lead[i] - patch.x_trail[i];
        if len <= 0.0 {
            continue;
        }
        let da = len * patch.dy;
        area += da;
        cx += da * 0.5 * (patch.x_lead[i] + patch.x_trail[i]);
        cy += da * patch.y[i];
        l_max = l_max.max(len);
        y_lo = y_lo.min(patch.y[i] - 0.5 * patch.dy);
        y_hi = y_hi.max(patch.y[i] + 0.5 * patch.dy);
        let de = da / ne as f64;
        let mut s = 0.0;
        for &p in patch.p[i][..ne].iter() {
            s += p;
            // p_max.max(p) (p_max is never NaN; a NaN p leaves it), one comparison
            if p > p_max {
                p_max = p;
            }
        }
        force += s * de;
    }
    patch.area = area;
    patch.normal_force = force;
    patch.p_max = p_max;
    if area > 0.0 {
        patch.centre = (cx / area, cy / area);
        let width = y_hi - y_lo;
        let ratio = l_max / width;
        patch.a = (area * ratio / PI).sqrt();
        patch.b = (area / (ratio * PI)).sqrt();
    } else {
        patch.centre = (0.0, 0.0);
        patch.a = 0.0;
        patch.b = 0.0;
    }
}

/// Scales the element pressures of `patches` by `factor` (the last step that makes the pressure
/// integrate exactly to the given normal force; finite). Only the strips and elements in use:
/// [`StripSet::write_patch`] leaves the others 0.
pub(crate) fn scale_pressure(patches: &mut [Patch], factor: f64) {
    for patch in patches.iter_mut() {
        let ne = patch.elements();
        for row in patch.p.iter_mut().take(patch.n_strips.min(STRIPS)) {
            for p in row[..ne].iter_mut() {
                *p *= factor;
            }
        }
        patch.normal_force *= factor;
        patch.p_max *= factor;
    }
}

/// The approach and normal load of an earlier solve of the same contact point: the start of the
/// search of the next one ([`search_penetration`]). The plants keep it per wheel and contact
/// point from one evaluation of the contact core to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WarmStart {
    /// Approach delta of the earlier solve, m.
    pub penetration: f64,
    /// The normal load it carried, N.
    pub normal_force: f64,
}

/// The approach carrying `target`: from `warm` by [`continue_penetration`] where it converges,
/// otherwise (and without a warm start) by [`find_penetration`] from the guess `delta_guess`
/// gives (computed only then). Returns the last delta evaluated, at which `force` was last
/// called.
pub(crate) fn search_penetration<F, G>(
    target: f64,
    delta_guess: G,
    warm: Option<WarmStart>,
    rel_tol: f64,
    mut force: F,
) -> Result<f64, ContactError>
where
    F: FnMut(f64) -> Result<f64, ContactError>,
    G: FnOnce() -> f64,
{
    if let Some(w) = warm
        && let Some(delta) = continue_penetration(target, w, rel_tol, &mut force)
    {
        return Ok(delta);
    }
    find_penetration(target, delta_guess(), rel_tol, force)
}

impl WarmStart {
    /// The earlier approach scaled to the load `n` by the power law N ~ delta^{3/2}, where the
    /// pair is usable (finite, positive).
    pub(crate) fn predict(self, n: f64) -> Option<f64> {
        let d = self.penetration * (n / self.normal_force).powf(2.0 / 3.0);
        (d.is_finite() && d > 0.0).then_some(d)
    }
}

/// Continues the root of an earlier solve (a warm start): from the earlier approach scaled to
/// the new load by the power law (N ~ delta^{3/2}), at most [`WARM_EVALS`] secant steps on
/// (ln delta, ln N), the first with exponent 3/2, the next with the exponent measured between
/// the last two points. `None` (the caller then runs the cold search) where the warm start is
/// not a finite positive pair, a step would change delta by more than [`WARM_RATIO`], the
/// measured exponent leaves [1, 3] (the force is not near the power law there: a width case
/// switching, a patch appearing), a force cannot be evaluated, or the budget is spent.
///
/// Where the force has more than one root (the EKP's, whose width case switches with the
/// approach) the cold search returns the smallest; the continuation keeps the root it starts
/// next to, so a plant follows its contact through such a fold instead of jumping between the
/// roots from one evaluation to the next. Returns the last delta evaluated.
pub(crate) fn continue_penetration<F>(
    target: f64,
    warm: WarmStart,
    rel_tol: f64,
    force: &mut F,
) -> Option<f64>
where
    F: FnMut(f64) -> Result<f64, ContactError>,
{
    let WarmStart {
        penetration,
        normal_force,
    } = warm;
    if !(penetration.is_finite()
        && penetration > 0.0
        && normal_force.is_finite()
        && normal_force > 0.0
        && target.is_finite()
        && target > 0.0)
    {
        return None;
    }
    let converged = |n: f64| n > 0.0 && ((n / target) - 1.0).abs() < rel_tol;
    let scale = (target / normal_force).powf(2.0 / 3.0);
    if !(1.0 / WARM_RATIO..=WARM_RATIO).contains(&scale) {
        return None;
    }
    let mut d = warm.predict(target)?;
    let mut exponent = 1.5;
    let mut prev: Option<(f64, f64)> = None;
    for _ in 0..WARM_EVALS {
        if !(d > 0.0 && d <= DELTA_MAX) {
            return None;
        }
        let n = force(d).ok()?;
        if converged(n) {
            return Some(d);
        }
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        if let Some((d0, n0)) = prev {
            exponent = (n / n0).ln() / (d / d0).ln();
            if !(1.0..=3.0).contains(&exponent) {
                return None;
            }
        }
        let ratio = (target / n).powf(1.0 / exponent);
        if !(1.0 / WARM_RATIO..=WARM_RATIO).contains(&ratio) {
            return None;
        }
        prev = Some((d, n));
        d *= ratio;
    }
    None
}

/// Finds the penetration delta at which `force(delta)` equals `target` (> 0).
///
/// `force` need not be monotone (the EKP's corrections switch on and off with the approach, and
/// its force can drop as delta grows), so the answer is defined as the smallest penetration
/// carrying `target` (the bodies loaded from contact), to the resolution of the upward march:
/// the march starts at [`FIRST`] times the guess when the force there lies below the target and
/// within reach of it (no more than 1/[`START`] below the power-law (N ~ delta^{3/2}) prediction
/// of the root); otherwise it starts at [`START`] times that prediction, or, where the force at
/// the first point already reaches the target, at [`START_CLOSE`] times it when that force is
/// below [`CLOSE_ABOVE`] times the target and at [`START_ABOVE`] times it when more (halving
/// while the force still reaches it). It marches up with steps of at most [`STEP`], each aimed at the
/// root by the power law fitted through the last two points below the target (exponent 3/2
/// until there are two), until the force reaches the target; the first crossing is then refined
/// by a safeguarded secant on (ln delta, ln N) with bisection, keeping a lower end below and an
/// upper end at or above the target. A crossing narrower than one march step may be stepped
/// over. At an upward jump of the force across the target the upper side is returned (scaled
/// afterwards). Returns the last delta evaluated, at which `force` was last called.
pub(crate) fn find_penetration<F>(
    target: f64,
    delta_guess: f64,
    rel_tol: f64,
    mut force: F,
) -> Result<f64, ContactError>
where
    F: FnMut(f64) -> Result<f64, ContactError>,
{
    let ln_t = target.ln();
    let mut evals = 0usize;
    let mut eval = |d: f64, evals: &mut usize| -> Result<f64, ContactError> {
        if !(d.is_finite() && d > 0.0 && d <= DELTA_MAX) || *evals >= MAX_EVAL {
            return Err(ContactError::NoConvergence(target));
        }
        *evals += 1;
        force(d)
    };
    let converged = |n: f64| n > 0.0 && ((n / target) - 1.0).abs() < rel_tol;
    let guess = if delta_guess.is_finite() && delta_guess > 0.0 {
        delta_guess.min(DELTA_MAX)
    } else {
        1e-4
    };
    // the first point, just below the guess
    let d1 = FIRST * guess;
    let n1 = eval(d1, &mut evals)?;
    if converged(n1) {
        return Ok(d1);
    }
    // predicted root from it
    let predicted = if n1 > 0.0 {
        d1 * (target / n1).powf(2.0 / 3.0).clamp(0.05, 20.0)
    } else {
        d1 * 4.0
    };
    let (mut lo, mut n_lo) = if n1 < target && d1 >= START * predicted {
        (d1, n1)
    } else {
        // a start below the target
        let start = if n1 >= CLOSE_ABOVE * target {
            START_ABOVE
        } else if n1 >= target {
            START_CLOSE
        } else {
            START
        };
        let mut d = (start * predicted).min(DELTA_MAX);
        let mut n = eval(d, &mut evals)?;
        while n >= target {
            d *= 0.5;
            n = eval(d, &mut evals)?;
        }
        (d, n)
    };
    // march up to the first point carrying the target; the previous point below the target
    // gives the local exponent of the power law
    let mut prev: Option<(f64, f64)> = None;
    let (mut hi, mut n_hi);
    loop {
        let ratio = if n_lo > 0.0 {
            let exponent = match prev {
                Some((d0, n0)) if n0 > 0.0 => {
                    let m = (n_lo / n0).ln() / (lo / d0).ln();
                    if m.is_finite() {
                        m.clamp(0.5, 4.0)
                    } else {
                        1.5
                    }
                }
                _ => 1.5,
            };
            (target / n_lo).powf(1.0 / exponent)
        } else {
            4.0
        };
        let next = (lo * ratio.clamp(1.0 + 1e-3, STEP)).min(DELTA_MAX);
        let n_next = eval(next, &mut evals)?;
        if converged(n_next) {
            return Ok(next);
        }
        if n_next >= target {
            (hi, n_hi) = (next, n_next);
            break;
        }
        if next >= DELTA_MAX {
            return Err(ContactError::NoConvergence(target));
        }
        prev = Some((lo, n_lo));
        (lo, n_lo) = (next, n_next);
    }
    // refine the crossing in [lo, hi]
    let mut last = hi;
    let mut slow = 0u32;
    let mut prev_width = f64::INFINITY;
    loop {
        let (l, h) = (lo.ln(), hi.ln());
        if h - l < 1e-6 {
            // closed on a jump: the upper side, scaled afterwards
            if last != hi {
                eval(hi, &mut evals)?;
            }
            return Ok(hi);
        }
        let mut x = if n_lo > 0.0 {
            l + (ln_t - n_lo.ln()) * (h - l) / (n_hi.ln() - n_lo.ln())
        } else {
            0.5 * (l + h)
        };
        // every other step bisects while the bracket does not shrink tenfold, so a jump is
        // closed in bounded time
        if (h - l) > 0.1 * prev_width {
            slow += 1;
        }
        prev_width = h - l;
        if slow.is_multiple_of(2) && slow > 0 || !(x.is_finite() && x > l && x < h) {
            x = 0.5 * (l + h);
        }
        let dx = x.exp();
        if evals + 2 >= MAX_EVAL && hi / lo - 1.0 < 1e-3 {
            // budget nearly spent: accept the upper side of a tight bracket
            if last != hi {
                eval(hi, &mut evals)?;
            }
            return Ok(hi);
        }
        let nx = eval(dx, &mut evals)?;
        last = dx;
        if converged(nx) {
            return Ok(dx);
        }
        if nx < target {
            (lo, n_lo) = (dx, nx);
        } else {
            (hi, n_hi) = (dx, nx);
        }
    }
}

/// First evaluation of [`find_penetration`], as a fraction of the guess: with a guess near the
/// root the force there lies below the target and one step of the march reaches it.
const FIRST: f64 = 0.9;
/// Lowest start of the march of [`find_penetration`], as a fraction of the predicted root.
const START: f64 = 0.85;
/// Start of the march of [`find_penetration`] where the force at the first point is
/// [`CLOSE_ABOVE`] times the target or more (the guess too deep: the sections are far from Hertzian,
/// or a second patch shares the load), as a fraction of the predicted root.
///
/// History: 0.7, then 0.75 (4.32 -> 4.13 evaluations per real-time solve on the 208 cases of
/// `find_penetration_finds_the_smallest_root_on_s1002_uic60`), now 0.85 with [`START_CLOSE`]:
/// 3.69, no root missed there at 0.75, 0.8, 0.85 or 0.9. On the 98 892 points of the shipped
/// rig's roller and rail tables (dy -8.5..8.5 mm, yaw -50..50 mrad, 40 / 80 / 120 kN, both
/// wheels; measured on 25 x 30 elements) 0.85 with [`START_CLOSE`] returns 0.75's root within 1e-3 at all
/// but 92: 60 deeper roots (by up to 10 %), 32 shallower ones (where 0.75 had missed the
/// smallest), all where the force has more than one root. The benchmark's dy 5 mm / 25 mrad
/// right wheel (a second patch: 1.35 times the load at the first point) takes 4 evaluations
/// instead of 5; 0.9 put 194 points deeper.
const START_ABOVE: f64 = 0.85;
/// Force at the first point of [`find_penetration`], as a multiple of the target, below which
/// the march starts at [`START_CLOSE`] instead of [`START_ABOVE`].
const CLOSE_ABOVE: f64 = 1.1;
/// Start of the march of [`find_penetration`] where the force at the first point reaches the
/// target but not [`CLOSE_ABOVE`] times it (the guess a little too deep, as the Hertzian one is on
/// the centred S1002 / UIC60 tread), as a fraction of the predicted root: the root lies just
/// below the first point, so the march starts one step below it (the benchmark's dy 0 case:
/// 4 evaluations per wheel instead of 7).
const START_CLOSE: f64 = 0.95;
/// Largest step ratio of the upward march of [`find_penetration`].
const STEP: f64 = 1.08;
/// Relative tolerance of the normal force in the search for the approach, for
/// [`Discretisation::Full`]. The pressure is scaled to the normal force afterwards in every
/// case, so the tolerance sets only how closely the patch's shape belongs to that force.
pub const FORCE_TOL: f64 = 1e-5;
/// As [`FORCE_TOL`] for [`Discretisation::RealTime`]: the approach within about 7e-4 of its
/// root, the patch's lengths within about 4e-4, far inside that discretisation's own error
/// against [`Discretisation::Full`] (`realtime_discretisation_error_against_50x50`).
pub const REALTIME_FORCE_TOL: f64 = 1e-3;
const MAX_EVAL: usize = 80;
/// Force evaluations [`continue_penetration`] may spend before the cold search takes over.
const WARM_EVALS: usize = 3;
/// Largest change of the approach per step of [`continue_penetration`] (and of the load's
/// power-law scaling of the warm start), as a ratio: beyond it the earlier root says little.
pub(crate) const WARM_RATIO: f64 = 1.25;
/// Largest penetration [`find_penetration`] tries, m.
const DELTA_MAX: f64 = 0.02;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::contact::{Surface, hertz, kp};

    const N: f64 = 80.0e3;
    const R_W: f64 = 0.46;
    const EPS_KP: f64 = kp::EPSILON;

    /// [`StripSet::influence_at`] against the integral itself: an elliptic patch (semi-axes
    /// 6 x 4 mm, the Hertzian pressure `sqrt(1 - (x/a)^2 - (y/b)^2)`) seen from points beside
    /// it, its 1/r integral summed on 2000 points along each strip: within 2e-4 from 0.5 mm
    /// off its edge to 20 mm away (measured 5e-5 at most). There, 20 mm along y, it is the
    /// far field of the load P (the strips' continuous semi-ellipses, `amp pi l^2 / 2` each):
    /// `P / r (1 + (2 b^2 - a^2) / (10 r^2))`, the quadrupole term -1.0e-3, within 2e-4
    /// (measured 1.0e-4: the next term, of order (a / r)^4).
    /// The AVX2 build of [`StripSet::integrals`] (four lanes) gives the baseline build's
    /// results to the bit: skewed, yawed-looking strips on both resolutions, the reference point
    /// on a strip, on an edge and outside.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn integrals_on_avx2_equal_the_baseline_build() {
        if !crate::isa::has_avx2() {
            eprintln!("no AVX2 here: nothing to compare");
            return;
        }
        for res in [Resolution::FULL, Resolution::REALTIME] {
            let mut set = StripSet::EMPTY;
            set.place(-4.0e-3, 5.0e-3, res);
            for i in 0..set.n {
                let t = (set.y[i] - 0.5e-3) / 4.5e-3;
                let l = 6.0e-3 * (1.0 - t * t).max(0.0).sqrt();
                set.x_lead[i] = l + 0.3e-3 * t;
                set.x_trail[i] = -l + 0.1e-3 * t * t;
                set.amp[i] = (1.0 + 0.2 * t) / 6.0e-3;
            }
            for (x, y, c) in [
                (0.0, 0.0, 1.0),
                (1.0e-3, -2.0e-3, 0.7),
                (9.0e-3, 7.0e-3, 0.0),
            ] {
                set.x_ref = x;
                set.y_ref = y;
                set.p_ref = c;
                // SAFETY: AVX2 is present (checked above).
                let avx = unsafe { set.integrals_avx2() };
                assert_eq!(avx, set.integrals_on_lanes(), "at ({x}, {y}), c {c}");
            }
        }
    }

    #[test]
    fn influence_at_is_the_one_over_r_integral_of_the_patch() {
        let (a, b) = (6.0e-3, 4.0e-3);
        let mut set = StripSet::EMPTY;
        set.place(-b, b, Resolution::FULL);
        for i in 0..set.n {
            let l = a * (1.0 - (set.y[i] / b).powi(2)).sqrt();
            set.x_lead[i] = l;
            set.x_trail[i] = -l;
            // sqrt(1 - (x/a)^2 - (y/b)^2) = (1/a) sqrt(l^2 - x^2)
            set.amp[i] = 1.0 / a;
        }
        let rule = InfluenceRule::new();
        let brute = |x: f64, y: f64| {
            let k = 2000;
            let mut sum = 0.0;
            for i in 0..set.n {
                let l = set.x_lead[i];
                let dx = 2.0 * l / k as f64;
                for j in 0..k {
                    let u = -l + (j as f64 + 0.5) * dx;
                    let p = set.amp[i] * (l * l - u * u).max(0.0).sqrt();
                    sum += p * dx * set.dy / ((u - x).powi(2) + (set.y[i] - y).powi(2)).sqrt();
                }
            }
            sum
        };
        for (x, y) in [
            (0.0, b + 0.5e-3),
            (0.0, b + 3.0e-3),
            (a + 0.5e-3, 0.0),
            (5.0e-3, 6.0e-3),
            (0.0, 20.0e-3),
        ] {
            let (q, r) = (set.influence_at(&rule, x, y), brute(x, y));
            eprintln!("({x}, {y}): {:e} off the brute-force sum", q / r - 1.0);
            assert!((q / r - 1.0).abs() < 2e-4, "({x}, {y}): {q} against {r}");
        }
        let load: f64 = (0..set.n)
            .map(|i| set.amp[i] * 0.5 * PI * set.x_lead[i].powi(2) * set.dy)
            .sum();
        let r = 20.0e-3;
        let far_field = load / r * (1.0 + (2.0 * b * b - a * a) / (10.0 * r * r));
        let far = set.influence_at(&rule, 0.0, r) / far_field - 1.0;
        eprintln!("20 mm: {far:e} off the far field");
        assert!(far.abs() < 2e-4, "{far}");
    }

    /// Sections of two bodies with constant lateral radii (Hertzian), 161 samples at 0.5 mm.
    pub(crate) fn quadratic(
        r_wheel_lat: f64,
        r_rail_lat: f64,
        surface: Surface,
        psi: f64,
    ) -> LocalSections {
        let mut s = LocalSections {
            y0: [0.0; SECTION_SAMPLES],
            z_wheel: [0.0; SECTION_SAMPLES],
            z_rail: [0.0; SECTION_SAMPLES],
            r_wheel: [R_W; SECTION_SAMPLES],
            r_roller: [surface.nominal_radius(); SECTION_SAMPLES],
            psi,
            contact_angle: 0.0,
            surface,
        };
        for k in 0..SECTION_SAMPLES {
            let y = (k as f64 - 80.0) * 0.5e-3;
            s.y0[k] = y;
            s.z_wheel[k] = y * y / (2.0 * r_wheel_lat);
            s.z_rail[k] = y * y / (2.0 * r_rail_lat);
        }
        s
    }

    /// [`Curve::index`] walks from the interval of its last lookup: it gives the interval of a
    /// binary search, whatever the order of the lookups, on halves sampled uniformly (the geometry's
    /// windows, cut short on one side), on a blend of two such windows (the sections table's
    /// interpolation) and on samples far from uniform, at points inside and outside the
    /// samples, on them, and at infinities and NaN.
    #[test]
    fn curve_index_is_the_binary_search_interval() {
        const N: usize = SECTION_SAMPLES;
        const MID: usize = N / 2;
        let window = |lo: f64, hi: f64| {
            let mut y = [0.0; N];
            for k in 0..N {
                y[k] = if k < MID {
                    -lo * (MID - k) as f64 / MID as f64
                } else {
                    hi * (k - MID) as f64 / (N - 1 - MID) as f64
                };
            }
            y
        };
        let (a, b) = (window(0.025, 0.025), window(0.011, 0.025));
        let mut blend = [0.0; N];
        let mut uneven = [0.0; N];
        for k in 0..N {
            blend[k] = 0.3 * a[k] + 0.7 * b[k];
            let u = k as f64 / (N - 1) as f64 - 0.4;
            uneven[k] = u * u * u;
        }
        let mut checked = 0;
        for y in [a, b, blend, uneven] {
            let c = Curve::new(&y, [0.0; N]);
            let reference = |t: f64| {
                y.partition_point(|&yy| yy <= t)
                    .saturating_sub(1)
                    .min(N - 2)
            };
            let (lo, hi) = (y[0], y[N - 1]);
            let mut points = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
            for k in 0..=4000 {
                points.push(lo - 0.01 + (hi - lo + 0.02) * k as f64 / 4000.0);
            }
            for k in 0..N {
                points.extend([y[k], y[k].next_up(), y[k].next_down()]);
            }
            for t in points {
                assert_eq!(c.index(t), reference(t), "t = {t:e}");
                checked += 1;
            }
        }
        assert!(checked > 4 * 4000);
    }

    /// Where a section ends (samples at the geometry's far sentinel beside a parabola, on
    /// either side), the curve on the defined samples keeps to the parabola: the second
    /// derivative from the defined side (exact for a parabola), the slope by a one-sided
    /// difference (first order: within h f'' / 2 at the end sample), and no overshoot on the last
    /// interval (the central difference across the cliff to the sentinel dug a trench 40 mm deep
    /// into this parabola). Down to one or two defined samples at an array's end, neither the
    /// slope nor the second derivative reads the cliff.
    #[test]
    fn curve_at_a_profile_end_keeps_to_the_defined_side() {
        const N: usize = SECTION_SAMPLES;
        let h = 0.05 / (N - 1) as f64;
        let y: [f64; N] = std::array::from_fn(|k| -0.025 + h * k as f64);
        let parabola = |t: f64| 2.0 * (t - 0.004) * (t - 0.004);
        // the parabola on samples first..=last, the far sentinel elsewhere
        let section = |first: usize, last: usize| -> [f64; N] {
            std::array::from_fn(|k| {
                if (first..=last).contains(&k) {
                    parabola(y[k])
                } else {
                    crate::geometry::FAR
                }
            })
        };
        for (first, last) in [(20, N - 1), (0, N - 21), (20, N - 21)] {
            let c = Curve::new(&y, section(first, last));
            for k in first..last {
                for s in [0.1, 0.25, 0.5, 0.75, 0.9] {
                    let t = y[k] + s * h;
                    let (val, der) = c.eval(t);
                    // the Hermite cubic with the slopes of a parabola's samples: the second
                    // derivative's error is h^2 f''' / 12 = 0 for a parabola, the value's
                    // within h^2 f'' / 8 of it on an interval with a one-sided slope
                    assert!(
                        (val - parabola(t)).abs() <= 0.125 * 4.0 * h * h + 1e-15,
                        "samples {first}..={last}, t {t:e}: {val:e} against {:e}",
                        parabola(t)
                    );
                    assert!(
                        (der - 4.0 * (t - 0.004)).abs() <= 2.2 * h + 1e-12,
                        "{der:e}"
                    );
                }
                assert!((c.second(y[k]) - 4.0).abs() < 1e-6, "{}", c.second(y[k]));
            }
        }
        // one or two defined samples at either end of the array
        for (first, last) in [(0, 0), (0, 1), (N - 1, N - 1), (N - 2, N - 1)] {
            let v = section(first, last);
            let c = Curve::new(&y, v);
            let (lo, hi) = (v[first].min(v[last]), v[first].max(v[last]));
            // beyond the array (the end cubic extended linearly) and across the defined samples
            for t in [
                y[first] - h,
                y[first],
                0.5 * (y[first] + y[last]),
                y[last] + h,
            ] {
                if !(t <= y[0] || t >= y[N - 1]) && first == last {
                    continue;
                }
                if first != last && !(y[first]..=y[last]).contains(&t) {
                    continue;
                }
                let (val, der) = c.eval(t);
                assert!(
                    val >= lo - 1e-12 && val <= hi + 1e-12,
                    "samples {first}..={last}, t {t:e}: {val:e} outside [{lo:e}, {hi:e}]"
                );
                assert!(der.abs() < 1.0, "samples {first}..={last}: slope {der:e}");
            }
            assert_eq!(c.d2[first], 0.0, "samples {first}..={last}");
            assert_eq!(c.d2[last], 0.0, "samples {first}..={last}");
        }
    }

    /// Two lobes: the rail touches at O and, `gap` higher, again around y = d.
    pub(crate) fn two_lobed(d: f64, gap: f64) -> LocalSections {
        let mut s = quadratic(1.0e9, 0.3, Surface::Rail, 0.0);
        for k in 0..SECTION_SAMPLES {
            let y = s.y0[k];
            let a = y * y / 0.6;
            let b = (y - d) * (y - d) / 0.6 + gap;
            s.z_rail[k] = a.min(b);
            s.z_wheel[k] = 0.0;
        }
        s
    }

    /// A force that drops by 20 % at `d_s` (as the EKP's can when a correction switches on) has
    /// three penetrations carrying N: from guesses below, between and above them the search
    /// returns the smallest one; a force jumping upward across N gives the upper side of the
    /// jump; and the last call is at the returned penetration.
    /// The exact integral of 1/r over a strip's rectangle by its eight corner terms (the
    /// antiderivative at each corner, each asinh by its own `ln_1p`): the reference of
    /// `rect_inverse_r_pairs_the_corners_into_four_logarithms`.
    /// Exact integral of 1/sqrt(x^2 + y^2) over the rectangle [x1, x2] x [y1, y2]
    /// (antiderivative x asinh(y/|x|) + y asinh(x/|y|), odd in x and in y).
    fn rect_inverse_r_by_corners(x1: f64, x2: f64, y1: f64, y2: f64) -> f64 {
        /// `|u| asinh(|v|/|u|)` from the shared `r = sqrt(u^2 + v^2)`:
        /// `asinh(t) = ln_1p(t + t^2 / (1 + sqrt(1 + t^2)))`, without cancellation.
        #[inline]
        fn term(au: f64, av: f64, r: f64) -> f64 {
            if au == 0.0 {
                0.0
            } else {
                au * ((av + av * av / (r + au)) / au).ln_1p()
            }
        }
        fn phi(x: f64, y: f64) -> f64 {
            let (ax, ay) = (x.abs(), y.abs());
            if ax == 0.0 || ay == 0.0 {
                return 0.0;
            }
            let r = (x * x + y * y).sqrt();
            let s = term(ax, ay, r) + term(ay, ax, r);
            if (x < 0.0) == (y < 0.0) { s } else { -s }
        }
        phi(x2, y2) - phi(x1, y2) - phi(x2, y1) + phi(x1, y1)
    }

    /// [`rect_inverse_r`] (four logarithms) against the eight corner terms, on rectangles as
    /// the strips make them about their reference point (the point inside, on an edge or a
    /// corner, beside and far outside, thin and wide), and against a midpoint quadrature away
    /// from the singularity: within 1e-13 relative.
    /// [`continue_penetration`] on a Hertzian force law `N = k delta^{3/2}`: from a warm start
    /// on the same law the power-law prediction is the root (one evaluation); with k 5 %
    /// stiffer the first secant step with exponent 3/2 is exact (two); where k doubled the
    /// needed change of delta (0.63) exceeds [`WARM_RATIO`], and where the force does not grow
    /// with delta as a contact's does (exponent 0.2), it gives up after one and two evaluations;
    /// a warm start that is not a finite positive pair costs none.
    #[test]
    fn continue_penetration_follows_a_power_law_and_gives_up_off_it() {
        let warm = WarmStart {
            penetration: 8.0e-5,
            normal_force: 80.0e3,
        };
        let k0 = warm.normal_force / warm.penetration.powf(1.5);
        let run = |law: &dyn Fn(f64) -> f64, w: WarmStart, target: f64| {
            let mut calls = 0;
            let r = continue_penetration(target, w, REALTIME_FORCE_TOL, &mut |d: f64| {
                calls += 1;
                Ok(law(d))
            });
            (r, calls)
        };
        let same = |d: f64| k0 * d.powf(1.5);
        let (r, calls) = run(&same, warm, 88.0e3);
        let root = (88.0e3 / k0).powf(2.0 / 3.0);
        assert_eq!(calls, 1);
        assert!((r.expect("converges") / root - 1.0).abs() < 1e-12);
        let stiffer = |d: f64| 1.05 * k0 * d.powf(1.5);
        let (r, calls) = run(&stiffer, warm, 80.0e3);
        assert_eq!(calls, 2);
        let root = (80.0e3 / (1.05 * k0)).powf(2.0 / 3.0);
        assert!((r.expect("converges") / root - 1.0).abs() < 1e-9);
        let doubled = |d: f64| 2.0 * k0 * d.powf(1.5);
        assert_eq!(run(&doubled, warm, 80.0e3), (None, 1));
        let flat = |d: f64| 0.9 * warm.normal_force * (d / warm.penetration).powf(0.2);
        assert_eq!(run(&flat, warm, 80.0e3), (None, 2));
        for bad in [f64::NAN, 0.0, -1.0e-5, f64::INFINITY] {
            let w = WarmStart {
                penetration: bad,
                ..warm
            };
            assert_eq!(run(&same, w, 80.0e3), (None, 0));
            let w = WarmStart {
                normal_force: bad,
                ..warm
            };
            assert_eq!(run(&same, w, 80.0e3), (None, 0));
        }
    }

    #[test]
    fn rect_inverse_r_pairs_the_corners_into_four_logarithms() {
        let mut checked = 0;
        let xs = [-3e-3, -1e-3, -2.5e-4, -1e-6, 0.0, 1e-7, 2e-4, 1e-3, 4e-3];
        let ys = [-5e-3, -2e-4, -1e-5, 0.0, 3e-6, 1e-4, 2e-3, 6e-3];
        for &x1 in &xs {
            for &x2 in &xs {
                for &y1 in &ys {
                    for &y2 in &ys {
                        if !(x1 < x2 && y1 < y2) {
                            continue;
                        }
                        let new = rect_inverse_r(x1, x2, y1, y2);
                        let old = rect_inverse_r_by_corners(x1, x2, y1, y2);
                        assert!(old > 0.0);
                        assert!(
                            (new / old - 1.0).abs() <= 1e-13,
                            "[{x1}, {x2}] x [{y1}, {y2}]: {new} against {old}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 500, "{checked}");
        // a rectangle beside the singularity by quadrature
        let (x1, x2, y1, y2) = (1e-3, 3e-3, -2e-3, 1e-3);
        let m = 400;
        let (hx, hy) = ((x2 - x1) / m as f64, (y2 - y1) / m as f64);
        let mut q = 0.0;
        for i in 0..m {
            for j in 0..m {
                let x = x1 + (i as f64 + 0.5) * hx;
                let y = y1 + (j as f64 + 0.5) * hy;
                q += hx * hy / x.hypot(y);
            }
        }
        let exact = rect_inverse_r(x1, x2, y1, y2);
        assert!((q / exact - 1.0).abs() < 1e-5, "{q} against {exact}");
    }

    #[test]
    fn find_penetration_returns_the_smallest_penetration_carrying_the_force() {
        let d_s: f64 = 60.0e-6;
        let k = N / (d_s * 0.95).powf(1.5); // F(0.95 d_s) = N
        let law = |d: f64| {
            let f = k * d.powf(1.5);
            if d < d_s { f } else { 0.8 * f }
        };
        let r1 = 0.95 * d_s;
        let r2 = (N / (0.8 * k)).powf(2.0 / 3.0);
        assert!(r1 < d_s && d_s < r2 && law(1.01 * d_s) < N);
        for guess in [
            0.2 * r1,
            0.9 * r1,
            1.02 * d_s,
            0.99 * r2,
            1.5 * r2,
            4.0 * r2,
        ] {
            let mut last = 0.0;
            let d = find_penetration(N, guess, FORCE_TOL, |d| {
                last = d;
                Ok(law(d))
            })
            .expect("converges");
            assert!(
                (d / r1 - 1.0).abs() < 1e-5,
                "guess {guess:e}: {d:e}, r1 {r1:e}"
            );
            assert_eq!(last, d);
        }
        // upward jump across N at d_j: the upper side
        let d_j = 50.0e-6;
        let jump = |d: f64| {
            if d < d_j {
                0.5 * N * d / d_j
            } else {
                2.0 * N * d / d_j
            }
        };
        for guess in [10.0e-6, 49.0e-6, 51.0e-6, 200.0e-6] {
            let mut last = 0.0;
            let d = find_penetration(N, guess, FORCE_TOL, |d| {
                last = d;
                Ok(jump(d))
            })
            .expect("closes on the jump");
            assert!(d >= d_j && d / d_j - 1.0 < 1e-5, "guess {guess:e}: {d:e}");
            assert_eq!(last, d);
        }
    }

    /// Hertz where the local lateral curvature at O is negative (O between two crests, as an
    /// interpolated real-time table point can be): the curvature is taken at the lowest sample
    /// of the separation near O, and Hertz solves and carries N.
    #[test]
    fn hertz_falls_back_to_the_lowest_point_near_o() {
        let mut s = quadratic(1.0e9, 0.3, Surface::Rail, 0.0);
        for k in 0..SECTION_SAMPLES {
            let y = s.y0[k];
            s.z_wheel[k] = 0.0;
            s.z_rail[k] = -0.3 * y * y + 1.0e4 * y.powi(4);
        }
        let (k_min, _) = (0..SECTION_SAMPLES)
            .filter(|&k| s.y0[k].abs() <= hertz::SECANT_HALF_WIDTH)
            .map(|k| (k, s.z_rail[k]))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        let y = s.y0[k_min];
        let expected = 0.5 * (-0.6 + 12.0e4 * y * y);
        let (_, b) = hertz::curvatures(&s);
        assert!(
            (b - expected).abs() < 0.02 * expected,
            "B {b} vs f''/2 {expected} at y {y}"
        );
        let (out, k) = solve(NormalModel::Hertz, &s, N);
        assert_eq!(k, 1);
        assert!((integral(&out[0]) - N).abs() < 1e-9 * N);
    }

    fn integral(p: &Patch) -> f64 {
        let mut f = 0.0;
        for i in 0..p.n_strips {
            let de = (p.x_lead[i] - p.x_trail[i]) * p.dy / ELEMENTS as f64;
            f += p.p[i].iter().sum::<f64>() * de;
        }
        f
    }

    fn solve(model: NormalModel, s: &LocalSections, n: f64) -> ([Patch; MAX_PATCHES], usize) {
        let mut out = core::array::from_fn(|_| Patch::empty());
        let k = solve_normal(model, s, n, &Material::STEEL, &mut out).expect("solve");
        (out, k)
    }

    #[test]
    fn hertz_circular_contact_matches_closed_form() {
        // sphere of radius R on a plane: A = B = 1/(2R)
        let r = 0.3;
        let m = Material::STEEL;
        let sol = hertz::solve_curvatures(0.5 / r, 0.5 / r, N, &m).unwrap();
        let e_star = m.contact_modulus();
        let a = (3.0 * N * r / (4.0 * e_star)).cbrt();
        assert!((sol.a / a - 1.0).abs() < 1e-9, "{} vs {a}", sol.a);
        assert!((sol.b / a - 1.0).abs() < 1e-9);
        assert!((sol.p0 / (3.0 * N / (2.0 * PI * a * a)) - 1.0).abs() < 1e-9);
        assert!((sol.penetration / (a * a / r) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn hertz_elliptic_matches_timoshenko_coefficients() {
        // Timoshenko & Goodier's Hertz coefficients m, n for cos(theta) = (B - A)/(A + B):
        // a = m c, b = n c, c = (3 N / (4 E* (A + B)))^(1/3)
        let m = Material::STEEL;
        for (theta_deg, mm, nn) in [
            (30.0_f64, 2.731, 0.493),
            (60.0, 1.486, 0.717),
            (80.0, 1.128, 0.893),
        ] {
            let ct = theta_deg.to_radians().cos();
            let a_c = 1.0;
            let b_c = a_c * (1.0 + ct) / (1.0 - ct);
            let sol = hertz::solve_curvatures(a_c, b_c, N, &m).unwrap();
            let c = (3.0 * N / (4.0 * m.contact_modulus() * (a_c + b_c))).cbrt();
            assert!(
                (sol.a / (mm * c) - 1.0).abs() < 2e-3,
                "theta {theta_deg}: m {}",
                sol.a / c
            );
            assert!(
                (sol.b / (nn * c) - 1.0).abs() < 2e-3,
                "theta {theta_deg}: n {}",
                sol.b / c
            );
            // swapping the curvatures swaps the axes
            let sw = hertz::solve_curvatures(b_c, a_c, N, &m).unwrap();
            assert!((sw.a - sol.b).abs() < 1e-12 && (sw.b - sol.a).abs() < 1e-12);
        }
    }

    /// KP at epsilon on Hertzian sections: the interpenetration ellipse at epsilon delta with
    /// the pressure (3.11) is self-similar in epsilon, so for a given N its area scales as
    /// epsilon^(2/3) and p_max as epsilon^(-2/3); epsilon = 0.5 reproduces Hertz exactly on a
    /// circular contact (a^2 = R delta). The EKP with its elastic refinement (the default)
    /// keeps Hertz on the circle (measured -0.12 % / +0.09 %) and, its strip lengths refined
    /// too, on the ellipse elongated along x (+0.19 % / +0.15 %; the thesis' EKP +0.85 % /
    /// -0.91 %): Hertz's solution is the refinement's fixed point, so both to 0.3 %.
    #[test]
    fn kp_and_ekp_approach_hertz_on_quadratic_sections() {
        let scale = (EPS_KP / 0.5_f64).powf(2.0 / 3.0);
        // circular (A = B) and elliptic (a/b = 1.58) Hertzian sections
        for (s, tol_ekp, tol_refined) in [
            (quadratic(1.0e9, R_W, Surface::Rail, 0.0), 0.005, 0.003),
            (quadratic(1.0, 0.3, Surface::Rail, 0.0), 0.02, 0.003),
        ] {
            let (h, _) = solve(NormalModel::Hertz, &s, N);
            let (e, _) = solve_thesis_ekp(&s, N);
            let (r, _) = solve(NormalModel::Ekp, &s, N);
            let (ra, rp) = (r[0].area / h[0].area - 1.0, r[0].p_max / h[0].p_max - 1.0);
            println!(
                "a/b {:.3}: refined EKP area {:+.2} % p_max {:+.2} %",
                h[0].a / h[0].b,
                100.0 * ra,
                100.0 * rp
            );
            assert!(
                ra.abs() < tol_refined && rp.abs() < tol_refined,
                "refined {ra} {rp}"
            );
            let (k, _) = solve(NormalModel::Kp, &s, N);
            let mut k5 = core::array::from_fn(|_| Patch::empty());
            kp::solve_with_epsilon(&s, N, &Material::STEEL, 0.5, &mut k5).unwrap();
            let (da, dp) = (e[0].area / h[0].area - 1.0, e[0].p_max / h[0].p_max - 1.0);
            println!(
                "a/b {:.3}: EKP area {:+.2} % p_max {:+.2} %; KP area {:+.2} % p_max {:+.2} %",
                h[0].a / h[0].b,
                100.0 * da,
                100.0 * dp,
                100.0 * (k[0].area / h[0].area - 1.0),
                100.0 * (k[0].p_max / h[0].p_max - 1.0)
            );
            assert!(da.abs() < tol_ekp && dp.abs() < tol_ekp, "EKP {da} {dp}");
            // KP(0.55) against KP(0.5): the epsilon^(2/3) similarity
            assert!((k[0].area / k5[0].area / scale - 1.0).abs() < 2e-3);
            assert!((k[0].p_max / k5[0].p_max * scale - 1.0).abs() < 2e-3);
        }
        // on the circular case KP(0.55) is Hertz times the similarity factor
        let s = quadratic(1.0e9, R_W, Surface::Rail, 0.0);
        let (h, _) = solve(NormalModel::Hertz, &s, N);
        let (k, _) = solve(NormalModel::Kp, &s, N);
        assert!((k[0].area / h[0].area / scale - 1.0).abs() < 5e-3);
        assert!((k[0].p_max / h[0].p_max * scale - 1.0).abs() < 5e-3);
    }

    #[test]
    fn pressure_integrates_to_the_normal_force_in_every_model() {
        for s in [
            quadratic(1.0e9, 0.3, Surface::Rail, 0.02),
            two_lobed(8e-3, 2e-6),
        ] {
            for model in [NormalModel::Hertz, NormalModel::Kp, NormalModel::Ekp] {
                if model == NormalModel::Hertz && s.z_wheel[0] == 0.0 && s.z_rail[80] != 0.0 {
                    continue;
                }
                let (p, k) = solve(model, &s, N);
                let total: f64 = p[..k].iter().map(integral).sum();
                assert!((total / N - 1.0).abs() < 1e-9, "{model:?}: {total}");
                let carried: f64 = p[..k].iter().map(|q| q.normal_force).sum();
                assert!((carried / N - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn ekp_equals_kp_with_half_epsilon_on_a_convex_patch_at_zero_yaw() {
        // the EKP as the thesis (the elastic refinement departs from the KP on purpose)
        let s = quadratic(2.0, 0.3, Surface::Rail, 0.0);
        let (e, ke) = solve_thesis_ekp(&s, N);
        let mut k = core::array::from_fn(|_| Patch::empty());
        let kk = kp::solve_with_epsilon(&s, N, &Material::STEEL, 0.5, &mut k).unwrap();
        assert_eq!((ke, kk), (1, 1));
        // the only difference: (3.10) on circles against the parabola of (3.3), O(g/R) ~ 1e-4
        for (x, y) in [
            (e[0].area, k[0].area),
            (e[0].p_max, k[0].p_max),
            (e[0].penetration, k[0].penetration),
        ] {
            assert!((x / y - 1.0).abs() < 1e-3, "{x} vs {y}");
        }
    }

    fn asymmetry(p: &Patch) -> f64 {
        (0..p.n_strips)
            .map(|i| (p.x_lead[i] + p.x_trail[i]).abs())
            .fold(0.0, f64::max)
    }

    /// The EKP as the thesis, 50 x 50 ([`Resolution::FULL`]: no elastic refinement).
    fn solve_thesis_ekp(s: &LocalSections, n: f64) -> ([Patch; MAX_PATCHES], usize) {
        let mut out = core::array::from_fn(|_| Patch::empty());
        let k =
            ekp::solve_with_resolution(s, n, &Material::STEEL, Resolution::FULL, None, &mut out)
                .unwrap();
        (out, k)
    }

    /// The yawed sections (3.4)-(3.10) on the thesis' EKP: symmetric at zero yaw, asymmetric
    /// under yaw, the mirror image under the opposite yaw to rounding. The elastic refinement
    /// keeps the mirror to its edge search's resolution (bisection brackets of 1e-5 of the
    /// width), which its strip lengths carry into the peak: area and p_max within 1e-3
    /// (measured 2.8e-7 / 2.8e-5 on the rail, 4.6e-4 / 6.8e-4 on the 0.5 m roller; with
    /// brackets of 1.6e-4 of the width the rail's p_max was 1.03e-3).
    #[test]
    fn yaw_makes_the_ekp_patch_asymmetric_and_its_mirror_mirrors_it() {
        for surface in [Surface::Rail, Surface::Roller { radius: 0.5 }] {
            let (pp, _) = solve(NormalModel::Ekp, &quadratic(2.0, 0.3, surface, 0.04), N);
            let (pm, _) = solve(NormalModel::Ekp, &quadratic(2.0, 0.3, surface, -0.04), N);
            let (a, b) = (&pp[0], &pm[0]);
            assert!((a.area / b.area - 1.0).abs() < 1e-3, "{surface:?}");
            assert!((a.p_max / b.p_max - 1.0).abs() < 1e-3, "{surface:?}");
            assert!(asymmetry(a) > 0.02 * a.a, "{surface:?}: {}", asymmetry(a));
        }
        let s0 = quadratic(2.0, 0.3, Surface::Rail, 0.0);
        let (p0, _) = solve_thesis_ekp(&s0, N);
        assert!(
            asymmetry(&p0[0]) < 1e-12 * p0[0].a,
            "zero yaw: {}",
            asymmetry(&p0[0])
        );
        for surface in [Surface::Rail, Surface::Roller { radius: 0.5 }] {
            let sp = quadratic(2.0, 0.3, surface, 0.04);
            let sm = quadratic(2.0, 0.3, surface, -0.04);
            let (pp, _) = solve_thesis_ekp(&sp, N);
            let (pm, _) = solve_thesis_ekp(&sm, N);
            let (a, b) = (&pp[0], &pm[0]);
            assert!(asymmetry(a) > 0.02 * a.a, "{surface:?}: {}", asymmetry(a));
            for i in 0..STRIPS {
                assert!((a.x_lead[i] + b.x_trail[i]).abs() < 1e-9 * a.a);
                assert!((a.x_trail[i] + b.x_lead[i]).abs() < 1e-9 * a.a);
                for j in 0..ELEMENTS {
                    let q = b.p[i][ELEMENTS - 1 - j];
                    assert!((a.p[i][j] - q).abs() <= 1e-6 * a.p_max);
                }
            }
            assert!((a.area / b.area - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn two_separated_lobes_give_two_patches_sharing_the_force() {
        let s = two_lobed(10e-3, 5e-6);
        for model in [NormalModel::Kp, NormalModel::Ekp] {
            let (p, k) = solve(model, &s, N);
            assert_eq!(k, 2, "{model:?}");
            let sum = p[0].normal_force + p[1].normal_force;
            assert!((sum / N - 1.0).abs() < 1e-9);
            // the deeper lobe (at O) carries more
            assert!(p[0].normal_force > p[1].normal_force);
            assert!(p[0].centre.1.abs() < 1e-3 && (p[1].centre.1 - 10e-3).abs() < 1e-3);
        }
    }

    #[test]
    fn roller_patch_is_smaller_than_rail_patch() {
        let mut area = [0.0; 3];
        for (c, surface) in [
            Surface::Rail,
            Surface::Roller { radius: 1.0 },
            Surface::Roller { radius: 0.5 },
        ]
        .into_iter()
        .enumerate()
        {
            let s = quadratic(1.0e9, 0.3, surface, 0.0);
            let (p, _) = solve(NormalModel::Ekp, &s, N);
            area[c] = p[0].area;
        }
        let r1 = area[1] / area[0];
        let r05 = area[2] / area[0];
        println!("roller 1.0 m / rail {r1:.3}, roller 0.5 m / rail {r05:.3}");
        // Table 3.4: about -10 % and -20 %
        assert!((0.85..0.95).contains(&r1), "{r1}");
        assert!((0.75..0.85).contains(&r05), "{r05}");
    }

    /// The real-time discretisation ([`REALTIME_STRIPS`] x [`REALTIME_ELEMENTS`]) against the
    /// default 50 x 50 EKP on the S1002 / UIC60 1:40 pair placed as the default setup, on the
    /// rail and on 1 m rollers: dy -1..5 mm, yaw 0 / 25 mrad, 40 / 80 / 120 kN, both wheels,
    /// the primary point's sections with the full window (what the real-time plant uses).
    /// Compared: area, p_max and the FASTSIM force |F| (xi_x = xi_y = 1e-3, spin 0.05 1/m,
    /// mu 0.5) as a fraction of mu N.
    ///
    /// On these profiles the 50 x 50 EKP is itself not converged in the strip count: its
    /// corrections (3.18)-(3.24) take extremes over the strips (the most negative compressed
    /// curvature, the largest r of (3.21)), and the hollow tread makes them act in most cases.
    /// So the same comparison is made for 45 strips, the default's own sensitivity.
    /// Measured (168 cases): the real-time 25 x 20 elements area 3.28 %, p_max 22.9 %, |F|
    /// 1.05 % of mu N at most (25 x 30: 3.17 %, 22.7 %, 1.01 %: the strips, not the elements
    /// along them, set the error, which is why 20 elements serve); 45 strips area 3.7 %, p_max
    /// 21.9 %, |F| 1.1 %. (An earlier state of the EKP, before its strip ends and dips were
    /// refined: 25 x 30 5.4 %, 38 %, 3.4 %; 20 strips area 15 %, |F| 6.7 %.) Bounds: about
    /// 1.5x the measured real-time errors.
    #[test]
    fn realtime_discretisation_error_against_50x50() {
        use crate::fastsim::{FastsimParams, fastsim};
        use crate::geometry::{Roll, Side};
        use crate::kinematics::Creepage;
        let g = crate::geometry::tests::geometry();
        let params = FastsimParams {
            young: Material::STEEL.youngs_modulus,
            poisson: Material::STEEL.poisson_ratio,
            mu: 0.5,
            speed: 20.0,
        };
        let creep = Creepage {
            xi_x: 1e-3,
            xi_y: 1e-3,
            xi_z: 0.05,
        };
        let mut buf: [Patch; MAX_PATCHES] = core::array::from_fn(|_| Patch::empty());
        let mut run = |s: &LocalSections, n: f64, d: Option<Discretisation>| {
            let k = match d {
                Some(d) => {
                    solve_normal_with(NormalModel::Ekp, s, n, &Material::STEEL, d, None, &mut buf)
                }
                None => ekp::solve_with_resolution(
                    s,
                    n,
                    &Material::STEEL,
                    Resolution {
                        strips: 45,
                        ..Resolution::FULL
                    },
                    None,
                    &mut buf,
                ),
            }
            .ok()?;
            let area: f64 = buf[..k].iter().map(|p| p.area).sum();
            let p_max = buf[..k].iter().map(|p| p.p_max).fold(0.0, f64::max);
            let (mut fx, mut fy) = (0.0, 0.0);
            for p in &buf[..k] {
                let t = fastsim(p, &creep, &params, None).ok()?;
                fx += t.fx;
                fy += t.fy;
            }
            Some((k, area, p_max, fx.hypot(fy)))
        };
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        // [real time, 45 strips]: area, p_max, |F| / (mu N)
        let mut err = [[0.0f64; 3]; 2];
        let mut cases = 0;
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for dy_mm in [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
                for psi in [0.0, 0.025] {
                    let c = g
                        .solve(dy_mm * 1e-3, psi, Roll::Equilibrium, surface)
                        .expect("geometry");
                    for side in [Side::Right, Side::Left] {
                        let s = g.primary_sections(&c, side, surface);
                        for n in [40e3, 80e3, 120e3] {
                            let Some(full) = run(&s, n, Some(Discretisation::Full)) else {
                                continue;
                            };
                            let rt = run(&s, n, Some(Discretisation::RealTime))
                                .expect("the real-time discretisation solves where 50 x 50 does");
                            let f45 = run(&s, n, None).expect("45 strips");
                            cases += 1;
                            assert_eq!(rt.0, full.0, "patch count at dy {dy_mm} mm, psi {psi}");
                            for (e, q) in err.iter_mut().zip([rt, f45]) {
                                e[0] = e[0].max(rel(q.1, full.1));
                                e[1] = e[1].max(rel(q.2, full.2));
                                e[2] = e[2].max((q.3 - full.3).abs() / (params.mu * n));
                            }
                        }
                    }
                }
            }
        }
        eprintln!(
            "{cases} cases against 50 x 50: {REALTIME_STRIPS} strips area {:.2e}, p_max {:.2e}, \
             |F|/(mu N) {:.2e}; 45 strips area {:.2e}, p_max {:.2e}, |F|/(mu N) {:.2e}",
            err[0][0], err[0][1], err[0][2], err[1][0], err[1][1], err[1][2]
        );
        assert!(cases > 150, "{cases}");
        let e = err[0];
        assert!(e[0] < 0.05, "area {}", e[0]);
        assert!(e[1] < 0.35, "p_max {}", e[1]);
        assert!(e[2] < 0.016, "|F| / (mu N) {}", e[2]);
    }

    /// FASTSIM on the Hertzian ellipse on [`REALTIME_STRIPS`] strips of [`ELEMENTS`] elements
    /// (the real-time grid of the previous round; now [`REALTIME_HERTZ_GRID`], test
    /// `hertz::tests::realtime_grid_fastsim_error`) against the 50 strips of
    /// [`Discretisation::Full`], on the cases of
    /// `realtime_discretisation_error_against_50x50` (S1002 / UIC60 1:40, rail and 1 m rollers,
    /// dy -1..5 mm, yaw 0 / 25 mrad, 40 / 80 / 120 kN, both wheels) and three creepage sets
    /// (small: xi 1e-4, spin 0.01 1/m, nearly linear; the benchmark's 1e-3 / 0.05 1/m; large:
    /// 5e-3, saturating), mu 0.5. Area, p_max, semi-axes and penetration are analytic, so the
    /// same; FASTSIM's F_x, F_y and M_z differ by the lateral mesh. Measured (168 cases x 3):
    /// |dF| 0.024 % of mu N, |dM_z| 0.022 % of mu N sqrt(a b); bounds 0.1 % each.
    #[test]
    fn realtime_hertz_patch_error_against_50_strips() {
        use crate::fastsim::{FastsimParams, fastsim};
        use crate::geometry::{Roll, Side};
        use crate::kinematics::Creepage;
        let g = crate::geometry::tests::geometry();
        let params = FastsimParams {
            young: Material::STEEL.youngs_modulus,
            poisson: Material::STEEL.poisson_ratio,
            mu: 0.5,
            speed: 20.0,
        };
        let creeps = [(1e-4, 0.01), (1e-3, 0.05), (5e-3, 0.2)].map(|(xi, spin)| Creepage {
            xi_x: xi,
            xi_y: xi,
            xi_z: spin,
        });
        let mut full: [Patch; MAX_PATCHES] = core::array::from_fn(|_| Patch::empty());
        let mut rt: [Patch; MAX_PATCHES] = core::array::from_fn(|_| Patch::empty());
        let (mut err_f, mut err_m) = (0.0f64, 0.0f64);
        let mut cases = 0;
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for dy_mm in [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
                for psi in [0.0, 0.025] {
                    let c = g
                        .solve(dy_mm * 1e-3, psi, Roll::Equilibrium, surface)
                        .expect("geometry");
                    for side in [Side::Right, Side::Left] {
                        let s = g.primary_sections(&c, side, surface);
                        for n in [40e3, 80e3, 120e3] {
                            let m = &Material::STEEL;
                            let kf = solve_normal_with(
                                NormalModel::Hertz,
                                &s,
                                n,
                                m,
                                Discretisation::Full,
                                None,
                                &mut full,
                            )
                            .expect("Hertz");
                            hertz::solve_into(&s, n, m, REALTIME_STRIPS, &mut rt[0])
                                .expect("Hertz");
                            assert_eq!(kf, 1);
                            let (pf, pr) = (&full[0], &rt[0]);
                            assert_eq!(pf.n_strips, STRIPS);
                            assert_eq!(pr.n_strips, REALTIME_STRIPS);
                            assert_eq!(
                                (pf.area, pf.p_max, pf.a, pf.b, pf.penetration),
                                (pr.area, pr.p_max, pr.a, pr.b, pr.penetration)
                            );
                            assert!((pr.normal_force / n - 1.0).abs() < 1e-12);
                            let c = (pf.a * pf.b).sqrt();
                            for creep in &creeps {
                                let tf = fastsim(pf, creep, &params, None).expect("fastsim");
                                let tr = fastsim(pr, creep, &params, None).expect("fastsim");
                                let f = (tf.fx - tr.fx).hypot(tf.fy - tr.fy) / (params.mu * n);
                                let dm = (tf.mz - tr.mz).abs() / (params.mu * n * c);
                                err_f = err_f.max(f);
                                err_m = err_m.max(dm);
                                cases += 1;
                            }
                        }
                    }
                }
            }
        }
        eprintln!(
            "{cases} Hertz cases, {REALTIME_STRIPS} against {STRIPS} strips: |dF|/(mu N) \
             {err_f:.2e}, |dMz|/(mu N c) {err_m:.2e}"
        );
        assert!(cases >= 500, "{cases}");
        assert!(err_f < 1e-3, "|dF| / (mu N) {err_f}");
        assert!(err_m < 1e-3, "|dMz| / (mu N c) {err_m}");
    }

    #[test]
    fn bad_inputs_give_errors_or_no_patch() {
        let s = quadratic(1.0e9, 0.3, Surface::Rail, 0.0);
        let mut out = core::array::from_fn(|_| Patch::empty());
        for model in [NormalModel::Hertz, NormalModel::Kp, NormalModel::Ekp] {
            for n in [f64::NAN, -1.0, f64::INFINITY] {
                assert!(matches!(
                    solve_normal(model, &s, n, &Material::STEEL, &mut out),
                    Err(ContactError::InvalidNormalForce(_))
                ));
            }
            assert_eq!(
                solve_normal(model, &s, 0.0, &Material::STEEL, &mut out),
                Ok(0)
            );
            let mut bad = s.clone();
            bad.z_rail[3] = f64::NAN;
            assert!(solve_normal(model, &bad, N, &Material::STEEL, &mut out).is_err());
            let mut bad = s.clone();
            bad.psi = f64::NAN;
            assert!(solve_normal(model, &bad, N, &Material::STEEL, &mut out).is_err());
            let m = Material {
                youngs_modulus: -1.0,
                poisson_ratio: 0.3,
            };
            assert!(solve_normal(model, &s, N, &m, &mut out).is_err());
            // conformal (concave) sections: no Hertz, and the KP family runs off the sections
            let flat = quadratic(-0.2, 0.3, Surface::Rail, 0.0);
            assert!(solve_normal(model, &flat, N, &Material::STEEL, &mut out).is_err());
        }
    }
}
