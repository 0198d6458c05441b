//! The track the target-side wheelset runs on (section 6.4, Table 6.1): a layout along the
//! distance s (tangent, clothoid transition, circular curve with cant, transition out, tangent),
//! a speed profile V(t) with its distance s(t), and the quasi-static quantities of the curve at
//! (s, V): centripetal acceleration, gravity across the canted track, cant deficiency and the
//! yaw rate of the track frame.
//!
//! # Frames and signs
//!
//! The thesis frame (see [`crate::kinematics`]): x along the running direction, y to the LEFT,
//! z up. A *left-hand* curve ([`Hand::Left`]) has its centre on the +y side; its signed curvature
//! kappa = 1/R is positive, that of a right-hand curve negative.
//!
//! The *track frame* at s has x along the track tangent, y in the plane of the rails (the plane
//! through the two contact points, their distance 2 b0), z normal to it. It is the horizontal
//! frame rolled by the cant angle phi_t about x, right-handed: a positive phi_t raises the LEFT
//! rail. The signed cant is h_s = z_left - z_right (m), sin(phi_t) = h_s / (2 b0). In a curve the
//! OUTER rail is raised, so a left-hand curve has h_s = -h < 0 and phi_t < 0, a right-hand curve
//! h_s = +h > 0 and phi_t > 0; `h >= 0` (the magnitude) is what a user gives and what Table 6.1
//! speaks of. The heading psi_t(s) is the angle of the track tangent from the x axis at s = 0,
//! positive counter-clockwise about z (so d psi_t / ds = kappa).
//!
//! The wheelset's yaw on track is its angle of attack, measured from the track tangent; the track
//! frame itself turns at psi_t' = V kappa ([`QuasiStatic::yaw_rate`]), so the wheelset's yaw rate
//! relative to the ground is V kappa + psi'.
//!
//! # Quasi-static quantities (per unit mass, SI)
//!
//! With a = V^2 kappa the centripetal acceleration (horizontal, towards the centre; signed along
//! the horizontal y axis) and gravity (0, 0, -g) in the horizontal frame, the track frame sees
//! - frame acceleration (track axes): a_y = V^2 kappa cos(phi_t), a_z = -V^2 kappa sin(phi_t);
//! - gravity (track axes): g_y = -g sin(phi_t), g_z = -g cos(phi_t);
//! - the force per unit mass the rails must supply to a body following the track, in the plane
//!   of the rails: a_y - g_y = V^2 kappa cos(phi_t) + g sin(phi_t) ([`QuasiStatic::a_nc_plane`],
//!   exact), and normal to it a_z - g_z = g cos(phi_t) - V^2 kappa sin(phi_t).
//!
//! The *cant deficiency* uses the linear (railway-practice) form, the one Table 6.1 is printed
//! with: a_nc = V^2 kappa + g h_s / (2 b0), i.e. for a curve of the given hand
//! |a_nc| = V^2 / R - g h / (2 b0), and D = (2 b0 / g) a_nc, in metres (mm / 1000). Since
//! h_s / (2 b0) = sin(phi_t), this is the exact in-plane value divided by cos(phi_t) up to the
//! O(phi_t^2) difference between sin and tan: a_nc_plane = cos(phi_t) (V^2 kappa + g tan(phi_t)).
//! With 2 b0 = 1.5 m and g = 9.81 m/s^2 this form reproduces every printed digit of Table 6.1's
//! cant deficiency from round cants (150 mm for cases 1-9); g = 9.80665 does not (case 5 would
//! print 4.87 mm, not 4.82 mm), hence [`G`] = 9.81 m/s^2.
//!
//! The layout provides curvature, its slope, cant, cant angle and their slopes, and the heading
//! (closed form). It does NOT provide the lateral position of the track centre line (that needs
//! Fresnel integrals and nothing in the track plant uses it: the plant works in the track frame).
//! Outside [0, length] the layout continues as tangent.
//!
//! Every query is allocation-free: all types here are `Copy`, the speed profile holds at most
//! [`MAX_KNOTS`] knots in fixed arrays.

use thiserror::Error;

/// Gravitational acceleration g, m/s^2: the value that reproduces Table 6.1 (see module doc).
pub const G: f64 = 9.81;

/// Distance of the rail contact points 2 b0, m, used for the cant (the usual 1500 mm base of
/// 1435 mm gauge track; Table 6.1 is reproduced with it, see module doc).
pub const CONTACT_BASE: f64 = 1.5;

/// Upper limit of the cant h of a layout given by a user, m (200 mm: above the maximum cant of
/// EN 13803 for ballasted and slab track).
pub const CANT_MAX: f64 = 0.200;

/// Upper limit of the cant of a [`TrackCase`], m. Table 6.1 cases 13-15 need 250, 300 and
/// 350 mm (the thesis sweeps the super-elevation of Figures 6.7(c)/6.8(c) far beyond what a line
/// has), so the table's cases are checked against this bound instead of [`CANT_MAX`].
pub const CANT_MAX_TABLE_6_1: f64 = 0.350;

/// Upper limit of the speed, m/s (400 km/h).
pub const SPEED_MAX: f64 = 400.0 / 3.6;

/// Allowed range of the contact-point distance 2 b0, m.
pub const CONTACT_BASE_RANGE: (f64, f64) = (1.0, 2.0);

/// Most knots a [`SpeedProfile`] holds.
pub const MAX_KNOTS: usize = 8;

/// Rate of change of cant used to size the transitions of [`TrackCase`], m/s (50 mm/s: the
/// recommended limit dD/dt of EN 13803-1:2010 for plain line; quoted from that standard's
/// recommended values as remembered, not re-read for this code).
pub const CANT_RATE_LIMIT: f64 = 0.050;

/// Rate of change of cant deficiency used to size the transitions of [`TrackCase`], m/s
/// (55 mm/s: the recommended limit dI/dt of EN 13803-1:2010; at 2 b0 = 1.5 m it is a lateral
/// jerk of (g / 2 b0) 0.055 = 0.36 m/s^3).
pub const CANT_DEFICIENCY_RATE_LIMIT: f64 = 0.055;

/// Errors of a track layout or speed profile built from user numbers. Values are SI.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrackError {
    #[error("{field} = {value} {unit} is outside the allowed range {min} ..= {max} {unit}")]
    OutOfRange {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    },
    #[error(
        "{field} = {value} {unit} must be positive and finite (allowed range: 0 < {field} < inf)"
    )]
    NotPositive {
        field: &'static str,
        value: f64,
        unit: &'static str,
    },
    #[error("the layout has length 0 m: at least one section length must be positive")]
    EmptyLayout,
    #[error(
        "speed profile knot {index}: {field} = {value} {unit} is outside the allowed range {min} ..= {max} {unit}"
    )]
    KnotOutOfRange {
        index: usize,
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    },
    #[error(
        "speed profile knot {index}: time {t} s must be later than the previous knot's {previous} s (times start at 0 and increase strictly)"
    )]
    KnotTime { index: usize, t: f64, previous: f64 },
    #[error("speed profile has {count} knots; allowed 1 ..= {max}")]
    KnotCount { count: usize, max: usize },
}

fn range(
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
    unit: &'static str,
) -> Result<(), TrackError> {
    // `contains` is false for NaN.
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(TrackError::OutOfRange {
            field,
            value,
            min,
            max,
            unit,
        })
    }
}

fn length(field: &'static str, value: f64) -> Result<(), TrackError> {
    range(field, value, 0.0, f64::MAX, "m")
}

fn positive(field: &'static str, value: f64, unit: &'static str) -> Result<(), TrackError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(TrackError::NotPositive { field, value, unit })
    }
}

/// Hand of a curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    /// Centre of the curve on the +y (left) side: kappa > 0, right (outer) rail raised.
    Left,
    /// Centre on the -y side: kappa < 0, left rail raised.
    Right,
}

impl Hand {
    /// Sign of the curvature: +1 left, -1 right.
    pub fn sign(self) -> f64 {
        match self {
            Hand::Left => 1.0,
            Hand::Right => -1.0,
        }
    }
}

/// A layout as a user gives it: the five sections in running order, the curve's radius and cant.
/// Lengths in m, cant magnitude h in m (raised outer rail), radius in m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayoutSpec {
    /// Hand of the curve.
    pub hand: Hand,
    /// Radius R of the full curve, m (> 0, finite).
    pub radius: f64,
    /// Cant h of the full curve, m: height of the outer rail's contact point above the inner's
    /// (0 ..= [`CANT_MAX`]).
    pub cant: f64,
    /// Tangent before the curve, m (>= 0).
    pub tangent_in: f64,
    /// Entry transition (clothoid, curvature and cant linear in s), m (>= 0; 0 = abrupt).
    pub transition_in: f64,
    /// Full (circular) curve, m (>= 0).
    pub curve: f64,
    /// Exit transition, m (>= 0).
    pub transition_out: f64,
    /// Tangent after the curve, m (>= 0).
    pub tangent_out: f64,
    /// Distance of the rail contact points 2 b0 the cant is measured over, m
    /// (in [`CONTACT_BASE_RANGE`]; usually [`CONTACT_BASE`]).
    pub contact_base: f64,
}

impl LayoutSpec {
    /// Checks every field against its allowed range, with the user cant limit [`CANT_MAX`].
    pub fn validate(&self) -> Result<(), TrackError> {
        self.validate_with(CANT_MAX)
    }

    fn validate_with(&self, cant_max: f64) -> Result<(), TrackError> {
        positive("radius", self.radius, "m")?;
        range("cant", self.cant, 0.0, cant_max, "m")?;
        length("tangent_in", self.tangent_in)?;
        length("transition_in", self.transition_in)?;
        length("curve", self.curve)?;
        length("transition_out", self.transition_out)?;
        length("tangent_out", self.tangent_out)?;
        range(
            "contact_base",
            self.contact_base,
            CONTACT_BASE_RANGE.0,
            CONTACT_BASE_RANGE.1,
            "m",
        )?;
        // Every length is finite and >= 0 here, so `total` is not NaN.
        let total = self.total_length();
        if total <= 0.0 {
            return Err(TrackError::EmptyLayout);
        }
        if !total.is_finite() {
            return Err(TrackError::OutOfRange {
                field: "total length",
                value: total,
                min: 0.0,
                max: f64::MAX,
                unit: "m",
            });
        }
        Ok(())
    }

    fn total_length(&self) -> f64 {
        self.tangent_in + self.transition_in + self.curve + self.transition_out + self.tangent_out
    }
}

/// Section of the layout a distance s falls in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// Tangent before the curve (also every s < 0).
    TangentIn,
    /// Entry transition.
    TransitionIn,
    /// Full curve.
    Curve,
    /// Exit transition.
    TransitionOut,
    /// Tangent after the curve (also every s beyond the end).
    TangentOut,
}

/// The track geometry at a distance s (see the module doc for frames and signs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Distance along the track, m.
    pub s: f64,
    /// Section s falls in.
    pub section: Section,
    /// Signed curvature kappa = 1/R(s), 1/m (> 0 left-hand).
    pub curvature: f64,
    /// d kappa / ds, 1/m^2 (constant in a transition, 0 elsewhere).
    pub curvature_slope: f64,
    /// Signed cant h_s = z_left - z_right, m (< 0 in a left-hand curve).
    pub cant: f64,
    /// d h_s / ds.
    pub cant_slope: f64,
    /// Cant angle phi_t = asin(h_s / 2 b0), rad, right-handed about x (> 0 raises the left rail).
    pub cant_angle: f64,
    /// d phi_t / ds, rad/m.
    pub cant_angle_slope: f64,
    /// Heading psi_t of the track tangent from the x axis at s = 0, rad (d psi_t / ds = kappa).
    pub heading: f64,
}

/// Quasi-static quantities of the track at (s, V), per unit mass, track axes (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuasiStatic {
    /// Speed V, m/s.
    pub speed: f64,
    /// Centripetal acceleration V^2 kappa, m/s^2, horizontal, signed along the horizontal y axis
    /// (towards the centre of the curve): magnitude V^2 / R.
    pub centripetal_acc: f64,
    /// Frame acceleration along track y: V^2 kappa cos(phi_t), m/s^2.
    pub frame_acc_y: f64,
    /// Frame acceleration along track z: -V^2 kappa sin(phi_t), m/s^2.
    pub frame_acc_z: f64,
    /// Gravity along track y (across the canted track): -g sin(phi_t), m/s^2 (> 0 in a
    /// left-hand curve: downhill is towards the centre).
    pub gravity_y: f64,
    /// Gravity along track z: -g cos(phi_t), m/s^2.
    pub gravity_z: f64,
    /// Uncompensated lateral acceleration, linear form: a_nc = V^2 kappa + g h_s / (2 b0),
    /// m/s^2 (magnitude V^2/R - g h/(2 b0); the form of Table 6.1).
    pub a_nc: f64,
    /// Uncompensated lateral acceleration in the plane of the rails, exact:
    /// frame_acc_y - gravity_y = V^2 kappa cos(phi_t) + g sin(phi_t), m/s^2.
    pub a_nc_plane: f64,
    /// Cant deficiency D = (2 b0 / g) a_nc, m, signed like a_nc (> 0 when a left-hand curve is
    /// run above its balanced speed). Table 6.1 prints |D| in mm.
    pub cant_deficiency: f64,
    /// Yaw rate of the track frame psi_t' = V kappa, rad/s.
    pub yaw_rate: f64,
}

/// A validated track layout. Queries are allocation-free and total (any finite s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackLayout {
    spec: LayoutSpec,
    /// Section ends b1..b5 (b5 = length), m.
    ends: [f64; 5],
    /// Signed curvature of the full curve, 1/m.
    kappa_c: f64,
    /// Signed cant of the full curve, m.
    h_c: f64,
}

impl TrackLayout {
    /// Builds a layout from user numbers, validated with [`LayoutSpec::validate`].
    pub fn new(spec: &LayoutSpec) -> Result<Self, TrackError> {
        spec.validate()?;
        Ok(Self::build(spec))
    }

    /// A straight track of `length` m (the tangent case: every quasi-static lateral quantity 0).
    pub fn straight(length: f64) -> Result<Self, TrackError> {
        positive("length", length, "m")?;
        let spec = LayoutSpec {
            hand: Hand::Left,
            radius: f64::INFINITY,
            cant: 0.0,
            tangent_in: length,
            transition_in: 0.0,
            curve: 0.0,
            transition_out: 0.0,
            tangent_out: 0.0,
            contact_base: CONTACT_BASE,
        };
        Ok(Self::build(&spec))
    }

    fn build(spec: &LayoutSpec) -> Self {
        let b1 = spec.tangent_in;
        let b2 = b1 + spec.transition_in;
        let b3 = b2 + spec.curve;
        let b4 = b3 + spec.transition_out;
        let b5 = b4 + spec.tangent_out;
        let sign = spec.hand.sign();
        TrackLayout {
            spec: *spec,
            ends: [b1, b2, b3, b4, b5],
            // 1/inf = 0 for the straight track.
            kappa_c: sign / spec.radius,
            // The outer rail is raised: h_s = z_left - z_right = -sign h.
            h_c: -sign * spec.cant,
        }
    }

    /// The numbers the layout was built from.
    pub fn spec(&self) -> &LayoutSpec {
        &self.spec
    }

    /// Total length, m.
    pub fn length(&self) -> f64 {
        self.ends[4]
    }

    /// Ends of the five sections (tangent in, transition in, curve, transition out, tangent
    /// out), m from the start.
    pub fn section_ends(&self) -> [f64; 5] {
        self.ends
    }

    /// Distance of the middle of the full curve, m.
    pub fn curve_middle(&self) -> f64 {
        0.5 * (self.ends[1] + self.ends[2])
    }

    /// Balanced speed of the full curve, where a_nc = 0 in the linear form:
    /// V_b = sqrt(g h R / (2 b0)), m/s (infinite on a straight track).
    pub fn balanced_speed(&self) -> f64 {
        (G * self.spec.cant * self.spec.radius / self.spec.contact_base).sqrt()
    }

    /// The geometry at distance s (m). Total: s < 0 is tangent before, s > length tangent after.
    pub fn at(&self, s: f64) -> TrackPoint {
        let [b1, b2, b3, b4, _] = self.ends;
        let (l1, lc, l2) = (
            self.spec.transition_in,
            self.spec.curve,
            self.spec.transition_out,
        );
        let (kc, hc) = (self.kappa_c, self.h_c);
        // (section, fraction f of the full curve's curvature and cant, df/ds, heading / kappa_c).
        // A zero-length transition is never selected (b1 == b2), so l1, l2 > 0 where divided by.
        let (section, f, df, psi_over_k) = if s < b1 {
            (Section::TangentIn, 0.0, 0.0, 0.0)
        } else if s < b2 {
            let u = s - b1;
            (Section::TransitionIn, u / l1, 1.0 / l1, u * u / (2.0 * l1))
        } else if s < b3 {
            let u = s - b2;
            (Section::Curve, 1.0, 0.0, 0.5 * l1 + u)
        } else if s < b4 {
            let u = s - b3;
            (
                Section::TransitionOut,
                1.0 - u / l2,
                -1.0 / l2,
                0.5 * l1 + lc + u - u * u / (2.0 * l2),
            )
        } else {
            (Section::TangentOut, 0.0, 0.0, 0.5 * l1 + lc + 0.5 * l2)
        };
        let base = self.spec.contact_base;
        let cant = hc * f;
        let cant_slope = hc * df;
        let cant_angle = (cant / base).asin();
        TrackPoint {
            s,
            section,
            curvature: kc * f,
            curvature_slope: kc * df,
            cant,
            cant_slope,
            cant_angle,
            cant_angle_slope: cant_slope / (base * cant_angle.cos()),
            heading: kc * psi_over_k,
        }
    }

    /// The quasi-static quantities at distance s (m) and speed V (m/s); see [`QuasiStatic`].
    pub fn quasi_static(&self, s: f64, v: f64) -> QuasiStatic {
        self.quasi_static_at(&self.at(s), v)
    }

    /// The quasi-static quantities at an already evaluated point.
    pub fn quasi_static_at(&self, p: &TrackPoint, v: f64) -> QuasiStatic {
        let base = self.spec.contact_base;
        let a_c = v * v * p.curvature;
        let (sin_phi, cos_phi) = p.cant_angle.sin_cos();
        let frame_acc_y = a_c * cos_phi;
        let gravity_y = -G * sin_phi;
        let a_nc = a_c + G * p.cant / base;
        QuasiStatic {
            speed: v,
            centripetal_acc: a_c,
            frame_acc_y,
            frame_acc_z: -a_c * sin_phi,
            gravity_y,
            gravity_z: -G * cos_phi,
            a_nc,
            a_nc_plane: frame_acc_y - gravity_y,
            cant_deficiency: base * a_nc / G,
            yaw_rate: v * p.curvature,
        }
    }
}

/// A speed profile V(t): piecewise linear between knots (t_i, V_i), t_0 = 0, constant V_0 before
/// and V_last after; s(t) = integral_0^t V, exact (quadratic in each ramp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedProfile {
    n: usize,
    t: [f64; MAX_KNOTS],
    v: [f64; MAX_KNOTS],
    /// s(t_i), m.
    s: [f64; MAX_KNOTS],
}

impl SpeedProfile {
    /// Constant speed V (m/s, 0 ..= [`SPEED_MAX`]).
    pub fn constant(v: f64) -> Result<Self, TrackError> {
        Self::from_knots(&[(0.0, v)])
    }

    /// V0 until `t_start`, then a linear ramp to V1 over `duration` s, then V1.
    pub fn ramp(v0: f64, v1: f64, t_start: f64, duration: f64) -> Result<Self, TrackError> {
        range("t_start", t_start, 0.0, f64::MAX, "s")?;
        positive("duration", duration, "s")?;
        if t_start > 0.0 {
            Self::from_knots(&[(0.0, v0), (t_start, v0), (t_start + duration, v1)])
        } else {
            Self::from_knots(&[(0.0, v0), (duration, v1)])
        }
    }

    /// From knots (t_i s, V_i m/s): 1 ..= [`MAX_KNOTS`] of them, t_0 = 0, times strictly
    /// increasing and finite, speeds in 0 ..= [`SPEED_MAX`].
    pub fn from_knots(knots: &[(f64, f64)]) -> Result<Self, TrackError> {
        if knots.is_empty() || knots.len() > MAX_KNOTS {
            return Err(TrackError::KnotCount {
                count: knots.len(),
                max: MAX_KNOTS,
            });
        }
        let mut p = SpeedProfile {
            n: knots.len(),
            t: [0.0; MAX_KNOTS],
            v: [0.0; MAX_KNOTS],
            s: [0.0; MAX_KNOTS],
        };
        for (i, &(t, v)) in knots.iter().enumerate() {
            if !(0.0..=SPEED_MAX).contains(&v) {
                return Err(TrackError::KnotOutOfRange {
                    index: i,
                    field: "speed",
                    value: v,
                    min: 0.0,
                    max: SPEED_MAX,
                    unit: "m/s",
                });
            }
            if i == 0 {
                if t != 0.0 {
                    return Err(TrackError::KnotOutOfRange {
                        index: 0,
                        field: "time",
                        value: t,
                        min: 0.0,
                        max: 0.0,
                        unit: "s",
                    });
                }
            } else {
                let previous = p.t[i - 1];
                if !(t > previous && t.is_finite()) {
                    return Err(TrackError::KnotTime {
                        index: i,
                        t,
                        previous,
                    });
                }
                // Trapezoid: exact for a linear V.
                p.s[i] = p.s[i - 1] + 0.5 * (p.v[i - 1] + v) * (t - previous);
            }
            p.t[i] = t;
            p.v[i] = v;
        }
        Ok(p)
    }

    /// The knots (t_i, V_i).
    pub fn knots(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.t[..self.n]
            .iter()
            .copied()
            .zip(self.v[..self.n].iter().copied())
    }

    /// Index i of the segment [t_i, t_{i+1}) holding t (n - 1 beyond the last knot, 0 before t_0).
    fn segment(&self, t: f64) -> usize {
        let mut i = 0;
        while i + 1 < self.n && t >= self.t[i + 1] {
            i += 1;
        }
        i
    }

    /// Acceleration on segment i, m/s^2 (0 on the last, open-ended one).
    fn slope(&self, i: usize) -> f64 {
        if i + 1 < self.n {
            (self.v[i + 1] - self.v[i]) / (self.t[i + 1] - self.t[i])
        } else {
            0.0
        }
    }

    /// Speed V(t), m/s.
    pub fn speed_at(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return self.v[0];
        }
        let i = self.segment(t);
        self.v[i] + self.slope(i) * (t - self.t[i])
    }

    /// Acceleration dV/dt at t, m/s^2 (right derivative at a knot; 0 for t < 0).
    pub fn accel_at(&self, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        self.slope(self.segment(t))
    }

    /// Distance s(t) = integral_0^t V, m (t < 0: V_0 t).
    pub fn distance_at(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return self.v[0] * t;
        }
        let i = self.segment(t);
        let tau = t - self.t[i];
        self.s[i] + self.v[i] * tau + 0.5 * self.slope(i) * tau * tau
    }

    /// The first time t >= 0 at which s(t) = s (s >= 0), s; None if s < 0, not finite, or never
    /// reached (the profile ends at standstill short of it).
    pub fn time_at_distance(&self, s: f64) -> Option<f64> {
        if !(s >= 0.0 && s.is_finite()) {
            return None;
        }
        let mut i = 0;
        while i + 1 < self.n && s > self.s[i + 1] {
            i += 1;
        }
        let ds = s - self.s[i];
        if ds <= 0.0 {
            return Some(self.t[i]);
        }
        let (v, a) = (self.v[i], self.slope(i));
        // Solve ds = v tau + a tau^2 / 2 for the smallest tau >= 0 (stable form).
        let disc = v * v + 2.0 * a * ds;
        let denom = v + disc.max(0.0).sqrt();
        if denom > 0.0 {
            Some(self.t[i] + 2.0 * ds / denom)
        } else {
            None
        }
    }
}

/// The state of the track seen by a wheelset running a profile along a layout at time t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackState {
    /// Time, s.
    pub t: f64,
    /// Distance s(t), m.
    pub s: f64,
    /// Speed V(t), m/s.
    pub speed: f64,
    /// dV/dt, m/s^2.
    pub accel: f64,
    /// Geometry at s.
    pub point: TrackPoint,
    /// Quasi-static quantities at (s, V).
    pub quasi_static: QuasiStatic,
    /// Yaw acceleration of the track frame d(V kappa)/dt = V' kappa + V^2 d kappa/ds, rad/s^2.
    pub yaw_acc: f64,
    /// Roll rate of the track frame d phi_t / dt = V d phi_t / ds, rad/s.
    pub cant_angle_rate: f64,
}

/// A layout and a speed profile: the track a target-side wheelset runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackRun {
    /// The layout.
    pub layout: TrackLayout,
    /// The speed profile; s(t) starts at the layout's s = 0 at t = 0.
    pub profile: SpeedProfile,
}

impl TrackRun {
    /// The track state at time t (s). Allocation-free.
    pub fn at(&self, t: f64) -> TrackState {
        self.at_offset(t, 0.0)
    }

    /// The track state at time t (s) of a point `ds` (m) ahead of the run's position s(t) along
    /// the track (behind it for `ds < 0`), moving with it: its distance s(t) + ds, the same speed
    /// and acceleration, the layout's geometry and quasi-static quantities there (the wheelsets
    /// and the frame of a bogie). Allocation-free.
    pub fn at_offset(&self, t: f64, ds: f64) -> TrackState {
        let s = self.profile.distance_at(t) + ds;
        let v = self.profile.speed_at(t);
        let a = self.profile.accel_at(t);
        let point = self.layout.at(s);
        TrackState {
            t,
            s,
            speed: v,
            accel: a,
            point,
            quasi_static: self.layout.quasi_static_at(&point, v),
            yaw_acc: a * point.curvature + v * v * point.curvature_slope,
            cant_angle_rate: v * point.cant_angle_slope,
        }
    }

    /// Time to traverse the whole layout, s (None if the profile stops short of its end).
    pub fn duration(&self) -> Option<f64> {
        self.profile.time_at_distance(self.layout.length())
    }
}

/// One simulation case of Table 6.1 (section 6.4): speed, radius and cant deficiency as printed,
/// and the layout numbers the table does not give, chosen here (see [`TrackCase::TABLE_6_1`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackCase {
    /// Case number (1-15).
    pub number: u8,
    /// Speed V, m/s (constant through the case).
    pub speed: f64,
    /// Radius R of the full curve, m.
    pub radius: f64,
    /// Cant deficiency in the full curve as Table 6.1 prints it, m.
    pub cant_deficiency: f64,
    /// Cant h of the full curve, m (chosen: not printed; see [`TrackCase::TABLE_6_1`]).
    pub cant: f64,
    /// Length of each transition (entry and exit), m (chosen).
    pub transition: f64,
    /// Length of the full curve, m (chosen).
    pub curve: f64,
    /// Length of each tangent (before and after), m (chosen).
    pub tangent: f64,
    /// Hand of the curve (chosen: the thesis does not say; chapter 7 runs case 10 both ways).
    pub hand: Hand,
}

const fn case(
    number: u8,
    speed: f64,
    radius: f64,
    d_mm: f64,
    h_mm: f64,
    transition: f64,
) -> TrackCase {
    TrackCase {
        number,
        speed,
        radius,
        cant_deficiency: d_mm / 1000.0,
        cant: h_mm / 1000.0,
        transition,
        curve: CASE_CURVE,
        tangent: CASE_TANGENT,
        hand: Hand::Left,
    }
}

/// Full-curve length of every case, m (chosen: 200 m, 4.4 s at 45 m/s and 8 s at 25 m/s, many
/// kinematic wavelengths of the wheelset, for the curving forces to settle to steady state).
const CASE_CURVE: f64 = 200.0;
/// Tangent length before and after the curve, m (chosen: 100 m, 2.2-4 s, for the start-up
/// transient to settle before the entry and the exit to be seen on straight track).
const CASE_TANGENT: f64 = 100.0;

impl TrackCase {
    /// Table 6.1. Printed: case number, V [m/s], R [m], cant deficiency [mm].
    ///
    /// Chosen (the table is silent):
    /// - cant h: h = 2 b0 V^2 / (g R) - D with 2 b0 = 1.5 m, g = 9.81 m/s^2, rounded to the
    ///   nearest 10 mm (the unrounded values are within 0.06 mm of it): 150 mm for cases 1-9 (the
    ///   speed and radius sweeps of Figures 6.7(a)/(b)), and 60, 100, 200, 250, 300, 350 mm for
    ///   cases 10-15 (the super-elevation sweep of Figure 6.7(c)); case 1 is the 150 mm point of
    ///   that sweep. Cases 13-15 exceed [`CANT_MAX`]; see [`CANT_MAX_TABLE_6_1`].
    /// - transitions: the shortest multiple of 10 m with a cant rate V h / L <= 50 mm/s and a
    ///   cant-deficiency rate V D / L <= 55 mm/s (EN 13803-1:2010 recommended limits,
    ///   [`CANT_RATE_LIMIT`], [`CANT_DEFICIENCY_RATE_LIMIT`]).
    /// - full curve 200 m, tangents 100 m, left-hand curve.
    ///
    /// Chapter 7 runs case 10 on a 3500 m track (two mirrored halves of 1750 m); the thesis gives
    /// no lengths for chapter 6, so these are shorter, sized for steady state in the curve.
    pub const TABLE_6_1: [TrackCase; 15] = [
        case(1, 45.0, 600.0, 366.0, 150.0, 300.0),
        case(2, 45.0, 900.0, 194.0, 150.0, 160.0),
        case(3, 45.0, 1200.0, 108.0, 150.0, 140.0),
        case(4, 45.0, 1500.0, 56.4, 150.0, 140.0),
        case(5, 45.0, 2000.0, 4.82, 150.0, 140.0),
        case(6, 37.0, 600.0, 199.0, 150.0, 140.0),
        case(7, 32.0, 600.0, 111.0, 150.0, 100.0),
        case(8, 29.0, 600.0, 64.3, 150.0, 90.0),
        case(9, 25.0, 600.0, 9.28, 150.0, 80.0),
        case(10, 45.0, 600.0, 456.0, 60.0, 380.0),
        case(11, 45.0, 600.0, 416.0, 100.0, 350.0),
        case(12, 45.0, 600.0, 316.0, 200.0, 260.0),
        case(13, 45.0, 600.0, 266.0, 250.0, 230.0),
        case(14, 45.0, 600.0, 216.0, 300.0, 270.0),
        case(15, 45.0, 600.0, 166.0, 350.0, 320.0),
    ];

    /// Case `n` (1-15) of Table 6.1; None for any other n.
    pub fn table_6_1(n: usize) -> Option<TrackCase> {
        n.checked_sub(1)
            .and_then(|i| Self::TABLE_6_1.get(i))
            .copied()
    }

    /// The layout numbers of the case (2 b0 = [`CONTACT_BASE`]).
    pub fn spec(&self) -> LayoutSpec {
        LayoutSpec {
            hand: self.hand,
            radius: self.radius,
            cant: self.cant,
            tangent_in: self.tangent,
            transition_in: self.transition,
            curve: self.curve,
            transition_out: self.transition,
            tangent_out: self.tangent,
            contact_base: CONTACT_BASE,
        }
    }

    /// The layout: tangent, transition, full curve, transition, tangent. Validated like a user
    /// layout except that the cant may reach [`CANT_MAX_TABLE_6_1`].
    pub fn layout(&self) -> Result<TrackLayout, TrackError> {
        let spec = self.spec();
        spec.validate_with(CANT_MAX_TABLE_6_1)?;
        Ok(TrackLayout::build(&spec))
    }

    /// The constant-speed profile of the case.
    pub fn speed_profile(&self) -> Result<SpeedProfile, TrackError> {
        SpeedProfile::constant(self.speed)
    }

    /// Layout and speed profile together.
    pub fn run(&self) -> Result<TrackRun, TrackError> {
        Ok(TrackRun {
            layout: self.layout()?,
            profile: self.speed_profile()?,
        })
    }

    /// Total track length, m.
    pub fn length(&self) -> f64 {
        2.0 * (self.tangent + self.transition) + self.curve
    }

    /// Simulation time needed to traverse the case at its constant speed, s.
    pub fn duration(&self) -> f64 {
        self.length() / self.speed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Table 6.1 as printed (text), independent of the data above: (case, V, R, D).
    const PRINTED: [(u8, &str, &str, &str); 15] = [
        (1, "45", "600", "366"),
        (2, "45", "900", "194"),
        (3, "45", "1200", "108"),
        (4, "45", "1500", "56.4"),
        (5, "45", "2000", "4.82"),
        (6, "37", "600", "199"),
        (7, "32", "600", "111"),
        (8, "29", "600", "64.3"),
        (9, "25", "600", "9.28"),
        (10, "45", "600", "456"),
        (11, "45", "600", "416"),
        (12, "45", "600", "316"),
        (13, "45", "600", "266"),
        (14, "45", "600", "216"),
        (15, "45", "600", "166"),
    ];

    /// Half a unit of the last printed digit, m (the text is in mm).
    fn half_unit_m(printed_mm: &str) -> f64 {
        let decimals = printed_mm.split('.').nth(1).map_or(0, str::len) as i32;
        0.5 * 10f64.powi(-decimals) / 1000.0
    }

    fn num(s: &str) -> f64 {
        s.parse().expect("test table literal")
    }

    fn user_spec() -> LayoutSpec {
        LayoutSpec {
            hand: Hand::Left,
            radius: 800.0,
            cant: 0.12,
            tangent_in: 50.0,
            transition_in: 120.0,
            curve: 150.0,
            transition_out: 90.0,
            tangent_out: 40.0,
            contact_base: 1.5,
        }
    }

    #[test]
    fn table_data_is_the_printed_table() {
        for (i, (n, v, r, d)) in PRINTED.iter().enumerate() {
            let c = TrackCase::table_6_1(i + 1).expect("case exists");
            assert_eq!(c.number, *n);
            assert_eq!(c.speed, num(v));
            assert_eq!(c.radius, num(r));
            assert!(
                (c.cant_deficiency * 1000.0 - num(d)).abs() < 1e-9,
                "case {n}"
            );
        }
        assert!(TrackCase::table_6_1(0).is_none());
        assert!(TrackCase::table_6_1(16).is_none());
    }

    #[test]
    fn chosen_cant_agrees_with_the_printed_cant_deficiency() {
        // The cant the printed D implies (linear form, 2 b0 = 1.5 m, g = 9.81), to within the
        // print's rounding of D.
        for (i, (n, v, r, d)) in PRINTED.iter().enumerate() {
            let c = TrackCase::table_6_1(i + 1).expect("case exists");
            let (v, r) = (num(v), num(r));
            let implied = 1.5 * v * v / (9.81 * r) - num(d) / 1000.0;
            assert!(
                (c.cant - implied).abs() <= half_unit_m(d),
                "case {n}: chosen cant {} m, the table implies {implied} m",
                c.cant
            );
        }
    }

    #[test]
    fn cant_deficiency_in_full_curve_is_the_printed_one() {
        for (i, (n, v, _, d)) in PRINTED.iter().enumerate() {
            let c = TrackCase::table_6_1(i + 1).expect("case exists");
            let layout = c.layout().expect("table case builds");
            let [_, b2, b3, _, _] = layout.section_ends();
            for s in [b2, layout.curve_middle(), b3 - 1e-6] {
                let q = layout.quasi_static(s, num(v));
                assert!(
                    (q.cant_deficiency - num(d) / 1000.0).abs() <= half_unit_m(d),
                    "case {n} at s = {s}: D = {} mm, printed {d} mm",
                    q.cant_deficiency * 1000.0
                );
                // a_nc = V^2/R - g h / 2b0, left-hand curve: positive.
                let a_nc = num(v).powi(2) / c.radius - 9.81 * c.cant / 1.5;
                assert!((q.a_nc - a_nc).abs() < 1e-12, "case {n}");
                assert!((q.yaw_rate - num(v) / c.radius).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn transitions_follow_the_rate_rule_and_are_the_shortest_that_do() {
        for c in TrackCase::TABLE_6_1 {
            let layout = c.layout().expect("table case builds");
            let [b1, ..] = layout.section_ends();
            let p = layout.at(b1 + 0.5 * c.transition);
            assert_eq!(p.section, Section::TransitionIn);
            // The rule, from the test's own numbers: rates V h / l and V D / l over a transition
            // of length l, D = 2b0 V^2 / (g R) - h.
            let d = 1.5 * c.speed.powi(2) / (9.81 * c.radius) - c.cant;
            let tol = 1.0 + 1e-12;
            let ok = |l: f64| {
                c.speed * c.cant / l <= CANT_RATE_LIMIT * tol
                    && c.speed * d / l <= CANT_DEFICIENCY_RATE_LIMIT * tol
            };
            assert!(ok(c.transition), "case {}", c.number);
            assert!(
                !ok(c.transition - 10.0),
                "case {}: a 10 m shorter transition fits",
                c.number
            );
            // The layout ramps at those rates: V dh/ds and V dD/ds, D = 2b0 V^2 kappa / g + h_s.
            let cant_rate = c.speed * p.cant_slope.abs();
            let d_rate =
                c.speed * (1.5 * c.speed.powi(2) * p.curvature_slope / 9.81 + p.cant_slope).abs();
            assert!((cant_rate - c.speed * c.cant / c.transition).abs() < 1e-15);
            assert!(
                (d_rate - c.speed * d / c.transition).abs() < 1e-12,
                "case {}",
                c.number
            );
            assert_eq!(c.transition % 10.0, 0.0);
        }
    }

    #[test]
    fn cases_build_and_give_their_duration() {
        for c in TrackCase::TABLE_6_1 {
            let run = c.run().expect("table case builds");
            assert_eq!(run.layout.length(), c.length());
            let t = run.duration().expect("constant speed reaches the end");
            assert!((t - c.duration()).abs() < 1e-9);
            assert!((c.duration() * c.speed - c.length()).abs() < 1e-9);
            assert_eq!(
                run.at(c.duration() + 1.0).point.section,
                Section::TangentOut
            );
        }
        // The user limit refuses the cants above 200 mm of cases 13-15, and only those.
        for c in TrackCase::TABLE_6_1 {
            let r = TrackLayout::new(&c.spec());
            assert_eq!(r.is_err(), c.cant > 0.2 + 1e-12, "case {}", c.number);
        }
    }

    #[test]
    fn curvature_and_cant_continuous_and_linear_through_transitions() {
        for hand in [Hand::Left, Hand::Right] {
            let spec = LayoutSpec {
                hand,
                ..user_spec()
            };
            let l = TrackLayout::new(&spec).expect("valid");
            let [b1, b2, b3, b4, b5] = l.section_ends();
            let kc = hand.sign() / spec.radius;
            let hc = -hand.sign() * spec.cant;
            // Linear: the curvature at u into a transition is kc u / L (entry), kc (1 - u / L)
            // (exit); the cant follows the curvature, h_s = (hc / kc) kappa.
            for k in 0..=40 {
                let f = k as f64 / 40.0;
                let u1 = f * spec.transition_in;
                let p = l.at(b1 + u1);
                assert!((p.curvature - kc * f).abs() < 1e-15, "entry f = {f}");
                assert!((p.cant - hc * f).abs() < 1e-15);
                let p = l.at(b3 + f * spec.transition_out);
                assert!((p.curvature - kc * (1.0 - f)).abs() < 1e-15, "exit f = {f}");
                assert!((p.cant - hc * (1.0 - f)).abs() < 1e-15);
            }
            // Continuity at every junction: the jump over 2 eps is at most slope * 2 eps.
            let eps = 1e-7;
            let slope_k = kc.abs() / spec.transition_out.min(spec.transition_in);
            for b in [b1, b2, b3, b4, b5] {
                let (a, c) = (l.at(b - eps), l.at(b + eps));
                assert!(
                    (a.curvature - c.curvature).abs() <= slope_k * 2.0 * eps * 1.0001,
                    "kappa at {b}"
                );
                assert!((a.cant_angle - c.cant_angle).abs() <= 1e-9, "phi at {b}");
                assert!((a.heading - c.heading).abs() <= 1e-9, "heading at {b}");
            }
            // Heading integrates curvature: psi_t(end) = kc (L1/2 + Lc + L2/2).
            let end = kc * (0.5 * spec.transition_in + spec.curve + 0.5 * spec.transition_out);
            assert!((l.at(b5 + 10.0).heading - end).abs() < 1e-14);
            // And d psi_t / ds = kappa inside the entry transition (central difference).
            let s = b1 + 0.3 * spec.transition_in;
            let d = (l.at(s + 1e-3).heading - l.at(s - 1e-3).heading) / 2e-3;
            assert!((d - l.at(s).curvature).abs() < 1e-12);
            // Cant angle slope is the derivative of asin(h_s / 2b0).
            let d = (l.at(s + 1e-4).cant_angle - l.at(s - 1e-4).cant_angle) / 2e-4;
            assert!((d - l.at(s).cant_angle_slope).abs() < 1e-12);
        }
    }

    #[test]
    fn a_nc_zero_at_balanced_speed() {
        let spec = user_spec();
        let l = TrackLayout::new(&spec).expect("valid");
        let vb = (9.81 * spec.cant * spec.radius / 1.5).sqrt();
        assert!((l.balanced_speed() - vb).abs() < 1e-12);
        let mid = l.curve_middle();
        let q = l.quasi_static(mid, vb);
        assert!(q.a_nc.abs() < 1e-12, "a_nc = {}", q.a_nc);
        assert!(q.cant_deficiency.abs() < 1e-12);
        // The exact in-plane balance is at V^2 = g R tan(phi), phi = asin(h / 2b0).
        let phi = (spec.cant / 1.5).asin();
        let ve = (9.81 * spec.radius * phi.tan()).sqrt();
        assert!(l.quasi_static(mid, ve).a_nc_plane.abs() < 1e-12);
        // Slower is cant excess, faster deficiency (left-hand: D > 0 towards the centre).
        assert!(l.quasi_static(mid, 0.9 * vb).cant_deficiency < 0.0);
        assert!(l.quasi_static(mid, 1.1 * vb).cant_deficiency > 0.0);
    }

    #[test]
    fn right_hand_curve_mirrors_left() {
        let left = TrackLayout::new(&user_spec()).expect("valid");
        let right = TrackLayout::new(&LayoutSpec {
            hand: Hand::Right,
            ..user_spec()
        })
        .expect("valid");
        for s in [10.0, 60.0, 130.0, 250.0, 350.0, 400.0] {
            let (a, b) = (left.at(s), right.at(s));
            assert_eq!(a.section, b.section);
            assert_eq!(a.curvature, -b.curvature);
            assert_eq!(a.cant_angle, -b.cant_angle);
            assert_eq!(a.heading, -b.heading);
            let (qa, qb) = (left.quasi_static(s, 40.0), right.quasi_static(s, 40.0));
            assert_eq!(qa.a_nc, -qb.a_nc);
            assert_eq!(qa.gravity_y, -qb.gravity_y);
            assert_eq!(qa.gravity_z, qb.gravity_z);
            assert_eq!(qa.yaw_rate, -qb.yaw_rate);
        }
        // Left-hand: centre on +y, right (outer) rail raised, gravity pulls towards +y.
        let p = left.at(left.curve_middle());
        assert!(p.curvature > 0.0 && p.cant < 0.0 && p.cant_angle < 0.0);
        let q = left.quasi_static(left.curve_middle(), 40.0);
        assert!(q.gravity_y > 0.0 && q.centripetal_acc > 0.0);
        // Normal load grows in a canted curve: a_z - g_z > g.
        assert!(q.frame_acc_z - q.gravity_z > 9.81);
        assert!((q.gravity_y - 9.81 * 0.12 / 1.5).abs() < 1e-12);
    }

    #[test]
    fn tangent_gives_zero_everything() {
        let l = TrackLayout::new(&user_spec()).expect("valid");
        let straight = TrackLayout::straight(500.0).expect("valid");
        let [b1, _, _, b4, b5] = l.section_ends();
        let points = [
            (l, -20.0),
            (l, 0.0),
            (l, 0.5 * b1),
            (l, b4 + 1.0),
            (l, b5 + 100.0),
            (straight, 0.0),
            (straight, 250.0),
            (straight, 900.0),
        ];
        for (layout, s) in points {
            let p = layout.at(s);
            assert!(matches!(
                p.section,
                Section::TangentIn | Section::TangentOut
            ));
            assert_eq!(p.curvature, 0.0);
            assert_eq!(p.curvature_slope, 0.0);
            assert_eq!(p.cant, 0.0);
            assert_eq!(p.cant_angle, 0.0);
            assert_eq!(p.cant_angle_slope, 0.0);
            let q = layout.quasi_static(s, 45.0);
            assert_eq!(q.centripetal_acc, 0.0);
            assert_eq!(q.a_nc, 0.0);
            assert_eq!(q.a_nc_plane, 0.0);
            assert_eq!(q.cant_deficiency, 0.0);
            assert_eq!(q.yaw_rate, 0.0);
            assert_eq!(q.gravity_y, 0.0);
            assert_eq!(q.frame_acc_y, 0.0);
            // Not zero: gravity normal to the track.
            assert_eq!(q.gravity_z, -G);
        }
        assert_eq!(straight.at(250.0).heading, 0.0);
        // Before the curve the heading is 0; after, constant.
        assert_eq!(l.at(0.5 * b1).heading, 0.0);
        assert_eq!(l.at(b4 + 1.0).heading, l.at(b5 + 100.0).heading);
    }

    #[test]
    fn distance_integrates_constant_speed() {
        let p = SpeedProfile::constant(37.0).expect("valid");
        for t in [0.0, 0.1, 1.0, 12.5, 300.0] {
            assert!((p.distance_at(t) - 37.0 * t).abs() <= 1e-12 * (1.0 + 37.0 * t));
            assert_eq!(p.speed_at(t), 37.0);
            assert_eq!(p.accel_at(t), 0.0);
            let back = p.time_at_distance(37.0 * t).expect("reached");
            assert!((back - t).abs() <= 1e-12 * (1.0 + t));
        }
    }

    #[test]
    fn distance_integrates_ramp_analytically() {
        let (v0, v1, ts, tr) = (10.0, 40.0, 2.0, 6.0);
        let p = SpeedProfile::ramp(v0, v1, ts, tr).expect("valid");
        let a = (v1 - v0) / tr;
        let analytic = |t: f64| {
            if t <= ts {
                v0 * t
            } else if t <= ts + tr {
                v0 * t + 0.5 * a * (t - ts).powi(2)
            } else {
                v0 * ts + 0.5 * (v0 + v1) * tr + v1 * (t - ts - tr)
            }
        };
        for k in 0..=60 {
            let t = 0.25 * k as f64;
            assert!((p.distance_at(t) - analytic(t)).abs() < 1e-10, "t = {t}");
            let v = if t <= ts {
                v0
            } else if t <= ts + tr {
                v0 + a * (t - ts)
            } else {
                v1
            };
            assert!((p.speed_at(t) - v).abs() < 1e-12, "t = {t}");
            let back = p.time_at_distance(analytic(t)).expect("reached");
            assert!((back - t).abs() < 1e-9, "t = {t}: {back}");
        }
        assert_eq!(p.accel_at(ts + 1.0), a);
        assert_eq!(p.accel_at(ts + tr + 1.0), 0.0);
        // A ramp starting at 0 and a braking ramp to standstill.
        let b = SpeedProfile::ramp(30.0, 0.0, 0.0, 10.0).expect("valid");
        assert!((b.distance_at(20.0) - 150.0).abs() < 1e-12);
        assert!((b.time_at_distance(150.0).expect("reached") - 10.0).abs() < 1e-6);
        assert_eq!(b.time_at_distance(150.1), None);
        // Run along a layout: s(t) feeds the layout; yaw rate V kappa.
        let run = TrackRun {
            layout: TrackLayout::new(&user_spec()).expect("valid"),
            profile: p,
        };
        let st = run.at(9.0);
        assert!((st.s - analytic(9.0)).abs() < 1e-10);
        assert_eq!(st.point, run.layout.at(st.s));
        assert!((st.quasi_static.yaw_rate - st.speed * st.point.curvature).abs() < 1e-15);
    }

    #[test]
    fn yaw_acceleration_is_the_derivative_of_yaw_rate() {
        let run = TrackRun {
            layout: TrackLayout::new(&user_spec()).expect("valid"),
            profile: SpeedProfile::ramp(20.0, 30.0, 0.0, 10.0).expect("valid"),
        };
        // t = 4 s: s = 20*4 + 0.5*4 = 88 m, inside the entry transition (50..170 m).
        let t = 4.0;
        assert_eq!(run.at(t).point.section, Section::TransitionIn);
        let h = 1e-4;
        let d =
            (run.at(t + h).quasi_static.yaw_rate - run.at(t - h).quasi_static.yaw_rate) / (2.0 * h);
        assert!(
            (d - run.at(t).yaw_acc).abs() < 1e-9,
            "{d} vs {}",
            run.at(t).yaw_acc
        );
        let d = (run.at(t + h).point.cant_angle - run.at(t - h).point.cant_angle) / (2.0 * h);
        assert!((d - run.at(t).cant_angle_rate).abs() < 1e-9);
    }

    #[test]
    fn validation_names_the_field_and_range() {
        let bad = |f: fn(&mut LayoutSpec), field: &str| {
            let mut s = user_spec();
            f(&mut s);
            let e = TrackLayout::new(&s).expect_err("must be refused");
            let msg = e.to_string();
            assert!(msg.starts_with(field), "{msg}");
            e
        };
        bad(|s| s.radius = 0.0, "radius");
        bad(|s| s.radius = -300.0, "radius");
        bad(|s| s.radius = f64::NAN, "radius");
        bad(|s| s.radius = f64::INFINITY, "radius");
        let e = bad(|s| s.cant = 0.25, "cant");
        assert_eq!(
            e,
            TrackError::OutOfRange {
                field: "cant",
                value: 0.25,
                min: 0.0,
                max: 0.2,
                unit: "m"
            }
        );
        bad(|s| s.cant = -0.01, "cant");
        bad(|s| s.tangent_in = -1.0, "tangent_in");
        bad(|s| s.transition_in = f64::NAN, "transition_in");
        bad(|s| s.curve = -0.5, "curve");
        bad(|s| s.transition_out = -2.0, "transition_out");
        bad(|s| s.tangent_out = f64::INFINITY, "tangent_out");
        bad(|s| s.contact_base = 0.5, "contact_base");
        let mut s = user_spec();
        s.tangent_in = 0.0;
        s.transition_in = 0.0;
        s.curve = 0.0;
        s.transition_out = 0.0;
        s.tangent_out = 0.0;
        assert_eq!(TrackLayout::new(&s), Err(TrackError::EmptyLayout));
        // Boundaries are allowed: cant 0 and 200 mm, zero-length sections.
        let mut s = user_spec();
        s.cant = 0.2;
        s.transition_in = 0.0;
        assert!(TrackLayout::new(&s).is_ok());
        s.cant = 0.0;
        assert!(TrackLayout::new(&s).is_ok());
        assert!(TrackLayout::straight(0.0).is_err());

        // Speeds: 0 ..= 400 km/h.
        assert!(SpeedProfile::constant(0.0).is_ok());
        assert!(SpeedProfile::constant(400.0 / 3.6).is_ok());
        for v in [-1.0, 112.0, f64::NAN] {
            let e = SpeedProfile::constant(v).expect_err("refused");
            assert!(
                matches!(e, TrackError::KnotOutOfRange { field: "speed", .. }),
                "{e}"
            );
            assert!(e.to_string().contains("speed"), "{e}");
        }
        assert!(matches!(
            SpeedProfile::from_knots(&[(0.0, 10.0), (5.0, 20.0), (5.0, 30.0)]),
            Err(TrackError::KnotTime { index: 2, .. })
        ));
        assert!(matches!(
            SpeedProfile::from_knots(&[(1.0, 10.0)]),
            Err(TrackError::KnotOutOfRange { field: "time", .. })
        ));
        assert!(matches!(
            SpeedProfile::from_knots(&[]),
            Err(TrackError::KnotCount { count: 0, .. })
        ));
        assert!(matches!(
            SpeedProfile::from_knots(&[(0.0, 1.0); MAX_KNOTS + 1]),
            Err(TrackError::KnotCount { .. })
        ));
        assert!(matches!(
            SpeedProfile::ramp(10.0, 20.0, 0.0, 0.0),
            Err(TrackError::NotPositive {
                field: "duration",
                ..
            })
        ));
    }
}
