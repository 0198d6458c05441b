//! Rigid contact geometry of a wheelset on its rails ([`Surface::Rail`]) or on rollers of radius
//! s0 ([`Surface::Roller`]) (thesis section 3.3), with the yaw effect on the contact position, the
//! shift angle beta (3.31), two-point (tread + flange) contact, the lateral sections handed to the
//! normal problem ([`LocalSections`]) and a precomputed (y, psi) table for the real-time plant.
//!
//! # Frames and signs
//!
//! * Public lateral displacement `y` (m): positive towards the **right** rail (dy > 0 moves the
//!   wheelset to the right; the right wheel's rolling radius grows).
//! * Yaw `psi` and roll `phi` (rad) as in the thesis (3.25): the wheelset frame is obtained from
//!   the inertial one by a rotation psi about the upward z axis (counter-clockwise seen from
//!   above: the wheelset's front turns towards the left rail) followed by a rotation phi about x
//!   (forwards), which lifts the left wheel.
//! * Internally the thesis frame is used (x forwards, y_th to the **left**, z up: y_th = -y); the
//!   wheel of side sigma (left +1, right -1) has its profile point S (m, from the tape circle,
//!   positive outwards) at y_th = sigma (b + S), b the tape circle half distance.
//! * The rail's (or roller's) top is at z = 0; a roller's axis is at z = -(s0 + d_c), along y, at
//!   x = 0; its radius at the profile point u is s(u) = s0 + d_c - d(u), d the depth of the placed
//!   rail profile below its top. s0 is the roller's *nominal* radius (section 3.3, "the nominal
//!   radii of the wheel and roller"): its radius at the nominal point, the profile point under
//!   the tape circle of the centred wheelset (y = psi = 0), at depth d_c below the top
//!   ([`ContactGeometry::nominal_contact_depth`]), just as the wheel's nominal radius r0 is its
//!   radius at the tape circle. This is the s0 of (3.31), (3.39) (the roller turns at V / s0)
//!   and (3.62), and s - s0 is the change of the roller radius with the contact position that
//!   (3.62) and Section 3.7 speak of. Like r0 it does not depend on where the contact is: on
//!   S1002 / UIC60 1:40 the centred contact is conformal (two points, neither under the tape
//!   circle), and the nominal point is 0.10 mm below its primary point. Table 3.3 fixes this
//!   choice: its roller longitudinal creepages at dy 3 mm (-0.0022 at s0 1.0 m, -0.0027 at
//!   0.5 m, against -0.0017 on the rail) imply s - s0 = -0.50 +- 0.05 mm; from the nominal
//!   point it is -0.55 mm, from the centred contact's primary point it would be -0.65 mm.
//!
//! # Method
//!
//! A wheel point is `P = R_w + A^{w2i} u` (3.27) with `u = (r sin(theta), y_th, -r cos(theta))`,
//! r = r0 + z_w(S) the radius at profile point S and theta the angle of the point about the axle
//! from the lowest line. Its vertical separation from the rail/roller surface below it is
//! `G = P_z - Z_s(P_x, P_y)` with `Z_s = -d` on the rail and `Z_s = -s0 + sqrt(s^2 - x^2)` on the
//! roller. For every lateral slice S of the wheel, G is minimised over theta (Newton; theta = 0 at
//! zero yaw): on the rail this is the apparent-profile (projection) method for the yawed wheel, on
//! the roller a 3-D search over the two surfaces of revolution, semi-analytic per slice. The
//! minima over S (scanned every 0.25 mm, refined by golden section to 0.1 um) are the contact
//! candidates: the lowest is the contact; others within [`TWO_POINT_GAP`] of it and more than
//! [`MIN_POINT_SPACING`] away on the wheel are kept as a second contact point. The equilibrium
//! roll makes the lowest separation of both wheels equal (both touch); the wheelset height is then
//! minus that separation.
//!
//! # Candidate points
//!
//! On S1002/UIC60 the rigid contact does not move continuously along the wheel profile: moving
//! the wheelset towards the flange it jumps from the tread (~0.13 rad) to the flange root
//! (~0.3 rad) at about 4.9 mm and slides through the fillet to the flange (~1.2 rad) within a
//! few hundredths of a millimetre at about 6.2 mm. One point per wheel (the lowest) makes every
//! scalar of the table, and with it the wheel's lateral force, a steep ramp over one table cell
//! there, and the wheelset chatters against the rail. Elastic bodies do not: as the gap of a
//! second point closes below the approach of the loaded one (0.05-0.1 mm) it takes load
//! continuously. So every wheel also carries [`NCAND`] candidate points
//! ([`WheelContact::candidates`]): the wheel profile is split ([`ContactGeometry::splits`]) at
//! the middles of the jumps of the rigid contact found by a zero-yaw sweep over 2..12 mm
//! (profile between the two ends of a jump never touches there), and candidate k is the lowest
//! point of region k (its local minimum, else the region's lowest point at its border), with its
//! gap from the wheelset's rigid position (the lowest candidate is the contact, gap 0). Away from
//! where a region's own lowest point jumps, each candidate is a continuous function of
//! (y, psi), so the table interpolates it as well as the primary point's scalars. Each
//! candidate's Hertz factor kappa ([`Candidate::hertz`], `N = E* kappa approach^(3/2)`) comes
//! from the curvature sums of its sections; `rig::mechanics::load_split` divides the wheel
//! load by elastic compatibility. The rigid height and roll stay those of the lowest point.
//! Each candidate's sections span the full window [`SECTION_HALF_WIDTH`], not cut at half the
//! distance to the next candidate (the conformal flange-root point would have too narrow a
//! window for Hertz's secant), and come with the lateral range where the wheel's section lies
//! in the candidate's region ([`ContactGeometry::candidate_sections_at`]). A candidate's
//! KP/EKP normal problem keeps to that range and to its own basin ([`keep_to_region`]): it
//! distributes only the candidate's own share of the wheel's load, and the regions of a
//! wheel's candidates do not overlap.
//!
//! Where a region's local minimum vanishes (a fold: the tread's at about 5.35 mm, the flange
//! root's at 6.24 mm, with gaps of about 0.1 mm and 0 mm) its candidate moves to the region's
//! border, a jump of its scalars while it may still carry part of the load; and the slide
//! through the root fillet at 6.2 mm takes a few hundredths of a millimetre. The
//! [`GeometryTable`] subdivides its cells there (its doc), so its interpolation resolves them;
//! a fold's jump of the candidate then stays a step over one 0.05 mm cell (the tread's moves
//! the lateral force of a 110 kN wheel by about 2.4 kN, `tests/two_point.rs`).

// Negated comparisons are used on purpose: they reject NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

use crate::contact::{LocalSections, SECTION_SAMPLES, Surface};
use crate::profile::{Profile, ProfileError, ProfileKind, ProfileSetup};
use rayon::prelude::*;
use thiserror::Error;

/// Two minima of one wheel's separation closer than this (m) are both contact points (the
/// elastic approach of a loaded wheel is about 0.05-0.1 mm, so both would carry load).
pub const TWO_POINT_GAP: f64 = 5e-5;
/// Least distance along the wheel profile (m) between two contact points of one wheel.
pub const MIN_POINT_SPACING: f64 = 2e-3;
/// Gap (m) above the wheel's lowest point beyond which a candidate carries no load at any
/// load the plants see (the approach of a 1 MN wheel load is about 0.45 mm), so a local
/// minimum of its region that high gives way to a lower border of the region.
pub const CANDIDATE_FAR_GAP: f64 = 1e-3;
/// Candidate points per wheel (module doc, "Candidate points").
pub const NCAND: usize = 3;
/// Lateral displacements (m) of the zero-yaw sweep that finds where the rigid contact jumps
/// along the wheel profile towards the flange ([`ContactGeometry::splits`]): 2..12 mm every
/// 0.05 mm (from 2 mm: the two crests of the centred conformal contact stay one point, their
/// conformal patches the normal problem's, as on the single-point path).
const SPLIT_SWEEP_MIN: f64 = 0.002;
const SPLIT_SWEEP_MAX: f64 = 0.012;
const SPLIT_SWEEP_STEP: f64 = 5e-5;
/// Scan step over the wheel profile, m.
const SCAN_STEP: f64 = 2.5e-4;
/// Half width of a lateral section window, m (less when another point of the same wheel is
/// nearer).
pub const SECTION_HALF_WIDTH: f64 = 0.025;
/// Separation given to section samples where a surface is not defined (beyond its profile, or
/// where it turns away from the tangent plane), m.
pub const FAR: f64 = 1.0;

/// Faults of the geometry.
#[derive(Debug, Error)]
pub enum GeometryError {
    #[error("profile: {0}")]
    Profile(#[from] ProfileError),
    #[error("setup: {0}")]
    Setup(String),
    #[error("{0} profile expected")]
    Kind(ProfileKind),
    #[error("no contact found on the {side:?} wheel at y = {y} m, psi = {psi} rad")]
    NoContact { side: Side, y: f64, psi: f64 },
    #[error("input not finite or out of range: {0}")]
    Input(String),
}

/// Wheel side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Right,
    Left,
}

impl Side {
    /// sigma of the thesis frame: +1 left (y_th > 0), -1 right.
    fn sigma(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

/// How the roll is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Roll {
    /// Rigid-contact equilibrium: both wheels touch.
    Equilibrium,
    /// Given roll (rad); the wheelset sits on the wheel that touches first, the other may have a
    /// gap.
    Prescribed(f64),
}

/// One contact point of a wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    /// Lateral position on the wheel profile, m, from the tape circle, positive outwards (S).
    pub wheel_lateral: f64,
    /// Lateral position on the placed rail/roller profile, m, from its top, positive outwards.
    pub rail_lateral: f64,
    /// Longitudinal position of the contact point in the track frame, m.
    pub x: f64,
    /// Lateral distance of the contact point from the wheelset centre in the wheelset frame, m
    /// (l of (3.29)/(3.30) for this wheel).
    pub l: f64,
    /// Wheel rolling radius r at the contact, m.
    pub rolling_radius: f64,
    /// Roller radius s at the contact, m (infinite on the rail).
    pub roller_radius: f64,
    /// Contact angle delta relative to the wheelset axle (the wheel profile's angle at the
    /// contact, the delta of (3.49)/(3.50)), rad, positive when the normal leans towards the
    /// flange side.
    pub contact_angle: f64,
    /// Contact angle relative to the track / roller axis, rad, same sign convention.
    pub contact_angle_track: f64,
    /// Shift angle beta of the contact point on the roller (as in (3.29)/(3.30): the right
    /// wheel's contact is at x = s beta on the roller, the left's at x = -s beta), rad; 0 on rail.
    pub beta: f64,
    /// Angle of the contact point about the wheel axle from its lowest line, rad.
    pub theta: f64,
    /// Separation at this point, m (0 for the touching point in equilibrium).
    pub gap: f64,
}

/// The contact points of one wheel, lowest gap first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelContact {
    pub points: [ContactPoint; 2],
    /// 1 or 2.
    pub n_points: usize,
    /// The candidate points of the quasi-elastic multi-point model (module doc, "Candidate
    /// points"): index k the lowest point of region k of the wheel profile between the
    /// [`ContactGeometry::splits`] (0 the tread, then towards the flange), each with its gap
    /// from the wheelset's rigid position (one of them is the contact, gap 0; an empty region's
    /// candidate has gap [`FAR`]).
    pub candidates: [ContactPoint; NCAND],
}

impl WheelContact {
    /// The contact (lowest separation).
    pub fn primary(&self) -> &ContactPoint {
        &self.points[0]
    }

    /// The points in use.
    pub fn active(&self) -> &[ContactPoint] {
        &self.points[..self.n_points]
    }
}

/// Rigid contact state of the wheelset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelsetContact {
    pub surface: Surface,
    /// Lateral displacement, m (positive to the right).
    pub y: f64,
    /// Yaw, rad (3.25).
    pub psi: f64,
    /// Roll, rad (3.25), equilibrium or prescribed.
    pub roll: f64,
    /// Height of the wheelset centre above the rail / roller top, m.
    pub height: f64,
    /// Half distance between the (primary) contact points, m: l of (3.29)-(3.31).
    pub l: f64,
    pub right: WheelContact,
    pub left: WheelContact,
}

impl WheelsetContact {
    pub fn wheel(&self, side: Side) -> &WheelContact {
        match side {
            Side::Right => &self.right,
            Side::Left => &self.left,
        }
    }
}

/// Inputs of thesis Table 3.3 for the right wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table33Inputs {
    /// delta, rad (relative to the wheelset axle).
    pub contact_angle: f64,
    /// r, m.
    pub rolling_radius: f64,
    /// s at the contact, m (infinite on the rail).
    pub roller_radius: f64,
    /// Equilibrium roll, rad.
    pub roll: f64,
    /// l, m.
    pub l: f64,
}

/// Per-(psi, phi) rotation (3.25).
#[derive(Clone, Copy)]
struct Pose {
    y_th: f64,
    a: [[f64; 3]; 3],
}

impl Pose {
    fn new(y: f64, psi: f64, phi: f64) -> Self {
        let (sp, cp) = psi.sin_cos();
        let (sf, cf) = phi.sin_cos();
        Pose {
            y_th: -y,
            a: [
                [cp, -sp, 0.0],
                [sp * cf, cp * cf, -sf],
                [sp * sf, cp * sf, cf],
            ],
        }
    }
}

/// Result of one slice minimisation.
#[derive(Clone, Copy, Debug)]
struct Slice {
    s: f64,
    theta: f64,
    g: f64,
}

/// Wheel and rail/roller profiles placed on the wheelset and track.
#[derive(Debug, Clone)]
pub struct ContactGeometry {
    wheel: Profile,
    rail: Profile,
    setup: ProfileSetup,
    /// Tape circle half distance b, m.
    b: f64,
    /// Outward position of the placed rail profile's origin from the track centre, m.
    rail_offset: f64,
    /// Depth d_c of the nominal point (under the centred wheelset's tape circle) below the
    /// rail/roller top, m (see the module doc): a roller of nominal radius s0 has radius
    /// s0 + d_c at its top.
    nominal_depth: f64,
    /// Wheel profile positions S (m) that split the candidates' regions, decreasing (towards
    /// the flange); unused ones at the profile's inner end.
    splits: [f64; NCAND - 1],
}

impl ContactGeometry {
    /// Places `wheel` and `rail` as `setup` says: the rail inclined to `setup.rail_inclination`
    /// (rotated by the difference from the inclination already in its data), its gauge point
    /// `gauge_depth` below the top at `gauge / 2` from the track centre; each tape circle at
    /// `flange_back_spacing / 2 + tape_to_flange_back` from the wheelset centre.
    pub fn new(
        wheel: &Profile,
        rail: &Profile,
        setup: &ProfileSetup,
    ) -> Result<Self, GeometryError> {
        setup.validate().map_err(GeometryError::Setup)?;
        if wheel.kind() != ProfileKind::Wheel {
            return Err(GeometryError::Kind(ProfileKind::Wheel));
        }
        if rail.kind() != ProfileKind::Rail {
            return Err(GeometryError::Kind(ProfileKind::Rail));
        }
        let placed = rail.with_inclination(setup.rail_inclination)?;
        let (ytop, _) = placed.top();
        // Re-origin the rail laterally at its top.
        let pts: Vec<[f64; 2]> = placed
            .points()
            .iter()
            .map(|p| [p[0] - ytop, p[1]])
            .collect();
        let placed = Profile::from_points(
            &pts,
            ProfileKind::Rail,
            placed.source(),
            crate::profile::LoadOptions {
                built_in_inclination: Some(setup.rail_inclination),
                ..Default::default()
            },
        )?;
        let ug = placed
            .inner_point_at_depth(setup.gauge_depth)
            .ok_or_else(|| {
                GeometryError::Setup(format!(
                    "rail profile does not reach {} m below its top",
                    setup.gauge_depth
                ))
            })?;
        let mut g = ContactGeometry {
            wheel: wheel.clone(),
            rail: placed,
            setup: *setup,
            b: setup.tape_circle_half_distance(),
            rail_offset: 0.5 * setup.gauge - ug,
            nominal_depth: 0.0,
            splits: [wheel.range().0; NCAND - 1],
        };
        g.splits = g.find_splits()?;
        // the nominal point: the profile point under the centred wheelset's tape circle
        g.nominal_depth = g.rail.z(g.b - g.rail_offset);
        Ok(g)
    }

    /// Wheel profile positions S (m, from the tape circle, positive outwards; decreasing) that
    /// split the profile into the candidates' regions: the middles of the jumps of the rigid
    /// contact along the profile (by more than [`MIN_POINT_SPACING`]) as the wheelset at zero
    /// yaw moves towards the flange over 2..12 mm on the rail (the largest
    /// `NCAND - 1` jumps; unused splits at the profile's inner end). The profile between the
    /// two ends of a jump never touches, so each region's lowest point is a continuous
    /// function of (y, psi) there.
    pub fn splits(&self) -> [f64; NCAND - 1] {
        self.splits
    }

    /// Candidate `k`'s region `(a, b)` of the wheel profile, S from `a` to `b` (m): between
    /// its two [`ContactGeometry::splits`], or a split and the profile's end.
    pub fn region(&self, k: usize) -> (f64, f64) {
        let (lo, hi) = self.wheel.range();
        let b = if k == 0 { hi } else { self.splits[k - 1] };
        let a = if k + 1 == NCAND { lo } else { self.splits[k] };
        (a, b)
    }

    fn find_splits(&self) -> Result<[f64; NCAND - 1], GeometryError> {
        let mut jumps: Vec<(f64, f64)> = Vec::new();
        let n = ((SPLIT_SWEEP_MAX - SPLIT_SWEEP_MIN) / SPLIT_SWEEP_STEP).round() as usize;
        let mut prev: Option<f64> = None;
        for i in 0..=n {
            let y = SPLIT_SWEEP_MIN + SPLIT_SWEEP_STEP * i as f64;
            // The right wheel moves towards its flange as y grows.
            let c = self.solve(y, 0.0, Roll::Equilibrium, Surface::Rail)?;
            let s = c.right.primary().wheel_lateral;
            if let Some(p) = prev
                && p - s > MIN_POINT_SPACING
            {
                jumps.push((p - s, 0.5 * (p + s)));
            }
            prev = Some(s);
        }
        jumps.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut out = [self.wheel.range().0; NCAND - 1];
        for (o, j) in out.iter_mut().zip(jumps.iter()) {
            *o = j.1;
        }
        out.sort_by(|a, b| b.total_cmp(a));
        Ok(out)
    }

    /// Depth d_c (m) below the rail/roller top of the nominal point, the profile point under the
    /// tape circle of the centred wheelset: the roller's radius there is its nominal radius s0
    /// (module doc).
    pub fn nominal_contact_depth(&self) -> f64 {
        self.nominal_depth
    }

    /// Radius of a roller of nominal radius `s0` at the placed profile point `u`:
    /// s(u) = s0 + d_c - d(u) (module doc; s0 of (3.31), (3.39), (3.62)).
    fn roller_radius_at(&self, s0: f64, u: f64) -> f64 {
        s0 + self.nominal_depth - self.rail.z(u)
    }

    /// The placed rail (roller) profile: origin at its top, inclined as the setup says.
    pub fn rail(&self) -> &Profile {
        &self.rail
    }

    /// The wheel profile.
    pub fn wheel(&self) -> &Profile {
        &self.wheel
    }

    /// The placement.
    pub fn setup(&self) -> &ProfileSetup {
        &self.setup
    }

    /// Separation G of the wheel point (s, theta) of `side` (see the module doc), `None` where the
    /// rail/roller profile is not defined below it.
    fn separation(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        s: f64,
        theta: f64,
    ) -> Option<f64> {
        let r = self.setup.wheel_radius + self.wheel.z(s);
        self.separation_over_theta(pose, side, surface, s, r, theta)
            .map(|g| g[0])
    }

    /// The separation at (s, theta) with its first and second derivatives in theta,
    /// `[g, dg/dtheta, d2g/dtheta2]`, the wheel's radius `r` at `s` known. The wheel point
    /// (3.27), `u = [r sin(theta), sigma (b + s), -r cos(theta)]` in the wheelset frame,
    /// `p = A u` in the track frame with A of (3.25); the surface below it at the rail's
    /// lateral coordinate of p (the rail profile's z with its slope and curvature), on the
    /// roller the circle of its radius there in the plane of p's x. The theta of the minimum
    /// places the contact along x (on the roller x = +-s beta, beta the shift angle of (3.31)).
    fn separation_over_theta(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        s: f64,
        r: f64,
        theta: f64,
    ) -> Option<[f64; 3]> {
        let sigma = side.sigma();
        let (st, ct) = theta.sin_cos();
        let u = [r * st, sigma * (self.b + s), -r * ct];
        // du/dtheta and d2u/dtheta2 (the second component does not depend on theta).
        let (u1, u2) = ([r * ct, r * st], [-r * st, r * ct]);
        let a = &pose.a;
        let px = a[0][0] * u[0] + a[0][1] * u[1];
        let py = pose.y_th + a[1][0] * u[0] + a[1][1] * u[1] + a[1][2] * u[2];
        let pz = a[2][0] * u[0] + a[2][1] * u[1] + a[2][2] * u[2];
        let d_theta = |d: [f64; 2]| {
            [
                a[0][0] * d[0],
                a[1][0] * d[0] + a[1][2] * d[1],
                a[2][0] * d[0] + a[2][2] * d[1],
            ]
        };
        let (p1, p2) = (d_theta(u1), d_theta(u2));
        let ur = sigma * py - self.rail_offset;
        if !self.rail.contains(ur) {
            return None;
        }
        let e = self.rail.eval(ur);
        let d = e.z;
        // d(theta) through ur(theta): ur' = sigma py', ur'' = sigma py''.
        let d1 = e.dz * sigma * p1[1];
        let d2 = e.d2z * p1[1] * p1[1] + e.dz * sigma * p2[1];
        let (zs, zs1, zs2) = match surface {
            Surface::Rail => (-d, -d1, -d2),
            Surface::Roller { radius } => {
                // Axis at z = -(s0 + d_c); radius s0 + d_c - d at this profile point.
                let top = radius + self.nominal_depth;
                let sr = top - d;
                let q = sr * sr - px * px;
                if q <= 0.0 {
                    return None;
                }
                let sq = q.sqrt();
                let q1 = -2.0 * sr * d1 - 2.0 * px * p1[0];
                let q2 = 2.0 * d1 * d1 - 2.0 * sr * d2 - 2.0 * p1[0] * p1[0] - 2.0 * px * p2[0];
                (
                    -top + sq,
                    q1 / (2.0 * sq),
                    q2 / (2.0 * sq) - q1 * q1 / (4.0 * q * sq),
                )
            }
        };
        Some([pz - zs, p1[2] - zs1, p2[2] - zs2])
    }

    /// Minimum of the separation over theta for the slice s (Newton on the analytic
    /// derivatives, from `theta0`, the neighbouring slice's).
    fn slice(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        s: f64,
        theta0: f64,
        yawed: bool,
    ) -> Option<Slice> {
        if !yawed {
            return self.separation(pose, side, surface, s, 0.0).map(|g| Slice {
                s,
                theta: 0.0,
                g,
            });
        }
        let r = self.setup.wheel_radius + self.wheel.z(s);
        let mut th = theta0;
        let mut g = self.separation_over_theta(pose, side, surface, s, r, th)?;
        for _ in 0..8 {
            if g[2] <= 0.0 {
                break;
            }
            let step = (-g[1] / g[2]).clamp(-0.05, 0.05);
            th += step;
            g = self.separation_over_theta(pose, side, surface, s, r, th)?;
            if step.abs() < 1e-10 {
                break;
            }
        }
        Some(Slice {
            s,
            theta: th,
            g: g[0],
        })
    }

    /// Golden-section refinement of a minimum of the slice separation in [a, b] (slices without
    /// a surface below count as infinitely far).
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        mut a: f64,
        mut b: f64,
        theta0: f64,
        yawed: bool,
    ) -> Option<Slice> {
        let eval = |x: f64, th: f64| {
            self.slice(pose, side, surface, x, th, yawed)
                .unwrap_or(Slice {
                    s: x,
                    theta: th,
                    g: f64::INFINITY,
                })
        };
        let gr = 0.5 * (5f64.sqrt() - 1.0);
        let mut x1 = b - gr * (b - a);
        let mut x2 = a + gr * (b - a);
        let mut f1 = eval(x1, theta0);
        let mut f2 = eval(x2, f1.theta);
        while b - a > 1e-7 {
            if f1.g < f2.g {
                b = x2;
                x2 = x1;
                f2 = f1;
                x1 = b - gr * (b - a);
                f1 = eval(x1, f2.theta);
            } else {
                a = x1;
                x1 = x2;
                f1 = f2;
                x2 = a + gr * (b - a);
                f2 = eval(x2, f1.theta);
            }
        }
        let best = if f1.g < f2.g { f1 } else { f2 };
        if best.g.is_finite() { Some(best) } else { None }
    }

    /// The slices every [`SCAN_STEP`] over the wheel profile (`None` where no surface lies
    /// below), with their profile positions. Walked out from the tape circle both ways, each
    /// slice's Newton over theta starting from its neighbour's: theta follows the contact
    /// from 0 at the tape circle. (From the flange's inner end the slices towards the flange
    /// find no surface below at theta 0 on a yawed roller, and the scan's first slice there
    /// stood for a minimum 0.1 mm above the flange's real lowest point at dy 6 mm, -40 mrad.)
    fn scan(&self, pose: &Pose, side: Side, surface: Surface, yawed: bool) -> Vec<Option<Slice>> {
        let (lo, hi) = self.wheel.range();
        let n = ((hi - lo) / SCAN_STEP) as usize;
        let at = |i: usize| lo + (hi - lo) * i as f64 / n as f64;
        let start = ((-lo / (hi - lo) * n as f64).round() as usize).min(n);
        let mut scan: Vec<Option<Slice>> = vec![None; n + 1];
        for dir in [-1isize, 1] {
            let mut theta = scan[start].map_or(0.0, |x| x.theta);
            let mut i = start as isize + if dir > 0 { 1 } else { 0 };
            while i >= 0 && i as usize <= n {
                let j = i as usize;
                let sl = self.slice(pose, side, surface, at(j), theta, yawed);
                if let Some(x) = sl {
                    theta = x.theta;
                }
                scan[j] = sl;
                i += dir;
            }
        }
        scan
    }

    /// All local minima over the wheel profile (refined), lowest first.
    fn minima(&self, pose: &Pose, side: Side, surface: Surface, yawed: bool) -> Vec<Slice> {
        self.minima_of(
            &self.scan(pose, side, surface, yawed),
            pose,
            side,
            surface,
            yawed,
        )
    }

    /// [`ContactGeometry::minima`] from the pose's `scan` ([`ContactGeometry::scan`]).
    fn minima_of(
        &self,
        scan: &[Option<Slice>],
        pose: &Pose,
        side: Side,
        surface: Surface,
        yawed: bool,
    ) -> Vec<Slice> {
        let n = scan.len() - 1;
        let mut out = Vec::new();
        for i in 1..n {
            let Some(c) = scan[i] else {
                continue;
            };
            // A neighbour without a surface below (beyond the rail's edge) counts as far.
            let gp = scan[i - 1].map_or(f64::INFINITY, |p| p.g);
            let gq = scan[i + 1].map_or(f64::INFINITY, |q| q.g);
            if c.g <= gp && c.g < gq {
                let (a, b) = (c.s - SCAN_STEP, c.s + SCAN_STEP);
                if let Some(r) = self.refine(pose, side, surface, a, b, c.theta, yawed) {
                    out.push(r);
                }
            }
        }
        if out.is_empty()
            && let Some(best) = scan.iter().flatten().min_by(|a, b| a.g.total_cmp(&b.g))
        {
            out.push(*best);
        }
        out.sort_by(|a, b| a.g.total_cmp(&b.g));
        out
    }

    /// The lowest point of the separation over the wheel profile range [a, b] (the slices of
    /// the pose's `scan` inside it, refined).
    #[allow(clippy::too_many_arguments)]
    fn region_minimum(
        &self,
        scan: &[Option<Slice>],
        pose: &Pose,
        side: Side,
        surface: Surface,
        a: f64,
        b: f64,
        yawed: bool,
    ) -> Option<Slice> {
        let c = scan
            .iter()
            .flatten()
            .copied()
            .filter(|x| x.s >= a && x.s <= b)
            .min_by(|p, q| p.g.total_cmp(&q.g))?;
        let (lo, hi) = ((c.s - SCAN_STEP).max(a), (c.s + SCAN_STEP).min(b));
        match self.refine(pose, side, surface, lo, hi, c.theta, yawed) {
            Some(r) if r.g <= c.g => Some(r),
            _ => Some(c),
        }
    }

    /// Re-refines known minima at a new pose (brackets of +-2 scan steps).
    fn rerefine(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        known: &[Slice],
        yawed: bool,
    ) -> Vec<Slice> {
        let mut out: Vec<Slice> = known
            .iter()
            .filter_map(|k| {
                self.refine(
                    pose,
                    side,
                    surface,
                    k.s - 2.0 * SCAN_STEP,
                    k.s + 2.0 * SCAN_STEP,
                    k.theta,
                    yawed,
                )
            })
            .collect();
        out.sort_by(|a, b| a.g.total_cmp(&b.g));
        out
    }

    /// Rigid contact of the wheelset at lateral displacement `y` (m, positive to the right), yaw
    /// `psi` (rad) and roll (equilibrium or prescribed) on `surface`.
    pub fn solve(
        &self,
        y: f64,
        psi: f64,
        roll: Roll,
        surface: Surface,
    ) -> Result<WheelsetContact, GeometryError> {
        if !(y.is_finite() && y.abs() < 0.05) || !(psi.is_finite() && psi.abs() < 0.2) {
            return Err(GeometryError::Input(format!(
                "y = {y} m (|y| < 0.05), psi = {psi} rad (|psi| < 0.2)"
            )));
        }
        if let Surface::Roller { radius } = surface
            && !(radius.is_finite() && radius > 0.1)
        {
            return Err(GeometryError::Input(format!("roller radius {radius} m")));
        }
        let yawed = psi != 0.0;
        let no_contact = |side| GeometryError::NoContact { side, y, psi };
        let phi = match roll {
            Roll::Prescribed(phi) => {
                if !(phi.is_finite() && phi.abs() < 0.1) {
                    return Err(GeometryError::Input(format!("roll {phi} rad")));
                }
                phi
            }
            Roll::Equilibrium => {
                let mut phi = 0.0;
                let mut result = None;
                for _pass in 0..3 {
                    let pose = Pose::new(y, psi, phi);
                    let mut mr = self.minima(&pose, Side::Right, surface, yawed);
                    let mut ml = self.minima(&pose, Side::Left, surface, yawed);
                    if mr.is_empty() {
                        return Err(no_contact(Side::Right));
                    }
                    if ml.is_empty() {
                        return Err(no_contact(Side::Left));
                    }
                    let keep = |v: &mut Vec<Slice>| {
                        let g0 = v[0].g;
                        v.retain(|s| s.g - g0 < 2e-3);
                    };
                    keep(&mut mr);
                    keep(&mut ml);
                    // Secant on f(phi) = m_R - m_L; df/dphi ~ -2 b.
                    let mut f0 = mr[0].g - ml[0].g;
                    let mut p0 = phi;
                    let mut p1 = phi - f0 / (-2.0 * self.b);
                    let start_phi = phi;
                    for _ in 0..30 {
                        if f0.abs() < 1e-11 {
                            break;
                        }
                        let pose1 = Pose::new(y, psi, p1);
                        mr = self.rerefine(&pose1, Side::Right, surface, &mr, yawed);
                        ml = self.rerefine(&pose1, Side::Left, surface, &ml, yawed);
                        if mr.is_empty() || ml.is_empty() {
                            break;
                        }
                        let f1 = mr[0].g - ml[0].g;
                        if f1.abs() < 1e-11 {
                            p0 = p1;
                            break;
                        }
                        let slope = if (p1 - p0).abs() > 1e-15 {
                            (f1 - f0) / (p1 - p0)
                        } else {
                            -2.0 * self.b
                        };
                        let slope = if slope < -0.1 { slope } else { -2.0 * self.b };
                        let p2 = p1 - f1 / slope;
                        p0 = p1;
                        f0 = f1;
                        p1 = p2;
                    }
                    phi = p0;
                    let converged = (phi - start_phi).abs() < 1e-9;
                    result = Some(phi);
                    if converged {
                        break;
                    }
                }
                result.unwrap_or(0.0)
            }
        };
        // the final pose's scans serve the minima and the candidates' regions
        let pose = Pose::new(y, psi, phi);
        let (sr, sl) = (
            self.scan(&pose, Side::Right, surface, yawed),
            self.scan(&pose, Side::Left, surface, yawed),
        );
        let mr = self.minima_of(&sr, &pose, Side::Right, surface, yawed);
        let ml = self.minima_of(&sl, &pose, Side::Left, surface, yawed);
        if mr.is_empty() {
            return Err(no_contact(Side::Right));
        }
        if ml.is_empty() {
            return Err(no_contact(Side::Left));
        }
        let height = -mr[0].g.min(ml[0].g);
        let right = self.wheel_contact(&pose, Side::Right, surface, &mr, &sr, height, yawed);
        let left = self.wheel_contact(&pose, Side::Left, surface, &ml, &sl, height, yawed);
        Ok(WheelsetContact {
            surface,
            y,
            psi,
            roll: phi,
            height,
            l: 0.5 * (right.primary().l + left.primary().l),
            right,
            left,
        })
    }

    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    fn wheel_contact(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        minima: &[Slice],
        scan: &[Option<Slice>],
        height: f64,
        yawed: bool,
    ) -> WheelContact {
        let first = self.point(pose, side, surface, &minima[0], height);
        let mut candidates = [first; NCAND];
        for k in 0..NCAND {
            let (a, b) = self.region(k);
            let inside = |m: &&Slice| m.s >= a && m.s <= b;
            // The lowest local minimum in the region (the contact itself when it lies there),
            // else the region's lowest point (at its border). A local minimum more than
            // [`CANDIDATE_FAR_GAP`] above the wheel's lowest point carries no load; where the
            // region's border is lower, the border is the region's lowest point: at dy 5.5 mm,
            // -40 mrad on the roller the tread region's only minimum is by the wheel's outer
            // chamfer, 29 mm above the roller, and its border by the flange root 0.12 mm.
            let m = if b - a < SCAN_STEP {
                None
            } else {
                match minima.iter().find(inside) {
                    Some(m) if m.s == minima[0].s || m.g - minima[0].g <= CANDIDATE_FAR_GAP => {
                        Some(*m)
                    }
                    Some(m) => {
                        let mut low = *m;
                        for border in [a, b] {
                            // Newton over theta from the nearest known minimum's.
                            let seed = minima
                                .iter()
                                .min_by(|p, q| {
                                    (p.s - border).abs().total_cmp(&(q.s - border).abs())
                                })
                                .map_or(0.0, |n| n.theta);
                            if let Some(x) = self.slice(pose, side, surface, border, seed, yawed)
                                && x.g < low.g
                            {
                                low = x;
                            }
                        }
                        Some(low)
                    }
                    None => self.region_minimum(scan, pose, side, surface, a, b, yawed),
                }
            };
            candidates[k] = match m {
                Some(m) if m.s == minima[0].s => first,
                Some(m) => self.point(pose, side, surface, &m, height),
                None => ContactPoint { gap: FAR, ..first },
            };
        }
        let mut wc = WheelContact {
            points: [first; 2],
            n_points: 1,
            candidates,
        };
        for m in &minima[1..] {
            if m.g - minima[0].g < TWO_POINT_GAP && (m.s - minima[0].s).abs() > MIN_POINT_SPACING {
                wc.points[1] = self.point(pose, side, surface, m, height);
                wc.n_points = 2;
                break;
            }
        }
        wc
    }

    fn point(
        &self,
        pose: &Pose,
        side: Side,
        surface: Surface,
        m: &Slice,
        height: f64,
    ) -> ContactPoint {
        let sigma = side.sigma();
        let we = self.wheel.eval(m.s);
        let r = self.setup.wheel_radius + we.z;
        let (st, ct) = m.theta.sin_cos();
        let u = [r * st, sigma * (self.b + m.s), -r * ct];
        let a = &pose.a;
        let px = a[0][0] * u[0] + a[0][1] * u[1];
        let py = pose.y_th + a[1][0] * u[0] + a[1][1] * u[1] + a[1][2] * u[2];
        let ur = sigma * py - self.rail_offset;
        let re = self.rail.eval(ur);
        let (roller_radius, slope_track, beta) = match surface {
            Surface::Rail => (f64::INFINITY, -re.dz, 0.0),
            Surface::Roller { radius } => {
                let s = self.roller_radius_at(radius, ur);
                let q = (s * s - px * px).max(1e-12).sqrt();
                // Right wheel (sigma = -1) touches the roller at x = s beta, the left at -s beta.
                (s, s * (-re.dz) / q, -sigma * (px / s).asin())
            }
        };
        ContactPoint {
            wheel_lateral: m.s,
            rail_lateral: ur,
            x: px,
            l: self.b + m.s,
            rolling_radius: r,
            roller_radius,
            contact_angle: (-we.dz).atan(),
            contact_angle_track: slope_track.atan(),
            beta,
            theta: m.theta,
            gap: m.g + height,
        }
    }

    /// Inputs of thesis Table 3.3 for the right wheel at (y, psi) in roll equilibrium.
    pub fn table_3_3_inputs(
        &self,
        y: f64,
        psi: f64,
        surface: Surface,
    ) -> Result<Table33Inputs, GeometryError> {
        let c = self.solve(y, psi, Roll::Equilibrium, surface)?;
        let p = c.right.primary();
        Ok(Table33Inputs {
            contact_angle: p.contact_angle,
            rolling_radius: p.rolling_radius,
            roller_radius: p.roller_radius,
            roll: c.roll,
            l: c.l,
        })
    }

    /// Lateral sections of wheel and rail/roller around contact point `index` of `side` in the
    /// common tangent plane at zero yaw (see [`LocalSections`]). y0 points outwards (towards the
    /// field side) on either wheel: the left wheel's sections are the mirror image, so its `psi`
    /// is the negated wheelset yaw (a left wheel at (y, psi) sees what a right wheel sees at
    /// (-y, -psi)). The window is [`SECTION_HALF_WIDTH`] each way, cut to half the distance to
    /// the other point of the same wheel on that side. Allocation-free.
    pub fn local_sections(
        &self,
        contact: &WheelsetContact,
        side: Side,
        index: usize,
    ) -> LocalSections {
        let wc = contact.wheel(side);
        let index = index.min(wc.n_points - 1);
        let p = &wc.points[index];
        let other = if wc.n_points == 2 {
            Some(&wc.points[1 - index])
        } else {
            None
        };
        self.sections_at(
            side,
            p,
            other,
            contact.y,
            contact.roll,
            contact.height,
            contact.psi,
            contact.surface,
        )
    }

    /// Lateral sections from the scalars of a contact point (as the table gives them), see
    /// [`ContactGeometry::local_sections`]. Allocation-free.
    #[allow(clippy::too_many_arguments)]
    pub fn sections_at(
        &self,
        side: Side,
        p: &ContactPoint,
        other: Option<&ContactPoint>,
        y: f64,
        roll: f64,
        height: f64,
        psi: f64,
        surface: Surface,
    ) -> LocalSections {
        self.sections_walk(side, p, other, y, roll, height, psi, surface)
            .0
    }

    /// [`ContactGeometry::sections_at`] of `side`'s primary point of a rigid contact `c` on
    /// `surface`, with the full window (no second point): the sections the real-time path
    /// uses. Allocation-free.
    pub fn primary_sections(
        &self,
        c: &WheelsetContact,
        side: Side,
        surface: Surface,
    ) -> LocalSections {
        self.sections_at(
            side,
            c.wheel(side).primary(),
            None,
            c.y,
            c.roll,
            c.height,
            c.psi,
            surface,
        )
    }

    /// The sections of `side`'s candidate `k` at its point `p` (as the table gives it), on the
    /// full window, and the lateral range `[lo, hi]` (m, in their `y0`) where the wheel's
    /// section lies in candidate `k`'s region of the profile
    /// ([`ContactGeometry::splits`]; module doc, "Candidate points"): a candidate's own
    /// normal problem keeps to it ([`keep_to_region`]). Allocation-free.
    #[allow(clippy::too_many_arguments)]
    pub fn candidate_sections_at(
        &self,
        side: Side,
        p: &ContactPoint,
        k: usize,
        y: f64,
        roll: f64,
        height: f64,
        psi: f64,
        surface: Surface,
    ) -> (LocalSections, [f64; 2]) {
        let (sec, s_of) = self.sections_walk(side, p, None, y, roll, height, psi, surface);
        let (a, b) = self.region(k);
        let limits = region_border(&sec.y0, &s_of, a, b);
        (sec, limits)
    }

    /// [`ContactGeometry::sections_at`] and the wheel profile position S of each sample (NaN
    /// where the wheel's section is not defined).
    #[allow(clippy::too_many_arguments)]
    fn sections_walk(
        &self,
        side: Side,
        p: &ContactPoint,
        other: Option<&ContactPoint>,
        y: f64,
        roll: f64,
        height: f64,
        psi: f64,
        surface: Surface,
    ) -> (LocalSections, [f64; SECTION_SAMPLES]) {
        let sigma = side.sigma();
        let (sf, cf) = roll.sin_cos();
        let r0 = self.setup.wheel_radius;
        let y_th = -y;
        // Wheel section in the cross-section plane x = 0 (zero yaw), outward coordinate W, z up.
        let wheel_pt = |s: f64| -> ([f64; 2], [f64; 2]) {
            let e = self.wheel.eval(s);
            let r = r0 + e.z;
            let eta = sigma * (self.b + s);
            let yy = y_th + cf * eta + sf * r;
            let zz = height + sf * eta - cf * r;
            let dy = cf * sigma + sf * e.dz;
            let dz = sf * sigma - cf * e.dz;
            ([sigma * yy, zz], [sigma * dy, dz])
        };
        let rail_pt = |u: f64| -> ([f64; 2], [f64; 2]) {
            let e = self.rail.eval(u);
            ([self.rail_offset + u, -e.z], [1.0, -e.dz])
        };
        let (ow, _) = wheel_pt(p.wheel_lateral);
        let (or, _) = rail_pt(p.rail_lateral);
        let slope = self.rail.eval(p.rail_lateral).dz;
        let norm = (1.0 + slope * slope).sqrt();
        let t = [1.0 / norm, -slope / norm];
        let n = [slope / norm, 1.0 / norm];
        // Window.
        let (mut w_minus, mut w_plus) = (SECTION_HALF_WIDTH, SECTION_HALF_WIDTH);
        if let Some(o) = other {
            let (oo, _) = wheel_pt(o.wheel_lateral);
            let d = [oo[0] - ow[0], oo[1] - ow[1]];
            let half = 0.5 * (d[0] * d[0] + d[1] * d[1]).sqrt();
            if d[0] * t[0] + d[1] * t[1] > 0.0 {
                w_plus = w_plus.min(half);
            } else {
                w_minus = w_minus.min(half);
            }
        }
        let mid = SECTION_SAMPLES / 2;
        let mut out = LocalSections {
            y0: [0.0; SECTION_SAMPLES],
            z_wheel: [FAR; SECTION_SAMPLES],
            z_rail: [FAR; SECTION_SAMPLES],
            r_wheel: [p.rolling_radius; SECTION_SAMPLES],
            r_roller: [p.roller_radius; SECTION_SAMPLES],
            psi: if side == Side::Right { psi } else { -psi },
            contact_angle: p.contact_angle,
            surface,
        };
        for k in 0..SECTION_SAMPLES {
            out.y0[k] = if k < mid {
                -w_minus * (mid - k) as f64 / mid as f64
            } else {
                w_plus * (k - mid) as f64 / (SECTION_SAMPLES - 1 - mid) as f64
            };
        }
        let mut s_of = [f64::NAN; SECTION_SAMPLES];
        // Walk outwards from the centre in both directions, warm-starting Newton.
        for dir in [-1i32, 1] {
            let (mut sw, mut ur) = (p.wheel_lateral, p.rail_lateral);
            let (mut wheel_ok, mut rail_ok) = (true, true);
            let mut k = mid as i32;
            while k >= 0 && (k as usize) < SECTION_SAMPLES {
                let target = out.y0[k as usize];
                if wheel_ok {
                    match newton_on_tangent(&wheel_pt, sw, ow, t, target, self.wheel.range()) {
                        Some(s) => {
                            sw = s;
                            let (q, _) = wheel_pt(s);
                            let dn = (q[0] - ow[0]) * n[0] + (q[1] - ow[1]) * n[1];
                            // Signed: a concave (hollow) wheel tread dips below the tangent
                            // plane; only the sum with the rail is >= 0 (conformal contact).
                            out.z_wheel[k as usize] = dn;
                            out.r_wheel[k as usize] = r0 + self.wheel.z(s);
                            s_of[k as usize] = s;
                        }
                        None => wheel_ok = false,
                    }
                }
                if rail_ok {
                    match newton_on_tangent(&rail_pt, ur, or, t, target, self.rail.range()) {
                        Some(u) => {
                            ur = u;
                            let (q, _) = rail_pt(u);
                            let dn = (q[0] - or[0]) * n[0] + (q[1] - or[1]) * n[1];
                            out.z_rail[k as usize] = -dn;
                            out.r_roller[k as usize] = match surface {
                                Surface::Rail => f64::INFINITY,
                                Surface::Roller { radius } => self.roller_radius_at(radius, u),
                            };
                        }
                        None => rail_ok = false,
                    }
                }
                k += dir;
            }
        }
        out.z_wheel[mid] = 0.0;
        out.z_rail[mid] = 0.0;
        // Rolling sections (3.4), (3.6): the section of a body of revolution by the contact
        // plane's xz plane, which is tilted by the contact angle from the body's radial plane,
        // is a circle of radius r / cos(delta) (Meusnier): R_cw = r / cos(delta) on the wheel,
        // R_cr = s / cos(delta_t) on the roller (delta_t: the contact angle to the roller axis).
        let (cw, cr) = (
            p.contact_angle.cos().abs().max(1e-3),
            p.contact_angle_track.cos().abs().max(1e-3),
        );
        for k in 0..SECTION_SAMPLES {
            out.r_wheel[k] /= cw;
            out.r_roller[k] /= cr;
        }
        s_of[mid] = p.wheel_lateral;
        (out, s_of)
    }
}

/// The lateral range `[lo, hi]` (m, in `y0`) over which the wheel's section lies in the
/// region `[a, b]` of the wheel profile (`s_of`: the profile position S of each sample, NaN
/// where undefined), walking out from the centre sample (the point itself, always inside):
/// each limit is the crossing of the region's border, linear between the samples about it;
/// the section's defined end where it stays inside.
fn region_border(
    y0: &[f64; SECTION_SAMPLES],
    s_of: &[f64; SECTION_SAMPLES],
    a: f64,
    b: f64,
) -> [f64; 2] {
    let mid = SECTION_SAMPLES / 2;
    let limit = |dir: isize| -> f64 {
        let mut last = mid;
        let mut k = mid as isize + dir;
        while k >= 0 && (k as usize) < SECTION_SAMPLES {
            let j = k as usize;
            let s = s_of[j];
            if s.is_nan() {
                break;
            }
            if s < a || s > b {
                let s0 = s_of[last];
                let border = if s < a { a } else { b };
                let t = if s == s0 {
                    0.0
                } else {
                    ((border - s0) / (s - s0)).clamp(0.0, 1.0)
                };
                return y0[last] + t * (y0[j] - y0[last]);
            }
            last = j;
            k += dir;
        }
        y0[last]
    };
    [limit(-1).min(0.0), limit(1).max(0.0)]
}

/// Keeps a candidate's sections to its own ground: the samples outside it become [`FAR`] (no
/// surface, as at a profile's end). Each way from the point (the centre sample) its ground
/// runs to the border of its region of the wheel profile, `region` (m, in `y0`, from
/// [`ContactGeometry::candidate_sections_at`] or [`SectionsTable::lookup_candidate_into`]), or
/// to the end of the defined section (either surface at the solver's profile end), whichever
/// comes first. Where the separation there is below the point's own (0), a lower basin runs on
/// past that end: another candidate's, which carries load before this point does, and the
/// ground ends instead at the highest separation between (the ridge; the point itself where
/// the separation only falls). A lower dip that rises again inside the ground stays: the two
/// crests of the centred tread on a yawed roller (a 2 um ridge, the far crest 7 um lower at
/// -45 mrad) are one candidate's.
///
/// A candidate's KP/EKP normal problem then distributes only its own share of the wheel's
/// load, over its own ground. On the full window the tread candidate of a wheel near flange
/// contact also sees the flange, where the separation from its point is negative (the flange
/// point is lower by the gap between them), so its force at zero approach already exceeds a
/// small share (about 30 kN at dy -5.4 mm, -50 mrad) and no approach carries it.
/// Allocation-free.
pub fn keep_to_region(sections: &mut LocalSections, region: [f64; 2]) {
    use crate::contact::normal::PROFILE_END;
    let mid = SECTION_SAMPLES / 2;
    let end = |dir: isize| -> usize {
        let (mut last, mut ridge) = (mid, (0.0, mid));
        let mut k = mid as isize + dir;
        while k >= 0 && (k as usize) < SECTION_SAMPLES {
            let j = k as usize;
            let y = sections.y0[j];
            let (zw, zr) = (sections.z_wheel[j], sections.z_rail[j]);
            if !(y >= region[0] && y <= region[1] && zw < PROFILE_END && zr < PROFILE_END) {
                break;
            }
            if zw + zr > ridge.0 {
                ridge = (zw + zr, j);
            }
            last = j;
            k += dir;
        }
        if sections.z_wheel[last] + sections.z_rail[last] < 0.0 {
            ridge.1
        } else {
            last
        }
    };
    let (lo, hi) = (end(-1), end(1));
    for j in (0..lo).chain(hi + 1..SECTION_SAMPLES) {
        sections.z_wheel[j] = FAR;
        sections.z_rail[j] = FAR;
    }
}

/// Parameter of the curve `f` whose point lies `target` along the tangent `t` from `o`; `None`
/// when the curve turns away (its tangent no longer advances along `t`) or leaves `range`.
fn newton_on_tangent(
    f: &dyn Fn(f64) -> ([f64; 2], [f64; 2]),
    start: f64,
    o: [f64; 2],
    t: [f64; 2],
    target: f64,
    range: (f64, f64),
) -> Option<f64> {
    let mut s = start;
    for _ in 0..30 {
        let (q, dq) = f(s);
        let along = (q[0] - o[0]) * t[0] + (q[1] - o[1]) * t[1] - target;
        let d = dq[0] * t[0] + dq[1] * t[1];
        // The curve must advance along t at least at 1/20 of its length (87 degrees).
        let len = (dq[0] * dq[0] + dq[1] * dq[1]).sqrt();
        if !(d > 0.05 * len) {
            return None;
        }
        let step = along / d;
        s -= step;
        if s < range.0 || s > range.1 {
            return None;
        }
        if step.abs() < 1e-12 {
            return Some(s);
        }
    }
    Some(s)
}

/// Grid of the precomputed table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableGrid {
    /// Lateral displacement range and node count, m.
    pub y_min: f64,
    pub y_max: f64,
    pub ny: usize,
    /// Yaw range and node count, rad.
    pub psi_min: f64,
    pub psi_max: f64,
    pub npsi: usize,
}

impl Default for TableGrid {
    /// y -10..10 mm every 0.25 mm, psi -60..60 mrad every 5 mrad: 81 x 25 = 2025 nodes.
    fn default() -> Self {
        TableGrid {
            y_min: -0.010,
            y_max: 0.010,
            ny: 81,
            psi_min: -0.060,
            psi_max: 0.060,
            npsi: 25,
        }
    }
}

/// Scalars of one wheel's (primary) contact, as the table interpolates them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelScalars {
    pub rolling_radius: f64,
    pub contact_angle: f64,
    pub contact_angle_track: f64,
    pub wheel_lateral: f64,
    pub rail_lateral: f64,
    /// Infinite on the rail.
    pub roller_radius: f64,
    pub x: f64,
    pub beta: f64,
}

impl WheelScalars {
    /// The contact point these scalars describe, at lever arm `l` (m) from the wheelset centre
    /// and separation `gap` (m) from the wheelset's rigid position; theta = 0 (the table's
    /// points lie in the plane of the axle).
    pub fn point(&self, l: f64, gap: f64) -> ContactPoint {
        ContactPoint {
            wheel_lateral: self.wheel_lateral,
            rail_lateral: self.rail_lateral,
            x: self.x,
            l,
            rolling_radius: self.rolling_radius,
            roller_radius: self.roller_radius,
            contact_angle: self.contact_angle,
            contact_angle_track: self.contact_angle_track,
            beta: self.beta,
            theta: 0.0,
            gap,
        }
    }
}

/// One candidate point of a wheel as the table interpolates it (module doc, "Two candidate
/// points").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Candidate {
    pub scalars: WheelScalars,
    /// Gap from the wheelset's rigid position, m (0 at the rigid contact).
    pub gap: f64,
    /// Hertz factor kappa of the point, m^(1/2): its load is `N = E* kappa approach^(3/2)`
    /// (E* the contact modulus), from the curvature sums of its sections.
    pub hertz: f64,
}

/// Interpolated geometry at one (y, psi).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TableEntry {
    pub right: WheelScalars,
    pub left: WheelScalars,
    pub height: f64,
    pub roll: f64,
    pub l: f64,
    /// The two candidate points of each wheel (tread side, flange side).
    pub right_candidates: [Candidate; NCAND],
    pub left_candidates: [Candidate; NCAND],
}

/// Scalars per candidate in the packed node: 8 of [`WheelScalars`], gap, Hertz factor.
const NC: usize = 10;
const NF: usize = 19 + 2 * NCAND * NC;

fn scalars(p: &ContactPoint) -> [f64; 8] {
    [
        p.rolling_radius,
        p.contact_angle,
        p.contact_angle_track,
        p.wheel_lateral,
        p.rail_lateral,
        if p.roller_radius.is_finite() {
            p.roller_radius
        } else {
            0.0
        },
        p.x,
        p.beta,
    ]
}

/// `hertz`: the Hertz factors of the candidates, right then left.
fn pack(c: &WheelsetContact, hertz: [f64; 2 * NCAND]) -> [f64; NF] {
    let (r, l) = (scalars(c.right.primary()), scalars(c.left.primary()));
    let mut out = [0.0; NF];
    out[..8].copy_from_slice(&r);
    out[8..16].copy_from_slice(&l);
    out[16] = c.height;
    out[17] = c.roll;
    out[18] = c.l;
    let cands = c.right.candidates.iter().chain(c.left.candidates.iter());
    for (m, p) in cands.enumerate() {
        let o = 19 + m * NC;
        out[o..o + 8].copy_from_slice(&scalars(p));
        out[o + 8] = p.gap;
        out[o + 9] = hertz[m];
    }
    out
}

/// Packed scalars of the primary points, height, roll and l (the first of the `NF`).
const NP: usize = 19;

/// The entry of the first `N` packed scalars (`N` = [`NF`]: all; [`NP`]: the candidates left
/// at their defaults).
fn unpack<const N: usize>(v: &[f64; N], rail: bool) -> TableEntry {
    let w = |o: usize| WheelScalars {
        rolling_radius: v[o],
        contact_angle: v[o + 1],
        contact_angle_track: v[o + 2],
        wheel_lateral: v[o + 3],
        rail_lateral: v[o + 4],
        roller_radius: if rail { f64::INFINITY } else { v[o + 5] },
        x: v[o + 6],
        beta: v[o + 7],
    };
    let c = |m: usize| {
        let o = 19 + m * NC;
        if o + NC > N {
            return Candidate::default();
        }
        Candidate {
            scalars: w(o),
            gap: v[o + 8],
            hertz: v[o + 9],
        }
    };
    TableEntry {
        right: w(0),
        left: w(8),
        height: v[16],
        roll: v[17],
        l: v[18],
        right_candidates: std::array::from_fn(c),
        left_candidates: std::array::from_fn(|k| c(NCAND + k)),
    }
}

/// Reference load of the Hertz factors, N (the factor does not depend on it).
const HERTZ_REFERENCE_LOAD: f64 = 1.0e5;

impl ContactGeometry {
    /// Sections of candidate `k` of `side` at the rigid contact `c` (the full window, as
    /// [`ContactGeometry::candidate_sections_at`]).
    pub fn candidate_sections(&self, c: &WheelsetContact, side: Side, k: usize) -> LocalSections {
        let cands = &c.wheel(side).candidates;
        self.candidate_sections_at(side, &cands[k], k, c.y, c.roll, c.height, c.psi, c.surface)
            .0
    }

    /// Hertz factor kappa (m^(1/2)) of candidate `k` of `side`: `N = E* kappa approach^(3/2)`
    /// from the curvature sums of its sections ([`crate::contact::hertz::curvatures`]); `None`
    /// where they are not Hertzian.
    pub fn candidate_hertz(&self, c: &WheelsetContact, side: Side, k: usize) -> Option<f64> {
        let sec = self.candidate_sections(c, side, k);
        let (a, b) = crate::contact::hertz::curvatures(&sec);
        let m = crate::contact::Material::STEEL;
        let sol = crate::contact::hertz::solve_curvatures(a, b, HERTZ_REFERENCE_LOAD, &m).ok()?;
        let kappa = HERTZ_REFERENCE_LOAD / (m.contact_modulus() * sol.penetration.powf(1.5));
        kappa.is_finite().then_some(kappa)
    }

    fn hertz_factors(&self, c: &WheelsetContact) -> [f64; 2 * NCAND] {
        let mut out = [0.0; 2 * NCAND];
        for (w, side) in [Side::Right, Side::Left].into_iter().enumerate() {
            let h: [Option<f64>; NCAND] = std::array::from_fn(|k| {
                if c.wheel(side).candidates[k].gap < FAR {
                    self.candidate_hertz(c, side, k)
                } else {
                    None
                }
            });
            // A point without a Hertzian neighbourhood takes the first Hertzian one's factor
            // (of a 0.3 m sphere on a plane if none).
            let fallback = h.iter().flatten().next().copied().unwrap_or(0.73);
            for k in 0..NCAND {
                out[w * NCAND + k] = h[k].unwrap_or(fallback);
            }
        }
        out
    }
}

/// Subdivisions of a table cell in y where a candidate slides or jumps along the wheel profile
/// ([`GeometryTable`]): 0.25 mm cells become 0.05 mm ones.
pub const REFINE_DIV: usize = 5;
/// Motion of a candidate point along the wheel profile over one cell of the grid (m) beyond
/// which that cell is subdivided ([`GeometryTable`]): half [`MIN_POINT_SPACING`]. On the tread
/// a contact point moves by up to a few millimetres per millimetre of lateral displacement
/// (0.25-0.75 mm over a 0.25 mm cell); more is a jump, a fold or the slide through a conformal
/// fillet.
const REFINE_SLIDE: f64 = 0.5 * MIN_POINT_SPACING;
/// Gap (m) below which a candidate can carry load: four times the elastic approach of a 250 kN
/// wheel on the tread (about 0.25 mm). Candidates farther from the rail at both nodes of a
/// cell do not refine it.
const REFINE_GAP: f64 = 1.0e-3;

/// The table's nodes in y: the grid's, with the cells where a contact point slides or jumps
/// subdivided by [`REFINE_DIV`] (the same for every psi row). Maps y to the continuous node
/// coordinate (node n at coordinate n), piecewise linearly; allocation-free.
#[derive(Debug, Clone)]
struct LateralAxis {
    grid: TableGrid,
    /// Per grid cell: its first node, and its subdivisions (1 or [`REFINE_DIV`]).
    first: Vec<usize>,
    div: Vec<usize>,
    /// y of every node, m.
    ys: Vec<f64>,
}

impl LateralAxis {
    fn new(grid: TableGrid, div: Vec<usize>) -> Self {
        let mut first = Vec::with_capacity(div.len());
        let mut ys = Vec::new();
        for (i, &d) in div.iter().enumerate() {
            first.push(ys.len());
            for k in 0..d {
                ys.push(Self::y_of(&grid, i, k, d));
            }
        }
        ys.push(Self::y_of(&grid, grid.ny - 1, 0, 1));
        LateralAxis {
            grid,
            first,
            div,
            ys,
        }
    }

    /// y of subdivision k of `d` in grid cell i (k = 0: the grid's node i, to the bit).
    fn y_of(grid: &TableGrid, i: usize, k: usize, d: usize) -> f64 {
        let f = i as f64 + k as f64 / d as f64;
        grid.y_min + (grid.y_max - grid.y_min) * f / (grid.ny - 1) as f64
    }

    fn len(&self) -> usize {
        self.ys.len()
    }

    /// Node coordinate of y (not clamped; beyond the grid, linear in the edge cell's step).
    fn coordinate(&self, y: f64) -> f64 {
        let g = &self.grid;
        let f = (y - g.y_min) / (g.y_max - g.y_min) * (g.ny - 1) as f64;
        if !f.is_finite() {
            return f;
        }
        let i = (f.max(0.0) as usize).min(g.ny - 2);
        self.first[i] as f64 + (f - i as f64) * self.div[i] as f64
    }

    /// d(coordinate)/dy in the cell of node n, 1/m.
    fn scale(&self, n: usize) -> f64 {
        1.0 / (self.ys[n + 1] - self.ys[n])
    }
}

/// Cell and weights of the bilinear lookup at (y, psi), clamped to the grid: the four nodes
/// (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1) as indices into the node-major arrays and
/// their weights, and the fractions (ty, tp) of the cell.
fn cell(axis: &LateralAxis, y: f64, psi: f64) -> ([usize; 4], [f64; 4], [f64; 2]) {
    let g = &axis.grid;
    let ny = axis.len();
    let fy = axis.coordinate(y).clamp(0.0, (ny - 1) as f64);
    let fp = ((psi - g.psi_min) / (g.psi_max - g.psi_min) * (g.npsi - 1) as f64)
        .clamp(0.0, (g.npsi - 1) as f64);
    let fy = if fy.is_finite() { fy } else { 0.0 };
    let fp = if fp.is_finite() { fp } else { 0.0 };
    let i = (fy as usize).min(ny - 2);
    let j = (fp as usize).min(g.npsi - 2);
    let (ty, tp) = (fy - i as f64, fp - j as f64);
    (
        [
            j * ny + i,
            j * ny + i + 1,
            (j + 1) * ny + i,
            (j + 1) * ny + i + 1,
        ],
        [
            (1.0 - tp) * (1.0 - ty),
            (1.0 - tp) * ty,
            tp * (1.0 - ty),
            tp * ty,
        ],
        [ty, tp],
    )
}

/// Whether a candidate point that can carry load (gap below [`REFINE_GAP`] at `a` or `b`, two
/// neighbouring nodes of a psi row) moves along the wheel profile by more than
/// [`REFINE_SLIDE`] between them.
fn slides(a: &[f64; NF], b: &[f64; NF], rail: bool) -> bool {
    let (a, b) = (unpack(a, rail), unpack(b, rail));
    let moved = |p: &Candidate, q: &Candidate| {
        p.gap < FAR
            && q.gap < FAR
            && p.gap.min(q.gap) < REFINE_GAP
            && (p.scalars.wheel_lateral - q.scalars.wheel_lateral).abs() > REFINE_SLIDE
    };
    (0..NCAND).any(|k| {
        moved(&a.right_candidates[k], &b.right_candidates[k])
            || moved(&a.left_candidates[k], &b.left_candidates[k])
    })
}

/// Geometry precomputed over a (y, psi) grid in roll equilibrium, with bilinear lookup.
///
/// The grid is refined in y where it is too coarse for the candidate points (module doc,
/// "Candidate points"): a cell at least 2 mm off centre (where the candidates are split, as
/// [`ContactGeometry::splits`]) in which a candidate of either wheel that can carry load moves
/// along the wheel profile by more than [`REFINE_SLIDE`] at some yaw of the grid is subdivided
/// by [`REFINE_DIV`] for every yaw. There the point jumps (the rigid contact's
/// tread -> root jump, a region's local minimum vanishing at a fold and its candidate moving to
/// the region's border) or slides through the root fillet (about 5 mm of profile within 0.04 mm
/// of lateral displacement on S1002/UIC60), and the bilinear blend of one 0.25 mm cell mixes two
/// different contacts (the flange's contact angle with the root's gap, say): a force law in y
/// the bodies do not have, steep and kinked where theirs is smooth, that drives the wheelset
/// into a limit cycle against the rail. The real contact is smooth there on the scale of the
/// elastic approach of the loaded wheel over the change of the contact slope across the
/// fillet, 0.1-0.2 mm / (tan 1.2 - tan 0.3), 0.05-0.1 mm of y; the subdivided cells, 0.05 mm,
/// resolve that. The lookup stays one cell search (the grid cell, then its
/// subdivision): allocation-free and deterministic.
#[derive(Debug, Clone)]
pub struct GeometryTable {
    axis: LateralAxis,
    surface: Surface,
    nodes: Vec<[f64; NF]>,
}

impl GeometryTable {
    /// Builds the table (once, at start; a few seconds for the default grid, its nodes solved in
    /// parallel): the grid's nodes, then the nodes of the subdivided cells (type doc).
    pub fn build(
        geometry: &ContactGeometry,
        surface: Surface,
        grid: TableGrid,
    ) -> Result<Self, GeometryError> {
        if grid.ny < 2
            || grid.npsi < 2
            || !(grid.y_max > grid.y_min)
            || !(grid.psi_max > grid.psi_min)
        {
            return Err(GeometryError::Input(format!("table grid {grid:?}")));
        }
        let psi_at = |j: usize| {
            grid.psi_min + (grid.psi_max - grid.psi_min) * j as f64 / (grid.npsi - 1) as f64
        };
        // Every node is solved on its own, on all cores; the nodes keep the order of `at`, and
        // the first failing node (in that order) is the error: the same table and the same
        // message as one after the other.
        let nodes_at = |at: Vec<(f64, usize)>| -> Result<Vec<[f64; NF]>, GeometryError> {
            at.into_par_iter()
                .map(|(y, j)| {
                    let c = geometry.solve(y, psi_at(j), Roll::Equilibrium, surface)?;
                    Ok(pack(&c, geometry.hertz_factors(&c)))
                })
                .collect::<Vec<_>>()
                .into_iter()
                .collect()
        };
        let coarse = nodes_at(
            (0..grid.npsi)
                .flat_map(|j| (0..grid.ny).map(move |i| (LateralAxis::y_of(&grid, i, 0, 1), j)))
                .collect(),
        )?;
        let rail = surface == Surface::Rail;
        let div: Vec<usize> = (0..grid.ny - 1)
            .map(|i| {
                // Within SPLIT_SWEEP_MIN of the centre the jumps are those between the two
                // crests of the centred conformal contact, one point whose patches the normal
                // problem finds (as for the splits).
                let (ya, yb) = (
                    LateralAxis::y_of(&grid, i, 0, 1),
                    LateralAxis::y_of(&grid, i + 1, 0, 1),
                );
                let off_centre =
                    ya.abs().min(yb.abs()) >= SPLIT_SWEEP_MIN - 1e-12 && ya * yb >= 0.0;
                let refine = off_centre
                    && (0..grid.npsi).any(|j| {
                        slides(&coarse[j * grid.ny + i], &coarse[j * grid.ny + i + 1], rail)
                    });
                if refine { REFINE_DIV } else { 1 }
            })
            .collect();
        let axis = LateralAxis::new(grid, div);
        let mut fine = Vec::new();
        for j in 0..grid.npsi {
            for i in 0..grid.ny - 1 {
                for k in 1..axis.div[i] {
                    fine.push((axis.ys[axis.first[i] + k], j));
                }
            }
        }
        let mut fine = nodes_at(fine)?.into_iter();
        let mut nodes = Vec::with_capacity(axis.len() * grid.npsi);
        for j in 0..grid.npsi {
            for i in 0..grid.ny - 1 {
                nodes.push(coarse[j * grid.ny + i]);
                nodes.extend(fine.by_ref().take(axis.div[i] - 1));
            }
            nodes.push(coarse[j * grid.ny + grid.ny - 1]);
        }
        Ok(GeometryTable {
            axis,
            surface,
            nodes,
        })
    }

    pub fn grid(&self) -> &TableGrid {
        &self.axis.grid
    }

    /// Nodes in y (the grid's and the subdivisions', type doc) and in all.
    pub fn lateral_nodes(&self) -> usize {
        self.axis.len()
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    pub fn surface(&self) -> Surface {
        self.surface
    }

    /// Bilinear interpolation at (y, psi), clamped to the grid. Allocation-free.
    pub fn lookup(&self, y: f64, psi: f64) -> TableEntry {
        self.lookup_n::<NF>(y, psi)
    }

    /// [`GeometryTable::lookup`] of the first `N` packed scalars.
    #[inline]
    fn lookup_n<const N: usize>(&self, y: f64, psi: f64) -> TableEntry {
        self.entry_n::<N>(&self.locate(y, psi))
    }

    /// The entry of the first `N` packed scalars blended over the cell `at` (the others left
    /// at their defaults).
    #[inline(always)]
    fn entry_n<const N: usize>(&self, at: &CellAt) -> TableEntry {
        let c = self.corners(at);
        let mut v = [0.0; N];
        for (k, x) in v.iter_mut().enumerate() {
            *x = c.blend(k);
        }
        unpack(&v, self.surface == Surface::Rail)
    }

    /// The cell of (y, psi), clamped to the grid, and its bilinear weights.
    #[inline]
    fn locate(&self, y: f64, psi: f64) -> CellAt {
        let (c, _, [ty, tp]) = cell(&self.axis, y, psi);
        CellAt { nodes: c, ty, tp }
    }

    /// Packed scalar `k` blended over the cell `at`.
    #[inline(always)]
    fn blend(&self, at: &CellAt, k: usize) -> f64 {
        self.corners(at).blend(k)
    }

    /// The four nodes of the cell `at` with its weights, for blending several scalars.
    #[inline(always)]
    fn corners(&self, at: &CellAt) -> Corners<'_> {
        let n = &at.nodes;
        Corners {
            n: [
                &self.nodes[n[0]],
                &self.nodes[n[1]],
                &self.nodes[n[2]],
                &self.nodes[n[3]],
            ],
            ty: at.ty,
            tp: at.tp,
        }
    }

    /// [`GeometryTable::lookup`] at (y, psi) with the central differences of the height and roll
    /// over `y +- h` and `psi +- h`: `(entry, [dheight/dy, dheight/dpsi], [droll/dy, droll/dpsi])`.
    /// Where both differences stay inside the cell of (y, psi) (and inside the grid) they are
    /// the bilinear interpolant's partial derivatives in that cell, taken from its four nodes
    /// (one lookup instead of five; equal to the differences up to rounding); otherwise the
    /// differences are formed from four more lookups, as before. Allocation-free.
    pub fn lookup_with_slopes(&self, y: f64, psi: f64, h: f64) -> (TableEntry, [f64; 2], [f64; 2]) {
        let (at, dh, dphi) = self.locate_with_slopes(y, psi, h);
        (self.entry_n::<NF>(&at), dh, dphi)
    }

    /// [`GeometryTable::lookup_with_slopes`] of the primary points only: the entry's candidates
    /// are left at their defaults (zero), everything else is the same bits. For the
    /// single-point path, which does not read them.
    pub fn lookup_primary_with_slopes(
        &self,
        y: f64,
        psi: f64,
        h: f64,
    ) -> (TableEntry, [f64; 2], [f64; 2]) {
        let (at, dh, dphi) = self.locate_with_slopes(y, psi, h);
        (self.entry_n::<NP>(&at), dh, dphi)
    }

    /// [`GeometryTable::lookup_with_slopes`] of the primary points and of the candidates' gaps
    /// and Hertz factors; the candidates' other scalars are left at their defaults (zero) and
    /// come, for the candidates in use, from [`GeometryTable::candidate_scalars`] on the
    /// returned cell. Every value given is the same bits as the full lookup's. For the
    /// two-point path, which reads the scalars of the points that can carry load only.
    pub fn lookup_gaps_with_slopes(
        &self,
        y: f64,
        psi: f64,
        h: f64,
    ) -> (TableEntry, [f64; 2], [f64; 2], CellAt) {
        let (at, dh, dphi) = self.locate_with_slopes(y, psi, h);
        let mut e = self.entry_n::<NP>(&at);
        let c = self.corners(&at);
        for k in 0..NCAND {
            for (m, cand) in [
                (k, &mut e.right_candidates[k]),
                (NCAND + k, &mut e.left_candidates[k]),
            ] {
                let o = NP + m * NC;
                cand.gap = c.blend(o + 8);
                cand.hertz = c.blend(o + 9);
            }
        }
        (e, dh, dphi, at)
    }

    /// The scalars of candidate `k` of `side`'s wheel blended over the cell `at` of
    /// [`GeometryTable::lookup_gaps_with_slopes`]: the same bits as the full lookup's.
    #[inline]
    pub fn candidate_scalars(&self, at: &CellAt, side: Side, k: usize) -> WheelScalars {
        let m = match side {
            Side::Right => k,
            Side::Left => NCAND + k,
        };
        let o = NP + m * NC;
        let c = self.corners(at);
        let b = |q: usize| c.blend(o + q);
        WheelScalars {
            rolling_radius: b(0),
            contact_angle: b(1),
            contact_angle_track: b(2),
            wheel_lateral: b(3),
            rail_lateral: b(4),
            roller_radius: if self.surface == Surface::Rail {
                f64::INFINITY
            } else {
                b(5)
            },
            x: b(6),
            beta: b(7),
        }
    }

    /// The cell of (y, psi) with the height's and roll's slopes of
    /// [`GeometryTable::lookup_with_slopes`].
    #[inline]
    fn locate_with_slopes(&self, y: f64, psi: f64, h: f64) -> (CellAt, [f64; 2], [f64; 2]) {
        let g = &self.axis.grid;
        let ny = self.axis.len();
        let sp = (g.npsi - 1) as f64 / (g.psi_max - g.psi_min);
        let raw_p = |p: f64| (p - g.psi_min) / (g.psi_max - g.psi_min) * (g.npsi - 1) as f64;
        let fy = self.axis.coordinate(y);
        let fp = raw_p(psi);
        let inside = |f: f64, n: usize| f.is_finite() && f >= 0.0 && f <= (n - 1) as f64;
        if inside(fy, ny) && inside(fp, g.npsi) {
            let i = (fy as usize).min(ny - 2);
            let j = (fp as usize).min(g.npsi - 2);
            let (yl, yh) = (self.axis.coordinate(y - h), self.axis.coordinate(y + h));
            let (pl, ph) = (raw_p(psi - h), raw_p(psi + h));
            let in_cell = |lo: f64, hi: f64, k: usize| lo >= k as f64 && hi <= (k + 1) as f64;
            if in_cell(yl, yh, i) && in_cell(pl, ph, j) {
                let sy = self.axis.scale(i);
                let (ty, tp) = (fy - i as f64, fp - j as f64);
                let nodes = [
                    j * ny + i,
                    j * ny + i + 1,
                    (j + 1) * ny + i,
                    (j + 1) * ny + i + 1,
                ];
                let (n00, n10, n01, n11) = (
                    &self.nodes[nodes[0]],
                    &self.nodes[nodes[1]],
                    &self.nodes[nodes[2]],
                    &self.nodes[nodes[3]],
                );
                let d = |k: usize| {
                    [
                        ((1.0 - tp) * (n10[k] - n00[k]) + tp * (n11[k] - n01[k])) * sy,
                        ((1.0 - ty) * (n01[k] - n00[k]) + ty * (n11[k] - n10[k])) * sp,
                    ]
                };
                return (CellAt { nodes, ty, tp }, d(16), d(17));
            }
        }
        let at = self.locate(y, psi);
        let hr = |y: f64, psi: f64| {
            let c = self.locate(y, psi);
            (self.blend(&c, 16), self.blend(&c, 17))
        };
        let (yp, ym, pp, pm) = (
            hr(y + h, psi),
            hr(y - h, psi),
            hr(y, psi + h),
            hr(y, psi - h),
        );
        let k = 0.5 / h;
        (
            at,
            [(yp.0 - ym.0) * k, (pp.0 - pm.0) * k],
            [(yp.1 - ym.1) * k, (pp.1 - pm.1) * k],
        )
    }
}

/// The four packed nodes of a cell with the fractions of a point in it.
struct Corners<'a> {
    n: [&'a [f64; NF]; 4],
    ty: f64,
    tp: f64,
}

impl Corners<'_> {
    /// Packed scalar `k` blended bilinearly.
    #[inline(always)]
    fn blend(&self, k: usize) -> f64 {
        let (ty, tp) = (self.ty, self.tp);
        let [n00, n10, n01, n11] = self.n;
        (1.0 - tp) * ((1.0 - ty) * n00[k] + ty * n10[k]) + tp * ((1.0 - ty) * n01[k] + ty * n11[k])
    }
}

/// A cell of a [`GeometryTable`] and the bilinear weights of a point in it: the four nodes
/// `(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)` and the fractions (ty, tp) along y and psi.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CellAt {
    nodes: [usize; 4],
    ty: f64,
    tp: f64,
}

/// Lateral sections of each wheel's primary contact point precomputed at the nodes of a
/// [`GeometryTable`], for the real-time plant: [`ContactGeometry::sections_at`] costs tens of
/// microseconds per wheel, a lookup here about a microsecond.
///
/// Every node's sections are those of `sections_at` for that node's primary point with no second
/// point, so every node has the same window of [`SECTION_HALF_WIDTH`] each way and the same
/// lateral grid `y0`: the samples of neighbouring nodes describe the same lateral positions in
/// their tangent planes and are blended bilinearly with the weights of
/// [`GeometryTable::lookup`], on its nodes (the subdivided cells too). Where the primary point
/// jumps between neighbouring nodes (the contact moves to another part of the profile: flange
/// onset, the two crests of the centred conformal contact) the blend is a mixture of two
/// different contacts and no interpolation holds, as for the table's scalars. Its error in
/// smooth cells is stated in the test `sections_table_interpolation_error_off_nodes`.
///
/// Built with candidates ([`SectionsTable::build_with`]) it holds instead the sections of the
/// [`NCAND`] candidate points of each wheel, on the same window, and each node's lateral range
/// of every candidate's region ([`ContactGeometry::candidate_sections_at`]), blended with the
/// same weights. Where a candidate jumps between nodes (to its region's border at a fold) the
/// blended range mixes the two as the sections do, and may reach into the neighbouring
/// region; [`keep_to_region`]'s ridge rule still ends the candidate's ground before a lower
/// basin there.
///
/// The rolling-section radii of the rail (infinite) are not stored.
#[derive(Debug, Clone)]
pub struct SectionsTable {
    axis: LateralAxis,
    surface: Surface,
    y0: [f64; SECTION_SAMPLES],
    /// Arrays per node, slot and wheel: z_wheel, z_rail, r_wheel (and r_roller on a roller).
    arrays: usize,
    /// Points per wheel and node: 1 (the primary) or [`NCAND`] (the candidates).
    slots: usize,
    /// Node-major, then slot, then wheel (right, left), then array, then sample.
    data: Vec<f64>,
    /// Contact angle of each node's point per slot and wheel (right, left), as in the table.
    contact_angle: Vec<[f64; 2]>,
    /// With candidates: the lateral range of each node's candidate region per slot and wheel
    /// (right, left), as [`ContactGeometry::candidate_sections_at`] gives it.
    regions: Vec<[[f64; 2]; 2]>,
}

impl SectionsTable {
    /// Sections of both wheels' primary points at every node of `table` (built from the
    /// table's own node scalars; `geometry` must be the one the table was built with).
    pub fn build(geometry: &ContactGeometry, table: &GeometryTable) -> Self {
        Self::build_with(geometry, table, false)
    }

    /// With `candidates`, the sections of the [`NCAND`] candidate points of each wheel (on the
    /// full window, with the lateral ranges of their regions) instead of the primary point's,
    /// for [`SectionsTable::lookup_candidate_into`].
    pub fn build_with(geometry: &ContactGeometry, table: &GeometryTable, candidates: bool) -> Self {
        let grid = table.axis.grid;
        let ny = table.axis.len();
        let surface = table.surface;
        let rail = surface == Surface::Rail;
        let arrays = if rail { 3 } else { 4 };
        let slots = if candidates { NCAND } else { 1 };
        let stride = 2 * slots * arrays * SECTION_SAMPLES;
        let mut data = Vec::with_capacity(table.nodes.len() * stride);
        let mut contact_angle = Vec::with_capacity(table.nodes.len() * slots);
        let mut regions = Vec::with_capacity(if candidates {
            table.nodes.len() * slots
        } else {
            0
        });
        let mut y0 = [0.0; SECTION_SAMPLES];
        for (n, node) in table.nodes.iter().enumerate() {
            let (i, j) = (n % ny, n / ny);
            let y = table.axis.ys[i];
            let psi =
                grid.psi_min + (grid.psi_max - grid.psi_min) * j as f64 / (grid.npsi - 1) as f64;
            let e = unpack(node, rail);
            let point = |ws: &WheelScalars, gap: f64| ws.point(e.l, gap);
            for k in 0..slots {
                let mut angles = [0.0; 2];
                let mut limits = [[0.0; 2]; 2];
                for (w, side) in [Side::Right, Side::Left].into_iter().enumerate() {
                    let (ws, cands) = match side {
                        Side::Right => (&e.right, &e.right_candidates),
                        Side::Left => (&e.left, &e.left_candidates),
                    };
                    let s = if candidates {
                        let p = point(&cands[k].scalars, cands[k].gap);
                        let (s, l) = geometry
                            .candidate_sections_at(side, &p, k, y, e.roll, e.height, psi, surface);
                        limits[w] = l;
                        s
                    } else {
                        geometry.sections_at(
                            side,
                            &point(ws, 0.0),
                            None,
                            y,
                            e.roll,
                            e.height,
                            psi,
                            surface,
                        )
                    };
                    y0 = s.y0;
                    data.extend_from_slice(&s.z_wheel);
                    data.extend_from_slice(&s.z_rail);
                    data.extend_from_slice(&s.r_wheel);
                    if !rail {
                        data.extend_from_slice(&s.r_roller);
                    }
                    angles[w] = s.contact_angle;
                }
                contact_angle.push(angles);
                if candidates {
                    regions.push(limits);
                }
            }
        }
        SectionsTable {
            axis: table.axis.clone(),
            surface,
            y0,
            arrays,
            slots,
            data,
            contact_angle,
            regions,
        }
    }

    pub fn grid(&self) -> &TableGrid {
        &self.axis.grid
    }

    pub fn surface(&self) -> Surface {
        self.surface
    }

    /// Heap memory held by the table, bytes.
    pub fn memory_bytes(&self) -> usize {
        self.data.capacity() * std::mem::size_of::<f64>()
            + self.contact_angle.capacity() * std::mem::size_of::<[f64; 2]>()
            + self.regions.capacity() * std::mem::size_of::<[[f64; 2]; 2]>()
    }

    /// The sections of `side`'s primary point at (y, psi), blended from the four nodes around
    /// it (clamped to the grid) into `out`. Allocation-free. On a table of candidates
    /// ([`SectionsTable::build_with`]) this is candidate 0's.
    pub fn lookup_into(&self, side: Side, y: f64, psi: f64, out: &mut LocalSections) {
        self.lookup_slot_into(side, 0, y, psi, out);
    }

    /// The sections of candidate `k` (0 the tread, towards the flange) of `side` at (y, psi) on a
    /// table built with candidates (on a table of primary points: the primary's), blended from
    /// the four nodes around it, and the lateral range of the candidate's region of the wheel
    /// profile ([`keep_to_region`]), blended likewise (the whole line on a table of primary
    /// points). Allocation-free.
    pub fn lookup_candidate_into(
        &self,
        side: Side,
        k: usize,
        y: f64,
        psi: f64,
        out: &mut LocalSections,
    ) -> [f64; 2] {
        let slot = k.min(self.slots - 1);
        let (nodes, w, wheel) = self.lookup_slot_into(side, slot, y, psi, out);
        if self.regions.is_empty() {
            return [f64::NEG_INFINITY, f64::INFINITY];
        }
        let mut limits = [0.0; 2];
        for (node, wi) in nodes.iter().zip(w) {
            let r = self.regions[node * self.slots + slot][wheel];
            limits = [limits[0] + wi * r[0], limits[1] + wi * r[1]];
        }
        [limits[0].min(0.0), limits[1].max(0.0)]
    }

    /// Blends slot `slot` of `side` into `out`; returns the cell's nodes, their weights and the
    /// wheel's index (for the candidates' region ranges).
    fn lookup_slot_into(
        &self,
        side: Side,
        slot: usize,
        y: f64,
        psi: f64,
        out: &mut LocalSections,
    ) -> ([usize; 4], [f64; 4], usize) {
        // The cell and weights of GeometryTable::lookup.
        let (nodes, w, _) = cell(&self.axis, y, psi);
        let wheel = match side {
            Side::Right => 0,
            Side::Left => 1,
        };
        let n = SECTION_SAMPLES;
        let per_slot = 2 * self.arrays * n;
        let stride = self.slots * per_slot;
        let at = |node: usize, array: usize| {
            let o = node * stride + slot * per_slot + (wheel * self.arrays + array) * n;
            &self.data[o..o + n]
        };
        let corners = |array: usize| {
            (
                at(nodes[0], array),
                at(nodes[1], array),
                at(nodes[2], array),
                at(nodes[3], array),
            )
        };
        // the bilinear blend of the four corners' sample k
        let mix = |(a, b, c, d): (&[f64], &[f64], &[f64], &[f64]), k: usize| {
            w[0] * a[k] + w[1] * b[k] + w[2] * c[k] + w[3] * d[k]
        };
        let blend = |array: usize, dst: &mut [f64; SECTION_SAMPLES]| {
            let corners = corners(array);
            for (k, v) in dst.iter_mut().enumerate() {
                *v = mix(corners, k);
            }
        };
        // A surface sample is defined only where it is at every node of the cell that weighs
        // in: a blend of [`FAR`] with a real height is neither (a cliff of a fraction of a
        // metre one sample inside the profile's end, which the yawed sections turn into
        // interpenetration). On a node the node's own sections come back.
        let blend_surface = |array: usize, dst: &mut [f64; SECTION_SAMPLES]| {
            let corners @ (a, b, c, d) = corners(array);
            let on = [w[0] > 0.0, w[1] > 0.0, w[2] > 0.0, w[3] > 0.0];
            let far = |x: f64, on: bool| if on { x } else { 0.0 };
            // the blend and the test in one branch-free pass (vector lanes)
            for k in 0..n {
                let v = mix(corners, k);
                let top = far(a[k], on[0])
                    .max(far(b[k], on[1]))
                    .max(far(c[k], on[2]))
                    .max(far(d[k], on[3]));
                dst[k] = if top >= FAR { FAR } else { v };
            }
        };
        let roller = self.surface != Surface::Rail;
        out.y0 = self.y0;
        blend_surface(0, &mut out.z_wheel);
        blend_surface(1, &mut out.z_rail);
        blend(2, &mut out.r_wheel);
        if roller {
            blend(3, &mut out.r_roller);
        } else {
            out.r_roller = [f64::INFINITY; SECTION_SAMPLES];
        }
        let ca = |node: usize| self.contact_angle[node * self.slots + slot][wheel];
        out.contact_angle =
            w[0] * ca(nodes[0]) + w[1] * ca(nodes[1]) + w[2] * ca(nodes[2]) + w[3] * ca(nodes[3]);
        out.psi = if side == Side::Right { psi } else { -psi };
        out.surface = self.surface;
        (nodes, w, wheel)
    }

    /// As [`SectionsTable::lookup_into`], returning the sections.
    pub fn lookup(&self, side: Side, y: f64, psi: f64) -> LocalSections {
        let mut out = LocalSections {
            y0: [0.0; SECTION_SAMPLES],
            z_wheel: [0.0; SECTION_SAMPLES],
            z_rail: [0.0; SECTION_SAMPLES],
            r_wheel: [0.0; SECTION_SAMPLES],
            r_roller: [0.0; SECTION_SAMPLES],
            psi: 0.0,
            contact_angle: 0.0,
            surface: self.surface,
        };
        self.lookup_into(side, y, psi, &mut out);
        out
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::profile::{LoadOptions, standard};
    use std::path::PathBuf;

    /// The shipped S1002 wheel on the UIC60 rail with the default set-up (the contact core's
    /// unit tests share it).
    pub(crate) fn geometry() -> ContactGeometry {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let w =
            Profile::load(&root.join(standard::S1002_FILE), LoadOptions::default()).expect("wheel");
        let r =
            Profile::load(&root.join(standard::UIC60_FILE), LoadOptions::default()).expect("rail");
        ContactGeometry::new(&w, &r, &ProfileSetup::default()).expect("geometry")
    }

    const ROLLER1: Surface = Surface::Roller { radius: 1.0 };

    /// The slice search's analytic theta derivatives of the separation are its central
    /// differences (rail and roller, both sides, a yawed and rolled pose, tread to flange).
    #[test]
    fn separation_theta_derivatives_are_its_central_differences() {
        let g = geometry();
        let pose = Pose::new(3.0e-3, 0.03, 2.0e-3);
        let mut checked = 0;
        for surface in [ROLLER1, Surface::Roller { radius: 0.5 }, Surface::Rail] {
            for side in [Side::Right, Side::Left] {
                let lowest = g.minima(&pose, side, surface, true)[0].g;
                for s in (0..=40).map(|k| -0.04 + 2.0e-3 * k as f64) {
                    let r = g.setup.wheel_radius + g.wheel.z(s);
                    for theta in [-0.05, -0.01, 0.0, 0.02] {
                        let at = |t: f64| g.separation_over_theta(&pose, side, surface, s, r, t);
                        let fd = |h: f64| match (at(theta), at(theta + h), at(theta - h)) {
                            (Some(c), Some(p), Some(m)) => Some((
                                c,
                                (p[0] - m[0]) / (2.0 * h),
                                (p[0] - 2.0 * c[0] + m[0]) / (h * h),
                            )),
                            _ => None,
                        };
                        // h sets the truncation, h^2 g''' / 6 (up to 1e4 on the gauge face,
                        // where the rail's z is steep), against the rounding, 1e-16 g / h (first
                        // derivative) and 1e-16 g / h^2 (second), g up to 0.5 m.
                        let (Some((c, d1, _)), Some((_, _, d2))) = (fd(1.0e-6), fd(1.0e-5)) else {
                            continue;
                        };
                        // Only where the surfaces are within 10 mm (where a slice's search runs).
                        if c[0] - lowest > 0.01 {
                            continue;
                        }
                        assert!(
                            (c[1] - d1).abs() < 1e-8 + 1e-6 * c[1].abs(),
                            "{surface:?} {side:?} s {s} theta {theta}: g' {} fd {d1}",
                            c[1]
                        );
                        assert!(
                            (c[2] - d2).abs() < 1e-5 * c[2].abs().max(1.0),
                            "{surface:?} {side:?} s {s} theta {theta}: g'' {} fd {d2}",
                            c[2]
                        );
                        checked += 1;
                    }
                }
            }
        }
        println!("{checked} points checked");
        assert!(checked >= 100, "only {checked} points within 10 mm");
    }

    /// `lookup_with_slopes` gives `lookup`'s entry (the same bits) and the central differences
    /// of height and roll: equal to them up to rounding inside a cell (the bilinear slopes),
    /// and the differences themselves where `+-h` leaves the cell or the grid. Points all over
    /// the grid, on and next to nodes, at and outside the edges; rollers and rail. And
    /// `lookup_primary_with_slopes` gives the same bits without the candidates.
    #[test]
    fn lookup_with_slopes_matches_central_differences() {
        let g = geometry();
        let grid = TableGrid {
            y_min: -0.006,
            y_max: 0.006,
            ny: 13,
            psi_min: -0.02,
            psi_max: 0.02,
            npsi: 5,
        };
        let h = 1.0e-5;
        let mut worst = 0.0f64;
        let mut n = 0;
        for surface in [ROLLER1, Surface::Rail] {
            let t = GeometryTable::build(&g, surface, grid).expect("table");
            let mut ys: Vec<f64> = (0..=200)
                .map(|k| -0.007 + 0.014 * k as f64 / 200.0)
                .collect();
            let mut ps: Vec<f64> = (0..=40).map(|k| -0.025 + 0.05 * k as f64 / 40.0).collect();
            // next to nodes, inside and outside +-h
            for k in 0..grid.ny {
                let y = grid.y_min + 1.0e-3 * k as f64;
                ys.extend([y, y + 0.5 * h, y - 0.5 * h, y + 2.0 * h, y - 2.0 * h]);
            }
            for k in 0..grid.npsi {
                let p = grid.psi_min + 1.0e-2 * k as f64;
                ps.extend([p, p + 0.5 * h, p - 2.0 * h]);
            }
            for &y in &ys {
                for &psi in &ps {
                    let (e, dh, dr) = t.lookup_with_slopes(y, psi, h);
                    assert_eq!(e, t.lookup(y, psi), "entry at ({y}, {psi})");
                    // The primary-only variant: the same bits, candidates at their defaults.
                    let (ep, dhp, drp) = t.lookup_primary_with_slopes(y, psi, h);
                    let primary = TableEntry {
                        right_candidates: Default::default(),
                        left_candidates: Default::default(),
                        ..e
                    };
                    assert_eq!(ep, primary, "primary entry at ({y}, {psi})");
                    assert_eq!((dhp, drp), (dh, dr), "primary slopes at ({y}, {psi})");
                    let yp = t.lookup(y + h, psi);
                    let ym = t.lookup(y - h, psi);
                    let pp = t.lookup(y, psi + h);
                    let pm = t.lookup(y, psi - h);
                    let k = 0.5 / h;
                    let cd = [
                        (yp.height - ym.height) * k,
                        (pp.height - pm.height) * k,
                        (yp.roll - ym.roll) * k,
                        (pp.roll - pm.roll) * k,
                    ];
                    for (got, want) in [dh[0], dh[1], dr[0], dr[1]].into_iter().zip(cd) {
                        let err = (got - want).abs() / want.abs().max(1e-3);
                        worst = worst.max(err);
                        assert!(err < 1e-7, "slope {got} against {want} at ({y}, {psi})");
                    }
                    n += 1;
                }
            }
        }
        eprintln!("{n} points: largest slope difference {worst:.2e} (relative, floor 1e-3)");
    }

    /// The lateral sections carry the true lateral curvatures: on the centred wheelset the
    /// S1002 tread is hollow (concave, curvature -F''(S) from the analytic section B of EN 13715)
    /// against the convex R300 crown of UIC60, a near-conformal pair. The curvature sum of the
    /// sections at O must equal 1/R300 - F''(S_c)/(1 + F'^2)^1.5 at the contact point S_c found.
    #[test]
    fn sections_carry_the_hollow_tread_and_the_rail_crown() {
        let g = geometry();
        let c = g
            .solve(0.0, 0.0, Roll::Equilibrium, Surface::Rail)
            .expect("c");
        let p = c.right.primary();
        let s_mm = p.wheel_lateral * 1e3;
        // Rail contact on the R300 crown (|u| < 10.2 mm of the upright head; the canted head's
        // top is its origin here).
        assert!(p.rail_lateral.abs() < 9e-3, "u = {}", p.rail_lateral);
        // F'(S), F''(S) of S1002 section B by central differences of the analytic polynomial.
        let h = 0.05;
        let f = |x: f64| standard::s1002_height_mm(x).expect("in range");
        let d1 = (f(s_mm + h) - f(s_mm - h)) / (2.0 * h);
        let d2 = (f(s_mm + h) - 2.0 * f(s_mm) + f(s_mm - h)) / (h * h);
        let kappa_wheel = -d2 / (1.0 + d1 * d1).powf(1.5) * 1e3; // 1/m, concave < 0
        assert!(
            kappa_wheel < 0.0,
            "S1002 tread must be hollow here: {kappa_wheel}"
        );
        let expected = 1.0 / 0.300 + kappa_wheel;
        let sec = g.local_sections(&c, Side::Right, 0);
        let (_, b) = crate::contact::hertz::curvatures(&sec);
        let got = 2.0 * b;
        assert!(
            (got - expected).abs() < 0.03 * expected,
            "lateral curvature sum {got} 1/m, analytic {expected} 1/m"
        );
        // And the wheel section alone is below the tangent plane on both sides of O.
        let mid = SECTION_SAMPLES / 2;
        assert!(sec.z_wheel[mid - 10] < 0.0 && sec.z_wheel[mid + 10] < 0.0);
    }

    /// The rolling sections are circles of radius r / cos(delta) (Meusnier), which matters at
    /// the flange: the longitudinal curvature sum of a flange contact on a 1 m roller equals
    /// (cos(delta)/r + cos(delta_t)/s)/2.
    #[test]
    fn rolling_sections_follow_meusnier_at_the_flange() {
        let g = geometry();
        let c = g.solve(0.008, 0.0, Roll::Equilibrium, ROLLER1).expect("c");
        let w = c.wheel(Side::Right);
        let (i, p) = w
            .active()
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.contact_angle.total_cmp(&b.1.contact_angle))
            .expect("a point");
        assert!(
            p.contact_angle > 0.8,
            "flange contact expected: {}",
            p.contact_angle
        );
        let sec = g.local_sections(&c, Side::Right, i);
        let (a, _) = crate::contact::hertz::curvatures(&sec);
        let expected = 0.5
            * (p.contact_angle.cos() / p.rolling_radius
                + p.contact_angle_track.cos() / p.roller_radius);
        assert!(
            (a - expected).abs() < 1e-9 * expected,
            "A = {a}, expected {expected}"
        );
    }

    #[test]
    fn centred_wheelset_rolls_on_r0_near_the_tape_circle() {
        let g = geometry();
        for surface in [Surface::Rail, ROLLER1] {
            let c = g
                .solve(0.0, 0.0, Roll::Equilibrium, surface)
                .expect("solve");
            eprintln!("centred {surface:?}: {c:?}");
            // Both wheels alike; the contact within 5 mm of the tape circle, where the S1002 tread
            // radius is within 0.2 mm of r0 (measured: S = +3.25 mm, r = r0 - 0.094 mm, with a
            // second minimum 8 um higher at S = -7.7 mm: the conformal centred contact).
            assert_eq!(c.right.primary(), c.left.primary());
            for w in [&c.right, &c.left] {
                let p = w.primary();
                assert!(
                    (p.rolling_radius - 0.46).abs() < 2e-4,
                    "r = {}",
                    p.rolling_radius
                );
                assert!(p.wheel_lateral.abs() < 5e-3, "S = {}", p.wheel_lateral);
                assert!(p.gap.abs() < 1e-9);
            }
            assert!(c.roll.abs() < 1e-9, "roll {}", c.roll);
        }
    }

    #[test]
    fn mirror_symmetry_and_odd_roll() {
        let g = geometry();
        for surface in [Surface::Rail, ROLLER1] {
            for (y, psi) in [(0.002, 0.0), (0.004, 0.02), (-0.003, -0.04)] {
                let a = g.solve(y, psi, Roll::Equilibrium, surface).expect("a");
                let b = g.solve(-y, -psi, Roll::Equilibrium, surface).expect("b");
                let (ar, bl) = (a.right.primary(), b.left.primary());
                assert!((ar.rolling_radius - bl.rolling_radius).abs() < 1e-9);
                assert!((ar.contact_angle - bl.contact_angle).abs() < 1e-7);
                assert!((ar.wheel_lateral - bl.wheel_lateral).abs() < 1e-6);
                assert!((ar.x - bl.x).abs() < 1e-6, "x {} {}", ar.x, bl.x);
                // beta is the same on both wheels of one wheelset (3.31), so it flips with the yaw.
                assert!((ar.beta + bl.beta).abs() < 1e-7);
                assert!((a.roll + b.roll).abs() < 1e-9, "roll {} {}", a.roll, b.roll);
                assert!((a.height - b.height).abs() < 1e-9);
            }
        }
    }

    fn delta_r(g: &ContactGeometry, y: f64) -> f64 {
        let c = g
            .solve(y, 0.0, Roll::Equilibrium, Surface::Rail)
            .expect("solve");
        c.right.primary().rolling_radius - c.left.primary().rolling_radius
    }

    #[test]
    fn rolling_radius_difference_is_odd_and_gives_a_plausible_conicity() {
        let g = geometry();
        for y in [0.001, 0.002, 0.003, 0.005] {
            let (p, m) = (delta_r(&g, y), delta_r(&g, -y));
            assert!((p + m).abs() < 1e-9, "Delta r not odd at {y}: {p} {m}");
            assert!(p > 0.0, "moving right must enlarge the right radius");
        }
        // Equivalent conicity from Delta r at 3 mm (lambda = Delta r / 2y); new S1002/UIC60 1:40
        // gauge 1435 / 1360: about 0.1-0.3.
        let lambda = delta_r(&g, 0.003) / (2.0 * 0.003);
        eprintln!("equivalent conicity at 3 mm: {lambda}");
        assert!((0.1..=0.3).contains(&lambda), "lambda = {lambda}");
    }

    #[test]
    fn equilibrium_roll_is_zero_centred_and_odd() {
        let g = geometry();
        let c0 = g
            .solve(0.0, 0.0, Roll::Equilibrium, Surface::Rail)
            .expect("c0");
        assert!(c0.roll.abs() < 1e-10);
        for y in [0.001, 0.003, 0.006] {
            let a = g
                .solve(y, 0.0, Roll::Equilibrium, Surface::Rail)
                .expect("a");
            let b = g
                .solve(-y, 0.0, Roll::Equilibrium, Surface::Rail)
                .expect("b");
            assert!((a.roll + b.roll).abs() < 1e-10);
            // The right wheel rides higher when moved right: roll lifts the right side (phi < 0).
            assert!(a.roll < 0.0, "roll {} at {y}", a.roll);
            // Both wheels touch.
            assert!(a.right.primary().gap.abs() < 1e-9 && a.left.primary().gap.abs() < 1e-9);
        }
    }

    #[test]
    fn roller_equals_rail_at_zero_yaw_and_differs_with_yaw() {
        let g = geometry();
        for y in [0.0, 0.002, 0.004] {
            let a = g
                .solve(y, 0.0, Roll::Equilibrium, Surface::Rail)
                .expect("rail");
            let b = g.solve(y, 0.0, Roll::Equilibrium, ROLLER1).expect("roller");
            for (p, q) in [
                (a.right.primary(), b.right.primary()),
                (a.left.primary(), b.left.primary()),
            ] {
                assert!((p.wheel_lateral - q.wheel_lateral).abs() < 1e-6);
                assert!((p.rolling_radius - q.rolling_radius).abs() < 1e-9);
                assert!((p.contact_angle - q.contact_angle).abs() < 1e-7);
                assert!(q.beta == 0.0 && p.beta == 0.0);
            }
            assert!((a.roll - b.roll).abs() < 1e-10);
        }
        let psi = 0.04;
        let a = g
            .solve(0.002, psi, Roll::Equilibrium, Surface::Rail)
            .expect("rail");
        let b = g
            .solve(0.002, psi, Roll::Equilibrium, ROLLER1)
            .expect("roller");
        let (p, q) = (a.right.primary(), b.right.primary());
        eprintln!("yawed rail {p:?}\nyawed roller {q:?}");
        // On the roller the contact moves along x towards the roller's top: it lies between the
        // wheel centre (x = l psi for the right wheel) and the roller axis (x = 0).
        assert!((p.x - q.x).abs() > 1e-3, "x rail {} roller {}", p.x, q.x);
        assert!(p.beta == 0.0);
        // beta against (3.31), l psi / (s0 + r0).
        let beta31 = b.l * psi / (1.0 + 0.46);
        assert!(
            (q.beta - beta31).abs() < 0.1 * beta31,
            "beta {} vs (3.31) {beta31}",
            q.beta
        );
    }

    /// Through the flange zone, with yaw, on the roller and the rail, against an independent
    /// search (every 0.25 mm of the wheel profile, Newton over theta from seven starts): no
    /// point of the wheel lies below the lowest point the geometry finds (a scan from the
    /// flange's inner end missed the flange's lowest point on a yawed roller by 0.1 mm at
    /// dy 6 mm, -40 mrad, its slices finding no surface below at theta 0), and each candidate
    /// in use is its region's lowest point or a local minimum within [`CANDIDATE_FAR_GAP`] of
    /// the wheel's lowest point (the tread region's local minimum by the wheel's outer chamfer,
    /// 29 mm above the roller at dy 5.5 mm, -40 mrad, is neither).
    #[test]
    fn candidates_are_their_regions_lowest_points() {
        let g = geometry();
        let (lo, hi) = g.wheel.range();
        let mut checked = 0;
        for surface in [Surface::Roller { radius: 1.0 }, Surface::Rail] {
            for i in 0..=16 {
                let y = -(4.8e-3 + 0.1e-3 * i as f64);
                for psi in [-0.04, -0.02, 0.0, 0.03] {
                    let c = g
                        .solve(y, psi, Roll::Equilibrium, surface)
                        .expect("contact");
                    let pose = Pose::new(y, psi, c.roll);
                    for side in [Side::Right, Side::Left] {
                        // The reference: the lowest slice over [a, b].
                        let lowest_in = |a: f64, b: f64| -> f64 {
                            let n = ((hi - lo) / SCAN_STEP) as usize;
                            let mut best = f64::INFINITY;
                            for m in 0..=n {
                                let s = lo + (hi - lo) * m as f64 / n as f64;
                                if s < a || s > b {
                                    continue;
                                }
                                for th in [-0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15] {
                                    if let Some(x) =
                                        g.slice(&pose, side, surface, s, th, psi != 0.0)
                                    {
                                        best = best.min(x.g);
                                    }
                                }
                            }
                            best
                        };
                        let w = c.wheel(side);
                        let found = g.minima(&pose, side, surface, psi != 0.0)[0].g;
                        let lowest = lowest_in(lo, hi);
                        assert!(
                            found - lowest <= 1e-7,
                            "{surface:?}, y {:.1} mm, psi {psi}, {side:?}: the wheel reaches \
                             {:.4} mm below the lowest point found",
                            y * 1e3,
                            (found - lowest) * 1e3
                        );
                        for k in 0..NCAND {
                            let cand = &w.candidates[k];
                            if cand.gap >= FAR {
                                continue;
                            }
                            let (a, b) = g.region(k);
                            let region = lowest_in(a, b) - found;
                            let gap = cand.gap - w.primary().gap;
                            assert!(
                                gap <= (region + 1e-6).max(CANDIDATE_FAR_GAP),
                                "{surface:?}, y {:.1} mm, psi {psi}, {side:?} candidate {k}: \
                                 gap {:.4} mm, the region's lowest point {:.4} mm",
                                y * 1e3,
                                gap * 1e3,
                                region * 1e3
                            );
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 200, "{checked}");
    }

    #[test]
    fn flange_contact_appears_at_5_to_7_mm() {
        let g = geometry();
        for psi in [0.0, 0.002] {
            let mut onset = None;
            let mut two_point = None;
            for i in 0..=80 {
                let y = 0.003 + 1e-4 * i as f64;
                let c = g
                    .solve(y, psi, Roll::Equilibrium, Surface::Rail)
                    .expect("solve");
                let w = &c.right;
                if onset.is_none() && w.active().iter().any(|p| p.contact_angle > 0.8) {
                    onset = Some(y);
                    two_point = Some(w.n_points);
                    eprintln!("psi {psi}: flange onset at {y} m: {w:?}");
                }
            }
            let y = onset.expect("flange contact within 3..11 mm");
            assert!((0.005..=0.007).contains(&y), "flange contact at {y} m");
            assert!(two_point.is_some());
        }
    }

    /// Thesis Table 3.3 (right wheel, r0 = 460 mm, no roll rate, psi = 0): on the rail spin
    /// xi_z = delta / r0 (3.66 with s0 -> inf) and xi_x = 1 - r / r0 (3.62); on the rollers
    /// xi_z = delta (1/r0 + 1/s0) - phi/s0 and xi_x = s/s0 - r/r0. The printed values imply
    /// delta = 0.0345 / 0.0906 rad at dy 0 / 3 mm (the same from all three surfaces),
    /// r - r0 = 0 / +0.78 mm and s - s0 = 0 / -0.5 mm.
    #[test]
    fn table_3_3_contact_angle_and_radii() {
        let g = geometry();
        let r0 = 0.46;
        let mut rows = Vec::new();
        for (y, xi_x_rail, xi_z) in [
            (0.0, 0.0, [0.075, 0.109, 0.143]),
            (0.003, -0.0017, [0.197, 0.287, 0.377]),
        ] {
            for (k, surface) in [Surface::Rail, ROLLER1, Surface::Roller { radius: 0.5 }]
                .into_iter()
                .enumerate()
            {
                let t = g.table_3_3_inputs(y, 0.0, surface).expect("inputs");
                let s0 = surface.nominal_radius();
                let spin = t.contact_angle * (1.0 / r0 + 1.0 / s0)
                    - if s0.is_finite() { t.roll / s0 } else { 0.0 };
                let xi_x = if s0.is_finite() {
                    t.roller_radius / s0 - t.rolling_radius / r0
                } else {
                    1.0 - t.rolling_radius / r0
                };
                eprintln!(
                    "Table 3.3 dy {y} {surface:?}: delta {:.5} r-r0 {:.4} mm s-s0 {:.4} mm roll {:.3e} -> xi_z {spin:.4} (printed {}) xi_x {xi_x:.5} (printed rail {xi_x_rail})",
                    t.contact_angle,
                    (t.rolling_radius - r0) * 1e3,
                    (t.roller_radius - s0) * 1e3,
                    t.roll,
                    xi_z[k]
                );
                rows.push((y, k, t, spin, xi_x, xi_z[k]));
            }
        }
        // dy = 3 mm: spin within 5 % and longitudinal within 10 % on all three surfaces.
        // (Measured: spin +1.6 %, +1.8 %, +2.0 %; xi_x -0.00170 / -0.00225 / -0.00280 against
        // the printed -0.0017 / -0.0022 / -0.0027: s - s0 = -0.55 mm, s0 under the tape circle;
        // see tests/contact_chain.rs.)
        let printed_xi_x = [-0.0017, -0.0022, -0.0027];
        for (y, k, _, spin, xi_x, printed) in &rows {
            if *y > 0.0 {
                assert!(
                    (spin / printed - 1.0).abs() < 0.05,
                    "spin {spin} vs {printed} (surface {k})"
                );
                assert!(
                    (xi_x / printed_xi_x[*k] - 1.0).abs() < 0.1,
                    "xi_x {xi_x} (surface {k})"
                );
            }
        }
        // dy = 0: the centred S1002/UIC60 1:40 contact is conformal: two minima 8 um apart in
        // separation, at delta 0.024 and 0.063 rad. The printed spin implies delta = 0.0345,
        // between the two (the thesis' patch spans both, "highly non-elliptic"); the lowest
        // point alone gives xi_z 0.053 (-30 %).
        let c = g
            .solve(0.0, 0.0, Roll::Equilibrium, Surface::Rail)
            .expect("centred");
        assert_eq!(c.right.n_points, 2);
        let (d0, d1) = (
            c.right.points[0].contact_angle,
            c.right.points[1].contact_angle,
        );
        let implied = 0.075 * r0;
        assert!(
            d0.min(d1) < implied && implied < d0.max(d1),
            "{d0} {d1} vs {implied}"
        );
    }

    /// Bilinear table over the default grid (y -10..10 mm by 0.25 mm, psi -60..60 mrad by
    /// 5 mrad) against direct solutions at 300 pseudo-random off-node points. Cells where the
    /// contact jumps (corner contact angles differ by more than 0.02 rad on either wheel) are
    /// counted apart: there the quantities are discontinuous and no interpolation holds.
    /// Measured in smooth cells: rolling radius 1.0, contact angle 1.0, height 1.0,
    /// roll 1.0 (see the bounds below).
    #[test]
    fn table_interpolation_error_off_nodes() {
        let g = geometry();
        let table = GeometryTable::build(&g, Surface::Rail, TableGrid::default()).expect("table");
        let grid = *table.grid();
        let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut er, mut ed, mut eh, mut ep) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut smooth, mut jumps) = (0, 0);
        for _ in 0..300 {
            let y = grid.y_min + (grid.y_max - grid.y_min) * next();
            let psi = grid.psi_min + (grid.psi_max - grid.psi_min) * next();
            let hp = (grid.psi_max - grid.psi_min) / (grid.npsi - 1) as f64;
            // The interpolation cell: a subdivision where the table refines (its doc).
            let i = (table.axis.coordinate(y) as usize).min(table.lateral_nodes() - 2);
            let (y0, y1) = (table.axis.ys[i], table.axis.ys[i + 1]);
            let p0 = grid.psi_min + ((psi - grid.psi_min) / hp).floor() * hp;
            let corners =
                [(y0, p0), (y1, p0), (y0, p0 + hp), (y1, p0 + hp)].map(|(a, b)| table.lookup(a, b));
            let spread = |f: &dyn Fn(&TableEntry) -> f64| {
                let v = corners.map(|c| f(&c));
                v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                    - v.iter().cloned().fold(f64::INFINITY, f64::min)
            };
            // A jump of the contact angle; in a subdivided cell also a slide of the contact
            // along the profile faster than the rate at which the table subdivides (a jump, or
            // the contact held at a corner of the profile and then sliding).
            let slide =
                if table.axis.scale(i) * (grid.y_max - grid.y_min) > 1.5 * (grid.ny - 1) as f64 {
                    REFINE_SLIDE / REFINE_DIV as f64
                } else {
                    f64::INFINITY
                };
            if spread(&|c| c.right.contact_angle) > 0.02
                || spread(&|c| c.left.contact_angle) > 0.02
                || (corners[1].right.wheel_lateral - corners[0].right.wheel_lateral).abs() > slide
                || (corners[3].right.wheel_lateral - corners[2].right.wheel_lateral).abs() > slide
                || (corners[1].left.wheel_lateral - corners[0].left.wheel_lateral).abs() > slide
                || (corners[3].left.wheel_lateral - corners[2].left.wheel_lateral).abs() > slide
            {
                jumps += 1;
                continue;
            }
            let d = g
                .solve(y, psi, Roll::Equilibrium, Surface::Rail)
                .expect("direct");
            // Two rigid contact points within TWO_POINT_GAP (the crests of the centred
            // conformal contact): which is the primary is arbitrary.
            if d.right.n_points == 2 || d.left.n_points == 2 {
                jumps += 1;
                continue;
            }
            smooth += 1;
            let t = table.lookup(y, psi);
            er = er.max((t.right.rolling_radius - d.right.primary().rolling_radius).abs());
            ed = ed.max((t.right.contact_angle - d.right.primary().contact_angle).abs());
            eh = eh.max((t.height - d.height).abs());
            ep = ep.max((t.roll - d.roll).abs());
        }
        eprintln!(
            "table: {smooth} smooth, {jumps} jump cells; max errors r {er:e} m, delta {ed:e} rad, height {eh:e} m, roll {ep:e} rad"
        );
        assert!(smooth > 150);
        assert!(er < 3e-4, "rolling radius error {er}");
        assert!(ed < 1e-3, "contact angle error {ed}");
        assert!(eh < 6e-5, "height error {eh}");
        assert!(ep < 8e-5, "roll error {ep}");
    }

    /// The sections table on the shipped rig's case (1 m rollers) and the default grid, against
    /// `sections_at` of the direct geometric solution at 240 pseudo-random off-node points, in
    /// cells without a contact jump (corner contact angles within 0.02 rad on both wheels, as in
    /// `table_interpolation_error_off_nodes`). Compared: the separation f = z_wheel + z_rail
    /// where it is below 0.5 mm (where the bodies can touch under load: the penetration at
    /// 80-120 kN is 0.05-0.15 mm), and the EKP and Hertz area and p_max at 80 kN. For
    /// comparison the old per-tick path (`sections_at` on the table's interpolated scalars) is
    /// measured on the same points. Measured (128 smooth cells, 255 EKP and 256 Hertz wheel
    /// cases): f within 1.25 um (old path 2.2 um); EKP area 0.25 % at the 95th percentile and
    /// 2.1 % at most, p_max 0.47 % and 14 % (the largest EKP p_max errors sit where EKP switches
    /// its width case or correction near a conformal zone, and the old path shows them too:
    /// 15 %); Hertz area and p_max 0.1 % and 0.42 %. The bounds below keep 2-4x margin. The
    /// table takes 2 x 4 x 161 doubles per node: 37.4 MB for the default grid (3625 nodes with
    /// the subdivided cells).
    #[test]
    fn sections_table_interpolation_error_off_nodes() {
        use crate::contact::normal::{Discretisation, solve_normal_with};
        use crate::contact::{MAX_PATCHES, Material, NormalModel, Patch};
        let g = geometry();
        let grid = TableGrid::default();
        let table = GeometryTable::build(&g, ROLLER1, grid).expect("table");
        let st = SectionsTable::build(&g, &table);
        // 2 wheels x 4 arrays x 161 samples x 8 bytes per node, plus 2 contact angles
        let nodes = table.node_count();
        assert_eq!(st.memory_bytes(), nodes * (2 * 4 * SECTION_SAMPLES + 2) * 8);
        eprintln!(
            "sections table: {nodes} nodes, {:.1} MB",
            st.memory_bytes() as f64 / 1e6
        );
        let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let hy = (grid.y_max - grid.y_min) / (grid.ny - 1) as f64;
        let hp = (grid.psi_max - grid.psi_min) / (grid.npsi - 1) as f64;
        let mut buf: [Patch; MAX_PATCHES] = std::array::from_fn(|_| Patch::empty());
        // the EKP as the plants run it, without the elastic refinement (which `rig contact`
        // runs on directly solved sections, not on the table's)
        let mut solve = |model, s: &LocalSections| {
            solve_normal_with(
                model,
                s,
                80e3,
                &Material::STEEL,
                Discretisation::Full,
                None,
                &mut buf,
            )
            .ok()
            .map(|n| {
                let area: f64 = buf[..n].iter().map(|p| p.area).sum();
                let p_max = buf[..n].iter().map(|p| p.p_max).fold(0.0, f64::max);
                (n, area, p_max)
            })
        };
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        // [table, old path]: largest f error; relative errors of EKP area, EKP p_max, Hertz
        // area, Hertz p_max
        let mut err_f = [0.0f64; 2];
        let mut all: [[Vec<f64>; 4]; 2] = Default::default();
        let (mut smooth, mut jumps, mut ekp_cases, mut hertz_cases) = (0, 0, 0, 0);
        for _ in 0..240 {
            let y = grid.y_min + (grid.y_max - grid.y_min) * next();
            let psi = grid.psi_min + (grid.psi_max - grid.psi_min) * next();
            let y0 = grid.y_min + ((y - grid.y_min) / hy).floor() * hy;
            let p0 = grid.psi_min + ((psi - grid.psi_min) / hp).floor() * hp;
            let corners = [(y0, p0), (y0 + hy, p0), (y0, p0 + hp), (y0 + hy, p0 + hp)]
                .map(|(a, b)| table.lookup(a, b));
            let spread = |f: &dyn Fn(&TableEntry) -> f64| {
                let v = corners.map(|c| f(&c));
                v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                    - v.iter().cloned().fold(f64::INFINITY, f64::min)
            };
            if spread(&|c| c.right.contact_angle) > 0.02 || spread(&|c| c.left.contact_angle) > 0.02
            {
                jumps += 1;
                continue;
            }
            smooth += 1;
            let d = g.solve(y, psi, Roll::Equilibrium, ROLLER1).expect("direct");
            let e = table.lookup(y, psi);
            for side in [Side::Right, Side::Left] {
                let exact = g.primary_sections(&d, side, ROLLER1);
                let ws = if side == Side::Right {
                    &e.right
                } else {
                    &e.left
                };
                let p = ws.point(e.l, 0.0);
                let old = g.sections_at(side, &p, None, y, e.roll, e.height, psi, ROLLER1);
                let tab = st.lookup(side, y, psi);
                assert_eq!(tab.y0, exact.y0);
                assert_eq!(tab.psi, exact.psi);
                let ekp_ref = solve(NormalModel::Ekp, &exact);
                let hertz_ref = solve(NormalModel::Hertz, &exact);
                for (m, s) in [&tab, &old].into_iter().enumerate() {
                    for k in 0..SECTION_SAMPLES {
                        let fe = exact.z_wheel[k] + exact.z_rail[k];
                        if fe < 5e-4 {
                            let ft = s.z_wheel[k] + s.z_rail[k];
                            err_f[m] = err_f[m].max((ft - fe).abs());
                        }
                    }
                    if let (Some(r), Some(t)) = (ekp_ref, solve(NormalModel::Ekp, s)) {
                        // the same number of patches (no split threshold crossed in between)
                        if r.0 == t.0 {
                            ekp_cases += usize::from(m == 0);
                            all[m][0].push(rel(t.1, r.1));
                            all[m][1].push(rel(t.2, r.2));
                        }
                    }
                    if let (Some(r), Some(t)) = (hertz_ref, solve(NormalModel::Hertz, s)) {
                        hertz_cases += usize::from(m == 0);
                        all[m][2].push(rel(t.1, r.1));
                        all[m][3].push(rel(t.2, r.2));
                    }
                }
            }
        }
        eprintln!(
            "sections table: {smooth} smooth, {jumps} jump cells; {ekp_cases} EKP, {hertz_cases} Hertz wheel cases"
        );
        // (95th percentile, max) of each relative error
        let stats = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            (v[(v.len() * 95) / 100], v[v.len() - 1])
        };
        let mut q = [[(0.0, 0.0); 4]; 2];
        for m in 0..2 {
            for k in 0..4 {
                q[m][k] = stats(&mut all[m][k]);
            }
        }
        for (m, name) in ["table", "old path (sections_at on table scalars)"]
            .into_iter()
            .enumerate()
        {
            eprintln!(
                "{name}: f {:.3e} m; (95 %, max) EKP area {:.1e} {:.1e}, p_max {:.1e} {:.1e}; \
                 Hertz area {:.1e} {:.1e}, p_max {:.1e} {:.1e}",
                err_f[m],
                q[m][0].0,
                q[m][0].1,
                q[m][1].0,
                q[m][1].1,
                q[m][2].0,
                q[m][2].1,
                q[m][3].0,
                q[m][3].1
            );
        }
        assert!(smooth > 120 && ekp_cases > 200 && hertz_cases > 200);
        let q = q[0];
        assert!(err_f[0] < 3e-6, "f error {} m", err_f[0]);
        assert!(q[0].0 < 0.01 && q[0].1 < 0.05, "EKP area {:?}", q[0]);
        assert!(q[1].0 < 0.015 && q[1].1 < 0.3, "EKP p_max {:?}", q[1]);
        assert!(
            q[2].1 < 0.01 && q[3].1 < 0.01,
            "Hertz {:?} {:?}",
            q[2],
            q[3]
        );
    }

    #[test]
    fn local_sections_touch_at_o_and_do_not_overlap() {
        let g = geometry();
        let c = g
            .solve(0.0, 0.0, Roll::Equilibrium, Surface::Rail)
            .expect("c");
        assert_eq!(c.right.n_points, 2);
        let a = g.local_sections(&c, Side::Right, 0);
        let b = g.local_sections(&c, Side::Right, 1);
        let mid = SECTION_SAMPLES / 2;
        for (s, gap) in [(&a, c.right.points[0].gap), (&b, c.right.points[1].gap)] {
            assert_eq!(s.y0[mid], 0.0);
            assert!(s.y0.windows(2).all(|w| w[1] > w[0]));
            // Rigid surfaces at the touching geometry do not interpenetrate: measured from a
            // point with gap g, the separation is >= -g (nothing lies below the lowest point;
            // each section alone may be negative where it is concave).
            assert!(
                s.z_wheel
                    .iter()
                    .zip(&s.z_rail)
                    .all(|(w, r)| *w + *r >= -gap - 1e-7),
                "gap {gap}"
            );
            // Separation near O is small and grows away from it (within the window).
            assert!(s.z_wheel[mid + 10] + s.z_rail[mid + 10] < 1e-3);
        }
        // The two windows of one wheel do not overlap along the wheel.
        let end_a = a.y0[SECTION_SAMPLES - 1].max(-a.y0[0]);
        let gap = ((c.right.points[0].wheel_lateral - c.right.points[1].wheel_lateral).abs()) * 1.0;
        assert!(end_a <= 0.5 * gap * 1.01 + 1e-9 || a.y0[0].abs() <= 0.5 * gap * 1.01);
        // The second point lies 8 um above the tangent plane of the first one: the separation
        // at its position in a's window is small (sections of the same surfaces).
        // Mirror: the left wheel at (y, psi) gives the right wheel's sections at (-y, -psi).
        let c1 = g
            .solve(0.003, 0.01, Roll::Equilibrium, ROLLER1)
            .expect("c1");
        let c2 = g
            .solve(-0.003, -0.01, Roll::Equilibrium, ROLLER1)
            .expect("c2");
        let r = g.local_sections(&c1, Side::Right, 0);
        let l = g.local_sections(&c2, Side::Left, 0);
        assert!((r.psi - l.psi).abs() < 1e-15);
        for k in 0..SECTION_SAMPLES {
            assert!(
                (r.z_wheel[k] - l.z_wheel[k]).abs() < 1e-7
                    && (r.z_rail[k] - l.z_rail[k]).abs() < 1e-7
            );
        }
        // Roller radius along the section: finite, near 1 m.
        assert!(r.r_roller.iter().all(|s| (s - 1.0).abs() < 0.03));
    }
}
