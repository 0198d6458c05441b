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
//! local approach `delta - f(y_ref)` and p0, and the forces follow, summing to N. The
//! interaction between separate patches through the half-space is neglected, as in the KP method.
#![allow(clippy::needless_range_loop)]

use super::normal::{
    ContactError, Curve, MAX_PATCHES, Material, Resolution, StripSet, WarmStart, check_inputs,
    kp_p0, radius_at, scale_pressure, search_penetration,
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
    pub r_wheel: Curve,
    pub r_roller: Curve,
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
            r_wheel: Curve::new(&s.y0, s.r_wheel),
            r_roller: Curve::new(&s.y0, s.r_roller),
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

/// Normal force carried by the strip sets for their local approaches; fills `p0`.
pub(crate) fn sets_force(
    sets: &[StripSet],
    material: &Material,
    p0: &mut [f64; MAX_PATCHES],
) -> f64 {
    let mut total = 0.0;
    for (c, set) in sets.iter().enumerate() {
        let (i_n, i_d) = set.integrals();
        p0[c] = kp_p0(material, set.delta_local, i_d);
        total += p0[c] * i_n;
    }
    total
}

/// Writes the strip sets as patches and scales them so the pressure integrates to `n`.
pub(crate) fn write_patches(
    sets: &[StripSet],
    p0: &[f64; MAX_PATCHES],
    delta: f64,
    n: f64,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    let count = sets.len();
    let mut total = 0.0;
    for c in 0..count {
        total += sets[c].write_patch(p0[c], delta, &mut out[c]);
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
