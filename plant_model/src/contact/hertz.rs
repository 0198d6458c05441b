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
use super::normal::{ContactError, Curve, Material, check_inputs};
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
    // At O only the samples about O are read: the interval of O, the radii's linear
    // interpolation there and the three-point second derivatives at its ends, with the
    // arithmetic of `Curve` (the same bits as its `linear` and `second`; test
    // `curvatures_read_the_sections_as_the_curves_do`). The curve of the separation is built
    // only for the fallback.
    let y = &sections.y0;
    let n = SECTION_SAMPLES;
    let k = y
        .partition_point(|&yy| yy <= 0.0)
        .saturating_sub(1)
        .min(n - 2);
    let s = ((0.0 - y[k]) / (y[k + 1] - y[k])).clamp(0.0, 1.0);
    let lin = |v: &[f64; SECTION_SAMPLES]| v[k] * (1.0 - s) + v[k + 1] * s;
    let rail = matches!(sections.surface, Surface::Rail);
    let r_roller = if rail {
        f64::INFINITY
    } else {
        lin(&sections.r_roller)
    };
    let a = 0.5 * (1.0 / lin(&sections.r_wheel) + 1.0 / r_roller);
    let f_at = |j: usize| sections.z_wheel[j] + sections.z_rail[j];
    let d2 = |j: usize| {
        let j = j.clamp(1, n - 2);
        let (h0, h1) = (y[j] - y[j - 1], y[j + 1] - y[j]);
        let s0 = (f_at(j) - f_at(j - 1)) / h0;
        let s1 = (f_at(j + 1) - f_at(j)) / h1;
        2.0 * (s1 - s0) / (h0 + h1)
    };
    let mut b = 0.5 * (d2(k) * (1.0 - s) + d2(k + 1) * s);
    if b.is_nan() || b <= 0.0 {
        let f = sum_section(sections);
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

/// [`curvatures`] at O from the full curves (the reference of its local reading).
#[cfg(test)]
fn curvatures_at_o_from_curves(sections: &LocalSections) -> (f64, f64) {
    let f = sum_section(sections);
    let rw = super::normal::Radii::new(&sections.y0, sections.r_wheel);
    let rr = super::normal::Radii::new(&sections.y0, sections.r_roller);
    let rail = matches!(sections.surface, Surface::Rail);
    (
        0.5 * (1.0 / rw.linear(0.0) + 1.0 / super::normal::radius_at(&rr, rail, 0.0)),
        0.5 * f.second(0.0),
    )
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

/// `((a/b)^2 E - K) / (K - E)` of [`curvature_ratio`] and its derivative with respect to
/// u = ln k, from dE/dm = (E - K) / (2 m) and dK/dm = (E - k^2 K) / (2 m k^2), dm/du = -2 k^2.
fn curvature_ratio_du(u: f64) -> Result<(f64, f64), ContactError> {
    let k = u.exp();
    let k2 = k * k;
    let m = 1.0 - k2;
    let (kk, ee) = ellipke(m)?;
    let de = -(ee - kk) * k2 / m;
    let dk = -(ee - k2 * kk) / m;
    let num = ee / k2 - kk;
    let den = kk - ee;
    let dnum = de / k2 - 2.0 * ee / k2 - dk;
    let dden = dk - de;
    Ok((num / den, (dnum * den - num * dden) / (den * den)))
}

/// Semi-axis ratio k = b/a <= 1 for a curvature ratio `rho = B/A >= 1` (the Hertz equation,
/// solved on u = ln k by Newton's method inside a bracket, bisecting where a Newton step would
/// leave it; b/a ~ rho^(-2/3) seeds the bracket and the start).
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
    let mut hi = (4.0 * k0).min(1.0 - 1e-9).ln();
    if curvature_ratio(lo.exp())? < rho {
        lo = -40.0;
    }
    if curvature_ratio(hi.exp())? > rho {
        hi = (1.0f64 - 1e-9).ln();
    }
    // The ratio falls with k: above rho at lo, below it at hi.
    let mut u = k0.ln().clamp(lo, hi);
    for _ in 0..100 {
        let (r, dr) = curvature_ratio_du(u)?;
        let f = r - rho;
        if f > 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let newton = u - f / dr;
        let next = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let step = (next - u).abs();
        u = next;
        if step < 1e-14 || hi - lo < 1e-14 {
            break;
        }
    }
    Ok(u.exp())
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

    /// The local reading of the sections at O in [`curvatures`] gives the same bits as the full
    /// curves' `linear` and `second` there, on the shipped S1002/UIC60 geometry (rail and 1 m
    /// roller, dy -2..10 mm, yaw 0 / 25 mrad, both wheels).
    #[test]
    fn curvatures_read_the_sections_as_the_curves_do() {
        use crate::geometry::{Roll, Side};
        let g = crate::geometry::tests::geometry();
        let mut compared = 0;
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for k in 0..=24 {
                let dy = -2e-3 + k as f64 * 0.5e-3;
                for psi in [0.0, 0.025] {
                    let Ok(c) = g.solve(dy, psi, Roll::Equilibrium, surface) else {
                        continue;
                    };
                    for side in [Side::Left, Side::Right] {
                        let s = g.primary_sections(&c, side, surface);
                        let (a, b) = curvatures(&s);
                        let (a_ref, b_ref) = curvatures_at_o_from_curves(&s);
                        assert_eq!(a.to_bits(), a_ref.to_bits(), "A at dy {dy} psi {psi}");
                        if b_ref > 0.0 {
                            assert_eq!(b.to_bits(), b_ref.to_bits(), "B at dy {dy} psi {psi}");
                            compared += 1;
                        }
                    }
                }
            }
        }
        assert!(compared > 100, "{compared} cases with a positive B at O");
    }

    /// The semi-axis ratio satisfies the Hertz equation B/A = ((a/b)^2 E - K) / (K - E) at
    /// curvature ratios from 1 + 1e-6 to 1e4 (to 1e-12 of B/A, and near 1 to the precision the
    /// equation is evaluated with), and falls with the curvature ratio;
    /// the derivative Newton uses equals a central difference.
    #[test]
    fn semi_axis_ratio_solves_the_hertz_equation() {
        let mut prev = 1.0;
        for e in 0..=400 {
            let rho = 10f64.powf(-6.0 + 10.0 * e as f64 / 400.0).min(1e4) + 1.0;
            let k = semi_axis_ratio(rho).unwrap();
            let back = curvature_ratio(k).unwrap();
            // Near rho = 1 the equation itself is evaluated to about 1e-16 / (K - E) only,
            // K - E ~ rho - 1.
            let tol = 1e-12 * rho + 2e-15 / (rho - 1.0);
            assert!((back - rho).abs() < tol, "rho {rho}: k {k}, back {back}");
            assert!(k < prev && k > 0.0, "rho {rho}: k {k} after {prev}");
            prev = k;
        }
        for u in [-6.0, -2.0, -0.5, -0.05] {
            let (_, d) = curvature_ratio_du(u).unwrap();
            let h = 1e-6;
            let fd = (curvature_ratio((u + h).exp()).unwrap()
                - curvature_ratio((u - h).exp()).unwrap())
                / (2.0 * h);
            assert!((d / fd - 1.0).abs() < 1e-6, "u {u}: {d} vs {fd}");
        }
    }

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
