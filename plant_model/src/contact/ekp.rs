//! The Extended Kik-Piotrowski (EKP) model, (3.1)-(3.24) of section 3.4.2: the KP method with
//! the yaw angle's effect on the rolling and lateral sections (3.4)-(3.10), the width correction
//! for joined or multiple patches (3.14)-(3.17) and the boundary and pressure corrections
//! (3.12)-(3.13) with the coefficients k1, k2 (3.18)-(3.24). 50 x 50 elements per patch.
//! Two departures, by default:
//!
//! * the right side of (3.22), the pressure factor on the second crest of a joined or multiple
//!   patch, is the Hertzian scaling `C_n(y_p)^(1/4)` instead of the thesis' empirical fit,
//!   which over-amplifies that crest on S1002/UIC60 ([`CrestPressure`]; (3.22) as printed
//!   stays selectable through [`solve_with`]);
//! * at the analysis resolution ([`Resolution::ANALYSIS`], what [`solve`] and `rig contact`
//!   use) the patches are refined on the half-space ([`refine`]): their
//!   lateral edges where the contact condition `f + u = delta` puts them, the strips'
//!   pressure by collocation and, on a one-patch window, the strips' lengths by the same
//!   condition. Against the exact solution on the Table 3.2-type set it takes R^2 of area /
//!   p_max from 0.92 / 0.82 to 1.00 / 0.99 on the rail and the 1.0 m roller
//!   (`tests/halfspace.rs`). It costs 57-144 ms per solve against 0.05-0.3 ms, so the plants'
//!   real-time and full resolutions ([`Resolution::REALTIME`], [`Resolution::FULL`]) run the
//!   EKP as the thesis.
//!
//! Frame: O x y z is O x0 y0 z0 turned about z0 by psi; a point (x, y) of the contact plane lies
//! on the rail/roller at `x0 = x cos psi - y sin psi`, `y0 = x sin psi + y cos psi`. All section
//! functions are gaps (>= 0) from the common tangent plane, so the roller's arc heights h add to
//! the rail side's gap (the thesis writes them with the opposite sign convention).
//!
//! Given N the approach delta is found so the pressure integrates to N (the KP p0 relation at the
//! reference point, then a final scaling); separate patches stay separate, as in [`super::kp`].
#![allow(clippy::needless_range_loop)]

use super::kp::{Interval, Sections, hertz_guess, intervals, sets_force, write_patches};
use super::normal::{
    ContactError, Curve, MAX_PATCHES, Material, PROFILE_END, Radii, Resolution, StripSet,
    WarmStart, check_inputs, kp_p0, max_nonzero, search_penetration,
};
use super::{LocalSections, Patch, SECTION_SAMPLES, STRIPS, Surface};

/// Approach scaling factor of the EKP where it falls back to the KP (Step 1 and Step 2).
pub const EPSILON: f64 = 0.5;
/// Compression coefficient alpha of (3.14) and (3.17).
pub const ALPHA: f64 = 0.01;

/// The right side of (3.22): the pressure factor `((k1 - 1 + k_p) / k1)^2` of (3.13) on the
/// patch region beyond strip m (the other crest p of a joined or multiple patch), from which
/// k_p follows by (3.23).
///
/// The KP family sets a strip's peak pressure by its length alone, `sqrt(g / A)` at the
/// interpenetration g of the strip (A the rolling curvature): it misses that at one approach a
/// crest whose lateral curvature B is larger carries a higher pressure. For a Hertzian crest
/// `p0 = E* sqrt(delta) (A B)^(1/4) phi(B/A)` (Johnson 4.2), so at equal g and A the peak
/// pressure of crest p over that of the reference crest is `(B_p / B_0)^(1/4)` to first order,
/// and `B_p / B_0` is what (3.18) normalises: `C_n(y_p)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CrestPressure {
    /// `C_n(y_p)^(1/4)`, the Hertzian scaling above (the default). Against the exact
    /// half-space solution on the Table 3.2-type set (128 x 128) it gives p_max R^2 0.82 on
    /// the rail and 0.83 on the 1.0 m roller where (3.22) gives 0.68 and 0.68, and 0.94 on both
    /// where the patch has one contact angle (0.55 and 0.44); the area R^2 is 0.007 lower
    /// (0.919 against 0.926 on the rail), the second crest's strips being longer
    /// (`tests/halfspace.rs`).
    #[default]
    Hertz,
    /// (3.22) as printed, `|C_n(y_m)|^1.4 (R(y_p) / R(y_q))^0.8 (g(0) w_q / (g(y_p) w_p))^0.08`,
    /// an empirical fit on the thesis' own cases. On S1002/UIC60 1:40 at dy 0-1 mm it amplifies
    /// the second crest's pressure 3.1 times where the exact solution has 1.9 (the narrow crest
    /// near the flange root lies 0.8 mm beyond a shallow dip of large curvature, so
    /// `|C_n(y_m)|` is 1.8).
    Thesis,
}

/// The yawed strips' dips are computed where approaches up to this multiple of the Hertzian
/// guess reach them ([`Yawed::up_to`]); a deeper approach completes them. For the analysis
/// resolution (with the elastic refinement).
const WIDTH_REACH: f64 = 2.0;

/// As [`WIDTH_REACH`] without the elastic refinement: a deeper approach fills the dips on
/// ([`Yawed::extend`]), to [`EXTEND_MARGIN`] times its level. The search's first point lies at
/// 0.9 of the guess, and most roots below it.
const REALTIME_WIDTH_REACH: f64 = 1.0;
/// How far beyond the level that asks for them [`Yawed::extend`] fills the dips: a step of the
/// search's march is at most 8 %.
const EXTEND_MARGIN: f64 = 1.1;

/// A yawed strip's dip below its lateral section is neglected where its bound
/// ([`Yawed::up_to`]) is at most this, m: 2e-6 of the smallest approaches of a loaded wheel
/// (50 um), so the force it could change lies far below the real-time search's tolerance
/// (test `negligible_dips_change_the_patch_below_the_tolerance`: 3.0e-8 of it at 0.1 and
/// 0.3 mrad). It spares the dips of the nearly unyawed wheelset a plant runs with (0.1 mrad:
/// bounds of about 10 pm on the tread, where the rail's slope is 0.05); the bound grows with
/// the square of yaw and of the rail's slope, so from about 0.4 mrad on the tread, and at far
/// smaller yaw where the profile is steep, every dip is computed.
pub(crate) const DIP_NEGLIGIBLE: f64 = 1e-10;

/// Newton steps of the strip edges stop below this step, m ([`Yawed::strip_ends`]).
const NEWTON_STEP: f64 = 1e-9;

/// The yawed strips' edges are taken once Newton's error after a step is below this, m
/// ([`Yawed::strip_ends_newton_to`]), by the solves without the elastic refinement: 2e-9 of a
/// strip's half-length of 5 mm. From the quadratic
/// model's start the first step is 4e-8 m (median; 1e-7 at the 90th percentile, S1002 on the
/// 1 m roller at 25 mrad), which leaves an error of about 1e-13 m, so one step takes most
/// ends instead of two.
const NEWTON_ERROR: f64 = 1e-11;

/// The yawed sections of one solve (also the undeformed separation of the exact half-space
/// reference, [`super::halfspace`]).
pub(crate) struct Yawed {
    /// Lateral sections (3.7): `f(y) = z_w(y) + z_r(y cos psi) + h_yz(y)`, plus the radii.
    pub(crate) sec: Sections,
    /// Rail/roller profile z_r(y0) at zero yaw.
    z_rail: Curve,
    sin: f64,
    cos: f64,
    /// Lateral extent of the interpenetration region: `f_width(y) = min over x` of the
    /// separation on the strip at y, `f(y) + min_x [z_w(x) + z_r(x, y) - z_r(0, y)]` (the left
    /// side of (3.10) plus f). Equal to f at zero yaw; see [`Yawed::strip_floor`].
    pub(crate) f_width: Curve,
    /// `f_width` is exact for every level below this one (infinite when complete); see
    /// [`Yawed::up_to`].
    exact_below: f64,
    /// Per sample, from the last [`Yawed::fill_width`]: the bound below which f_width cannot
    /// lie (`f - bound`; f where the dip is neglected), whether the dip is neglected and
    /// whether f_width holds it, for [`Yawed::extend`].
    lowest: [f64; SECTION_SAMPLES],
    neglected: [bool; SECTION_SAMPLES],
    filled: [bool; SECTION_SAMPLES],
    /// Newton's error at which [`Yawed::strip_ends_newton_to`] takes an end, m: 0 (every step to
    /// below [`NEWTON_STEP`]), or [`NEWTON_ERROR`] in the force evaluations without the
    /// elastic refinement ([`force_at`]).
    pub(crate) newton_error: f64,
}

/// Arc height of a roller of radius r at the circumferential distance x0 from its top
/// ((3.6) and the line under (3.7), with the square root holding r^2 - x0^2); 0 on the rail.
#[inline]
fn arc_height(r: f64, x0: f64) -> (f64, f64) {
    if !r.is_finite() {
        return (0.0, 0.0);
    }
    let q = max_nonzero(r * r - x0 * x0, r * r * 1e-6);
    let s = q.sqrt();
    (r - s, x0 / s)
}

/// The quadratic model of a strip's rolling section, `(R_cw, z_r(0, y), slope, curv)`
/// ([`Yawed::rolling_model`]).
type Model = (f64, f64, f64, f64);

/// Whether a curve's values that its cubic on interval k reads (k - 1 to k + 2) all lie on a
/// profile (below the geometry's far sentinel).
#[inline]
fn window_defined(v: &[f64; SECTION_SAMPLES], k: usize) -> bool {
    if (1..=SECTION_SAMPLES - 3).contains(&k) {
        // the four values inside the array, tested without branches
        (v[k - 1] < PROFILE_END)
            & (v[k] < PROFILE_END)
            & (v[k + 1] < PROFILE_END)
            & (v[k + 2] < PROFILE_END)
    } else {
        v[k.saturating_sub(1)..(k + 3).min(SECTION_SAMPLES)]
            .iter()
            .all(|&v| v < PROFILE_END)
    }
}

impl Yawed {
    /// The yawed sections, `f_width` complete.
    pub(crate) fn new(s: &LocalSections) -> Self {
        Self::up_to(s, f64::INFINITY)
    }

    /// The yawed sections with `f_width` exact wherever it can lie below `level` and on the
    /// samples that its interpolation there reads (complete for a level that is not a finite
    /// number): the dips of the strips ([`Yawed::strip_floor`]) are computed only where a bound
    /// lets them reach the level, so [`super::kp::intervals`] on `f_width` gives what it gives
    /// on the complete one for any level below `exact_below`; [`Yawed::reach`] completes it for
    /// a deeper one.
    ///
    /// The bound: on the strip at y the wheel's circle rises at least as `x^2 / (2 R_cw)`, the
    /// yawed rail section `z_r(x sin psi + y cos psi) - z_r(y cos psi)` falls at most as
    /// `|x sin psi| M`, M the largest slope of the rail's interpolant on the part of the profile
    /// the strip crosses (`|x| <= R_cw / 2`; a cubic Hermite's slope is at most
    /// `1.5 |secant| + |d_k| + |d_k+1|` on each interval), and the roller's arc heights are not
    /// negative, less the one at x = 0, `<= (y sin psi)^2 / R_cr`: the dip is at least
    /// `-(M sin psi)^2 R_cw / 2 - (y sin psi)^2 / R_cr`.
    pub(crate) fn up_to(s: &LocalSections, level: f64) -> Self {
        let mut yawed = Self::unfilled(s);
        yawed.fill_up_to(level);
        yawed
    }

    /// The yawed sections with `f_width` = f (not yet filled: [`Yawed::fill_up_to`]). The
    /// struct is built where it is returned, so a caller's `let` receives it without a copy.
    pub(crate) fn unfilled(s: &LocalSections) -> Self {
        let rail = matches!(s.surface, Surface::Rail);
        let z_rail = Curve::new(&s.y0, s.z_rail);
        // the radii are interpolated linearly only
        let r_roller = Radii::new(&s.y0, s.r_roller);
        let (sin, cos) = s.psi.sin_cos();
        let mut v = [0.0; SECTION_SAMPLES];
        for k in 0..SECTION_SAMPLES {
            let y = s.y0[k];
            let y0 = y * cos;
            // z_r and R_cr are sampled at the same y0: one interval search serves both
            let j = z_rail.index(y0);
            // z_r's cubic and R_cr at y0, the interval's position found once on the roller
            let (zr_cubic, r_cr) = if rail {
                (z_rail.eval_at(j, y0).0, f64::INFINITY)
            } else {
                let (v, _, r) = z_rail.eval_with_radius_at(j, y0, &r_roller);
                (v, r)
            };
            let zr = if s.psi == 0.0 {
                s.z_rail[k]
            } else {
                // y0 lies within a sample spacing of y: keep the value between the bracketing
                // samples, so the cubic cannot overshoot where the rail section ends (a sample
                // at the far sentinel next to a real one)
                let (lo, hi) = (
                    s.z_rail[j].min(s.z_rail[j + 1]),
                    s.z_rail[j].max(s.z_rail[j + 1]),
                );
                zr_cubic.clamp(lo, hi)
            };
            let (h, _) = arc_height(r_cr, -y * sin);
            v[k] = s.z_wheel[k] + zr + h; // (3.7)
        }
        let f = Curve::new(&s.y0, v);
        Yawed {
            sec: Sections {
                f: f.clone(),
                r_wheel: Radii::new(&s.y0, s.r_wheel),
                r_roller,
                rail,
            },
            z_rail,
            sin,
            cos,
            f_width: f,
            exact_below: f64::INFINITY,
            lowest: [f64::INFINITY; SECTION_SAMPLES],
            neglected: [false; SECTION_SAMPLES],
            filled: [false; SECTION_SAMPLES],
            newton_error: 0.0,
        }
    }

    /// Fills `f_width` of [`Yawed::unfilled`] sections as [`Yawed::up_to`] `level` gives it
    /// (nothing to fill at zero yaw).
    pub(crate) fn fill_up_to(&mut self, level: f64) {
        if self.sin != 0.0 {
            self.fill_width(level);
        }
    }

    /// Completes `f_width` if `level` reaches `exact_below`.
    #[inline]
    pub(crate) fn reach(&mut self, level: f64) {
        if level >= self.exact_below {
            self.fill_width(f64::INFINITY);
        }
    }

    /// If `level` reaches `exact_below`, fills `f_width` on to [`EXTEND_MARGIN`] times the
    /// level: the dips of the samples it then reaches are added to those filled before. The
    /// samples filled are those a [`Yawed::fill_width`] at the highest level so far fills (the
    /// set only grows with the level), so [`super::kp::intervals`] on it gives what it gives on
    /// the complete f_width below `exact_below`, as [`Yawed::reach`]'s.
    #[inline]
    pub(crate) fn extend(&mut self, level: f64) {
        if level >= self.exact_below {
            self.extend_to(EXTEND_MARGIN * level);
        }
    }

    fn extend_to(&mut self, level: f64) {
        const N: usize = SECTION_SAMPLES;
        if !level.is_finite() {
            self.fill_width(level);
            return;
        }
        let mut need = [false; N];
        let mut exact_below = f64::INFINITY;
        for k in 0..N {
            let lowest = self.lowest[k];
            if lowest >= level {
                exact_below = exact_below.min(lowest);
            } else {
                need[k.saturating_sub(2)..(k + 3).min(N)].fill(true);
            }
        }
        let mut w = self.f_width.v;
        let mut added = false;
        for k in 0..N {
            if need[k] && !self.filled[k] && !self.neglected[k] {
                w[k] = self.sec.f.v[k] + self.dip_at(k);
                self.filled[k] = true;
                added = true;
            }
        }
        if added {
            self.f_width.set_values(&w);
        }
        self.exact_below = exact_below;
    }

    /// `f_width = f + strip_floor` on the samples where it can lie below `level` and two
    /// samples either side of them (what the interpolation between them reads), f elsewhere;
    /// sets `exact_below`. See [`Yawed::up_to`]. Dips whose bound is at most
    /// [`DIP_NEGLIGIBLE`] are neglected at every level (f there).
    fn fill_width(&mut self, level: f64) {
        self.fill_width_neglecting(level, DIP_NEGLIGIBLE);
    }

    /// [`Yawed::fill_width`] with the dips of bound at most `negligible` neglected.
    fn fill_width_neglecting(&mut self, level: f64, negligible: f64) {
        const N: usize = SECTION_SAMPLES;
        let f = &self.sec.f;
        // a level that is not a finite number (infinite or NaN) asks for the complete f_width
        let partial = level.is_finite();
        let mut need = [false; N];
        let mut neglected = [false; N];
        let mut exact_below = f64::INFINITY;
        let z = &self.z_rail;
        // a.max(r) and a.min(r) of the accumulator a, never NaN (a NaN r leaves it), by one
        // comparison each
        let rcw_max = (self.sec.r_wheel.v.iter()).fold(0.0_f64, |a, &r| if r > a { r } else { a });
        let inv_rcr = if self.sec.rail {
            0.0
        } else {
            1.0 / (self.sec.r_roller.v.iter())
                .fold(f64::INFINITY, |a, &r| if r < a { r } else { a })
        };
        let mut slope = [0.0; N - 1];
        for i in 0..N - 1 {
            let secant = (z.v[i + 1] - z.v[i]) / (z.y[i + 1] - z.y[i]);
            slope[i] = 1.5 * secant.abs() + z.d1[i].abs() + z.d1[i + 1].abs();
        }
        let reach = 0.5 * rcw_max * self.sin.abs();
        // the intervals holding y cos psi -+ reach (as Curve::index) move up with k: their
        // largest slope by a sliding-window maximum (indices of decreasing slopes)
        let mut window = [0usize; N - 1];
        let (mut head, mut tail) = (0usize, 0usize);
        let (mut lo, mut hi) = (0usize, 0usize);
        let mut pushed = 0usize;
        for k in 0..N {
            let yc = f.y[k] * self.cos;
            while lo + 1 < N - 1 && z.y[lo + 1] <= yc - reach {
                lo += 1;
            }
            while hi + 1 < N - 1 && z.y[hi + 1] <= yc + reach {
                hi += 1;
            }
            while pushed <= hi {
                while tail > head && slope[window[tail - 1]] <= slope[pushed] {
                    tail -= 1;
                }
                window[tail] = pushed;
                tail += 1;
                pushed += 1;
            }
            while window[head] < lo {
                head += 1;
            }
            let m = slope[window[head]];
            let t = m * self.sin;
            let ys = f.y[k] * self.sin;
            // the dip is at least -bound
            let bound = 0.5 * rcw_max * t * t + ys * ys * inv_rcr;
            // a neglected dip leaves f_width at f; the interpolation there reads the samples
            // either side of it too, so below the level it asks for them as any other
            neglected[k] = bound <= negligible;
            let lowest = if neglected[k] { f.v[k] } else { f.v[k] - bound };
            self.lowest[k] = lowest;
            if partial && lowest >= level {
                exact_below = exact_below.min(lowest);
            } else {
                need[k.saturating_sub(2)..(k + 3).min(N)].fill(true);
            }
        }
        let mut w = f.v;
        for k in 0..N {
            self.filled[k] = need[k] && !neglected[k];
            if self.filled[k] {
                w[k] += self.dip_at(k);
            }
        }
        // f_width is sampled at f's y (a copy of f, or filled from it before)
        self.f_width.set_values(&w);
        self.exact_below = exact_below;
        self.neglected = neglected;
    }

    /// Quadratic model of the left side of (3.10) on the strip at y,
    /// `z_w(x) + z_r(x, y) - z_r(0, y) ~ slope x + curv x^2` (the one [`Yawed::strip_ends`]
    /// starts from): the wheel's rolling circle (3.4), the yawed rail profile's curvature and the
    /// roller's circle. Returns R_cw, `z_r(0, y)`, the slope and curv at x = 0.
    #[inline]
    #[cfg_attr(not(test), allow(dead_code))]
    fn rolling_model(&self, y: f64) -> Model {
        self.rolling_model_with(y, self.sec.r_wheel.linear(y))
    }

    /// [`Yawed::rolling_model`] with R_cw at y given.
    #[inline]
    fn rolling_model_with(&self, y: f64, rcw: f64) -> Model {
        let (r0, slope, second, rcr) = self.rail_centre(y);
        let mut curv = 0.5 / rcw + 0.5 * second * self.sin * self.sin;
        if rcr.is_finite() {
            curv += 0.5 * self.cos * self.cos / rcr;
        }
        (rcw, r0, slope, max_nonzero(curv, 0.25 / rcw))
    }

    /// `min over x of [z_w(x) + z_r(x, y) - z_r(0, y)]` (<= 0): how far the strip at y dips
    /// below its lateral section f(y) of (3.7).
    ///
    /// At zero yaw the strip's lowest point lies on the lateral section (x = 0), as for the two
    /// bodies of revolution with axes in one plane that (3.3) assumes. With yaw the rail (roller)
    /// rolling section (3.5)/(3.9) crosses the strip obliquely: it climbs the rail profile's
    /// slope at the rate `z_r'(y0) sin psi` (and, on the roller, its circle is seen off its top),
    /// so the strip's lowest point moves off x = 0 to about `x = -slope / (2 curv)` and lies
    /// `slope^2 / (4 curv)` below f(y). The contact zone of the KP method is the interpenetration
    /// region (section 3.4.2, Figure 3.3: the projection on Oxy of the closed line on which the
    /// penetrated surfaces intersect), and (3.10) gives its boundary on each strip: the strip is
    /// in the region exactly where (3.10) has its two solutions, i.e. where
    /// `f(y) + strip_floor(y) < delta0`, not only where `f(y) < delta0`. Quadratic model, then
    /// Newton steps on the full sections for the stationary point.
    ///
    /// At any y; the solves fill f_width at the samples with [`Yawed::dip_at`], the same value.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn strip_floor(&self, y: f64) -> f64 {
        let f = &self.sec.f;
        let f_defined =
            y >= f.y[0] && y <= f.y[SECTION_SAMPLES - 1] && window_defined(&f.v, f.index(y));
        self.floor_from(y, f_defined, self.rolling_model(y))
    }

    /// [`Yawed::strip_floor`] of the strip at the sample y_k (the same value): the samples'
    /// interval is k itself, and f's test needs no search.
    fn dip_at(&self, k: usize) -> f64 {
        let f = &self.sec.f;
        let y = f.y[k];
        // Curve::index(y_k): k, clamped to the last interval
        let i = k.min(SECTION_SAMPLES - 2);
        if !window_defined(&f.v, i) {
            return 0.0;
        }
        let rcw = self.sec.r_wheel.linear_at(i, y);
        self.floor_from(y, true, self.rolling_model_with(y, rcw))
    }

    /// The dip of [`Yawed::strip_floor`] from the quadratic model `(R_cw, z_r(0, y), slope,
    /// curv)` of [`Yawed::rolling_model`]: Newton steps on the full sections for the
    /// stationary point, the floor there (0 where f is not `f_defined` at y, or the rail profile
    /// not at the stationary point: beyond a profile's end, the geometry's far sentinel, there
    /// is no surface to dip to).
    #[inline]
    fn floor_from(&self, y: f64, f_defined: bool, (rcw, r0, slope, curv): Model) -> f64 {
        if !f_defined {
            return 0.0;
        }
        let xmax = 0.5 * rcw;
        let mut x = (-slope / (2.0 * curv)).clamp(-xmax, xmax);
        for _ in 0..4 {
            let xs = x.clamp(-xmax, xmax);
            let w = (rcw * rcw - xs * xs).sqrt();
            let (_, dr) = self.rail_rolling(xs, y);
            let d = xs / w + dr;
            let step = d / (2.0 * curv);
            if !step.is_finite() {
                break;
            }
            x = (x - step).clamp(-xmax, xmax);
            // the floor is stationary in x: an error e of x is one of curv e^2 in the floor
            if step.abs() < NEWTON_STEP {
                break;
            }
        }
        // x lies within +-xmax (or is NaN): rail_rolling's y0 at x, its interval for the test
        // and the floor's evaluation
        let z = &self.z_rail;
        let y0 = x * self.sin + y * self.cos;
        let k = z.index(y0);
        if !(y0 >= z.y[0] && y0 <= z.y[SECTION_SAMPLES - 1] && window_defined(&z.v, k)) {
            return 0.0;
        }
        let w = (rcw * rcw - x * x).sqrt();
        let (zr, _, rcr) = self.rail_at(k, y0);
        let (h, _) = arc_height(rcr, x * self.cos - y * self.sin);
        let r = zr + h;
        (rcw - w + r - r0).min(0.0)
    }

    /// The left side of (3.10) on the strip at y, at x: `z_w(x) + z_r(x, y) - z_r(0, y)`, the
    /// wheel's rolling circle (3.4) clamped at half its radius as [`Yawed::strip_ends`].
    pub(crate) fn rise(&self, x: f64, y: f64) -> f64 {
        let rcw = self.sec.r_wheel.linear(y);
        let xs = x.clamp(-0.5 * rcw, 0.5 * rcw);
        let (r, _) = self.rail_rolling(xs, y);
        let (r0, _) = self.rail_rolling(0.0, y);
        rcw - (rcw * rcw - xs * xs).sqrt() + r - r0
    }

    /// Rail/roller part of the rolling section of the strip at y, at x: `z_r(y0) + h(x0)`,
    /// with (3.5), (3.8) and the roller's rotation (3.9) in closed form, and its x-derivative.
    #[inline(always)]
    pub(crate) fn rail_rolling(&self, x: f64, y: f64) -> (f64, f64) {
        let y0 = x * self.sin + y * self.cos;
        let x0 = x * self.cos - y * self.sin;
        // z_r and R_cr are sampled at the same y0: one interval search serves both
        let k = self.z_rail.index(y0);
        let (zr, dzr, rcr) = self.rail_at(k, y0);
        let (h, dh) = arc_height(rcr, x0);
        (zr + h, dzr * self.sin + dh * self.cos)
    }

    /// z_r, its slope and R_cr (infinite on the rail) at y0 in the interval k of the samples.
    #[inline(always)]
    fn rail_at(&self, k: usize, y0: f64) -> (f64, f64, f64) {
        if self.sec.rail {
            let (zr, dzr) = self.z_rail.eval_at(k, y0);
            (zr, dzr, f64::INFINITY)
        } else {
            self.z_rail.eval_with_radius_at(k, y0, &self.sec.r_roller)
        }
    }

    /// [`Yawed::rail_rolling`] at the strip's centre (x = 0), with the rail profile's second
    /// derivative and R_cr there: `(z_r(0, y), slope, z_r''(y cos psi), R_cr)`, one interval
    /// search for all (the same values as the separate evaluations).
    #[inline(always)]
    fn rail_centre(&self, y: f64) -> (f64, f64, f64, f64) {
        // rail_rolling's y0 and x0 at x = 0
        let y0 = y * self.cos;
        let x0 = -(y * self.sin);
        let k = self.z_rail.index(y0);
        let (zr, dzr, second, rcr) = if self.sec.rail {
            let (zr, dzr) = self.z_rail.eval_at(k, y0);
            (zr, dzr, self.z_rail.second_at(k, y0), f64::INFINITY)
        } else {
            self.z_rail
                .eval_second_with_radius_at(k, y0, &self.sec.r_roller)
        };
        let (h, dh) = arc_height(rcr, x0);
        (zr + h, dzr * self.sin + dh * self.cos, second, rcr)
    }

    /// R_cr at y0 in the interval k of the samples (infinite on the rail).
    #[inline]
    fn roller_radius_at(&self, k: usize, y0: f64) -> f64 {
        if self.sec.rail {
            f64::INFINITY
        } else {
            self.sec.r_roller.linear_at(k, y0)
        }
    }

    /// Trailing and leading edges of the strip at y for interpenetration g: the two solutions of
    /// (3.10), `z_w(x) + [z_r(x, y) - z_r(0, y)] = g`, with the wheel's rolling circle (3.4);
    /// quadratic model first, then Newton on the full sections.
    ///
    /// g may be negative on a yawed strip that dips below its lateral section
    /// ([`Yawed::strip_floor`]): both solutions then lie on the same side of x = 0.
    fn strip_ends(&self, y: f64, g: f64) -> (f64, f64) {
        self.strip_ends_at(self.sec.f.index(y), y, g)
    }

    /// [`Yawed::strip_ends`] with f's interval k = `f.index(y)` already found (that of the
    /// radii and of z_r at y too: all are sampled at the same y).
    #[inline]
    fn strip_ends_at(&self, k: usize, y: f64, g: f64) -> (f64, f64) {
        if self.sin == 0.0 {
            self.strip_ends_unyawed(k, y, g)
        } else {
            self.strip_ends_newton_to(k, y, g, self.newton_error)
        }
    }

    /// [`Yawed::strip_ends`] by the quadratic model and Newton steps (any yaw), with f's
    /// interval k at y given, each end taken once Newton's error after a step,
    /// `|curv / der| step^2` (the quadratic model's curvature over the slope at the step's
    /// start), is below `error` (`newton_error` in the solves), or the step below
    /// [`NEWTON_STEP`].
    fn strip_ends_newton_to(&self, k: usize, y: f64, g: f64, error: f64) -> (f64, f64) {
        if g <= 0.0 && self.sin == 0.0 {
            return (0.0, 0.0);
        }
        let rcw = self.sec.r_wheel.linear_at(k, y);
        let (r0, slope, second, rcr) = self.rail_centre(y);
        let mut curv = 0.5 / rcw + 0.5 * second * self.sin * self.sin;
        if rcr.is_finite() {
            curv += 0.5 * self.cos * self.cos / rcr;
        }
        let curv = max_nonzero(curv, 0.25 / rcw);
        let disc2 = slope * slope + 4.0 * curv * g;
        if disc2 <= 0.0 {
            return (0.0, 0.0);
        }
        let disc = disc2.sqrt();
        let mut ends = [
            (-slope - disc) / (2.0 * curv),
            (-slope + disc) / (2.0 * curv),
        ];
        let xmax = 0.5 * rcw;
        for (e, x) in ends.iter_mut().enumerate() {
            for _ in 0..4 {
                let xs = x.clamp(-xmax, xmax);
                let w = (rcw * rcw - xs * xs).sqrt();
                let (r, dr) = self.rail_rolling(xs, y);
                let val = rcw - w + r - r0 - g;
                let der = xs / w + dr;
                let step = val / der;
                if !(step.is_finite()) || (e == 0 && der >= 0.0) || (e == 1 && der <= 0.0) {
                    break;
                }
                *x = xs - step;
                // Newton's error after a step is about |val''/(2 val')| step^2, val'' ~ 2 curv
                // (< step^2 / x: the circles' curvature over the slope); below 1e-9 m the
                // end is exact to rounding
                if curv * step * step < error * der.abs() || step.abs() < NEWTON_STEP {
                    break;
                }
            }
        }
        if g > 0.0 {
            (ends[0].min(0.0), ends[1].max(0.0))
        } else if ends[1] > ends[0] {
            (ends[0], ends[1])
        } else {
            (0.0, 0.0)
        }
    }

    /// [`Yawed::strip_ends`] at zero yaw: (3.10) with the two rolling circles in one plane,
    /// `R_cw - sqrt(R_cw^2 - x^2) + R_cr - sqrt(R_cr^2 - x^2) = g`, in closed form. With
    /// `p = sqrt(R_cw^2 - x^2)` and `q = sqrt(R_cr^2 - x^2)`, `p + q = C = R_cw + R_cr - g` and
    /// `p^2 - q^2 = R_cw^2 - R_cr^2` give `R_cw - p = g (2 R_cr - g) / (2 C)` without
    /// cancellation, and `x^2 = (R_cw - p)(R_cw + p)`; on the rail (R_cr infinite)
    /// `R_cw - p = g`. The strip is symmetric about x = 0.
    fn strip_ends_unyawed(&self, k: usize, y: f64, g: f64) -> (f64, f64) {
        if g <= 0.0 {
            return (0.0, 0.0);
        }
        let rcw = self.sec.r_wheel.linear_at(k, y);
        let rcr = self.roller_radius_at(k, y);
        let below = if rcr.is_finite() {
            g * (2.0 * rcr - g) / (2.0 * (rcw + rcr - g))
        } else {
            g
        };
        // as the Newton search, which clamps x to half the wheel radius
        let x2 = (below * (2.0 * rcw - below)).min(0.25 * rcw * rcw);
        if x2.is_nan() || x2 <= 0.0 {
            return (0.0, 0.0);
        }
        let x = x2.sqrt();
        (-x, x)
    }
}

/// How the interpenetration of a patch follows from the gap: `g = delta0 - f` ((3.2), Steps 1
/// and 2 with epsilon = 0.5), `g = scale (delta - f)` ((3.16), Step 3, scale = 0.5 delta /
/// max U), or, for the elastic refinement's lateral extent ([`refine`]), the KP's g at the
/// reference point falling linearly in f to 0 at each side's edge,
/// `g = g_ref (f_edge - f) / (f_edge - f_ref)` (the KP's own g where the edges lie at delta0).
#[derive(Clone, Copy)]
enum GMode {
    Shift {
        delta0: f64,
    },
    Scaled {
        delta: f64,
        scale: f64,
    },
    Edges {
        y_ref: f64,
        f_ref: f64,
        g_ref: f64,
        f_left: f64,
        f_right: f64,
    },
}

impl GMode {
    #[inline]
    fn g(&self, f: f64, y: f64) -> f64 {
        self.g_signed(f, y).max(0.0)
    }
    /// The right side of (3.10) without the clamp at 0 (negative where a yawed strip reaches
    /// the interpenetration region only off its lateral section, [`Yawed::strip_floor`]).
    #[inline]
    fn g_signed(&self, f: f64, y: f64) -> f64 {
        match *self {
            GMode::Shift { delta0 } => delta0 - f,
            GMode::Scaled { delta, scale } => scale * (delta - f),
            GMode::Edges {
                y_ref,
                f_ref,
                g_ref,
                f_left,
                f_right,
            } => {
                let edge = if y < y_ref { f_left } else { f_right };
                g_ref * (edge - f) / (edge - f_ref)
            }
        }
    }
    /// d g / d f (for [`GMode::Edges`] that of the KP, whose compressed curvature (3.17) it
    /// keeps).
    fn dg(&self) -> f64 {
        match *self {
            GMode::Shift { .. } | GMode::Edges { .. } => -1.0,
            GMode::Scaled { scale, .. } => -scale,
        }
    }
}

/// Curvature of the compressed function ((3.14), (3.17)) at the image of a point where u has the
/// derivatives u', u'', signed so that a cap (a height) is positive and a valley negative, as the
/// thesis reads it.
///
/// The graph of u is compressed in the lateral coordinate by alpha: the compressed function
/// takes at `alpha y` the value u takes at y, so its slope is `u' / alpha` and its second
/// derivative `u'' / alpha^2`, and its curvature `(u'' / alpha^2) / (1 + (u' / alpha)^2)^(3/2)`.
/// This is what gives alpha the effect the thesis tunes it for ("0.01 is a suitable value"): the
/// slope term weighs the curvature down on the flanks of a height. Stretching instead (reading
/// `U(alpha y)` as the value at the same y, slope `alpha u'`) would make the slope term about
/// 1e-8 for any alpha up to 0.1, so the compression and its coefficient would have no effect at
/// all and C_n of (3.18) would be the plain ratio of second derivatives.
#[inline]
fn compressed_curvature(d1: f64, d2: f64) -> f64 {
    let s = d1 / ALPHA;
    let q = 1.0 + s * s;
    -d2 / (ALPHA * ALPHA * q * q.sqrt())
}

/// The width correction (3.14)-(3.16): the case of the potential interpenetration
/// `U = delta - f` (delta0 = delta in (3.2)).
enum WidthCase {
    /// Steps 1 and 2: the KP with epsilon = 0.5.
    Kp,
    /// Step 3: one patch on (y_l, y_r) with g of (3.16).
    Corrected(Interval, GMode),
}

fn width_case(y: &Yawed, delta: f64) -> Result<WidthCase, ContactError> {
    let f = &y.sec.f;
    let n = SECTION_SAMPLES;
    // Step 1: negative compressed curvature of U inside the potential contact zone (3.14).
    let k_o = f.index(0.0);
    let c_ref = compressed_curvature(-f.eval(0.0).1, -f.second(0.0))
        .abs()
        .max(1e-300);
    let mut negative = false;
    // heights of U: local minima of f below delta (the two deepest)
    let mut h_idx = [usize::MAX; 2];
    for k in 1..n - 1 {
        if !(f.v[k - 1] < delta && f.v[k] < delta && f.v[k + 1] < delta) {
            continue;
        }
        // U's compressed curvature has the sign of -f'' (its denominator is positive): it is
        // computed only where f'' < 0 (or NaN) and until one negative is found
        if !negative && (f.d2[k] < 0.0 || f.d2[k].is_nan()) {
            let cu = compressed_curvature(-f.d1[k], -f.d2[k]);
            if cu < -1e-6 * c_ref {
                negative = true;
            }
        }
        if f.v[k] <= f.v[k - 1] && f.v[k] < f.v[k + 1] {
            if h_idx[0] == usize::MAX || f.v[k] < f.v[h_idx[0]] {
                h_idx[1] = h_idx[0];
                h_idx[0] = k;
            } else if h_idx[1] == usize::MAX || f.v[k] < f.v[h_idx[1]] {
                h_idx[1] = k;
            }
        }
    }
    let _ = k_o;
    if !negative || h_idx[1] == usize::MAX {
        return Ok(WidthCase::Kp);
    }
    let (k_hi, k_lo) = (h_idx[0], h_idx[1]);
    let h_hi = delta - f.v[k_hi];
    let h_lo = delta - f.v[k_lo];
    // Step 2
    if (h_hi - h_lo).abs() < 0.5 * delta {
        return Ok(WidthCase::Kp);
    }
    // Step 3 (3.15): the side towards the lower height is cut at U = h_hi - h_lo (1 - h_lo/h_hi),
    // the other side at U = 0.5 h_hi (the thesis' "else" branch, with h1 and h2 left unswapped,
    // is read as the mirror image of its first branch).
    let level_near = h_hi - h_lo * (1.0 - h_lo / h_hi);
    let level_far = 0.5 * h_hi;
    let (level_l, level_r) = if k_lo < k_hi {
        (level_near, level_far)
    } else {
        (level_far, level_near)
    };
    // U(y) = level  <=>  f(y) = delta - level, searched outwards from the higher height
    let fl = delta - level_l;
    let fr = delta - level_r;
    let mut kl = k_hi;
    while kl > 0 && f.v[kl] < fl {
        kl -= 1;
    }
    let mut kr = k_hi;
    while kr < n - 1 && f.v[kr] < fr {
        kr += 1;
    }
    if (kl == 0 && f.v[0] < fl) || (kr == n - 1 && f.v[n - 1] < fr) {
        return Err(ContactError::SectionsTooShort);
    }
    let ya = if kl == k_hi {
        f.y[k_hi]
    } else {
        f.crossing(f.y[kl + 1], f.y[kl], fl)
    };
    let yb = if kr == k_hi {
        f.y[k_hi]
    } else {
        f.crossing(f.y[kr - 1], f.y[kr], fr)
    };
    if yb <= ya {
        return Ok(WidthCase::Kp);
    }
    let y_ref = if ya <= 0.0 && 0.0 <= yb {
        0.0
    } else {
        f.y[k_hi]
    };
    let iv = Interval {
        ya,
        yb,
        y_ref,
        f_ref: f.value(y_ref),
    };
    // (3.16): g = 0.5 delta U / max U
    Ok(WidthCase::Corrected(
        iv,
        GMode::Scaled {
            delta,
            scale: 0.5 * delta / h_hi,
        },
    ))
}

/// Strips of one patch: edges from (3.10), then the corrections (3.12)/(3.13) with k1, k2
/// (3.17)-(3.24) where the interpenetration has a negative (compressed) curvature.
fn ekp_strips(
    y: &Yawed,
    iv: &Interval,
    mode: GMode,
    delta: f64,
    res: Resolution,
    crest: CrestPressure,
    set: &mut StripSet,
) {
    let f = &y.sec.f;
    set.place(iv.ya, iv.yb, res);
    let n = set.n;
    let mut g = [0.0; STRIPS];
    let mut xc = [0.0; STRIPS];
    // f's slope and second derivative at the strips, for the corrections' curvature (one
    // interval search per strip for all three)
    let mut df = [0.0; STRIPS];
    let mut d2f = [0.0; STRIPS];
    for i in 0..n {
        let k = f.index(set.y[i]);
        let (fi, dfi) = f.eval_at(k, set.y[i]);
        df[i] = dfi;
        d2f[i] = f.second_at(k, set.y[i]);
        g[i] = mode.g(fi, set.y[i]);
        let (xt, xl) = y.strip_ends_at(k, set.y[i], mode.g_signed(fi, set.y[i]));
        set.x_trail[i] = xt;
        set.x_lead[i] = xl;
        xc[i] = 0.5 * (xl + xt);
    }
    let k_ref = f.index(iv.y_ref);
    let (f_ref, df_ref) = f.eval_at(k_ref, iv.y_ref);
    let curv_ref = (df_ref, f.second_at(k_ref, iv.y_ref));
    let g_ref = mode.g(f_ref, iv.y_ref);
    let (xt_ref, xl_ref) = y.strip_ends_at(k_ref, iv.y_ref, mode.g_signed(f_ref, iv.y_ref));
    let h_ref = 0.5 * (xl_ref - xt_ref);
    set.x_ref = 0.5 * (xl_ref + xt_ref);
    set.y_ref = iv.y_ref;
    set.delta_local = delta - iv.f_ref;
    let mut factor = [1.0; STRIPS];
    let slopes = Slopes {
        df: &df,
        d2f: &d2f,
        at_ref: curv_ref,
    };
    corrections(iv, mode, n, &set.y, &g, g_ref, &slopes, crest, &mut factor);
    let amp = if h_ref > 0.0 { 1.0 / h_ref } else { 0.0 };
    let i_ref = (((iv.y_ref - iv.ya) / set.dy).floor().max(0.0) as usize).min(n - 1);
    set.p_ref = factor[i_ref] * factor[i_ref];
    for i in 0..n {
        // (3.12) boundaries scaled about the strip centre, (3.13) pressure amplitude
        let fi = factor[i];
        set.x_lead[i] = fi * (set.x_lead[i] - xc[i]) + xc[i];
        set.x_trail[i] = fi * (set.x_trail[i] - xc[i]) + xc[i];
        set.amp[i] = fi * amp;
    }
}

/// f's slope and second derivative at the strips and at the reference point, for
/// [`corrections`].
struct Slopes<'a> {
    df: &'a [f64; STRIPS],
    d2f: &'a [f64; STRIPS],
    at_ref: (f64, f64),
}

/// The correction factors `(k1 - 1 + k2(y_i)) / k1` of (3.12)/(3.13) per strip; all 1 where the
/// compressed interpenetration has no negative curvature (single convex patch).
#[allow(clippy::too_many_arguments)]
fn corrections(
    iv: &Interval,
    mode: GMode,
    n: usize,
    ys: &[f64; STRIPS],
    g: &[f64; STRIPS],
    g_ref: f64,
    slopes: &Slopes,
    crest: CrestPressure,
    factor: &mut [f64; STRIPS],
) {
    if g_ref <= 0.0 {
        return;
    }
    let dg = mode.dg();
    // (3.17)/(3.18): curvature of the compressed g, normalised by its value at the reference
    let curv = |(d1, d2): (f64, f64)| compressed_curvature(dg * d1, dg * d2);
    let at = |i: usize| (slopes.df[i], slopes.d2f[i]);
    let c0 = curv(slopes.at_ref);
    if c0 <= 0.0 {
        return;
    }
    let mut cn = [0.0; STRIPS];
    let mut m = usize::MAX;
    for i in 1..n - 1 {
        cn[i] = curv(at(i)) / c0;
        if cn[i] < -1e-6 && (m == usize::MAX || cn[i] < cn[m]) {
            m = i;
        }
    }
    cn[0] = curv(at(0)) / c0;
    cn[n - 1] = curv(at(n - 1)) / c0;
    if m == usize::MAX {
        return;
    }
    let gn = |i: usize| g[i] / g_ref;
    // (3.20)
    let denom = 1.0 - gn(m);
    if denom <= 1e-9 {
        return;
    }
    let k1 = (1.0 - cn[m]) / denom;
    if !(k1.is_finite() && k1 > 0.0) {
        return;
    }
    // (3.21)
    let mut r_of = [0.0; STRIPS];
    for i in 0..n {
        if cn[i] > 0.0 {
            r_of[i] = cn[i].powf(0.08);
        }
    }
    let r = |i: usize| r_of[i];
    // q: the height on the reference point's side of m, p: the other one (3.22)-(3.24) are
    // written for p < m < q; the sequence is reversed when the reference lies left of m.
    // (3.19) takes k2 = 1 at the reference point and (3.24) gives k2 = 1 only beyond q (and
    // R(y_q) at q), so q is the peak of R between m and the reference strip, both included: where
    // R keeps rising past the reference (no peak before it) q is the reference strip itself,
    // R = C_n = 1 there, and the ramp of (3.24) ends at k2 = 1 on it.
    let ref_right = iv.y_ref > ys[m];
    let i_ref = (((iv.y_ref - ys[0]) / (ys[1] - ys[0])).round().max(0.0) as usize).min(n - 1);
    let (mut p, mut q) = (usize::MAX, usize::MAX);
    for i in 0..n {
        if i == m || r(i) <= 0.0 {
            continue;
        }
        let far_side = if ref_right { i < m } else { i > m };
        let beyond_ref = if ref_right { i > i_ref } else { i < i_ref };
        if !far_side && beyond_ref {
            continue;
        }
        let slot = if far_side { &mut p } else { &mut q };
        if *slot == usize::MAX || r(i) > r(*slot) {
            *slot = i;
        }
    }
    if p == usize::MAX || q == usize::MAX || gn(p) <= 0.0 {
        return;
    }
    let half = 0.5 * (ys[1] - ys[0]);
    let (w_p, w_q) = if ref_right {
        (ys[m] - (ys[0] - half), (ys[n - 1] + half) - ys[m])
    } else {
        ((ys[n - 1] + half) - ys[m], ys[m] - (ys[0] - half))
    };
    // (3.22): the pressure factor on the region of p
    let inner = match crest {
        CrestPressure::Hertz => cn[p].powf(0.25),
        CrestPressure::Thesis => {
            cn[m].abs().powf(1.4) * (r(p) / r(q)).powf(0.8) * (w_q / (gn(p) * w_p)).powf(0.08)
        }
    };
    // (3.23)
    let k_p = k1 * inner.sqrt() + 1.0 - k1;
    // (3.24), indices counted from the far side
    let idx = |i: usize| if ref_right { i } else { n - 1 - i };
    let (pp, mm, qq) = (idx(p), idx(m), idx(q));
    for i in 0..n {
        let ii = idx(i);
        let k2 = if ii <= pp {
            k_p
        } else if ii < mm {
            r(i)
        } else if ii <= qq {
            let t = if qq > mm {
                (ii - mm) as f64 / (qq - mm) as f64
            } else {
                1.0
            };
            r(m) + (r(q) - r(m)) * t
        } else {
            1.0
        };
        factor[i] = ((k1 - 1.0 + k2) / k1).max(0.0);
    }
}

/// The force the EKP strips carry at the approach `delta` (fills the patches' strip sets).
#[allow(clippy::too_many_arguments)]
fn force_at(
    yawed: &mut Yawed,
    material: &Material,
    delta: f64,
    res: Resolution,
    crest: CrestPressure,
    ivs: &mut [Interval; MAX_PATCHES],
    sets: &mut [StripSet; MAX_PATCHES],
    p0: &mut [f64; MAX_PATCHES],
    count: &mut usize,
) -> Result<f64, ContactError> {
    // the elastic refinement's edge search tells the strips' ends apart to rounding
    yawed.newton_error = if res.elastic { 0.0 } else { NEWTON_ERROR };
    let g_ref0 = match width_case(yawed, delta)? {
        WidthCase::Kp => {
            let delta0 = EPSILON * delta;
            if res.elastic {
                yawed.reach(delta0);
            } else {
                yawed.extend(delta0);
            }
            // the lateral extent of the interpenetration region, (3.2) with (3.10)
            *count = intervals(&yawed.f_width, delta0, ivs)?;
            for c in 0..*count {
                ekp_strips(
                    yawed,
                    &ivs[c],
                    GMode::Shift { delta0 },
                    delta,
                    res,
                    crest,
                    &mut sets[c],
                );
            }
            None
        }
        WidthCase::Corrected(iv, mode) => {
            *count = 1;
            ivs[0] = iv;
            ekp_strips(yawed, &iv, mode, delta, res, crest, &mut sets[0]);
            // the width correction's g at the reference point, which the refinement keeps
            Some(mode.g(iv.f_ref, iv.y_ref))
        }
    };
    if res.elastic && *count > 0 {
        return Ok(refine(
            yawed,
            material,
            delta,
            res,
            crest,
            &mut ivs[..*count],
            &mut sets[..*count],
            p0,
            g_ref0,
        ));
    }
    Ok(sets_force(&sets[..*count], material, p0))
}

/// Passes of the elastic refinement's lateral extent ([`refine`]).
const ELASTIC_PASSES: usize = 3;
/// Fraction of the change of an edge taken by the passes after the first ([`refine`]).
const EDGE_RELAXATION: f64 = 0.5;
/// Step of the march for an edge, of the patch's width.
const EDGE_STEP: f64 = 0.04;
/// Steps of the march for an edge at most, and bisections of its bracket (to 0.04 / 2^12 =
/// 1e-5 of the width: the refined patch's mirror under +-yaw, see `contact::normal`'s tests).
const EDGE_MARCH: usize = 60;
const EDGE_BISECTIONS: usize = 12;
/// Passes of the elastic refinement's strip lengths ([`refine`]), and the largest factor by
/// which one pass changes a strip's half-length.
const LENGTH_PASSES: usize = 4;
const LENGTH_STEP: f64 = 2.0;
/// The strips' lengths are refined on a patch at least this many times as wide as it is long
/// ([`refine`]).
const LENGTH_MIN_ASPECT: f64 = 0.5;

/// The elastic refinement of the patches of one window ([`Resolution::elastic`]), after the
/// EKP's strips and their p0 at the approach `delta` (the KP's of Steps 1 and 2, or Step 3's
/// width-corrected patch, whose g at the reference point `g_ref0` the refined strips keep).
/// Returns the force.
///
/// The KP family ends a patch where the separation f reaches epsilon delta, which assumes that
/// the bodies' displacement at the edge is `(1 - epsilon) delta`. Where f is flat (the
/// conformal tread of S1002 on UIC60, whose contact runs out over the shoulder of the
/// separation) or the patch is far from round, the half-space gives the edge elsewhere: the
/// contact condition `f + u = delta` with `u` the displacement of the patch's pressure
/// (Boussinesq, both bodies: `u = 2 (1 - nu^2) / (pi E) int p / r dA`, section 3.4.2).
///
/// * **Lateral extent.** Each side's edge is where `phi(y) = delta - f_width(y) - u(x_c, y)`
///   changes sign along the line of the edge strip's centre x_c, found by a march of
///   [`EDGE_STEP`] of the width and [`EDGE_BISECTIONS`] bisections, within the window's share
///   of the patch (halfway to a neighbour) and where `f_width < delta`. First pass: u of the
///   KP pressure, the edges only moved outwards (inside the KP patch its pressure is not the
///   contact's and phi there is noise); then [`ELASTIC_PASSES`] - 1 passes on the collocated
///   pressure, each edge moved by [`EDGE_RELAXATION`] of its change (the passes alternate
///   about the edge otherwise). The strips on the new extent take [`GMode::Edges`].
/// * **Pressure.** Each strip keeps the semi-elliptic shape along x of (3.11), but its peak
///   P_i is its own instead of `p0 x_l(y_i) / x_l(0)` times the factor of (3.13): it is set
///   so that the displacement at the strip's centre is the interpenetration there,
///   `u(x_i, y_i) = delta - f_width(y_i)`, with P >= 0 (strips whose P comes out negative are
///   dropped and the system solved again until none is, as the exact solution's
///   complementarity; a dropped strip is not taken back). Separate patches of the window
///   press on each other through the same system. The strips' ends keep (3.10) and the
///   boundary factor of (3.12) (without it the area's R^2 below falls to 0.977 / 0.953).
///
/// * **Strip lengths**, where the window carries one patch and it is at least
///   [`LENGTH_MIN_ASPECT`] as wide as it is long: the
///   KP's lengths (3.10) come from the same reduced approach as its width, and on a joined
///   tread and flange-root patch they leave the neck between the two empty (120 kN, dy 5 mm:
///   the exact patch 149 mm^2, the strips above 122 mm^2). In the contact the displacement
///   falls from a strip's centre by what the separation rises, `u(x_c) - u(x) = rise(x) -
///   rise(x_c)` (`rise` the left side of (3.10)). At the two points halfway to its ends, a
///   semi-elliptic strip's drop of u grows with its peak over its half-length, the
///   separation's rise with the square of it, so each side's half-length is scaled by
///   `sqrt(drop / rise)` (at most [`LENGTH_STEP`] either way) and the pressure collocated
///   again, [`LENGTH_PASSES`] times. An empty strip whose centre the bodies still
///   interpenetrate by `delta - f_width - u > 0` takes (3.10)'s ends for that
///   interpenetration. Hertz's solution on an ellipse is the rule's fixed point. On a patch
///   much longer than wide the strips are too (50 strips across the 1 mm of a flange contact
///   21 mm long: 1000 times longer than wide), the collocation at their centres no longer
///   tells neighbouring strips apart, and the passes alternate long and empty strips (dy
///   6.7 mm: p_max +175 to +366 %, area -28 to -49 %). Beside the narrow flange-root patch
///   of a two-patch window (2.2 x 8 mm under yaw) single strips' peaks jumped, in that patch
///   (+93 % at 80 kN, dy 5 mm, 50 mrad on the roller) or, with only the tread patch refined,
///   through the joint collocation (+30 % at 105 kN, dy 4.9 mm, -43 mrad). Those patches and
///   windows keep the KP's lengths.
///
/// Against the exact half-space solution on the Table 3.2-type set (`tests/halfspace.rs`,
/// 63 cases per surface, 128 x 128): R^2 of area / p_max 1.000 / 0.991 on the rail (0.999 /
/// 0.990 on Table 3.2's own 36 cases) and 0.999 / 0.993 on the 1.0 m roller, where the
/// thesis' EKP gives 0.919 / 0.823 and 0.918 / 0.831; every area within 4.3 %. On flange
/// contact (dy 6.7-6.9 mm) within 12 % (`flange_contact_follows_the_exact_solution`); on 60
/// random cases over dy -3..7 mm, yaw +-60 mrad, 20-160 kN and three surfaces
/// (`random_cases_against_exact`) 0.998 / 0.990. On Hertzian
/// sections (`contact::normal`'s `kp_and_ekp_approach_hertz_on_quadratic_sections`) it
/// stays within that test's bounds.
#[allow(clippy::too_many_arguments)]
fn refine(
    yawed: &mut Yawed,
    material: &Material,
    delta: f64,
    res: Resolution,
    crest: CrestPressure,
    ivs: &mut [Interval],
    sets: &mut [StripSet],
    p0: &mut [f64; MAX_PATCHES],
    g_ref0: Option<f64>,
) -> f64 {
    let n_patches = ivs.len();
    yawed.reach(delta);
    let kappa = 1.0 / kp_p0(material, 1.0, 1.0);
    let (y_lo, y_hi) = (yawed.f_width.y[0], yawed.f_width.y[SECTION_SAMPLES - 1]);
    let kp: Vec<Interval> = ivs.to_vec();
    // the KP pressure, for the first pass's displacements
    sets_force(sets, material, p0);
    for pass in 0..ELASTIC_PASSES {
        if pass > 0 && collocate(yawed, material, delta, sets, p0).is_none() {
            // a singular system: the KP pressure on the strips as they stand
            return sets_force(sets, material, p0);
        }
        let mut edges = vec![(0.0, 0.0); n_patches];
        for c in 0..n_patches {
            let iv = ivs[c];
            let set = &sets[c];
            let last = set.n - 1;
            let x_left = 0.5 * (set.x_lead[0] + set.x_trail[0]);
            let x_right = 0.5 * (set.x_lead[last] + set.x_trail[last]);
            let lo = if c > 0 {
                0.5 * (kp[c - 1].yb + kp[c].ya)
            } else {
                y_lo
            };
            let hi = if c + 1 < n_patches {
                0.5 * (kp[c].yb + kp[c + 1].ya)
            } else {
                y_hi
            };
            let phi = |x: f64, y: f64| {
                let u: f64 = (0..n_patches)
                    .filter(|&d| p0[d] > 0.0)
                    .map(|d| p0[d] * sets[d].displacement_integral_at(x, y))
                    .sum();
                delta - yawed.f_width.value(y) - kappa * u
            };
            let step = EDGE_STEP * (iv.yb - iv.ya);
            let edge = |from: f64, dir: f64, x: f64, limit: f64| -> f64 {
                let (mut inside, mut outside) = (from, from);
                if phi(x, from) > 0.0 {
                    let mut k = 0;
                    loop {
                        let t = inside + dir * step;
                        if (t - limit) * dir >= 0.0
                            || yawed.f_width.value(t) >= delta
                            || k == EDGE_MARCH
                        {
                            return inside;
                        }
                        if phi(x, t) > 0.0 {
                            inside = t;
                        } else {
                            outside = t;
                            break;
                        }
                        k += 1;
                    }
                } else {
                    if pass == 0 {
                        return from;
                    }
                    let mut k = 0;
                    loop {
                        let t = outside - dir * step;
                        if (t - iv.y_ref) * dir <= 0.0 || k == EDGE_MARCH {
                            return outside;
                        }
                        if phi(x, t) > 0.0 {
                            inside = t;
                            break;
                        }
                        outside = t;
                        k += 1;
                    }
                }
                for _ in 0..EDGE_BISECTIONS {
                    let mid = 0.5 * (inside + outside);
                    if phi(x, mid) > 0.0 {
                        inside = mid;
                    } else {
                        outside = mid;
                    }
                }
                0.5 * (inside + outside)
            };
            let relax = if pass == 0 { 1.0 } else { EDGE_RELAXATION };
            let ya = edge(iv.ya, -1.0, x_left, lo);
            let yb = edge(iv.yb, 1.0, x_right, hi);
            edges[c] = (iv.ya + relax * (ya - iv.ya), iv.yb + relax * (yb - iv.yb));
        }
        for c in 0..n_patches {
            let (ya, yb) = edges[c];
            let iv = Interval { ya, yb, ..ivs[c] };
            let g_ref = g_ref0.unwrap_or(EPSILON * delta - iv.f_ref);
            let (f_left, f_right) = (yawed.f_width.value(ya), yawed.f_width.value(yb));
            if !(g_ref > 0.0
                && f_left > iv.f_ref
                && f_right > iv.f_ref
                && ya < iv.y_ref
                && iv.y_ref < yb)
            {
                continue;
            }
            ivs[c] = iv;
            let mode = GMode::Edges {
                y_ref: iv.y_ref,
                f_ref: iv.f_ref,
                g_ref,
                f_left,
                f_right,
            };
            ekp_strips(yawed, &iv, mode, delta, res, crest, &mut sets[c]);
        }
    }
    let Some(mut force) = collocate(yawed, material, delta, sets, p0) else {
        return sets_force(sets, material, p0);
    };
    // the strips' lengths, where the window carries one patch and it is at least
    // LENGTH_MIN_ASPECT as wide as long (module doc of `refine`)
    if p0[..n_patches].iter().filter(|&&p| p > 0.0).count() != 1 {
        return force;
    }
    let mut refined = [false; MAX_PATCHES];
    for (c, set) in sets.iter().enumerate() {
        let loaded = || (0..set.n).filter(|&i| set.amp[i] > 0.0);
        if let (Some(a), Some(b)) = (loaded().next(), loaded().next_back()) {
            let width = set.y[b] - set.y[a] + set.dy;
            let length = loaded()
                .map(|i| set.x_lead[i] - set.x_trail[i])
                .fold(0.0, f64::max);
            refined[c] = width >= LENGTH_MIN_ASPECT * length;
        }
    }
    if !refined.iter().any(|&r| r) {
        return force;
    }
    let u_at = |sets: &[StripSet], p0: &[f64; MAX_PATCHES], x: f64, y: f64| -> f64 {
        kappa
            * (0..n_patches)
                .filter(|&d| p0[d] > 0.0)
                .map(|d| p0[d] * sets[d].displacement_integral_at(x, y))
                .sum::<f64>()
    };
    let mut ends: Vec<(usize, usize, f64, f64)> = Vec::new();
    for _ in 0..LENGTH_PASSES {
        ends.clear();
        for c in 0..n_patches {
            if !refined[c] {
                continue;
            }
            let set = &sets[c];
            for i in 0..set.n {
                let y = set.y[i];
                let (xt, xl) = (set.x_trail[i], set.x_lead[i]);
                let xc = 0.5 * (xt + xl);
                let h = 0.5 * (xl - xt);
                if !(h > 0.0 && set.amp[i] > 0.0) {
                    // an empty strip whose centre the bodies still interpenetrate: (3.10)'s
                    // ends for what is left of the interpenetration
                    let rest = delta - yawed.f_width.value(y) - u_at(sets, p0, xc, y);
                    if rest > 0.0 {
                        let (t, l) = yawed.strip_ends(y, rest);
                        if l > t {
                            ends.push((c, i, t, l));
                        }
                    }
                    continue;
                }
                let uc = u_at(sets, p0, xc, y);
                let rc = yawed.rise(xc, y);
                let mut new = [xt, xl];
                for (k, dir) in [(0usize, -1.0f64), (1, 1.0)] {
                    // halfway to the end: the displacement's drop from the centre against the
                    // separation's rise (equal in the contact)
                    let xh = xc + dir * 0.5 * h;
                    let du = uc - u_at(sets, p0, xh, y);
                    let dr = yawed.rise(xh, y) - rc;
                    if du > 0.0 && dr > 0.0 {
                        let r = (du / dr).sqrt().clamp(1.0 / LENGTH_STEP, LENGTH_STEP);
                        new[k] = xc + dir * h * r;
                    }
                }
                ends.push((c, i, new[0], new[1]));
            }
        }
        for &(c, i, t, l) in &ends {
            let set = &mut sets[c];
            set.x_trail[i] = t;
            set.x_lead[i] = l;
            // any positive amplitude: collocation sets it
            set.amp[i] = 1.0;
        }
        match collocate(yawed, material, delta, sets, p0) {
            Some(f) => force = f,
            None => return sets_force(sets, material, p0),
        }
    }
    force
}

/// The strips' pressure by collocation ([`refine`]): strip i's peak P_i >= 0 so that the
/// displacement at its centre is `delta - f_width(y_i)`; the amplitudes written back with
/// p0 = 1 for a patch that carries load, 0 for one that does not, a strip that carries
/// nothing emptied. Returns the force, `None` where the system is singular.
fn collocate(
    yawed: &Yawed,
    material: &Material,
    delta: f64,
    sets: &mut [StripSet],
    p0: &mut [f64; MAX_PATCHES],
) -> Option<f64> {
    use nalgebra::{DMatrix, DVector};
    let kappa = 1.0 / kp_p0(material, 1.0, 1.0);
    let strips: Vec<(usize, usize)> = sets
        .iter()
        .enumerate()
        .flat_map(|(c, set)| {
            (0..set.n)
                .filter(move |&i| set.x_lead[i] > set.x_trail[i])
                .map(move |i| (c, i))
        })
        .collect();
    let n = strips.len();
    if n == 0 {
        return None;
    }
    let centre =
        |&(c, i): &(usize, usize)| (0.5 * (sets[c].x_lead[i] + sets[c].x_trail[i]), sets[c].y[i]);
    let points: Vec<(f64, f64)> = strips.iter().map(centre).collect();
    let a = DMatrix::from_fn(n, n, |r, k| {
        let (c, i) = strips[k];
        kappa * sets[c].strip_integral_at(i, points[r].0, points[r].1)
    });
    let b = DVector::from_iterator(
        n,
        points.iter().map(|&(_, y)| delta - yawed.f_width.value(y)),
    );
    // active set: strips without interpenetration at their centre, then those whose peak comes
    // out negative, carry nothing
    let mut active: Vec<bool> = b.iter().map(|&v| v > 0.0).collect();
    let mut peak = DVector::<f64>::zeros(n);
    for _ in 0..n {
        let on: Vec<usize> = (0..n).filter(|&k| active[k]).collect();
        if on.is_empty() {
            return None;
        }
        let sub = DMatrix::from_fn(on.len(), on.len(), |r, k| a[(on[r], on[k])]);
        let rhs = DVector::from_fn(on.len(), |r, _| b[on[r]]);
        let sol = sub.lu().solve(&rhs)?;
        peak.fill(0.0);
        let mut negative = false;
        for (r, &k) in on.iter().enumerate() {
            peak[k] = sol[r];
            if sol[r] < 0.0 {
                active[k] = false;
                negative = true;
            }
        }
        if !negative {
            break;
        }
    }
    if peak.iter().any(|p| !p.is_finite()) {
        return None;
    }
    for (k, &(c, i)) in strips.iter().enumerate() {
        let set = &mut sets[c];
        let half = 0.5 * (set.x_lead[i] - set.x_trail[i]);
        if peak[k] > 0.0 {
            set.amp[i] = peak[k] / half;
        } else {
            set.amp[i] = 0.0;
            let xc = 0.5 * (set.x_lead[i] + set.x_trail[i]);
            set.x_lead[i] = xc;
            set.x_trail[i] = xc;
        }
    }
    let mut force = 0.0;
    for (c, set) in sets.iter().enumerate() {
        let carried = set.integrals().0;
        p0[c] = if carried > 0.0 { 1.0 } else { 0.0 };
        force += carried;
    }
    Some(force)
}

/// The EKP model ([`STRIPS`] strips, with the elastic refinement: [`Resolution::ANALYSIS`]).
pub fn solve(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    solve_with_resolution(
        sections,
        normal_force,
        material,
        Resolution::ANALYSIS,
        None,
        out,
    )
}

/// The EKP model on the strips and elements of `res`, the approach found to its force
/// tolerance, from `warm` where given.
pub fn solve_with_resolution(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    res: Resolution,
    warm: Option<WarmStart>,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    solve_with(
        sections,
        normal_force,
        material,
        res,
        warm,
        CrestPressure::default(),
        out,
    )
}

/// As [`solve_with_resolution`], with the right side of (3.22) given.
pub fn solve_with(
    sections: &LocalSections,
    normal_force: f64,
    material: &Material,
    res: Resolution,
    warm: Option<WarmStart>,
    crest: CrestPressure,
    out: &mut [Patch; MAX_PATCHES],
) -> Result<usize, ContactError> {
    if check_inputs(sections, normal_force, material)? {
        return Ok(0);
    }
    let hertz = || hertz_guess(sections, normal_force, material);
    // the warm start's prediction, or the Hertzian guess (whose roots lie at 0.6-1.0 of it)
    let warm_guess = warm.and_then(|w| w.predict(normal_force));
    let guess = warm_guess.unwrap_or_else(hertz);
    // the yawed strips' dips where approaches up to twice the guess (the guess itself without
    // the elastic refinement) can reach them, completed (filled on) should the search go deeper
    let mut yawed = Yawed::unfilled(sections);
    let reach = if res.elastic {
        WIDTH_REACH
    } else {
        REALTIME_WIDTH_REACH
    };
    yawed.fill_up_to(EPSILON * reach * guess);
    let mut ivs = [Interval::default(); MAX_PATCHES];
    let mut sets = [StripSet::EMPTY; MAX_PATCHES];
    let mut p0 = [0.0; MAX_PATCHES];
    let mut count = 0usize;
    let cold_guess = || if warm_guess.is_some() { hertz() } else { guess };
    let delta = search_penetration(normal_force, cold_guess, warm, res.force_tol, |delta| {
        force_at(
            &mut yawed, material, delta, res, crest, &mut ivs, &mut sets, &mut p0, &mut count,
        )
    })?;
    write_patches(&sets[..count], &p0, delta, normal_force, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sections with a wheel of rolling radius 0.46 m, lateral sections `y^2 / (2 r_w)` and
    /// `y^2 / (2 r_r)` (rail, or a roller of radius s0), at yaw psi.
    fn sections(r_w_lat: f64, r_r_lat: f64, surface: Surface, psi: f64) -> LocalSections {
        super::super::normal::tests::quadratic(r_w_lat, r_r_lat, surface, psi)
    }

    /// At zero yaw the closed form of the strip edges gives the Newton search's edges: the
    /// S1002 wheel on UIC60 rail and on 1.0 m and 0.5 m rollers, strips across the window,
    /// interpenetrations from 1 um to 1 mm. Newton's steps stop below 1e-9 m with an error of
    /// order step^2 / x, so the two differ by the rounding of Newton's residual
    /// `R_cw - sqrt(R_cw^2 - x^2) + ...`, which cancels to about eps R_cw (R_cw <= 0.5 m): an
    /// edge error of eps R_cw^2 / x (1e-11 relative at x = 1 mm, the closed form has none).
    #[test]
    fn unyawed_strip_ends_in_closed_form_equal_the_newton_search() {
        use crate::geometry::{Roll, Side};
        let g = crate::geometry::tests::geometry();
        let mut worst = 0.0_f64;
        for surface in [
            Surface::Rail,
            Surface::Roller { radius: 1.0 },
            Surface::Roller { radius: 0.5 },
        ] {
            let c = g
                .solve(2e-3, 0.0, Roll::Equilibrium, surface)
                .expect("geometry");
            for side in [Side::Right, Side::Left] {
                let y = Yawed::new(&g.primary_sections(&c, side, surface));
                for k in 0..=40 {
                    let t = -15e-3 + k as f64 * 0.75e-3;
                    for gap in [1e-6, 2e-5, 1e-4, 1e-3] {
                        // Newton to its last step (the rounding of the residual)
                        let k = y.sec.f.index(t);
                        let (a0, b0) = y.strip_ends_newton_to(k, t, gap, 0.0);
                        let (a1, b1) = y.strip_ends_unyawed(k, t, gap);
                        assert!(b0 > 0.0 && a0 < 0.0, "{a0} {b0}");
                        assert_eq!(a1, -b1);
                        // Newton's residual `R_cw - w + ...` cancels to rounding of R_cw:
                        // its edges carry `eps R_cw` over the slope `x / R_cw`
                        let scale = 4.0 * f64::EPSILON * 0.25 / b0;
                        worst = worst.max((b1 - b0).abs().max((a1 - a0).abs()) / scale);
                    }
                    let k = y.sec.f.index(t);
                    assert_eq!(y.strip_ends_unyawed(k, t, 0.0), (0.0, 0.0));
                    assert_eq!(y.strip_ends_unyawed(k, t, -1e-5), (0.0, 0.0));
                }
            }
        }
        assert!(worst <= 1.0, "difference {worst:e} of the rounding bound");
    }

    /// The dips at the samples ([`Yawed::dip_at`], what f_width is filled with) equal
    /// [`Yawed::strip_floor`] there to the bit: S1002 on UIC60 rail and 1.0 m rollers, dy -1 to 5 mm, yaw 0 to 50 mrad either way,
    /// both wheels, every sample (the profile's ends, where the far sentinel makes a dip 0,
    /// included).
    #[test]
    fn dips_at_the_samples_equal_strip_floor() {
        use crate::geometry::{Roll, Side};
        let g = crate::geometry::tests::geometry();
        let mut nonzero = 0usize;
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for dy in [-1e-3, 0.0, 2.5e-3, 5e-3] {
                for psi in [0.0, 0.0003, 0.005, -0.025, 0.025, 0.05] {
                    let c = g
                        .solve(dy, psi, Roll::Equilibrium, surface)
                        .expect("geometry");
                    for side in [Side::Right, Side::Left] {
                        let s = g.primary_sections(&c, side, surface);
                        let y = Yawed::unfilled(&s);
                        for k in 0..SECTION_SAMPLES {
                            let a = y.dip_at(k);
                            let b = y.strip_floor(y.sec.f.y[k]);
                            assert_eq!(
                                a.to_bits(),
                                b.to_bits(),
                                "{surface:?} dy {dy} psi {psi} {side:?} k {k}: {a:e} {b:e}"
                            );
                            nonzero += usize::from(a != 0.0);
                        }
                    }
                }
            }
        }
        assert!(nonzero > 1000, "{nonzero}");
    }

    /// The yawed sections built up to a level give the complete ones' intervals, to the bit,
    /// for every level below their `exact_below`, and a deeper level completes them: S1002 on
    /// UIC60 rail and 1.0 m rollers, dy -1 to 5 mm, yaw 0.3, 5, 25 and 50 mrad (at 0.3 mrad
    /// most dips are neglected, [`DIP_NEGLIGIBLE`]: the complete sections neglect them too),
    /// both wheels, at the level of an EKP solve at 80 kN. The dips skipped lie above the bound
    /// that let them be skipped. Sections filled on level by level ([`Yawed::extend`], the
    /// real-time solve's) give the complete intervals at each level.
    #[test]
    fn yawed_sections_up_to_a_level_give_the_complete_intervals() {
        use super::super::kp::intervals;
        use crate::geometry::{Roll, Side};
        let g = crate::geometry::tests::geometry();
        let m = Material::STEEL;
        let (mut cases, mut skipped, mut samples) = (0usize, 0usize, 0usize);
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for dy in [-1e-3, 0.0, 1e-3, 2.5e-3, 4e-3, 5e-3] {
                for psi in [0.0003, 0.005, 0.025, 0.05] {
                    let c = g
                        .solve(dy, psi, Roll::Equilibrium, surface)
                        .expect("geometry");
                    for side in [Side::Right, Side::Left] {
                        let s = g.primary_sections(&c, side, surface);
                        let level = EPSILON * WIDTH_REACH * hertz_guess(&s, 80e3, &m);
                        let full = Yawed::new(&s);
                        let part = Yawed::up_to(&s, level);
                        assert!(part.exact_below >= level);
                        for k in 0..SECTION_SAMPLES {
                            if part.f_width.v[k] != full.f_width.v[k] {
                                // skipped: f there, above the level the skip relied on
                                assert_eq!(part.f_width.v[k], part.sec.f.v[k]);
                                assert!(full.f_width.v[k] >= part.exact_below);
                                skipped += 1;
                            }
                        }
                        samples += SECTION_SAMPLES;
                        let top = part.exact_below.min(0.1);
                        for j in 0..=60 {
                            let l = level * 0.05 * j as f64;
                            if l >= top {
                                break;
                            }
                            let mut a = [Interval::default(); MAX_PATCHES];
                            let mut b = [Interval::default(); MAX_PATCHES];
                            let na = intervals(&full.f_width, l, &mut a);
                            let nb = intervals(&part.f_width, l, &mut b);
                            let at = format!("{surface:?} dy {dy} psi {psi} {side:?} level {l}");
                            assert_eq!(na, nb, "{at}");
                            assert_eq!(a, b, "{at}");
                        }
                        for not_finite in [f64::INFINITY, f64::NAN] {
                            let y = Yawed::up_to(&s, not_finite);
                            assert_eq!(y.f_width.v, full.f_width.v);
                            assert_eq!(y.exact_below, f64::INFINITY);
                        }
                        let mut reached = Yawed::up_to(&s, level);
                        reached.reach(part.exact_below);
                        assert_eq!(reached.f_width.v, full.f_width.v);
                        assert_eq!(reached.exact_below, f64::INFINITY);
                        // filled on from a quarter of the level, level by level up to 3 times
                        // it: the complete intervals at each
                        let mut extended = Yawed::up_to(&s, 0.25 * level);
                        for j in 0..=60 {
                            let l = level * 0.05 * j as f64;
                            if l >= 0.1 {
                                break;
                            }
                            extended.extend(l);
                            assert!(extended.exact_below > l);
                            let mut a = [Interval::default(); MAX_PATCHES];
                            let mut b = [Interval::default(); MAX_PATCHES];
                            let na = intervals(&full.f_width, l, &mut a);
                            let nb = intervals(&extended.f_width, l, &mut b);
                            let at = format!("{surface:?} dy {dy} psi {psi} {side:?} level {l}");
                            assert_eq!(na, nb, "extended, {at}");
                            assert_eq!(a, b, "extended, {at}");
                        }
                        cases += 1;
                    }
                }
            }
        }
        let share = skipped as f64 / samples as f64;
        eprintln!(
            "{cases} sections: {:.1} % of the samples' dips differ",
            100.0 * share
        );
        assert_eq!(cases, 96);
        assert!(share > 0.2, "{share}");
    }

    /// The dips neglected by [`DIP_NEGLIGIBLE`] at the small yaw a plant runs with: S1002 on
    /// UIC60 rail and 1.0 m rollers, dy -1 to 5 mm, yaw 0.1 and 0.3 mrad, both wheels, against
    /// every dip computed. The lateral extent f_width differs by no more than the constant,
    /// and the force of the EKP strips at the approach of an 80 kN solve by less than 1e-6 of
    /// it (the real-time search's tolerance is 1e-3). Measured: f_width within 7.8e-12 m, the
    /// force within 3.0e-8; of the samples with a dip, 2128 neglected and 5355 computed (the
    /// bound exceeds the constant where the rail's slope, or y on the roller, is larger).
    #[test]
    fn negligible_dips_change_the_patch_below_the_tolerance() {
        use crate::geometry::{Roll, Side};
        let g = crate::geometry::tests::geometry();
        let m = Material::STEEL;
        let (mut cases, mut neglected, mut computed) = (0usize, 0usize, 0usize);
        let (mut worst_f, mut worst_n) = (0.0f64, 0.0f64);
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for dy in [-1e-3, 0.0, 1e-3, 2.5e-3, 4e-3, 5e-3] {
                for psi in [1e-4, 3e-4] {
                    let c = g
                        .solve(dy, psi, Roll::Equilibrium, surface)
                        .expect("geometry");
                    for side in [Side::Right, Side::Left] {
                        let s = g.primary_sections(&c, side, surface);
                        let mut out = std::array::from_fn(|_| Patch::empty());
                        solve_with_resolution(&s, 80e3, &m, Resolution::FULL, None, &mut out)
                            .expect("solve");
                        let delta = out[0].penetration;
                        let mut rule = Yawed::new(&s);
                        let mut every = Yawed::new(&s);
                        every.fill_width_neglecting(f64::INFINITY, 0.0);
                        for k in 0..SECTION_SAMPLES {
                            let d = (rule.f_width.v[k] - every.f_width.v[k]).abs();
                            worst_f = worst_f.max(d);
                            if rule.f_width.v[k] == rule.sec.f.v[k] && d > 0.0 {
                                neglected += 1;
                            } else if d == 0.0 && every.f_width.v[k] != every.sec.f.v[k] {
                                computed += 1;
                            }
                        }
                        let force = |y: &mut Yawed| {
                            let mut ivs = [Interval::default(); MAX_PATCHES];
                            let mut sets = [StripSet::EMPTY; MAX_PATCHES];
                            let mut p0 = [0.0; MAX_PATCHES];
                            let mut count = 0usize;
                            force_at(
                                y,
                                &m,
                                delta,
                                Resolution::FULL,
                                CrestPressure::default(),
                                &mut ivs,
                                &mut sets,
                                &mut p0,
                                &mut count,
                            )
                            .expect("force")
                        };
                        let (a, b) = (force(&mut rule), force(&mut every));
                        worst_n = worst_n.max((a / b - 1.0).abs());
                        cases += 1;
                    }
                }
            }
        }
        eprintln!(
            "{cases} sections: {neglected} dips neglected, {computed} computed; f_width within \
             {worst_f:.2e} m, force within {worst_n:.2e}"
        );
        assert_eq!(cases, 48);
        assert!(worst_f <= DIP_NEGLIGIBLE, "{worst_f}");
        assert!(worst_n < 1e-6, "{worst_n}");
    }

    /// The dip of a yawed strip below its lateral section, against the parabola by hand: on the
    /// rail, the strip at y sees `z_r(x sin psi + y cos psi) - z_r(y cos psi)
    /// = x y sin psi cos psi / r_r + x^2 sin^2 psi / (2 r_r)` and the wheel circle
    /// `~ x^2 / (2 R_w)`, so its lowest point lies `s^2 / (4 c)` below f(y) with
    /// `s = y sin psi cos psi / r_r`, `c = 1 / (2 R_w) + sin^2 psi / (2 r_r)` (to O(x^4 / R_w^3)).
    /// On a roller of radius s0 the strip sees the roller's circle off its top, at
    /// `x0 = x cos psi - y sin psi` ((3.6), (3.9)): slope `-y sin psi cos psi / s0` and
    /// curvature `cos^2 psi / s0` more (to O(y^2 sin^2 psi / s0^2)).
    /// None at zero yaw and none at O; the lateral extent used for the width is f plus the dip.
    #[test]
    fn yawed_strip_dips_below_its_lateral_section_as_the_parabola_says() {
        let (r_r, psi) = (0.08, 0.05_f64);
        let (sn, cs) = psi.sin_cos();
        for surface in [Surface::Rail, Surface::Roller { radius: 0.5 }] {
            let inv_s0 = 1.0 / surface.nominal_radius();
            let flat = Yawed::new(&sections(1.0e9, r_r, surface, 0.0));
            let yawed = Yawed::new(&sections(1.0e9, r_r, surface, psi));
            let c = 0.5 / 0.46 + 0.5 * sn * sn / r_r + 0.5 * cs * cs * inv_s0;
            for y in [-20e-3, -7e-3, 3e-3, 12e-3, 25e-3] {
                assert_eq!(flat.strip_floor(y), 0.0);
                let s = y * sn * cs * (1.0 / r_r - inv_s0);
                let expected = -s * s / (4.0 * c);
                let got = yawed.strip_floor(y);
                assert!(
                    (got / expected - 1.0).abs() < 1e-3,
                    "{surface:?} y {y}: {got:e} against {expected:e}"
                );
                let f_width = yawed.f_width.value(y);
                assert!((f_width - (yawed.sec.f.value(y) + got)).abs() < 1e-3 * got.abs());
            }
            assert!(yawed.strip_floor(0.0).abs() < 1e-15);
        }
        let yawed = Yawed::new(&sections(1.0e9, r_r, Surface::Rail, psi));
        let c = 0.5 / 0.46 + 0.5 * sn * sn / r_r;
        // a strip that lies above delta0 on its lateral section but dips into the
        // interpenetration region has the two solutions of (3.10), on one side of x = 0
        let y = 20e-3;
        let g = -0.5 * yawed.strip_floor(y);
        let (xt, xl) = yawed.strip_ends(y, -g);
        assert!(xt < xl && xl < 0.0, "{xt} {xl}");
        let s = y * sn * cs / r_r;
        let x_low = -s / (2.0 * c);
        assert!((0.5 * (xt + xl) / x_low - 1.0).abs() < 1e-2);
    }

    /// The compressed curvature (3.14)/(3.17): at the top of a height (u' = 0) it is the
    /// compressed second derivative, at a slope of alpha (u' / alpha = 1) it is weighed down by
    /// 2^(3/2), so C_n of (3.18) depends on alpha, as the thesis' choice of 0.01 implies; the
    /// sign makes a cap positive and a valley negative.
    #[test]
    fn compressed_curvature_weighs_the_slope_through_alpha() {
        let d2 = -2.0; // a cap of u
        let top = compressed_curvature(0.0, d2);
        assert!((top - 2.0 / (ALPHA * ALPHA)).abs() < 1e-9 * top);
        let flank = compressed_curvature(ALPHA, d2);
        assert!((top / flank - 2f64.powf(1.5)).abs() < 1e-12);
        assert!(compressed_curvature(0.0, 2.0) < 0.0);
    }

    /// The smallest penetration carrying `target` by a fine march (steps of 1 %) from `lo0`
    /// (where the force must lie below the target), refined by bisection: the reference of
    /// `find_penetration_finds_the_smallest_root_on_s1002_uic60`.
    fn smallest_root_by_fine_march(
        target: f64,
        lo0: f64,
        mut force: impl FnMut(f64) -> f64,
    ) -> f64 {
        let mut lo = lo0;
        assert!(force(lo) < target, "the fine march starts below the target");
        let mut hi;
        loop {
            hi = lo * 1.01;
            if force(hi) >= target {
                break;
            }
            lo = hi;
            assert!(lo < 0.02, "no root");
        }
        while hi / lo - 1.0 > 1e-9 {
            let m = (lo * hi).sqrt();
            if force(m) >= target { hi = m } else { lo = m }
        }
        hi
    }

    /// The cases of the penetration searches' tests: the S1002 / UIC60 1:40 pair on the rail
    /// and on 1 m rollers, dy -1..5 mm in steps of 0.5 mm, yaw 0 / 25 mrad, both wheels, the
    /// primary point's sections with the full window, each at 60 and 100 kN (208 cases).
    /// `case(label, dy, psi, side, sections, n)`.
    fn for_each_search_case(
        mut case: impl FnMut(&str, f64, f64, crate::geometry::Side, &LocalSections, f64),
    ) {
        use crate::geometry::{Roll, Side};
        let g = crate::geometry::tests::geometry();
        for surface in [Surface::Rail, Surface::Roller { radius: 1.0 }] {
            for k in 0..=12 {
                let dy = -1e-3 + k as f64 * 0.5e-3;
                for psi in [0.0, 0.025] {
                    let c = g
                        .solve(dy, psi, Roll::Equilibrium, surface)
                        .expect("geometry");
                    for side in [Side::Right, Side::Left] {
                        let s = g.primary_sections(&c, side, surface);
                        for n in [60e3, 100e3] {
                            let label = format!("{surface:?} dy {dy:.1e} psi {psi} {side:?} {n} N");
                            case(&label, dy, psi, side, &s, n);
                        }
                    }
                }
            }
        }
    }

    /// The force of the EKP strips at an approach, on `s` at the real-time resolution (as
    /// [`solve_with_resolution`] evaluates it).
    fn force_fn(s: &LocalSections) -> impl FnMut(f64) -> f64 + '_ {
        let mut yawed = Yawed::new(s);
        let mut ivs = [Interval::default(); MAX_PATCHES];
        let mut sets = [StripSet::EMPTY; MAX_PATCHES];
        let mut p0 = [0.0; MAX_PATCHES];
        let mut count = 0usize;
        move |d: f64| {
            force_at(
                &mut yawed,
                &Material::STEEL,
                d,
                Resolution::REALTIME,
                CrestPressure::default(),
                &mut ivs,
                &mut sets,
                &mut p0,
                &mut count,
            )
            .expect("force")
        }
    }

    /// The penetration search of the EKP on the S1002 / UIC60 1:40 pair as the real-time plant
    /// solves it ([`Resolution::REALTIME`]; the cases of [`for_each_search_case`]): against the
    /// smallest root found by a fine march from half the returned penetration (steps of 1 %).
    /// The EKP's force is not monotone in the penetration in these sections (its width case
    /// switches), so a search with coarser steps can step over a narrow crossing. Counted as a
    /// miss: a returned penetration above the fine march's root (one below it is a crossing the
    /// fine march stepped over). Run at both force tolerances, [`FORCE_TOL`] (a miss: above the
    /// root by more than 1e-4) and the real-time [`REALTIME_FORCE_TOL`] (by more than it).
    /// Measured (208 cases, 25 x 20 elements, the march's start above the target at 0.85 or,
    /// within 10 % of it, 0.95 of the prediction): no miss at either; 4.77 and 3.69 force
    /// evaluations per solve (at 0.75 without the close start, 25 x 30: 5.46 and 4.48 when
    /// written, 4.13 at the real-time tolerance after later changes; 25 x 50: 5.49 and 4.49).
    /// (When written, with the start above at 0.7 of the prediction and an earlier EKP: the
    /// first point at 0.95-0.98 of the guess instead of 0.9, or the start above at 0.8, one miss
    /// each; 0.92 of the guess misses none now, 0.94 two.) At 1e-5 with a march step of 12 %
    /// instead of 8 % it took 5.05, but one case (1 m roller,
    /// dy 0.5 mm, 25 mrad, 100 kN, and its mirror) came out 5 % above its smallest root: there
    /// the force crosses N at 8.91e-5 m, peaks 2 % above it and falls back below N between
    /// 9.1e-5 and 9.4e-5 m, a crossing 2.3 % of delta wide inside one 12 % step. (The earlier
    /// search, from 0.85 of the power-law prediction at the Hertzian guess: 1 miss, 6.01
    /// evaluations.) Bounds: the measured counts.
    #[test]
    fn find_penetration_finds_the_smallest_root_on_s1002_uic60() {
        use super::super::normal::{FORCE_TOL, REALTIME_FORCE_TOL, find_penetration};
        let m = Material::STEEL;
        for (tol, bound) in [(FORCE_TOL, 4.8), (REALTIME_FORCE_TOL, 3.7)] {
            let (mut cases, mut evals, mut misses) = (0usize, 0usize, 0usize);
            for_each_search_case(|label, _, _, _, s, n| {
                // force_at does not read the tolerance, the search gets `tol`
                let mut force = force_fn(s);
                let guess = hertz_guess(s, n, &m);
                let mut calls = 0;
                let d = find_penetration(n, guess, tol, |d| {
                    calls += 1;
                    Ok(force(d))
                })
                .expect("search");
                // N within the tolerance, or the upper side of a jump across it
                assert!(force(d) / n > 1.0 - tol, "carries N");
                let d_ref = smallest_root_by_fine_march(n, 0.5 * d, &mut force);
                cases += 1;
                evals += calls;
                // a larger penetration than the smallest root (a smaller one is a crossing that
                // the fine march stepped over)
                if d / d_ref - 1.0 > tol.max(1e-4) {
                    misses += 1;
                    eprintln!("{label}: {d:.4e} m, smallest root {d_ref:.4e} m");
                }
            });
            let per_solve = evals as f64 / cases as f64;
            eprintln!(
                "tolerance {tol:e}: {cases} cases: {misses} off the smallest root, \
             {per_solve:.2} evaluations"
            );
            assert_eq!(cases, 208);
            assert_eq!(misses, 0, "{misses} of {cases} above the smallest root");
            assert!(per_solve <= bound, "{per_solve} evaluations per solve");
        }
    }

    /// The warm start of the real-time search ([`search_penetration`] with a [`WarmStart`]),
    /// on the cases of [`for_each_search_case`]: each case continued from its solve at the
    /// state one contact evaluation (1 ms) of a brisk motion earlier, 20 um further left,
    /// 0.02 mrad less yawed and 1 % less loaded (as the benchmark `both_wheels_warm`).
    ///
    /// Every result carries N to the tolerance (or is the upper side of a jump across it, as
    /// the cold search's). Where it is the cold search's root (within twice the tolerance) the
    /// patches agree with the cold ones as the tolerance lets them (area and p_max within
    /// 2e-3); where not, both are roots (the force has two or more: the EKP's width case
    /// switches) and the warm one is the one next to the earlier solve's, within
    /// [`WARM_RATIO`] of its power-law prediction.
    ///
    /// Measured when written: 2.45 force evaluations per solve against the cold search's 4.48
    /// (bound: the measured count; 2.14 against 4.13 since the march's start above the target
    /// at 0.75 of the prediction, with 2 cases on another root; 2.14 against 3.69 with the
    /// start at 0.85 / 0.95 on 25 x 20 elements); 5 of the 208 cases continue
    /// another root than the cold search's
    /// smallest, all at 25 mrad or dy 5 mm: 1.4-8.6 % deeper on four, and 28 % on the 1 m
    /// roller at dy 5 mm, 100 kN, right wheel (1.306e-4 against 1.024e-4 m), where the force
    /// carries N at both and falls below it between them: 20 um earlier only the deeper root
    /// existed. The cold search there jumps to the new shallow root, the warm start stays on
    /// the branch the contact was on until it ends.
    #[test]
    fn warm_start_continues_the_root_with_fewer_evaluations() {
        use super::super::normal::{REALTIME_FORCE_TOL, WARM_RATIO, search_penetration};
        use crate::geometry::Roll;
        let g = crate::geometry::tests::geometry();
        let m = Material::STEEL;
        let tol = REALTIME_FORCE_TOL;
        let (mut cases, mut evals, mut other_roots) = (0usize, 0usize, 0usize);
        let solve = |s: &LocalSections, n: f64, warm: Option<WarmStart>| {
            let mut out = std::array::from_fn(|_| Patch::empty());
            let k = solve_with_resolution(s, n, &m, Resolution::REALTIME, warm, &mut out)
                .expect("solve");
            assert!(k > 0, "contact");
            out
        };
        for_each_search_case(|label, dy, psi, side, s, n| {
            let surface = s.surface;
            let c = g
                .solve(dy - 20e-6, psi - 0.02e-3, Roll::Equilibrium, surface)
                .expect("geometry");
            let before = g.primary_sections(&c, side, surface);
            let warm = WarmStart {
                penetration: solve(&before, 0.99 * n, None)[0].penetration,
                normal_force: 0.99 * n,
            };
            let mut force = force_fn(s);
            let mut calls = 0;
            let d = search_penetration(
                n,
                || hertz_guess(s, n, &m),
                Some(warm),
                tol,
                |d| {
                    calls += 1;
                    Ok(force(d))
                },
            )
            .expect("search");
            cases += 1;
            evals += calls;
            // N within the tolerance, or the upper side of a jump across it (as the cold search)
            assert!(force(d) / n > 1.0 - tol, "{label}: carries N");
            let cold = solve(s, n, None);
            let hot = solve(s, n, Some(warm));
            assert_eq!(hot[0].penetration, d, "{label}: the solve's search");
            let d_cold = cold[0].penetration;
            if (d / d_cold - 1.0).abs() <= 2.0 * tol {
                let rel = |a: f64, b: f64| (a / b - 1.0).abs();
                let area = |p: &[Patch; MAX_PATCHES]| p.iter().map(|q| q.area).sum::<f64>();
                let p_max =
                    |p: &[Patch; MAX_PATCHES]| p.iter().fold(0.0_f64, |a, q| a.max(q.p_max));
                let (a, b) = (area(&hot), area(&cold));
                assert!(rel(a, b) < 2e-3, "{label}: area {a:e} warm, {b:e} cold");
                let (a, b) = (p_max(&hot), p_max(&cold));
                assert!(
                    rel(a, b) < 2e-3,
                    "{label}: p_max {a:e} warm, {b:e} cold, approach {d:e} and {d_cold:e}"
                );
            } else {
                other_roots += 1;
                let predicted = warm.predict(n).expect("prediction");
                eprintln!(
                    "{label}: warm root {d:.4e} m, cold {d_cold:.4e} m, predicted {predicted:.4e} m"
                );
                assert!(force(d_cold) / n > 1.0 - tol, "{label}: the cold root");
                assert!(d / predicted < WARM_RATIO && predicted / d < WARM_RATIO);
            }
        });
        let per_solve = evals as f64 / cases as f64;
        eprintln!(
            "warm start: {cases} cases, {per_solve:.2} evaluations, {other_roots} other roots"
        );
        assert_eq!(cases, 208);
        assert!(per_solve <= 2.5, "{per_solve} evaluations per solve");
    }
}
