//! Hertz's solution of the normal problem (section 3.4.1): the surfaces near O are replaced by
//! second-order polynomials `z = A x^2 + B y^2`, the contact area is an ellipse of semi-axes a (x)
//! and b (y) and the pressure is ellipsoidal, `p = p0 sqrt(1 - x^2/a^2 - y^2/b^2)`.
//!
//! With the major semi-axis along the direction of the smaller curvature sum, `k = b/a <= 1`,
//! `e^2 = 1 - k^2` and K, E the complete elliptic integrals of modulus e (Johnson, Contact
//! Mechanics, section 4.2):
//!
//! ```text
//! B/A = ((a/b)^2 E - K) / (K - E)          (semi-axis ratio from the curvature ratio)
//! a^3 = 3 N (K - E) / (2 pi E* e^2 A)      (A the smaller curvature sum)
//! p0  = 3 N / (2 pi a b),   delta = p0 b K / E*,   1/E* = 2 (1 - nu^2)/E
//! ```
//!
//! The elliptic integrals come from the `ellip` crate (Boost-derived, pure Rust).
#![allow(clippy::needless_range_loop)]

use super::SECTION_SAMPLES;
use super::normal::{ContactError, Curve, Material, check_inputs, radius_at};
use super::{ELEMENTS, LocalSections, Patch, STRIPS, Surface};
use std::f64::consts::PI;

/// Hertz's solution for one contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzSolution {
    /// Semi-axis along x (rolling direction), m.
    pub a: f64,
    /// Semi-axis along y (lateral), m.
    pub b: f64,
    /// Maximum pressure, Pa.
    pub p0: f64,
    /// Approach of the bodies, m.
    pub penetration: f64,
}

/// Half width of the secant that replaces the local lateral curvature where it is not positive,
/// m (the order of a conformal patch's half width on S1002/UIC60).
pub const SECANT_HALF_WIDTH: f64 = 5.0e-3;

/// Curvature sums `(A, B)` (1/m, as in `z = A x^2 + B y^2`) at O from the sections:
/// longitudinally `A = (1/R_cw + 1/R_cr)/2` (the rolling circles (3.4), (3.6)), laterally
/// `B = f''(0)/2` with `f = z_wheel + z_rail` (3.1).
///
/// Where the local lateral curvature sum is not positive (a conformal contact, the hollow tread
/// on the rail crown, or a point between two crests as the real-time table's interpolation can
/// give) Hertz is undefined there. `B` is then taken at the lowest point of the separation
/// within +-[`SECANT_HALF_WIDTH`] of O, and if it is not positive there either, from the parabola
/// through f at +-h about that point: `B = (f(y+h) + f(y-h) - 2 f(y)) / (2 h^2)` (an
/// equivalent-ellipse fallback; the patch stays centred at O).
pub fn curvatures(sections: &LocalSections) -> (f64, f64) {
    let f = sum_section(sections);
    let rw = Curve::new(&sections.y0, sections.r_wheel);
    let rr = Curve::new(&sections.y0, sections.r_roller);
    let rail = matches!(sections.surface, Surface::Rail);
    let a = 0.5 * (1.0 / rw.linear(0.0) + 1.0 / radius_at(&rr, rail, 0.0));
    let mut b = 0.5 * f.second(0.0);
    if b.is_nan() || b <= 0.0 {
        // Around the lowest sample of the separation within the secant's reach of O (O itself
        // when it is the lowest).
        let h = SECANT_HALF_WIDTH;
        let (lo, hi) = (sections.y0[0], sections.y0[SECTION_SAMPLES - 1]);
        let mut y_min = 0.0;
        let mut f_min = f.value(0.0);
        for k in 0..SECTION_SAMPLES {
            let y = sections.y0[k];
            let v = sections.z_wheel[k] + sections.z_rail[k];
            if y.abs() <= h && v < f_min {
                (y_min, f_min) = (y, v);
            }
        }
        b = 0.5 * f.second(y_min);
        if (b.is_nan() || b <= 0.0) && y_min - h >= lo && y_min + h <= hi {
            b = (f.value(y_min + h) + f.value(y_min - h) - 2.0 * f_min) / (2.0 * h * h);
        }
    }
    (a, b)
}

fn sum_section(s: &LocalSections) -> Curve {
    let mut v = s.z_wheel;
    for (vk, zr) in v.iter_mut().zip(s.z_rail.iter()) {
        *vk += zr;
    }
    Curve::new(&s.y0, v)
}

fn ellipke(m: f64) -> Result<(f64, f64), ContactError> {
    ellip::ellipke(m).map_err(|_| ContactError::Numerical("ellipke"))
}

/// `((a/b)^2 E - K) / (K - E)` as a function of k = b/a: the curvature ratio B/A (major axis
/// along the direction of A) that gives the semi-axis ratio k.
fn curvature_ratio(k: f64) -> Result<f64, ContactError> {
    let m = 1.0 - k * k;
    if m <= 0.0 {
        return Ok(1.0);
    }
    let (kk, ee) = ellipke(m)?;
    Ok((ee / (k * k) - kk) / (kk - ee))
}

/// Semi-axis ratio k = b/a <= 1 for a curvature ratio `rho = B/A >= 1` (the Hertz equation,
/// solved by bisection on ln k; b/a ~ rho^(-2/3) seeds the bracket).
pub fn semi_axis_ratio(rho: f64) -> Result<f64, ContactError> {
    if !(rho.is_finite() && rho >= 1.0) {
        return Err(ContactError::Numerical(
            "curvature ratio must be finite and >= 1",
        ));
    }
    if rho - 1.0 < 1e-12 {
        return Ok(1.0);
    }
    let k0 = rho.powf(-2.0 / 3.0);
    let mut lo = (0.25 * k0).ln();
    let mut hi = (4.0 * k0).min(1.0).ln();
    if curvature_ratio(lo.exp())? < rho {
        lo = -40.0;
    }
    if curvature_ratio(hi.exp())? > rho {
        hi = 0.0;
    }
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        // ratio decreases with k
        if curvature_ratio(mid.exp())? > rho {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-14 {
            break;
        }
    }
    Ok((0.5 * (lo + hi)).exp())
}

/// Hertz's solution for curvature sums A (along x) and B (along y), normal force N, material.
pub fn solve_curvatures(
    a_curv: f64,
    b_curv: f64,
    normal_force: f64,
    material: &Material,
) -> Result<HertzSolution, ContactError> {
    if !(a_curv.is_finite() && b_curv.is_finite() && a_curv > 0.0 && b_curv > 0.0) {
        return Err(ContactError::NonHertzian {
            a: a_curv,
            b: b_curv,
        });
    }
    if !(normal_force.is_finite() && normal_force > 0.0) {
        return Err(ContactError::InvalidNormalForce(normal_force));
    }
    material.validate()?;
    let e_star = material.contact_modulus();
    let (c_small, c_large) = if a_curv <= b_curv {
        (a_curv, b_curv)
    } else {
        (b_curv, a_curv)
    };
    let k = semi_axis_ratio(c_large / c_small)?;
    let m = 1.0 - k * k;
    let (kk, ee, k_minus_e_over_m) = if m < 1e-12 {
        (PI / 2.0, PI / 2.0, PI / 4.0 * (1.0 + 0.375 * m))
    } else {
        let (kk, ee) = ellipke(m)?;
        (kk, ee, (kk - ee) / m)
    };
    let major = (3.0 * normal_force * k_minus_e_over_m / (2.0 * PI * e_star * c_small)).cbrt();
    let minor = k * major;
    let p0 = 3.0 * normal_force / (2.0 * PI * major * minor);
    let penetration = p0 * minor * kk / e_star;
    let _ = ee;
    let (a, b) = if a_curv <= b_curv {
        (major, minor)
    } else {
        (minor, major)
    };
    Ok(HertzSolution {
        a,
        b,
        p0,
        penetration,
    })
}

/// Hertz's solution at the sections' point of contact, as a discretised [`Patch`].
pub fn solve(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
) -> Result<Patch, ContactError> {
    if check_inputs(sections, normal_force, material)? {
        return Ok(Patch::empty());
    }
    let (a_curv, b_curv) = curvatures(sections);
    let sol = solve_curvatures(a_curv, b_curv, normal_force, material)?;
    Ok(patch(&sol, normal_force))
}

/// The Hertzian ellipse as a [`Patch`]: [`STRIPS`] strips across 2b, each strip cut into
/// [`ELEMENTS`] elements with the ellipsoidal pressure at their centres, scaled so the element
/// pressures integrate exactly to `normal_force`. `area` and `p_max` are the analytic pi a b and
/// p0; `a`, `b` the Hertz semi-axes.
pub fn patch(sol: &HertzSolution, normal_force: f64) -> Patch {
    let mut patch = Patch::empty();
    patch_into(sol, normal_force, STRIPS, &mut patch);
    patch
}

/// [`patch`] with `strips` strips (1..=[`STRIPS`], clamped) written into `out` in place (no
/// patch-sized temporaries); strips from `strips` on are left empty. With [`STRIPS`] strips the
/// same bits as [`patch`].
pub fn patch_into(sol: &HertzSolution, normal_force: f64, strips: usize, out: &mut Patch) {
    patch_grid_into(sol, normal_force, strips, ELEMENTS, out);
}

/// [`patch_into`] on `strips` x `elements` (1..=[`STRIPS`], 1..=[`ELEMENTS`], clamped): strip i
/// at `y_i = -b + (i + 1/2) 2b / strips` spans `x = +-a sqrt(1 - y_i^2/b^2)` in `elements` equal
/// elements with the ellipsoidal pressure at their centres, scaled so that they integrate
/// exactly to `normal_force`. With [`ELEMENTS`] elements the same bits as [`patch_into`].
pub fn patch_grid_into(
    sol: &HertzSolution,
    normal_force: f64,
    strips: usize,
    elements: usize,
    out: &mut Patch,
) {
    let (a, b) = (sol.a, sol.b);
    if !(a > 0.0 && b > 0.0) {
        *out = Patch::empty();
        return;
    }
    let n = strips.clamp(1, STRIPS);
    let ne = elements.clamp(1, ELEMENTS);
    let patch = out;
    patch.n_strips = n;
    patch.n_elements = ne;
    patch.dy = 2.0 * b / n as f64;
    let mut sum = 0.0;
    for i in 0..n {
        let y = -b + (i as f64 + 0.5) * patch.dy;
        let h = a * (1.0 - (y / b) * (y / b)).max(0.0).sqrt();
        patch.y[i] = y;
        patch.x_lead[i] = h;
        patch.x_trail[i] = -h;
        let dx = 2.0 * h / ne as f64;
        for j in 0..ne {
            let x = -h + (j as f64 + 0.5) * dx;
            let q = 1.0 - (x / a) * (x / a) - (y / b) * (y / b);
            let p = sol.p0 * q.max(0.0).sqrt();
            patch.p[i][j] = p;
            sum += p * dx * patch.dy;
        }
    }
    let scale = if sum > 0.0 { normal_force / sum } else { 0.0 };
    for row in patch.p[..n].iter_mut() {
        for p in row[..ne].iter_mut() {
            *p *= scale;
        }
        row[ne..].fill(0.0);
    }
    for i in n..STRIPS {
        patch.y[i] = 0.0;
        patch.x_lead[i] = 0.0;
        patch.x_trail[i] = 0.0;
        patch.p[i] = [0.0; ELEMENTS];
    }
    patch.normal_force = normal_force;
    patch.area = PI * a * b;
    patch.p_max = sol.p0;
    patch.centre = (0.0, 0.0);
    patch.a = a;
    patch.b = b;
    patch.penetration = sol.penetration;
}

/// [`solve`] with `strips` strips, written into `out` in place.
pub fn solve_into(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    strips: usize,
    out: &mut Patch,
) -> Result<(), ContactError> {
    if check_inputs(sections, normal_force, material)? {
        *out = Patch::empty();
        return Ok(());
    }
    solve_checked_into(sections, normal_force, material, strips, ELEMENTS, out)
}

/// [`solve_into`] on `strips` x `elements` ([`patch_grid_into`]) for inputs that `check_inputs`
/// has accepted with a positive `normal_force`.
pub(crate) fn solve_checked_into(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    strips: usize,
    elements: usize,
    out: &mut Patch,
) -> Result<(), ContactError> {
    let (a_curv, b_curv) = curvatures(sections);
    let sol = solve_curvatures(a_curv, b_curv, normal_force, material)?;
    patch_grid_into(&sol, normal_force, strips, elements, out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::normal::{Discretisation, REALTIME_HERTZ_GRID};
    use crate::fastsim::{FastsimParams, fastsim};
    use crate::kinematics::Creepage;

    /// FASTSIM on the Hertzian ellipse of [`REALTIME_HERTZ_GRID`] (20 strips x 30 elements)
    /// against the 50 x 50 of [`Discretisation::Full`] and against Kalker's linear theory.
    /// Ellipses of a/b = 0.25 .. 4 at 80 kN (steel, mu 0.5); creepages from the linear range to
    /// full slip (|xi| 1e-5 .. 1e-2 along x, y and both diagonals) with spin 0, 0.1, -0.5,
    /// 2 1/m (tread to flange). Measured: |dF| 0.71 % of mu N, |dM_z| 0.43 % of mu N sqrt(a b)
    /// (the previous real-time ellipse, 25 x 50, on the same cases: 0.15 % / 0.12 %); at
    /// vanishing creepage F_x, F_y and the spin part of F_y within 0.13 % of Kalker's C11, C22,
    /// C23 (25 x 50: 0.08 %). Bounds: 1 % of mu N, 1 % of mu N sqrt(a b), 0.2 %; and the coarser
    /// 16 x 24 grid must exceed 0.9 % (the bound is tight enough to tell grids apart).
    #[test]
    fn realtime_grid_fastsim_error() {
        let m = Material::STEEL;
        let params = FastsimParams {
            young: m.youngs_modulus,
            poisson: m.poisson_ratio,
            mu: 0.5,
            speed: 20.0,
        };
        let n = 80e3;
        let g = params.shear_modulus();
        let (mut full, mut rt) = (Patch::empty(), Patch::empty());
        // (|dF| / (mu N), |dMz| / (mu N c), linear theory) of a grid against 50 x 50.
        let mut errors = |(strips, elements): (usize, usize)| {
            let (mut ef, mut em, mut lin) = (0.0f64, 0.0f64, 0.0f64);
            let mut cases = 0;
            for ratio in [0.25f64, 0.5, 0.8, 1.0, 1.25, 2.0, 4.0] {
                // a/b ~ (B/A)^(-2/3): B/A = ratio^(-3/2) gives a/b near `ratio`
                let a_curv = 0.5 / 0.46;
                let sol = solve_curvatures(a_curv, a_curv * ratio.powf(-1.5), n, &m).unwrap();
                let (sf, ef_) = Discretisation::Full.hertz_grid();
                patch_grid_into(&sol, n, sf, ef_, &mut full);
                patch_grid_into(&sol, n, strips, elements, &mut rt);
                assert_eq!((rt.n_strips, rt.n_elements), (strips, elements));
                assert!((rt.pressure_integral() / n - 1.0).abs() < 1e-12);
                let c = (sol.a * sol.b).sqrt();
                for mag in [1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2] {
                    for (dx, dy) in [(1.0, 0.0), (0.0, 1.0), (0.7, 0.7), (0.7, -0.7)] {
                        for spin in [0.0, 0.1, -0.5, 2.0] {
                            let cr = Creepage {
                                xi_x: mag * dx,
                                xi_y: mag * dy,
                                xi_z: spin,
                            };
                            let tf = fastsim(&full, &cr, &params, None).unwrap();
                            let tr = fastsim(&rt, &cr, &params, None).unwrap();
                            ef = ef.max((tf.fx - tr.fx).hypot(tf.fy - tr.fy) / (0.5 * n));
                            em = em.max((tf.mz - tr.mz).abs() / (0.5 * n * c));
                            cases += 1;
                        }
                    }
                }
                let coef = crate::kalker::KalkerTable::get()
                    .unwrap()
                    .lookup(sol.a / sol.b, m.poisson_ratio)
                    .unwrap();
                let (xi, phi) = (1e-7, 1e-4);
                let creep = |xi_x, xi_y, xi_z| Creepage { xi_x, xi_y, xi_z };
                let t = fastsim(&rt, &creep(xi, 0.0, 0.0), &params, None).unwrap();
                lin = lin.max((t.fx / (-g * c * c * coef.c11 * xi) - 1.0).abs());
                let t = fastsim(&rt, &creep(0.0, xi, 0.0), &params, None).unwrap();
                lin = lin.max((t.fy / (-g * c * c * coef.c22 * xi) - 1.0).abs());
                let t = fastsim(&rt, &creep(0.0, 0.0, phi), &params, None).unwrap();
                lin = lin.max((t.fy / (-g * c * c * c * coef.c23 * phi) - 1.0).abs());
            }
            assert_eq!(cases, 7 * 7 * 4 * 4);
            (ef, em, lin)
        };
        let (ef, em, lin) = errors(REALTIME_HERTZ_GRID);
        let previous = errors((25, 50));
        let coarser = errors((16, 24));
        eprintln!(
            "{REALTIME_HERTZ_GRID:?} against 50 x 50: |dF|/(mu N) {ef:.2e}, |dMz|/(mu N c) \
             {em:.2e}, linear theory {lin:.2e}; 25 x 50: {previous:.3?}; 16 x 24: {coarser:.3?}"
        );
        assert!(ef < 1e-2, "|dF| / (mu N) {ef}");
        assert!(em < 1e-2, "|dMz| / (mu N c) {em}");
        assert!(lin < 2e-3, "linear theory {lin}");
        assert!(coarser.0 > 0.9e-2, "16 x 24: {coarser:?}");
    }
}
