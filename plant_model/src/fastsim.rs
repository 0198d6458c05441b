//! Tangential problem: Kalker's FASTSIM extended to a non-elliptic patch (section 3.6.2, (3.67)).
//!
//! Each strip of the [`Patch`] is swept from its leading edge (`x_lead`, where material enters:
//! the rolling direction is +x) to its trailing edge. In adhesion the traction follows (3.67),
//! integrated from the strip's own leading edge x_l:
//!
//! tau_x = (xi_x / L1 - y xi_z / L3) (x - x_l),
//! tau_y = xi_y / L2 (x - x_l) + xi_z / (2 L3) (x^2 - x_l^2),
//!
//! stepped element by element (the steps are integrated exactly, so an all-adhesion strip
//! reproduces (3.67) at every element centre), and wherever |tau| would exceed the traction
//! bound mu p (Coulomb, local), it is scaled back onto the bound: that element slips.
//!
//! Flexibilities (three, one per creepage component) from the equivalent ellipse (`patch.a`,
//! `patch.b`) and Kalker's coefficients at a/b and nu (see `data/README.md`):
//! L1 = 8a / (3 C11 G), L2 = 8a / (3 C22 G), L3 = pi a sqrt(a/b) / (4 C23 G),
//! G = E / (2 (1 + nu)) (wheel and rail/roller of the same material).
//!
//! Signs: creepages as in [`crate::kinematics`] (wheel minus rail, divided by V); tractions and
//! forces are those acting ON THE WHEEL, opposing the creepage, as in Kalker's linear theory
//! Fx = -G c^2 C11 xi_x, Fy = -G c^2 (C22 xi_y + c C23 xi_z),
//! Mz = -G c^3 (-C23 xi_y + c C33 xi_z), c = sqrt(a b). By construction of L1, L2, L3, FASTSIM
//! on an elliptic patch reproduces Fx (C11), Fy (C22 and C23) at vanishing creepage. Its spin
//! moment does not carry C33: on an ellipse in adhesion FASTSIM gives
//! Mz = -8 a^2 b^3 xi_z / (15 L3) (i.e. a C33 of 32 C23 (b/a)^{3/2} / (15 pi)) and
//! Mz = 3 pi a^2 b C22 G xi_y / 32 (a C23 of 3 pi C22 (a/b)^{1/2} / 32); the tests state both.
//!
//! Mz is the moment about the z axis through the ORIGIN of the patch coordinates (the
//! geometric contact point O, where the creepages are defined); [`TangentialSolution::mz_about`]
//! moves it to another point (e.g. the patch centroid).
//!
//! At full slip the traction of each element points against (xi_x / L1, xi_y / L2), i.e.
//! against (C11 xi_x, C22 xi_y), not exactly against (xi_x, xi_y) unless C11 = C22 (a property
//! of FASTSIM with three flexibilities; a few degrees for the usual a/b).
//!
//! Sliding velocity of a slipping element (rolling speed V): s_x = V L1 (tau_x - tau*_x) / h,
//! s_y = V L2 (tau_y - tau*_y) / h, with tau* the traction the element would have in adhesion
//! and h the step from the previous element (this is s = V (w - L dtau/dx) of the simplified
//! theory, exactly 0 in adhesion). Its magnitude is kept and its direction set opposite to the
//! traction (Coulomb); with L1 = L2 the two coincide. Frictional power
//! P = sum |tau| |s| dA over the elements (W).
//!
//! Allocation-free; the per-element traction and sliding velocity go into an optional
//! caller-provided [`TractionField`].

use thiserror::Error;

use crate::contact::{ELEMENT_CENTRES, ELEMENTS, Patch, STRIPS};
use crate::kalker::{KalkerCoefficients, KalkerError, KalkerTable};
use crate::kinematics::Creepage;

/// Errors of the tangential problem.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FastsimError {
    #[error("{name} = {value} is not a valid value ({allowed})")]
    Parameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("creepage {0} is not finite")]
    Creepage(&'static str),
    #[error("patch: {0}")]
    Patch(&'static str),
    #[error(transparent)]
    Kalker(#[from] KalkerError),
}

/// Material, friction and speed of one contact (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FastsimParams {
    /// Young's modulus E, Pa (both bodies).
    pub young: f64,
    /// Poisson's ratio nu (both bodies).
    pub poisson: f64,
    /// Coulomb friction coefficient mu.
    pub mu: f64,
    /// Rolling speed V, m/s (only scales the sliding velocities and the frictional power).
    pub speed: f64,
}

impl FastsimParams {
    /// Shear modulus G = E / (2 (1 + nu)), Pa.
    pub fn shear_modulus(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }
}

/// FASTSIM flexibility parameters, m/Pa.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Flexibilities {
    pub l1: f64,
    pub l2: f64,
    pub l3: f64,
}

impl Flexibilities {
    /// L1 = 8a/(3 C11 G), L2 = 8a/(3 C22 G), L3 = pi a sqrt(a/b)/(4 C23 G) (data/README.md).
    pub fn from_ellipse(a: f64, b: f64, g: f64, c: &KalkerCoefficients) -> Self {
        Flexibilities {
            l1: 8.0 * a / (3.0 * c.c11 * g),
            l2: 8.0 * a / (3.0 * c.c22 * g),
            l3: std::f64::consts::PI * a * (a / b).sqrt() / (4.0 * c.c23 * g),
        }
    }
}

/// Traction and sliding velocity of one element.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ElementTraction {
    /// Tangential traction on the wheel (tau_x, tau_y), Pa.
    pub tau_x: f64,
    pub tau_y: f64,
    /// Sliding velocity of the wheel relative to the rail/roller (s_x, s_y), m/s (0 in adhesion).
    pub s_x: f64,
    pub s_y: f64,
    /// Element area, m^2.
    pub area: f64,
    /// True when the element slips (traction on the bound mu p).
    pub slip: bool,
}

/// Per-element results, indexed like [`Patch::p`]: `[strip][element]`.
pub type TractionField = [[ElementTraction; ELEMENTS]; STRIPS];

/// A zeroed [`TractionField`] (about 120 kB: keep it in a long-lived buffer, e.g. boxed).
pub fn empty_field() -> TractionField {
    [[ElementTraction::default(); ELEMENTS]; STRIPS]
}

/// Result of the tangential problem for one patch (forces on the wheel, contact frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TangentialSolution {
    /// Longitudinal and lateral creep forces, N.
    pub fx: f64,
    pub fy: f64,
    /// Spin moment about z through the patch origin O, N m.
    pub mz: f64,
    /// Slipping area over total area, 0..1.
    pub slip_fraction: f64,
    /// Frictional power sum |tau| |s| dA, W.
    pub friction_power: f64,
    /// The flexibilities used, m/Pa.
    pub flexibilities: Flexibilities,
}

impl TangentialSolution {
    /// Spin moment about the z axis through (x, y) of the patch frame, N m.
    pub fn mz_about(&self, x: f64, y: f64) -> f64 {
        self.mz - (x * self.fy - y * self.fx)
    }
}

fn check_param(
    name: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), FastsimError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(FastsimError::Parameter {
            name,
            value,
            allowed,
        })
    }
}

/// Solve the tangential problem on `patch` for `creep` (FASTSIM, (3.67)); see the module doc.
/// An empty patch (no strips or no load) gives a zero solution. If `field` is given, every
/// element's traction and sliding velocity is written into it (elements outside the patch are
/// zeroed).
pub fn fastsim(
    patch: &Patch,
    creep: &Creepage,
    params: &FastsimParams,
    field: Option<&mut TractionField>,
) -> Result<TangentialSolution, FastsimError> {
    check_param("E", params.young, params.young > 0.0, "> 0 Pa")?;
    check_param(
        "nu",
        params.poisson,
        (0.0..=0.5).contains(&params.poisson),
        "0..0.5",
    )?;
    check_param("mu", params.mu, params.mu >= 0.0, ">= 0")?;
    check_param("V", params.speed, params.speed >= 0.0, ">= 0 m/s")?;
    for (x, name) in [
        (creep.xi_x, "xi_x"),
        (creep.xi_y, "xi_y"),
        (creep.xi_z, "xi_z"),
    ] {
        if !x.is_finite() {
            return Err(FastsimError::Creepage(name));
        }
    }

    let mut field = field;
    if let Some(f) = field.as_deref_mut() {
        for row in f.iter_mut() {
            row.fill(ElementTraction::default());
        }
    }

    let n_strips = patch.n_strips.min(STRIPS);
    if patch.normal_force.is_nan() {
        return Err(FastsimError::Patch("normal force is NaN"));
    }
    if n_strips == 0 || patch.normal_force <= 0.0 {
        return Ok(TangentialSolution::default());
    }
    if !(patch.a.is_finite() && patch.b.is_finite() && patch.a > 0.0 && patch.b > 0.0) {
        return Err(FastsimError::Patch(
            "equivalent semi-axes must be finite and positive",
        ));
    }
    if !(patch.dy.is_finite() && patch.dy > 0.0) {
        return Err(FastsimError::Patch(
            "strip width must be finite and positive",
        ));
    }

    let g = params.shear_modulus();
    let coef = KalkerTable::get()?.lookup(patch.a / patch.b, params.poisson)?;
    let flex = Flexibilities::from_ellipse(patch.a, patch.b, g, &coef);
    let (l1, l2, l3) = (flex.l1, flex.l2, flex.l3);
    let (xi_x, xi_y, xi_z) = (creep.xi_x, creep.xi_y, creep.xi_z);
    let v = params.speed;

    // Pressures first, so the sweep below needs no test per element.
    for i in 0..n_strips {
        if patch.element_length(i) == 0.0 {
            continue;
        }
        if !patch.y[i].is_finite() {
            return Err(FastsimError::Patch("strip position is not finite"));
        }
        // Finite and non-negative (NaN fails both comparisons), counted branch-free.
        let bad = patch.p[i][..patch.elements()]
            .iter()
            .fold(0u32, |n, &p| n + u32::from(!(0.0..=f64::MAX).contains(&p)));
        if bad > 0 {
            return Err(FastsimError::Patch(
                "pressure must be finite and non-negative",
            ));
        }
    }

    // Non-empty strips, swept LANES at a time: the strips are independent, and the traction
    // recursion along one strip is a serial chain (a square root and a division per slipping
    // element), so interleaving strips keeps the pipelines full. Each strip's arithmetic is
    // the same as swept alone; only the order of the sums over the patch differs.
    let mut rows = [0usize; STRIPS];
    let mut n_rows = 0;
    for i in 0..n_strips {
        if patch.element_length(i) != 0.0 {
            rows[n_rows] = i;
            n_rows += 1;
        }
    }
    let cy = xi_y / l2;
    let cz = xi_z / (2.0 * l3);
    let mu = params.mu;
    let k = Sweep {
        xi_x,
        xi_z,
        l1,
        l2,
        l3,
        cy,
        cz,
        mu,
        v,
    };
    // without a field to fill, the sweep computes no slip velocities
    let acc = match field {
        Some(f) => sweep_dispatch::<true>(patch, &rows[..n_rows], &k, Some(f)),
        None => sweep_dispatch::<false>(patch, &rows[..n_rows], &k, None),
    };
    let sum = |a: &[f64; LANES]| (a[0] + a[1]) + (a[2] + a[3]);
    let (fx, fy, mz) = (sum(&acc[0]), sum(&acc[1]), sum(&acc[2]));
    let (area, slip_area, power) = (sum(&acc[3]), sum(&acc[4]), sum(&acc[5]));

    Ok(TangentialSolution {
        fx,
        fy,
        mz,
        slip_fraction: if area > 0.0 { slip_area / area } else { 0.0 },
        friction_power: power,
        flexibilities: flex,
    })
}

/// Strips [`fastsim`] sweeps at a time.
const LANES: usize = 4;

/// The constants of [`sweep`].
#[derive(Clone, Copy)]
struct Sweep {
    xi_x: f64,
    xi_z: f64,
    l1: f64,
    l2: f64,
    l3: f64,
    cy: f64,
    cz: f64,
    mu: f64,
    v: f64,
}

/// [`sweep`] compiled for AVX2 where the processor has it (its lanes four wide), else for the
/// build's baseline; the same operations in the same order, so the same results.
fn sweep_dispatch<const FIELD: bool>(
    patch: &Patch,
    rows: &[usize],
    k: &Sweep,
    field: Option<&mut TractionField>,
) -> [[f64; LANES]; 6] {
    #[cfg(target_arch = "x86_64")]
    if crate::isa::has_avx2() {
        // SAFETY: the processor has AVX2 (checked just above).
        return unsafe { sweep_avx2::<FIELD>(patch, rows, k, field) };
    }
    sweep::<FIELD>(patch, rows, k, field)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sweep_avx2<const FIELD: bool>(
    patch: &Patch,
    rows: &[usize],
    k: &Sweep,
    field: Option<&mut TractionField>,
) -> [[f64; LANES]; 6] {
    sweep::<FIELD>(patch, rows, k, field)
}

/// The traction sweep of [`fastsim`] over the non-empty strips `rows`, [`LANES`] at a time: per
/// lane the sums of fx, fy, mz, area, slip area and friction power. The slip velocities are
/// computed, and the field filled, only with `FIELD`.
#[inline(always)]
fn sweep<const FIELD: bool>(
    patch: &Patch,
    rows: &[usize],
    k: &Sweep,
    field: Option<&mut TractionField>,
) -> [[f64; LANES]; 6] {
    let Sweep {
        xi_x,
        xi_z,
        l1,
        l2,
        l3,
        cy,
        cz,
        mu,
        v,
    } = *k;
    let mut field = field;
    let mut acc = [[0.0f64; LANES]; 6]; // fx, fy, mz, area, slip area, power
    for group in rows.chunks(LANES) {
        let m = group.len();
        let mut dx = [0.0; LANES];
        let mut da = [0.0; LANES];
        let mut y = [0.0; LANES];
        let mut gx = [0.0; LANES];
        let mut trail = [0.0; LANES];
        let mut x_prev = [0.0; LANES];
        for (l, &i) in group.iter().enumerate() {
            dx[l] = patch.element_length(i);
            da[l] = dx[l] * patch.dy;
            y[l] = patch.y[i];
            // rate of tau_x along x in adhesion, constant over the strip (3.67)
            gx[l] = xi_x / l1 - y[l] * xi_z / l3;
            trail[l] = patch.x_trail[i];
            x_prev[l] = patch.x_lead[i];
        }
        let (mut tx, mut ty) = ([0.0; LANES], [0.0; LANES]);
        // per strip, the sums over its elements of fx, fy, mz, slipping elements and power per
        // unit element area (the strip's elements share it: multiplied once at its end)
        let mut strip = [[0.0f64; LANES]; 5];
        let ne = patch.elements();
        for j in (0..ne).rev() {
            for l in 0..m {
                let i = group[l];
                let x = trail[l] + ELEMENT_CENTRES[j] * dx[l];
                let h = x_prev[l] - x;
                let p = patch.p[i][j];
                // adhesion step of (3.67) from x_prev to x (x < x_prev)
                let tx_h = tx[l] - gx[l] * h;
                let ty_h = ty[l] - cy * h - cz * (x_prev[l] * x_prev[l] - x * x);
                let bound = mu * p;
                let m2 = tx_h * tx_h + ty_h * ty_h;
                let slipping = m2 > bound * bound;
                let (mut sx, mut sy) = (0.0, 0.0);
                if slipping {
                    // m2 > 0 here
                    let mag = m2.sqrt();
                    let k = bound / mag;
                    tx[l] = tx_h * k;
                    ty[l] = ty_h * k;
                    // |s| from s = V L (tau - tau*) / h; direction opposite to the traction
                    let (ex, ey) = (l1 * (tx[l] - tx_h), l2 * (ty[l] - ty_h));
                    let s_mag = v * (ex * ex + ey * ey).sqrt() / h;
                    if FIELD {
                        sx = -s_mag * tx_h / mag;
                        sy = -s_mag * ty_h / mag;
                    }
                    strip[3][l] += 1.0;
                    strip[4][l] += bound * s_mag;
                } else {
                    tx[l] = tx_h;
                    ty[l] = ty_h;
                }
                strip[0][l] += tx[l];
                strip[1][l] += ty[l];
                strip[2][l] += x * ty[l] - y[l] * tx[l];
                if FIELD && let Some(f) = field.as_deref_mut() {
                    f[i][j] = ElementTraction {
                        tau_x: tx[l],
                        tau_y: ty[l],
                        s_x: sx,
                        s_y: sy,
                        area: da[l],
                        slip: slipping,
                    };
                }
                x_prev[l] = x;
            }
        }
        for l in 0..m {
            acc[0][l] += strip[0][l] * da[l];
            acc[1][l] += strip[1][l] * da[l];
            acc[2][l] += strip[2][l] * da[l];
            acc[3][l] += ne as f64 * da[l];
            acc[4][l] += strip[3][l] * da[l];
            acc[5][l] += strip[4][l] * da[l];
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kalker::coefficients;
    use std::f64::consts::PI;

    const E: f64 = 210e9; // Table 3.1 (GPa, see DESIGN.md)
    const NU: f64 = 0.3;
    const MU: f64 = 0.35;
    const N: f64 = 80e3;

    fn params() -> FastsimParams {
        FastsimParams {
            young: E,
            poisson: NU,
            mu: MU,
            speed: 20.0,
        }
    }

    fn creep(xi_x: f64, xi_y: f64, xi_z: f64) -> Creepage {
        Creepage { xi_x, xi_y, xi_z }
    }

    fn g() -> f64 {
        E / (2.0 * (1.0 + NU))
    }

    /// Elliptic patches of different shape (a/b = 0.6, 1, 1.5).
    fn patches() -> [Patch; 3] {
        [
            Patch::ellipse(4.2e-3, 7.0e-3, N).unwrap(),
            Patch::ellipse(5.5e-3, 5.5e-3, N).unwrap(),
            Patch::ellipse(7.2e-3, 4.8e-3, N).unwrap(),
        ]
    }

    /// The AVX2 build of the traction sweep gives the baseline build's sums and field to the
    /// bit, in adhesion and in gross slip, with and without the field.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sweep_on_avx2_equals_the_baseline_build() {
        if !crate::isa::has_avx2() {
            eprintln!("no AVX2 here: nothing to compare");
            return;
        }
        for p in patches() {
            let rows: Vec<usize> = (0..p.n_strips)
                .filter(|&i| p.x_lead[i] > p.x_trail[i])
                .collect();
            for (xi_x, xi_z, mu) in [(1e-6, 1e-4, 0.35), (3e-3, 0.5, 0.35), (-8e-3, -2.0, 0.2)] {
                let k = Sweep {
                    xi_x,
                    xi_z,
                    l1: 4.0e-14,
                    l2: 4.5e-14,
                    l3: 3.5e-14,
                    cy: xi_x / 4.5e-14,
                    cz: 0.5 * xi_z / 3.5e-14,
                    mu,
                    v: 20.0,
                };
                // SAFETY: AVX2 is present (checked above).
                let avx = unsafe { sweep_avx2::<false>(&p, &rows, &k, None) };
                let base = sweep::<false>(&p, &rows, &k, None);
                assert_eq!(avx, base);
                // the first set sticks everywhere, the others slip
                let slip: f64 = base[4].iter().sum();
                assert_eq!(slip == 0.0, xi_x == 1e-6, "slip area {slip}");
                let mut fa = Box::new(empty_field());
                let mut fb = Box::new(empty_field());
                // SAFETY: as above.
                let avx = unsafe { sweep_avx2::<true>(&p, &rows, &k, Some(&mut fa)) };
                assert_eq!(avx, sweep::<true>(&p, &rows, &k, Some(&mut fb)));
                assert!(fa == fb);
            }
        }
    }

    /// At vanishing creepage (no slip anywhere) FASTSIM reproduces Kalker's linear theory for
    /// Fx (C11), Fy (C22) and the spin part of Fy (C23). The only difference is the midpoint
    /// quadrature over the 50 strips (~1e-4 for the polynomials involved, a little more for the
    /// (1 - y^2/b^2)^{3/2} of the spin term), hence 0.2 %.
    #[test]
    fn small_creepage_matches_linear_theory() {
        for p in patches() {
            let c = coefficients(p.a / p.b, NU).unwrap();
            let cc = (p.a * p.b).sqrt();
            let gg = g();
            let xi = 1e-6;
            let phi = 1e-4; // 1/m: c phi ~ 5e-7, as small as xi

            let sx = fastsim(&p, &creep(xi, 0.0, 0.0), &params(), None).unwrap();
            let fx_lin = -gg * cc * cc * c.c11 * xi;
            assert_eq!(sx.slip_fraction, 0.0);
            assert!(
                (sx.fx / fx_lin - 1.0).abs() < 2e-3,
                "Fx {} vs {fx_lin}",
                sx.fx
            );
            assert!(sx.fy.abs() < 1e-9 * fx_lin.abs());

            let sy = fastsim(&p, &creep(0.0, xi, 0.0), &params(), None).unwrap();
            let fy_lin = -gg * cc * cc * c.c22 * xi;
            assert!(
                (sy.fy / fy_lin - 1.0).abs() < 2e-3,
                "Fy {} vs {fy_lin}",
                sy.fy
            );

            let sz = fastsim(&p, &creep(0.0, 0.0, phi), &params(), None).unwrap();
            let fy_spin = -gg * cc.powi(3) * c.c23 * phi;
            assert!(
                (sz.fy / fy_spin - 1.0).abs() < 2e-3,
                "Fy(spin) {} vs {fy_spin}",
                sz.fy
            );
            assert!(
                sz.fx.abs() < 1e-9 * fy_spin.abs(),
                "no Fx from spin on an ellipse"
            );

            // Spin moment: FASTSIM's own closed form -8 a^2 b^3 phi / (15 L3) (not C33).
            let l3 = sz.flexibilities.l3;
            let mz_fs = -8.0 * p.a.powi(2) * p.b.powi(3) * phi / (15.0 * l3);
            assert!(
                (sz.mz / mz_fs - 1.0).abs() < 3e-3,
                "Mz {} vs {mz_fs}",
                sz.mz
            );
            let mz_lin = -gg * cc.powi(4) * c.c33 * phi;
            let ratio = 32.0 * c.c23 * (p.b / p.a).powf(1.5) / (15.0 * PI * c.c33);
            assert!((mz_fs / mz_lin - ratio).abs() < 1e-12);
            // Mz from lateral creepage: 3 pi a^2 b C22 G xi_y / 32 against G c^3 C23 xi_y.
            let mzy_fs = 3.0 * PI * p.a.powi(2) * p.b * c.c22 * gg * xi / 32.0;
            assert!(
                (sy.mz / mzy_fs - 1.0).abs() < 3e-3,
                "Mz(xi_y) {} vs {mzy_fs}",
                sy.mz
            );
            let mzy_lin = gg * cc.powi(3) * c.c23 * xi;
            println!(
                "a/b {:.2}: Fx/lin {:.5}, Fy/lin {:.5}, Fy_spin/lin {:.5}, Mz_spin/lin(C33) {:.4}, \
                 Mz_xi_y/lin(C23) {:.4}",
                p.a / p.b,
                sx.fx / fx_lin,
                sy.fy / fy_lin,
                sz.fy / fy_spin,
                sz.mz / mz_lin,
                sy.mz / mzy_lin
            );
        }
    }

    /// Linear superposition holds in adhesion: combined creepage = sum of the parts.
    #[test]
    fn adhesion_is_linear() {
        let p = &patches()[1];
        let a = fastsim(p, &creep(1e-6, 0.0, 0.0), &params(), None).unwrap();
        let b = fastsim(p, &creep(0.0, 2e-6, 0.0), &params(), None).unwrap();
        let c = fastsim(p, &creep(0.0, 0.0, 1e-4), &params(), None).unwrap();
        let s = fastsim(p, &creep(1e-6, 2e-6, 1e-4), &params(), None).unwrap();
        assert_eq!(s.slip_fraction, 0.0);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-30);
        assert!(rel(s.fx, a.fx + b.fx + c.fx) < 1e-9);
        assert!(rel(s.fy, a.fy + b.fy + c.fy) < 1e-9);
        assert!(rel(s.mz, a.mz + b.mz + c.mz) < 1e-9);
    }

    #[test]
    fn zero_creepage_gives_zero_force() {
        for p in patches() {
            let mut f = Box::new(empty_field());
            let s = fastsim(&p, &creep(0.0, 0.0, 0.0), &params(), Some(&mut f)).unwrap();
            assert_eq!((s.fx, s.fy, s.mz, s.friction_power), (0.0, 0.0, 0.0, 0.0));
            assert_eq!(s.slip_fraction, 0.0);
            assert!(
                f.iter()
                    .flatten()
                    .all(|e| e.tau_x == 0.0 && e.tau_y == 0.0 && !e.slip)
            );
        }
    }

    /// Coulomb: |F| <= mu N for every creepage, and |F| -> mu N at large creepage.
    #[test]
    fn saturation_and_coulomb_bound() {
        for p in patches() {
            let n = p.pressure_integral();
            assert!((n / N - 1.0).abs() < 1e-12);
            for k in 0..40 {
                let xi = 1e-5 * 1.4f64.powi(k);
                for (cx, cy, cz) in [
                    (1.0, 0.0, 0.0),
                    (0.0, 1.0, 0.0),
                    (0.6, -0.8, 0.0),
                    (0.5, 0.5, 20.0),
                ] {
                    let s =
                        fastsim(&p, &creep(cx * xi, cy * xi, cz * xi), &params(), None).unwrap();
                    let f = s.fx.hypot(s.fy);
                    assert!(f <= MU * N * (1.0 + 1e-12), "|F| {f} > mu N");
                }
            }
            for (cx, cy) in [(1.0, 0.0), (0.0, 1.0), (0.6, -0.8)] {
                let s = fastsim(&p, &creep(cx, cy, 0.0), &params(), None).unwrap();
                let f = s.fx.hypot(s.fy);
                assert!(f / (MU * N) > 0.995, "|F|/(mu N) = {}", f / (MU * N));
                assert!(s.slip_fraction > 0.999);
                // direction: opposite to (xi_x / L1, xi_y / L2), i.e. to (C11 xi_x, C22 xi_y):
                // with three flexibilities FASTSIM's full-slip force is not exactly opposite to
                // the creepage unless C11 = C22 (a property of the method, see the module doc)
                let fl = s.flexibilities;
                let (dx, dy) = (cx / fl.l1, cy / fl.l2);
                let dn = dx.hypot(dy);
                assert!((s.fx / f + dx / dn).abs() < 1e-3 && (s.fy / f + dy / dn).abs() < 1e-3);
                // full sliding: power -> mu N V |xi| (the elastic part is negligible at xi = 1)
                let pw = MU * N * params().speed * cx.hypot(cy);
                assert!(
                    (s.friction_power / pw - 1.0).abs() < 0.01,
                    "{} vs {pw}",
                    s.friction_power
                );
            }
        }
    }

    /// xi -> -xi gives F -> -F, Mz -> -Mz (slip fraction and power unchanged).
    #[test]
    fn sign_symmetry() {
        for p in patches() {
            for c in [
                creep(1e-3, 0.0, 0.0),
                creep(2e-4, -1e-3, 0.3),
                creep(-5e-3, 2e-3, -1.0),
            ] {
                let a = fastsim(&p, &c, &params(), None).unwrap();
                let b = fastsim(&p, &creep(-c.xi_x, -c.xi_y, -c.xi_z), &params(), None).unwrap();
                let tol = 1e-12 * MU * N;
                assert!((a.fx + b.fx).abs() < tol && (a.fy + b.fy).abs() < tol);
                assert!((a.mz + b.mz).abs() < tol * 1e-2);
                assert_eq!(a.slip_fraction, b.slip_fraction);
                assert!((a.friction_power - b.friction_power).abs() <= 1e-12 * a.friction_power);
            }
        }
    }

    /// The slip area grows monotonically from 0 (small creepage) to 1 (large), and so do |F|
    /// and the frictional power.
    #[test]
    fn slip_fraction_rises_monotonically() {
        for p in patches() {
            let (mut prev_k, mut prev_f, mut prev_p) = (0.0, 0.0, 0.0);
            let mut first = true;
            for k in 0..60 {
                let xi = 1e-7 * 1.3f64.powi(k);
                let s = fastsim(&p, &creep(0.8 * xi, 0.6 * xi, 0.0), &params(), None).unwrap();
                if first {
                    assert_eq!(s.slip_fraction, 0.0);
                    first = false;
                }
                let f = s.fx.hypot(s.fy);
                assert!(s.slip_fraction >= prev_k, "slip fraction fell at xi {xi}");
                // (|F| reaches mu N to rounding: allow 1e-12 mu N of round-off once saturated)
                assert!(
                    f >= prev_f - 1e-12 * MU * N && s.friction_power >= prev_p,
                    "xi {xi}: |F| {f} (prev {prev_f}), P {} (prev {prev_p})",
                    s.friction_power
                );
                (prev_k, prev_f, prev_p) = (s.slip_fraction, f, s.friction_power);
            }
            assert_eq!(prev_k, 1.0);
        }
    }

    /// Continuum simplified theory for pure longitudinal creepage on a Hertz ellipse: on each
    /// strip tau = min(xi_x (a' - x) / L1, mu p(x, y)) (in adhesion the line, once it meets the
    /// bound the strip slips to its trailing edge), integrated finely.
    fn continuum_fx(a: f64, b: f64, xi: f64, l1: f64) -> f64 {
        let p0 = 3.0 * N / (2.0 * PI * a * b);
        let (ny, nx) = (2000, 2000);
        let dy = 2.0 * b / ny as f64;
        let mut f = 0.0;
        for i in 0..ny {
            let y = -b + (i as f64 + 0.5) * dy;
            let ah = a * (1.0 - (y / b).powi(2)).sqrt();
            let dx = 2.0 * ah / nx as f64;
            for j in 0..nx {
                let x = -ah + (j as f64 + 0.5) * dx;
                let p = p0 * (1.0 - (x / a).powi(2) - (y / b).powi(2)).max(0.0).sqrt();
                f += (xi * (ah - x) / l1).min(MU * p) * dx * dy;
            }
        }
        -f
    }

    /// Mesh convergence of the saturation curve: on 12, 25 and 50 strips the FASTSIM curve
    /// Fx(xi_x) approaches the continuum one, its error falls with refinement and is below 1 % of
    /// mu N on the 50 x 50 mesh.
    #[test]
    fn saturation_curve_converges_with_the_mesh() {
        let (a, b) = (5.5e-3, 5.5e-3);
        let l1 = Flexibilities::from_ellipse(a, b, g(), &coefficients(1.0, NU).unwrap()).l1;
        let mut worst = [0.0f64; 3];
        for xi in [2e-4, 5e-4, 1e-3, 2e-3, 4e-3] {
            let reference = continuum_fx(a, b, xi, l1);
            for (k, n) in [12usize, 25, 50].into_iter().enumerate() {
                let p = Patch::ellipse_with_strips(a, b, N, n).unwrap();
                let s = fastsim(&p, &creep(xi, 0.0, 0.0), &params(), None).unwrap();
                worst[k] = worst[k].max((s.fx - reference).abs() / (MU * N));
            }
        }
        println!("saturation-curve error / (mu N) on 12, 25, 50 strips: {worst:?}");
        assert!(worst[2] < worst[1] && worst[1] < worst[0], "{worst:?}");
        assert!(worst[2] < 0.01, "{worst:?}");
    }

    /// The per-element field: sliding only in slip elements, opposite to the traction, with the
    /// traction on the bound there; its sums give the totals.
    #[test]
    fn element_field_is_consistent() {
        let p = &patches()[2];
        let mut f = Box::new(empty_field());
        let s = fastsim(p, &creep(1.5e-3, -8e-4, 0.4), &params(), Some(&mut f)).unwrap();
        assert!(s.slip_fraction > 0.05 && s.slip_fraction < 0.95);
        let (mut fx, mut fy, mut pw, mut area) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..p.n_strips {
            for j in 0..ELEMENTS {
                let e = f[i][j];
                fx += e.tau_x * e.area;
                fy += e.tau_y * e.area;
                area += e.area;
                let t = e.tau_x.hypot(e.tau_y);
                let sv = e.s_x.hypot(e.s_y);
                pw += t * sv * e.area;
                if e.slip {
                    assert!((t - MU * p.p[i][j]).abs() <= 1e-9 * t.max(1.0));
                    assert!(e.tau_x * e.s_x + e.tau_y * e.s_y <= 0.0);
                } else {
                    assert_eq!(sv, 0.0);
                    assert!(t <= MU * p.p[i][j]);
                }
            }
        }
        assert!((fx - s.fx).abs() < 1e-9 * MU * N && (fy - s.fy).abs() < 1e-9 * MU * N);
        assert!((pw - s.friction_power).abs() <= 1e-9 * s.friction_power);
        assert!((area / p.area - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_and_empty_patches() {
        let p = &patches()[0];
        let ok = creep(1e-3, 0.0, 0.0);
        assert!(matches!(
            fastsim(p, &creep(f64::NAN, 0.0, 0.0), &params(), None),
            Err(FastsimError::Creepage(_))
        ));
        for bad in [
            FastsimParams {
                mu: -0.1,
                ..params()
            },
            FastsimParams {
                mu: f64::NAN,
                ..params()
            },
            FastsimParams {
                young: 0.0,
                ..params()
            },
            FastsimParams {
                poisson: 0.7,
                ..params()
            },
            FastsimParams {
                speed: f64::INFINITY,
                ..params()
            },
        ] {
            assert!(fastsim(p, &ok, &bad, None).is_err());
        }
        let s = fastsim(&Patch::empty(), &ok, &params(), None).unwrap();
        assert_eq!(s, TangentialSolution::default());
        let mut q = p.clone();
        q.p[3][7] = f64::NAN;
        assert!(fastsim(&q, &ok, &params(), None).is_err());
        let mut q = p.clone();
        q.a = 0.0;
        assert!(fastsim(&q, &ok, &params(), None).is_err());
        let mut q = p.clone();
        q.n_strips = 1000; // clamped to STRIPS, no panic
        assert!(fastsim(&q, &ok, &params(), None).is_ok());
        let zero = Patch::ellipse(5e-3, 5e-3, 0.0).unwrap();
        assert_eq!(fastsim(&zero, &ok, &params(), None).unwrap().fx, 0.0);
        assert!(Patch::ellipse(0.0, 1e-3, N).is_err());
        assert!(Patch::ellipse(1e-3, 1e-3, f64::NAN).is_err());
    }

    /// The Hertzian patch: discrete force equals N, area -> pi a b, p_max -> 3N/(2 pi a b).
    #[test]
    fn hertz_ellipse_patch() {
        for p in patches() {
            assert!((p.pressure_integral() / N - 1.0).abs() < 1e-12);
            assert!(
                (p.area / (PI * p.a * p.b) - 1.0).abs() < 5e-3,
                "area {}",
                p.area
            );
            let p0 = 3.0 * N / (2.0 * PI * p.a * p.b);
            assert!(
                (p.p_max / p0 - 1.0).abs() < 5e-3,
                "p_max {} vs {p0}",
                p.p_max
            );
        }
    }
}
