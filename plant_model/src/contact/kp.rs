//! The Kik-Piotrowski (KP) method (section 3.4.2; Kik and Piotrowski, refs. [60, 83, 84]): the
//! contact zone is the interpenetration region of the undeformed surfaces pushed together by the
//! virtual penetration `delta0 = epsilon delta` (epsilon = 0.55), the pressure is semi-elliptic
//! along each strip with its maximum proportional to the strip length, and p0 follows from the
//! half-space displacement at the initial point of contact, which must equal the approach.
//!
//! Given the normal force N the approach delta is found by a one-dimensional root search (the
//! method itself is non-iterative for a given delta); the pressure is finally scaled so it
//! integrates exactly to N. Separate interpenetration intervals are separate patches sharing the
//! same approach of the bodies: each has its own initial point (deepest point of its interval),
//! local approach `delta - f(y_ref)` and p0, and the forces follow, summing to N. Where the KP
//! method neglects the patches' interaction through the half-space, here each patch's
//! displacement at its reference point counts the others' pressure too ([`sets_force`]): the
//! patches of one window (one tangent plane). Contact points solved in windows of their own
//! (`case::ContactContext`'s split windows, the plants' separate contact points) do not
//! interact.
#![allow(clippy::needless_range_loop)]

use super::normal::{
    ContactError, Curve, InfluenceRule, MAX_PATCHES, Material, Radii, Resolution, StripSet,
    WarmStart, check_inputs, kp_p0, radius_at, scale_pressure, search_penetration,
};
use super::{LocalSections, Patch, SECTION_SAMPLES, Surface, hertz};

/// The KP approach scaling factor epsilon of `delta0 = epsilon delta`.
pub const EPSILON: f64 = 0.55;

/// An interval of the lateral coordinate where the interpenetration is positive, with its
/// reference point (the initial point of contact of that interval).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Interval {
    pub ya: f64,
    pub yb: f64,
    pub y_ref: f64,
    /// Undeformed gap f at the reference point.
    pub f_ref: f64,
}

/// Intervals where `f(y) < level` (the interpenetration `level - f` of (3.2) is positive), at most
/// [`MAX_PATCHES`] of them (the deepest), in increasing y. The interval holding O (y = 0) takes
/// O as its reference point; any other the point of its smallest gap.
pub(crate) fn intervals(
    f: &Curve,
    level: f64,
    out: &mut [Interval; MAX_PATCHES],
) -> Result<usize, ContactError> {
    let n = SECTION_SAMPLES;
    let mut count = 0usize;
    let mut k = 0usize;
    while k < n {
        if f.v[k] >= level {
            k += 1;
            continue;
        }
        let k0 = k;
        let mut kmin = k;
        while k < n && f.v[k] < level {
            if f.v[k] < f.v[kmin] {
                kmin = k;
            }
            k += 1;
        }
        let k1 = k - 1;
        if k0 == 0 || k1 == n - 1 {
            return Err(ContactError::SectionsTooShort);
        }
        let ya = f.crossing(f.y[k0], f.y[k0 - 1], level);
        let yb = f.crossing(f.y[k1], f.y[k1 + 1], level);
        let (y_ref, f_ref) = if ya <= 0.0 && 0.0 <= yb {
            (0.0, f.value(0.0))
        } else {
            let y = vertex(f, kmin);
            (y, f.value(y))
        };
        let iv = Interval {
            ya,
            yb,
            y_ref,
            f_ref,
        };
        if count < MAX_PATCHES {
            out[count] = iv;
            count += 1;
        } else {
            // replace the shallowest kept interval if this one is deeper
            let mut worst = 0;
            for c in 1..MAX_PATCHES {
                if out[c].f_ref > out[worst].f_ref {
                    worst = c;
                }
            }
            if iv.f_ref < out[worst].f_ref {
                for c in worst..MAX_PATCHES - 1 {
                    out[c] = out[c + 1];
                }
                out[MAX_PATCHES - 1] = iv;
            }
        }
    }
    Ok(count)
}

/// Parabolic vertex through the samples around a sampled minimum.
fn vertex(f: &Curve, k: usize) -> f64 {
    if k == 0 || k + 1 >= SECTION_SAMPLES {
        return f.y[k];
    }
    let (x0, x1, x2) = (f.y[k - 1], f.y[k], f.y[k + 1]);
    let (v0, v1, v2) = (f.v[k - 1], f.v[k], f.v[k + 1]);
    let d = (x0 - x1) * (x0 - x2) * (x1 - x2);
    let a = (x2 * (v1 - v0) + x1 * (v0 - v2) + x0 * (v2 - v1)) / d;
    let b = (x2 * x2 * (v0 - v1) + x1 * x1 * (v2 - v0) + x0 * x0 * (v1 - v2)) / d;
    if a > 0.0 {
        (-b / (2.0 * a)).clamp(x0, x2)
    } else {
        x1
    }
}

/// Shared data of one solve: the distance function f of (3.2) and the rolling radii.
pub(crate) struct Sections {
    pub f: Curve,
    pub r_wheel: Radii,
    pub r_roller: Radii,
    pub rail: bool,
}

impl Sections {
    /// Zero-yaw sections: `f(y) = z_wheel(y) + z_rail(y)` (3.2).
    pub fn zero_yaw(s: &LocalSections) -> Self {
        let mut v = s.z_wheel;
        for (vk, zr) in v.iter_mut().zip(s.z_rail.iter()) {
            *vk += zr;
        }
        Sections {
            f: Curve::new(&s.y0, v),
            // radii are read by linear interpolation only (`radius_at`)
            r_wheel: Radii::new(&s.y0, s.r_wheel),
            r_roller: Radii::new(&s.y0, s.r_roller),
            rail: matches!(s.surface, Surface::Rail),
        }
    }

    /// Radius of the summed rolling sections, `1/R = 1/R_cw + 1/R_cr` (R_cr infinite on rail).
    pub fn rolling_radius(&self, y: f64) -> f64 {
        let rw = self.r_wheel.linear(y);
        let rr = radius_at(&self.r_roller, self.rail, y);
        1.0 / (1.0 / rw + 1.0 / rr)
    }
}

/// Penetration guess from Hertz at O, or 0.1 mm where Hertz does not apply.
pub(crate) fn hertz_guess(s: &LocalSections, n: f64, material: &Material) -> f64 {
    let (a, b) = hertz::curvatures(s);
    match hertz::solve_curvatures(a, b, n, material) {
        Ok(sol) => sol.penetration,
        Err(_) => 1e-4,
    }
}

/// The KP strips of one interval for virtual penetration `delta0`: half-lengths (3.3)
/// `x_l = -x_t = sqrt(2 R g(y))` with `g = delta0 - f` (3.2) and R the radius of the summed
/// rolling sections (R_w on the rail), and the unit pressure of (3.11),
/// `p / p0 = sqrt(x_l(y)^2 - x^2) / x_l(y_ref)`.
fn kp_strips(
    sec: &Sections,
    iv: &Interval,
    delta0: f64,
    delta: f64,
    res: Resolution,
    set: &mut StripSet,
) {
    set.place(iv.ya, iv.yb, res);
    let g_ref = (delta0 - iv.f_ref).max(0.0);
    let xl_ref = (2.0 * sec.rolling_radius(iv.y_ref) * g_ref).sqrt();
    let amp = if xl_ref > 0.0 { 1.0 / xl_ref } else { 0.0 };
    for i in 0..set.n {
        let y = set.y[i];
        let g = (delta0 - sec.f.value(y)).max(0.0);
        let xl = (2.0 * sec.rolling_radius(y) * g).sqrt();
        set.x_lead[i] = xl;
        set.x_trail[i] = -xl;
        set.amp[i] = amp;
    }
    set.x_ref = 0.0;
    set.y_ref = iv.y_ref;
    set.delta_local = delta - iv.f_ref;
    set.p_ref = 1.0;
}

/// Passes of the projected Gauss-Seidel iteration of [`sets_force`] at most, and the change
/// of every p0 (relative to it) below which it stops.
const COUPLING_PASSES: usize = 50;
const COUPLING_TOL: f64 = 1e-12;

/// Normal force carried by the strip sets for their local approaches; fills `p0`.
///
/// Each patch's p0 makes the half-space displacement at its reference point equal its local
/// approach (section 3.4.2), the displacement there being its own pressure's and, for
/// separate patches, the other patches' (Boussinesq's 1/r, [`StripSet::influence_at`]): with
/// `kappa = 2 (1 - nu^2) / (pi E)`, `kappa (p0_c I_delta,c + sum_d p0_d I_cd) = delta_local,c`.
/// The KP method neglects the sum; here it is solved for, by projected Gauss-Seidel (p0 >= 0:
/// a patch the others press below its approach carries nothing). The patches' shapes stay
/// those of the virtual penetration: letting each patch shrink by what the others press it
/// down drives a weak patch towards the edge of its lobe, where the KP interval is born with
/// no width and a finite local approach, so its pressure diverges.
pub(crate) fn sets_force(
    sets: &[StripSet],
    material: &Material,
    p0: &mut [f64; MAX_PATCHES],
) -> f64 {
    let n = sets.len();
    let mut i_n = [0.0; MAX_PATCHES];
    let mut i_d = [0.0; MAX_PATCHES];
    for (c, set) in sets.iter().enumerate() {
        (i_n[c], i_d[c]) = set.integrals();
        p0[c] = kp_p0(material, set.delta_local, i_d[c]);
    }
    if n > 1 {
        // I_cd: the 1/r integral of patch d's unit pressure about patch c's reference point
        let mut i_cd = [[0.0; MAX_PATCHES]; MAX_PATCHES];
        let rule = InfluenceRule::new();
        for c in 0..n {
            for d in 0..n {
                if d != c && p0[d] > 0.0 {
                    i_cd[c][d] = sets[d].influence_at(&rule, sets[c].x_ref, sets[c].y_ref);
                }
            }
        }
        // kappa: the approach per unit of p0 times the 1/r integral
        let kappa = 1.0 / kp_p0(material, 1.0, 1.0);
        for _ in 0..COUPLING_PASSES {
            let mut change = 0.0_f64;
            for c in 0..n {
                let others: f64 = (0..n).map(|d| p0[d] * i_cd[c][d]).sum();
                // the KP relation on the local approach less the others' displacement: 0 where
                // that is not positive (p0 >= 0); a NaN goes on to the root search
                let next = kp_p0(material, sets[c].delta_local - kappa * others, i_d[c]);
                change = change.max((next - p0[c]).abs() / next.max(p0[c]).max(f64::MIN_POSITIVE));
                p0[c] = next;
            }
            if change <= COUPLING_TOL {
                break;
            }
        }
    }
    (0..n).map(|c| p0[c] * i_n[c]).sum()
}

/// Writes the strip sets that carry load as patches and scales them so the pressure integrates
/// to `n`.
pub(crate) fn write_patches(
    sets: &[StripSet],
    p0: &[f64; MAX_PATCHES],
    delta: f64,
    n: f64,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    // a patch that carries nothing ([`sets_force`]) is not a patch
    let mut count = 0;
    let mut total = 0.0;
    for c in 0..sets.len() {
        if p0[c] > 0.0 {
            total += sets[c].write_patch(p0[c], delta, &mut out[count]);
            count += 1;
        }
    }
    if !(total.is_finite() && total > 0.0) {
        return Err(ContactError::NoConvergence(n));
    }
    scale_pressure(&mut out[..count], n / total);
    Ok(count)
}

/// The KP method with epsilon = 0.55.
pub fn solve(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    solve_with_epsilon(sections, normal_force, material, EPSILON, out)
}

/// The KP method with a given approach scaling factor epsilon (0 < epsilon <= 1); the yaw angle
/// is ignored (the KP patch is symmetric about the y axis).
pub fn solve_with_epsilon(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    epsilon: f64,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    solve_with_epsilon_resolution(
        sections,
        normal_force,
        material,
        epsilon,
        Resolution::FULL,
        None,
        out,
    )
}

/// As [`solve_with_epsilon`] on the strips and elements of `res`, the approach found to its
/// force tolerance, from `warm` where given.
pub fn solve_with_epsilon_resolution(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    epsilon: f64,
    res: Resolution,
    warm: Option<WarmStart>,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    if check_inputs(sections, normal_force, material)? {
        return Ok(0);
    }
    if !(epsilon.is_finite() && epsilon > 0.0 && epsilon <= 1.0) {
        return Err(ContactError::InvalidSections("epsilon must lie in (0, 1]"));
    }
    let sec = Sections::zero_yaw(sections);
    let mut ivs = [Interval::default(); MAX_PATCHES];
    let mut sets = [StripSet::EMPTY; MAX_PATCHES];
    let mut p0 = [0.0; MAX_PATCHES];
    let mut count = 0usize;
    let guess = || hertz_guess(sections, normal_force, material);
    let delta = search_penetration(normal_force, guess, warm, res.force_tol, |delta| {
        let delta0 = epsilon * delta;
        count = intervals(&sec.f, delta0, &mut ivs)?;
        for c in 0..count {
            kp_strips(&sec, &ivs[c], delta0, delta, res, &mut sets[c]);
        }
        Ok(sets_force(&sets[..count], material, &mut p0))
    })?;
    write_patches(&sets[..count], &p0, delta, normal_force, out)
}

#[cfg(test)]
mod tests {
    use super::super::normal::tests::{quadratic, two_lobed};
    use super::*;
    use std::f64::consts::PI;

    /// Separate patches press on each other through the half-space ([`sets_force`]): two equal
    /// lobes 20 mm apart (lateral radius 0.3 m against a laterally flat wheel of rolling radius
    /// 0.46 m, patches of about 7 x 5 mm) under 80 kN share it equally, and each lowers the
    /// surface under the other by Boussinesq's `u = P / (pi E* d)` (P = 40 kN, two bodies of
    /// one steel; the point load misses the quadrupole `(2 b^2 - a^2) / (10 d^2)` of it, about
    /// 1e-4 here). One lobe
    /// alone carries `P = K delta_1^(3/2)` (the virtual penetration's patch grows as sqrt(delta),
    /// p0 as sqrt(delta)); with the patches' shapes those of `delta` and their p0 from the local
    /// approach less `u`, `K delta^(1/2) (delta - u) = P`, so `t = delta / delta_1` solves
    /// `t^(1/2) (t - u / delta_1) = 1`: about 2/3 of u more approach (a patch that also shrank
    /// by u would take all of u). Measured: the excess +0.13 % off that (KP and EKP); without
    /// the interaction it is -100 %, with kappa twice too large +100 %. Bound: 0.5 % of the
    /// excess (each patch's load, half of N by symmetry, is checked as well).
    #[test]
    fn separate_patches_press_on_each_other_as_boussinesq_gives() {
        let m = Material::STEEL;
        let (n, d) = (80.0e3, 20.0e-3);
        let one = quadratic(1.0e9, 0.3, Surface::Rail, 0.0);
        let two = two_lobed(d, 0.0);
        let boussinesq = 0.5 * n / (PI * m.contact_modulus() * d);
        for (name, solve) in [
            (
                "KP 0.5",
                (|s: &LocalSections, f: f64, out: &mut [Patch; MAX_PATCHES]| {
                    solve_with_epsilon(s, f, &Material::STEEL, 0.5, out)
                }) as fn(&LocalSections, f64, &mut [Patch; MAX_PATCHES]) -> _,
            ),
            ("EKP", |s, f, out| {
                super::super::ekp::solve_with_resolution(
                    s,
                    f,
                    &Material::STEEL,
                    Resolution::FULL,
                    None,
                    out,
                )
            }),
        ] {
            let mut out = std::array::from_fn(|_| Patch::empty());
            assert_eq!(solve(&one, 0.5 * n, &mut out).expect("one lobe"), 1);
            let delta_one = out[0].penetration;
            assert_eq!(solve(&two, n, &mut out).expect("two lobes"), 2, "{name}");
            let delta_two = out[0].penetration;
            for p in &out[..2] {
                assert!(
                    (p.normal_force / (0.5 * n) - 1.0).abs() < 1e-9,
                    "{name}: {}",
                    p.normal_force
                );
            }
            let v = boussinesq / delta_one;
            // Newton on t^(1/2) (t - v) = 1 from t = 1
            let mut t = 1.0_f64;
            for _ in 0..20 {
                let g = t.sqrt() * (t - v) - 1.0;
                let dg = 1.5 * t.sqrt() - 0.5 * v / t.sqrt();
                t -= g / dg;
            }
            let expected = (t - 1.0) * delta_one;
            let error = (delta_two - delta_one) / expected - 1.0;
            eprintln!(
                "{name}: approach {:.3} um alone, {:.3} um with the other patch; Boussinesq \
                 {:.3} um, expected excess {:.3} um: {:+.2} %",
                delta_one * 1e6,
                delta_two * 1e6,
                boussinesq * 1e6,
                expected * 1e6,
                100.0 * error
            );
            assert!(error.abs() < 0.005, "{name}: {error}");
        }
    }
}
