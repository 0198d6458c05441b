//! The exact elastic half-space solution of the frictionless normal contact problem: the
//! reference against which Hertz, KP and EKP are judged (what the thesis takes from Kalker's
//! CONTACT, section 3.4.3). Not a model of the real-time plant: it allocates and iterates.
//!
//! Problem (Kalker's variational formulation, "NORM"; Johnson, Contact Mechanics, 1985, ch. 3):
//! on the undeformed separation h(x, y) >= 0 find the pressure p and the approach delta with
//!
//! ```text
//! g = h + u - delta >= 0,   p >= 0,   p g = 0,   integral of p dA = N,
//! u(x, y) = 1/(pi E*) integral of p(x', y') / rho dA'           (Boussinesq, both bodies)
//! ```
//!
//! with `E* = E / (2 (1 - nu^2))` for two bodies of the same material ([`Material::contact_modulus`]).
//!
//! Discretisation: a rectangular grid of uniform-pressure elements (Kalker's boundary elements),
//! displacements collocated at the element centres, influence coefficients from Love's (1929)
//! closed form for a uniformly loaded rectangle ([`rectangle_integral`]).
//!
//! Solver: Polonsky & Keer's constrained conjugate gradient (Wear 231 (1999) 206-219) with the
//! total force prescribed (the approach delta is the mean of h + u over the contact set), and the
//! displacements by discrete-convolution FFT on a zero-padded grid of twice the size (Liu, Wang &
//! Liu, Wear 243 (2000) 101-111), which is exact for the linear convolution (no periodic wrap).
//!
//! The separation is the one KP and EKP use: [`solve_sections`] evaluates the yawed rolling and
//! lateral sections (3.4)-(3.10) of [`super::ekp`] through `Separation`.
#![allow(clippy::needless_range_loop)]

use super::ekp::Yawed;
use super::kp::hertz_guess;
use super::normal::{ContactError, Curve, Material, check_inputs};
use super::{LocalSections, SECTION_SAMPLES};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use std::f64::consts::PI;
use std::sync::Arc;
use thiserror::Error;

/// Why the exact solution could not be found.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ExactError {
    #[error(transparent)]
    Input(#[from] ContactError),
    #[error("invalid grid: {0}")]
    Grid(&'static str),
    #[error("conjugate gradient did not converge in {iterations} iterations (change {change:e})")]
    NotConverged { iterations: usize, change: f64 },
    #[error("the potential contact zone reaches the end of the lateral sections")]
    SectionsTooShort,
    #[error("the potential contact zone could not be bounded")]
    Unbounded,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactOptions {
    /// Elements along x and along y over the bounding box of the potential contact zone.
    pub nx: usize,
    pub ny: usize,
    /// Stop when the relative change of the pressure in one iteration,
    /// `sum |p_new - p_old| dA / N` (Polonsky & Keer's epsilon), falls below this.
    pub tolerance: f64,
    /// Most conjugate-gradient iterations.
    pub max_iterations: usize,
}

impl Default for ExactOptions {
    /// 128 x 128 elements over the potential contact zone, epsilon 1e-10.
    fn default() -> Self {
        ExactOptions {
            nx: 128,
            ny: 128,
            tolerance: 1e-10,
            max_iterations: 5000,
        }
    }
}

/// A grid of `nx x ny` equal rectangular elements `dx x dy`; element (i, j) is centred at
/// `(x0 + i dx, y0 + j dy)`; flat arrays are indexed `i * ny + j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub x0: f64,
    pub y0: f64,
    pub dx: f64,
    pub dy: f64,
}

impl Grid {
    /// `nx x ny` elements covering `[x_lo, x_hi] x [y_lo, y_hi]`.
    pub fn covering(x_lo: f64, x_hi: f64, y_lo: f64, y_hi: f64, nx: usize, ny: usize) -> Self {
        let dx = (x_hi - x_lo) / nx as f64;
        let dy = (y_hi - y_lo) / ny as f64;
        Grid {
            nx,
            ny,
            x0: x_lo + 0.5 * dx,
            y0: y_lo + 0.5 * dy,
            dx,
            dy,
        }
    }

    /// Centre of element (i, j).
    #[inline]
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        (self.x0 + i as f64 * self.dx, self.y0 + j as f64 * self.dy)
    }

    /// Element area dA.
    pub fn element_area(&self) -> f64 {
        self.dx * self.dy
    }
}

/// One connected set of loaded elements (4-neighbour connectivity).
#[derive(Debug, Clone, PartialEq)]
pub struct ExactPatch {
    /// Area (element count times dA), m^2.
    pub area: f64,
    /// Largest element pressure, Pa.
    pub p_max: f64,
    /// Force carried, N.
    pub normal_force: f64,
    /// Centroid of the area (x, y), m.
    pub centre: (f64, f64),
    /// Extents along x and y of the loaded elements, m.
    pub length: f64,
    pub width: f64,
}

/// The exact solution on one grid.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactSolution {
    pub grid: Grid,
    /// Element pressures p, Pa (>= 0).
    pub pressure: Vec<f64>,
    /// Undeformed separation h at the element centres, m.
    pub separation: Vec<f64>,
    /// Sum of both bodies' normal surface displacements u at the element centres, m.
    pub displacement: Vec<f64>,
    /// Approach delta of the bodies (Kalker's penetration), m.
    pub penetration: f64,
    /// Contact area (loaded elements times dA), m^2.
    pub area: f64,
    /// Largest element pressure, Pa.
    pub p_max: f64,
    /// Integral of p dA, N.
    pub normal_force: f64,
    /// Centroid of the contact area (x, y), m.
    pub centre: (f64, f64),
    /// Separate patches, largest force first.
    pub patches: Vec<ExactPatch>,
    /// Conjugate-gradient iterations used (last grid).
    pub iterations: usize,
}

impl ExactSolution {
    /// Number of separate patches.
    pub fn n_patches(&self) -> usize {
        self.patches.len()
    }

    /// Gap `g = h + u - delta` of element k (0 in contact, >= 0 outside at the exact solution).
    pub fn gap(&self, k: usize) -> f64 {
        self.separation[k] + self.displacement[k] - self.penetration
    }
}

/// Love's integral of `1/rho` over the rectangle `|x'| <= a, |y'| <= b` seen from (x, y):
/// `I = integral of dx' dy' / sqrt((x - x')^2 + (y - y')^2)`, in the antiderivative form
/// `F(X, Y) = X asinh(Y/|X|) + Y asinh(X/|Y|)` (Love, Phil. Trans. A 228 (1929) 377-420:
/// `X ln(Y + rho) + Y ln(X + rho)` less terms in X or Y alone, which the corners cancel),
/// `I = F(x+a, y+b) - F(x+a, y-b) - F(x-a, y+b) + F(x-a, y-b)`; free of the cancellation of the
/// logarithmic form far from the rectangle. The displacement of both surfaces under a uniform
/// pressure p on it is `p I / (pi E*)`. m.
pub fn rectangle_integral(a: f64, b: f64, x: f64, y: f64) -> f64 {
    #[inline]
    fn f(xx: f64, yy: f64) -> f64 {
        let t1 = if xx == 0.0 {
            0.0
        } else {
            xx * (yy / xx.abs()).asinh()
        };
        let t2 = if yy == 0.0 {
            0.0
        } else {
            yy * (xx / yy.abs()).asinh()
        };
        t1 + t2
    }
    f(x + a, y + b) - f(x + a, y - b) - f(x - a, y + b) + f(x - a, y - b)
}

/// Displacements `u = K * p` on a grid by FFT: the influence coefficients of [`rectangle_integral`]
/// on a `2nx x 2ny` zero-padded grid (the discrete convolution of Liu, Wang & Liu 2000).
pub struct Convolution {
    nx: usize,
    ny: usize,
    px: usize,
    py: usize,
    /// Spectrum of the padded kernel, transposed layout `[jy * px + ix]`, divided by px py.
    kernel: Vec<Complex<f64>>,
    fwd_x: Arc<dyn Fft<f64>>,
    fwd_y: Arc<dyn Fft<f64>>,
    inv_x: Arc<dyn Fft<f64>>,
    inv_y: Arc<dyn Fft<f64>>,
    buf: Vec<Complex<f64>>,
    tmp: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Convolution {
    /// The operator of `grid` for contact modulus `e_star` (Pa).
    pub fn new(grid: &Grid, e_star: f64) -> Self {
        let (nx, ny) = (grid.nx, grid.ny);
        let (px, py) = (2 * nx, 2 * ny);
        let mut planner = FftPlanner::<f64>::new();
        let fwd_x = planner.plan_fft_forward(px);
        let fwd_y = planner.plan_fft_forward(py);
        let inv_x = planner.plan_fft_inverse(px);
        let inv_y = planner.plan_fft_inverse(py);
        let scratch_len = [&fwd_x, &fwd_y, &inv_x, &inv_y]
            .iter()
            .map(|f| f.get_inplace_scratch_len())
            .max()
            .unwrap_or(0);
        let mut c = Convolution {
            nx,
            ny,
            px,
            py,
            kernel: vec![Complex::new(0.0, 0.0); px * py],
            fwd_x,
            fwd_y,
            inv_x,
            inv_y,
            buf: vec![Complex::new(0.0, 0.0); px * py],
            tmp: vec![Complex::new(0.0, 0.0); px * py],
            scratch: vec![Complex::new(0.0, 0.0); scratch_len],
        };
        // padded kernel: offsets 0..n-1, then -(n-1)..-1; the middle index n unused (0)
        let offset = |m: usize, n: usize| -> Option<f64> {
            if m < n {
                Some(m as f64)
            } else if m == n {
                None
            } else {
                Some(m as f64 - 2.0 * n as f64)
            }
        };
        let (a, b) = (0.5 * grid.dx, 0.5 * grid.dy);
        let scale = 1.0 / (PI * e_star);
        for ix in 0..px {
            for jy in 0..py {
                let v = match (offset(ix, nx), offset(jy, ny)) {
                    (Some(mx), Some(my)) => {
                        scale * rectangle_integral(a, b, mx * grid.dx, my * grid.dy)
                    }
                    _ => 0.0,
                };
                c.buf[ix * py + jy] = Complex::new(v, 0.0);
            }
        }
        c.forward();
        let norm = 1.0 / (px * py) as f64;
        for (k, t) in c.kernel.iter_mut().zip(c.tmp.iter()) {
            *k = *t * norm;
        }
        c
    }

    /// 2-D forward FFT of `buf` (layout `[ix * py + jy]`) into `tmp` (layout `[jy * px + ix]`).
    fn forward(&mut self) {
        self.fwd_y
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        transpose(&self.buf, &mut self.tmp, self.px, self.py);
        self.fwd_x
            .process_with_scratch(&mut self.tmp, &mut self.scratch);
    }

    /// `out[k] = sum over l of K(k - l) p[l]` (m, for p in Pa), both `nx * ny` long.
    pub fn apply(&mut self, p: &[f64], out: &mut [f64]) {
        let (nx, ny, py) = (self.nx, self.ny, self.py);
        self.buf.fill(Complex::new(0.0, 0.0));
        for i in 0..nx {
            for j in 0..ny {
                self.buf[i * py + j] = Complex::new(p[i * ny + j], 0.0);
            }
        }
        self.forward();
        for (t, k) in self.tmp.iter_mut().zip(self.kernel.iter()) {
            *t *= *k;
        }
        self.inv_x
            .process_with_scratch(&mut self.tmp, &mut self.scratch);
        transpose(&self.tmp, &mut self.buf, self.py, self.px);
        self.inv_y
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        for i in 0..nx {
            for j in 0..ny {
                out[i * ny + j] = self.buf[i * py + j].re;
            }
        }
    }
}

/// `dst[c * rows + r] = src[r * cols + c]` for a `rows x cols` row-major `src`.
fn transpose(src: &[Complex<f64>], dst: &mut [Complex<f64>], rows: usize, cols: usize) {
    for r in 0..rows {
        for c in 0..cols {
            dst[c * rows + r] = src[r * cols + c];
        }
    }
}

/// The exact solution for the separation `h` (m, at the element centres of `grid`, flat as
/// [`Grid`] says) and the normal force N: Polonsky & Keer's conjugate gradient with the total
/// force prescribed.
///
/// Each iteration: the residual `r = h + u - mean over the contact set I_c` (its mean is the
/// approach delta); the conjugate direction `t = r + beta t` on I_c (beta = G/G_old, reset to 0
/// after a non-contact element entered); the step `tau = (r.t) / (q.t)`, `q = K t` less its
/// mean on I_c; `p -= tau t`, negative pressures set to 0; elements out of contact with
/// `r < 0` (overlapping) re-enter with `p = -tau r`; p scaled so that `sum p dA = N`.
pub fn solve_on_grid(
    grid: Grid,
    separation: Vec<f64>,
    normal_force: f64,
    material: &Material,
    options: &ExactOptions,
) -> Result<ExactSolution, ExactError> {
    let m = grid.nx * grid.ny;
    if grid.nx < 2 || grid.ny < 2 || separation.len() != m {
        return Err(ExactError::Grid(
            "at least 2 x 2 elements, one separation each",
        ));
    }
    if !(grid.dx > 0.0 && grid.dy > 0.0 && grid.dx.is_finite() && grid.dy.is_finite()) {
        return Err(ExactError::Grid(
            "element sizes must be finite and positive",
        ));
    }
    if !(normal_force.is_finite() && normal_force > 0.0) {
        return Err(ContactError::InvalidNormalForce(normal_force).into());
    }
    material.validate()?;
    if separation.iter().any(|h| !h.is_finite()) {
        return Err(ExactError::Grid("separation must be finite"));
    }
    let da = grid.element_area();
    let mut conv = Convolution::new(&grid, material.contact_modulus());
    // start: uniform pressure on the lowest quarter of the separation's range, carrying N
    let h_min = separation.iter().copied().fold(f64::INFINITY, f64::min);
    let h_max = separation.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let level = h_min + 0.25 * (h_max - h_min);
    let mut p: Vec<f64> = separation
        .iter()
        .map(|&h| if h <= level { 1.0 } else { 0.0 })
        .collect();
    scale_to_force(&mut p, da, normal_force);
    let mut u = vec![0.0; m];
    let mut r = vec![0.0; m];
    let mut t = vec![0.0; m];
    let mut q = vec![0.0; m];
    let mut g_old = 1.0;
    let mut conjugate = false;
    let mut iterations = 0;
    let mut change = f64::INFINITY;
    while iterations < options.max_iterations {
        iterations += 1;
        conv.apply(&p, &mut u);
        let mut n_c = 0usize;
        let mut mean = 0.0;
        for k in 0..m {
            r[k] = separation[k] + u[k];
            if p[k] > 0.0 {
                n_c += 1;
                mean += r[k];
            }
        }
        mean /= n_c.max(1) as f64;
        let mut g = 0.0;
        for k in 0..m {
            r[k] -= mean;
            if p[k] > 0.0 {
                g += r[k] * r[k];
            }
        }
        let beta = if conjugate { g / g_old } else { 0.0 };
        for k in 0..m {
            t[k] = if p[k] > 0.0 { r[k] + beta * t[k] } else { 0.0 };
        }
        g_old = g;
        conv.apply(&t, &mut q);
        let mut q_mean = 0.0;
        for k in 0..m {
            if p[k] > 0.0 {
                q_mean += q[k];
            }
        }
        q_mean /= n_c.max(1) as f64;
        let (mut rt, mut qt) = (0.0, 0.0);
        for k in 0..m {
            if p[k] > 0.0 {
                rt += r[k] * t[k];
                qt += (q[k] - q_mean) * t[k];
            }
        }
        let tau = if qt > 0.0 { rt / qt } else { 0.0 };
        let mut overlap = false;
        let mut delta_p = 0.0;
        let mut p_new_sum = 0.0;
        for k in 0..m {
            let old = p[k];
            let mut new = if old > 0.0 {
                (old - tau * t[k]).max(0.0)
            } else {
                0.0
            };
            if old <= 0.0 && r[k] < 0.0 {
                overlap = true;
                new = -tau * r[k];
            }
            p[k] = new.max(0.0);
            p_new_sum += p[k];
            delta_p += (p[k] - old).abs();
        }
        conjugate = !overlap;
        if p_new_sum <= 0.0 || p_new_sum.is_nan() {
            return Err(ExactError::NotConverged { iterations, change });
        }
        // rescale to N; the change is measured on the unscaled step
        scale_to_force(&mut p, da, normal_force);
        change = delta_p * da / normal_force;
        if change < options.tolerance {
            break;
        }
    }
    if change >= options.tolerance {
        return Err(ExactError::NotConverged { iterations, change });
    }
    conv.apply(&p, &mut u);
    Ok(finish(grid, p, separation, u, iterations))
}

fn scale_to_force(p: &mut [f64], da: f64, normal_force: f64) {
    let s: f64 = p.iter().sum::<f64>() * da;
    if s > 0.0 {
        let f = normal_force / s;
        p.iter_mut().for_each(|v| *v *= f);
    }
}

/// Area, p_max, approach, centroid and the connected patches of a converged pressure.
fn finish(grid: Grid, p: Vec<f64>, h: Vec<f64>, u: Vec<f64>, iterations: usize) -> ExactSolution {
    let (nx, ny) = (grid.nx, grid.ny);
    let da = grid.element_area();
    let (mut n_c, mut mean) = (0usize, 0.0);
    for k in 0..nx * ny {
        if p[k] > 0.0 {
            n_c += 1;
            mean += h[k] + u[k];
        }
    }
    let penetration = mean / n_c.max(1) as f64;
    // connected components
    let mut label = vec![usize::MAX; nx * ny];
    let mut patches = Vec::new();
    let mut stack = Vec::new();
    for start in 0..nx * ny {
        if p[start] <= 0.0 || label[start] != usize::MAX {
            continue;
        }
        let id = patches.len();
        label[start] = id;
        stack.push(start);
        let (mut count, mut force, mut pm, mut cx, mut cy) = (0usize, 0.0, 0.0f64, 0.0, 0.0);
        let (mut i_lo, mut i_hi, mut j_lo, mut j_hi) = (usize::MAX, 0, usize::MAX, 0);
        while let Some(k) = stack.pop() {
            let (i, j) = (k / ny, k % ny);
            let (x, y) = grid.centre(i, j);
            count += 1;
            force += p[k] * da;
            pm = pm.max(p[k]);
            cx += x;
            cy += y;
            (i_lo, i_hi, j_lo, j_hi) = (i_lo.min(i), i_hi.max(i), j_lo.min(j), j_hi.max(j));
            let mut visit = |kk: usize| {
                if p[kk] > 0.0 && label[kk] == usize::MAX {
                    label[kk] = id;
                    stack.push(kk);
                }
            };
            if i > 0 {
                visit(k - ny);
            }
            if i + 1 < nx {
                visit(k + ny);
            }
            if j > 0 {
                visit(k - 1);
            }
            if j + 1 < ny {
                visit(k + 1);
            }
        }
        patches.push(ExactPatch {
            area: count as f64 * da,
            p_max: pm,
            normal_force: force,
            centre: (cx / count as f64, cy / count as f64),
            length: (i_hi - i_lo + 1) as f64 * grid.dx,
            width: (j_hi - j_lo + 1) as f64 * grid.dy,
        });
    }
    patches.sort_by(|a, b| b.normal_force.total_cmp(&a.normal_force));
    let area: f64 = patches.iter().map(|q| q.area).sum();
    let centre = if area > 0.0 {
        (
            patches.iter().map(|q| q.area * q.centre.0).sum::<f64>() / area,
            patches.iter().map(|q| q.area * q.centre.1).sum::<f64>() / area,
        )
    } else {
        (0.0, 0.0)
    };
    ExactSolution {
        grid,
        p_max: p.iter().copied().fold(0.0, f64::max),
        normal_force: p.iter().sum::<f64>() * da,
        pressure: p,
        separation: h,
        displacement: u,
        penetration,
        area,
        centre,
        patches,
        iterations,
    }
}

/// The undeformed separation of KP/EKP over the contact plane ((3.4)-(3.10) of [`super::ekp`]).
pub(crate) struct Separation {
    yawed: Yawed,
    z_wheel: Curve,
    z_rail: Curve,
    sin: f64,
    cos: f64,
}

/// Section samples at or above this lie beyond a profile (the geometry's sentinel
/// `crate::geometry::FAR` = 1 m); no contact can reach them.
const UNDEFINED: f64 = 0.1;

impl Separation {
    pub(crate) fn new(sections: &LocalSections) -> Self {
        let (sin, cos) = sections.psi.sin_cos();
        Separation {
            yawed: Yawed::new(sections),
            z_wheel: Curve::new(&sections.y0, sections.z_wheel),
            z_rail: Curve::new(&sections.y0, sections.z_rail),
            sin,
            cos,
        }
    }

    /// Whether (x, y) maps into a section interval whose cubic involves an undefined sample (its
    /// ends, or their neighbours through the three-point slopes), on the wheel (at y) or on the
    /// yawed rail/roller (at `y0 = x sin psi + y cos psi`): it interpolates towards the sentinel
    /// and means nothing.
    fn undefined(&self, x: f64, y: f64) -> bool {
        let beyond = |c: &Curve, t: f64| {
            let k = c.index(t);
            t < c.y[0]
                || t > c.y[SECTION_SAMPLES - 1]
                || c.v[k.saturating_sub(1)..(k + 3).min(SECTION_SAMPLES)]
                    .iter()
                    .any(|&v| v >= UNDEFINED)
        };
        beyond(&self.z_wheel, y) || beyond(&self.z_rail, x * self.sin + y * self.cos)
    }

    /// h(x, y), m: the wheel's lateral section z_w(y) plus the rise of its rolling circle (3.4),
    /// `R_cw - sqrt(R_cw^2 - x^2)`, plus the rail/roller's yawed rolling section at (x, y),
    /// `z_r(y0) + h(x0)` ((3.5), (3.8), (3.9), `Yawed::rail_rolling`): the left side of the
    /// strip-end equation (3.10) with f(y) of (3.7) written out, so that where the rail section
    /// ends (its far sentinel) h is large rather than the difference of two sentinels.
    /// Where a profile is undefined ([`Separation::undefined`]), [`UNDEFINED`].
    pub(crate) fn at(&self, x: f64, y: f64) -> f64 {
        if self.undefined(x, y) {
            return UNDEFINED;
        }
        let rcw = self.yawed.sec.r_wheel.linear(y);
        let xs = x.clamp(-0.5 * rcw, 0.5 * rcw);
        let w = (rcw * rcw - xs * xs).sqrt();
        let (r, _) = self.yawed.rail_rolling(xs, y);
        self.z_wheel.value(y) + (rcw - w) + r
    }
}

/// The exact solution on the KP/EKP separation of `sections` (`Separation`) for normal force N.
///
/// The grid covers the bounding box of the potential contact zone `{h < level}`: the contact
/// set lies inside `{h < delta}` (u > 0 under any positive pressure), so the solution is
/// accepted once `delta <= level <= 1.1 delta`; otherwise the box is rebuilt with
/// `level = 1.04 delta` (a few rounds, starting from the Hertz approach at O).
pub fn solve_sections(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    options: &ExactOptions,
) -> Result<Option<ExactSolution>, ExactError> {
    if check_inputs(sections, normal_force, material)? {
        return Ok(None);
    }
    let sep = Separation::new(sections);
    let h = |x: f64, y: f64| sep.at(x, y);
    let y_lo = sections.y0[0];
    let y_hi = sections.y0[SECTION_SAMPLES - 1];
    let r_min = sections
        .r_wheel
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut level = 1.3 * hertz_guess(sections, normal_force, material);
    for _ in 0..8 {
        let (xa, xb, ya, yb) = potential_zone(&h, level, y_lo, y_hi, r_min)?;
        let grid = Grid::covering(xa, xb, ya, yb, options.nx, options.ny);
        let mut sep = vec![0.0; options.nx * options.ny];
        for i in 0..options.nx {
            for j in 0..options.ny {
                let (x, y) = grid.centre(i, j);
                sep[i * options.ny + j] = h(x, y);
            }
        }
        let sol = solve_on_grid(grid, sep, normal_force, material, options)?;
        let delta = sol.penetration;
        if delta <= level && level <= 1.1 * delta {
            return Ok(Some(sol));
        }
        level = 1.04 * delta;
    }
    Err(ExactError::Unbounded)
}

/// Bounding box `(x_lo, x_hi, y_lo, y_hi)` of `{h < level}`: a coarse scan over the sections'
/// lateral window and `|x| <= X` (X from the rolling radius), then a fine one around what it
/// found, padded by one fine step.
fn potential_zone<H: Fn(f64, f64) -> f64>(
    h: &H,
    level: f64,
    y_lo: f64,
    y_hi: f64,
    r_min: f64,
) -> Result<(f64, f64, f64, f64), ExactError> {
    const N: usize = 160;
    if !(level.is_finite() && level > 0.0) {
        return Err(ExactError::Unbounded);
    }
    let x_half = (3.0 * (2.0 * r_min * level).sqrt()).min(0.45 * r_min);
    let scan = |xa: f64, xb: f64, ya: f64, yb: f64| {
        let (sx, sy) = ((xb - xa) / N as f64, (yb - ya) / N as f64);
        let mut bb = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for j in 0..=N {
            let y = ya + j as f64 * sy;
            for i in 0..=N {
                let x = xa + i as f64 * sx;
                if h(x, y) < level {
                    bb = (bb.0.min(x), bb.1.max(x), bb.2.min(y), bb.3.max(y));
                }
            }
        }
        (bb, sx, sy)
    };
    let (c, sx, sy) = scan(-x_half, x_half, y_lo, y_hi);
    if !c.0.is_finite() {
        return Err(ExactError::Unbounded);
    }
    if c.2 <= y_lo || c.3 >= y_hi {
        return Err(ExactError::SectionsTooShort);
    }
    if c.0 <= -x_half || c.1 >= x_half {
        return Err(ExactError::Unbounded);
    }
    let (f, fx, fy) = scan(c.0 - sx, c.1 + sx, c.2 - sy, c.3 + sy);
    Ok((
        f.0 - fx,
        f.1 + fx,
        (f.2 - fy).max(y_lo),
        (f.3 + fy).min(y_hi),
    ))
}
