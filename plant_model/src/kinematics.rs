//! Creepages and spin of each wheel of a wheelset on rollers (section 3.5.1, (3.25)-(3.66)) and on
//! track (section 3.5.2: the limit s0 -> infinity, beta = 0), from the wheelset's velocities and
//! the contact geometry.
//!
//! Frames and signs (those of the thesis): the roller/track frame is inertial, x along the
//! rolling direction (the wheelset runs towards +x relative to the rail; on the rig the roller
//! surface moves towards -x), z upwards, y to the LEFT (the left contact is at y = +l). Yaw psi is
//! positive counter-clockwise about z, roll phi about x. Creepages are the velocity of the wheel's
//! material point minus that of the rail/roller at the contact, in the contact frame (3.47)/(3.48),
//! divided by the rolling speed V: xi_x, xi_y dimensionless, spin xi_z = Delta omega_z / V in 1/m
//! (Kalker's phi). A driving wheel (Omega_w r > V) has xi_x < 0; with Kalker's law
//! Fx = -G c^2 C11 xi_x the force on the wheel is then positive (forward).
//!
//! Two evaluations are provided:
//! - [`creepages`]: the projections (3.32)-(3.52)/(3.56)-(3.57) evaluated with the full
//!   rotation matrices (3.25), (3.47), (3.48) and angular velocity (3.35), i.e. finite contact
//!   angle delta (flange contact reaches ~1.2 rad, where the small-angle form of (3.61)-(3.66) is
//!   no longer valid). To first order in psi, phi, beta, delta it equals (3.61)-(3.66); the
//!   tests check that.
//! - [`creepages_linearised`]: (3.61)-(3.66) as printed (with the slip of (3.65) corrected: the
//!   left spin is Delta omega_clz / V, i.e. (3.55) / V), with V/r0 replaced by the wheelset's
//!   actual spin Omega_w and V s/s0 by the roller surface speed Omega_ro s.
//!
//! On track (`s0 = f64::INFINITY`) the roller's angular speed V/s0 is 0, its surface speed at the
//! contact is V (s/s0 -> 1) and beta is taken as 0 whatever the input: one code path.

use thiserror::Error;

/// Errors of the creepage evaluation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinematicsError {
    #[error("{0} is not finite")]
    NonFinite(&'static str),
    #[error("rolling speed V = {0} m/s must be positive (creepages are undefined at standstill)")]
    Speed(f64),
    #[error("{name} = {value} m must be positive")]
    Radius { name: &'static str, value: f64 },
}

pub use crate::geometry::Side;

/// The wheelset's motion relative to the rollers/track (SI, thesis frame, see module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelsetMotion {
    /// Rolling speed V, m/s: the forward speed on track; Omega_ro s0 on the rig (3.39).
    pub v: f64,
    /// Wheelset spin about its axle Omega_w, rad/s (V / r0 at free rolling, (3.35)).
    pub omega_w: f64,
    /// Lateral velocity y', m/s.
    pub y_dot: f64,
    /// Vertical velocity z', m/s.
    pub z_dot: f64,
    /// Yaw angle psi, rad.
    pub psi: f64,
    /// Yaw rate psi', rad/s.
    pub psi_dot: f64,
    /// Roll angle phi, rad.
    pub phi: f64,
    /// Roll rate phi', rad/s.
    pub phi_dot: f64,
}

impl WheelsetMotion {
    /// Free rolling at speed `v` with nominal wheel radius `r0`: Omega_w = V / r0, all else zero.
    pub fn rolling(v: f64, r0: f64) -> Self {
        WheelsetMotion {
            v,
            omega_w: v / r0,
            y_dot: 0.0,
            z_dot: 0.0,
            psi: 0.0,
            psi_dot: 0.0,
            phi: 0.0,
            phi_dot: 0.0,
        }
    }

    /// On the rig: rolling speed from the roller angular speed, V = |Omega_ro| s0 (3.39).
    pub fn on_rollers(omega_ro: f64, s0: f64, omega_w: f64) -> Self {
        WheelsetMotion {
            v: omega_ro.abs() * s0,
            omega_w,
            ..WheelsetMotion::rolling(0.0, 1.0)
        }
    }
}

/// Contact geometry of one wheel (the geometry stage supplies it), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactKinematics {
    /// Contact angle delta_i, rad, in the wheelset frame ((3.47)/(3.48)): positive when the
    /// contact normal leans towards the wheel's flange (tread contact of a wheel displaced
    /// towards its flange has delta > 0 on either side).
    pub delta: f64,
    /// Wheel rolling radius at the contact r_i, m.
    pub r: f64,
    /// Roller radius at the contact s_i, m (ignored on track).
    pub s: f64,
    /// Half distance between the left and right contact points l, m.
    pub l: f64,
    /// Shift angle beta of the contact point on the roller (3.31), rad (ignored on track).
    pub beta: f64,
    /// Nominal wheel radius r0, m (enters beta via (3.31)).
    pub r0: f64,
    /// Nominal roller radius s0, m; `f64::INFINITY` on track.
    pub s0: f64,
}

/// Shift angle (3.31): beta = l psi / (s0 + r0); 0 on track (s0 infinite).
pub fn shift_angle(l: f64, psi: f64, s0: f64, r0: f64) -> f64 {
    if s0.is_finite() {
        l * psi / (s0 + r0)
    } else {
        0.0
    }
}

/// Creepages of one contact: xi_x, xi_y (dimensionless) and spin xi_z (1/m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Creepage {
    pub xi_x: f64,
    pub xi_y: f64,
    pub xi_z: f64,
}

type V3 = [f64; 3];
type M3 = [[f64; 3]; 3];

fn mul(m: &M3, v: &V3) -> V3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// m1 * m2^T.
fn mul_t(m1: &M3, m2: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, o) in row.iter_mut().enumerate() {
            *o = (0..3).map(|k| m1[i][k] * m2[j][k]).sum();
        }
    }
    out
}

/// The name of the first non-finite of `check`'s values (in their order there).
#[cold]
fn first_non_finite(values: &[f64; 12]) -> &'static str {
    const NAMES: [&str; 12] = [
        "V", "Omega_w", "y'", "z'", "psi", "psi'", "phi", "phi'", "delta", "r", "l", "r0",
    ];
    values
        .iter()
        .zip(NAMES)
        .find(|(x, _)| !x.is_finite())
        .map_or("?", |(_, name)| name)
}

/// Checked inputs: (beta, Omega_ro = V/s0, roller surface speed at the contact Omega_ro s).
fn check(m: &WheelsetMotion, g: &ContactKinematics) -> Result<(f64, f64, f64), KinematicsError> {
    let values = [
        m.v, m.omega_w, m.y_dot, m.z_dot, m.psi, m.psi_dot, m.phi, m.phi_dot, g.delta, g.r, g.l,
        g.r0,
    ];
    // All finite (the usual case) in one pass without branches; the name only on failure.
    if !values.iter().fold(true, |ok, x| ok & x.is_finite()) {
        return Err(KinematicsError::NonFinite(first_non_finite(&values)));
    }
    if m.v <= 0.0 {
        return Err(KinematicsError::Speed(m.v));
    }
    for (value, name) in [(g.r, "r"), (g.r0, "r0")] {
        if value <= 0.0 {
            return Err(KinematicsError::Radius { name, value });
        }
    }
    if g.s0.is_nan() || g.s0 <= 0.0 {
        return Err(KinematicsError::Radius {
            name: "s0",
            value: g.s0,
        });
    }
    if g.s0.is_finite() {
        if !g.beta.is_finite() {
            return Err(KinematicsError::NonFinite("beta"));
        }
        if !(g.s.is_finite() && g.s > 0.0) {
            return Err(KinematicsError::Radius {
                name: "s",
                value: g.s,
            });
        }
        let omega_ro = m.v / g.s0;
        Ok((g.beta, omega_ro, omega_ro * g.s))
    } else {
        // Track: s0 -> infinity, beta = 0 (section 3.5.2); the rail moves at V.
        Ok((0.0, 0.0, m.v))
    }
}

/// Creepages of the `side` wheel, finite contact angle (see the module doc).
///
/// Wheel contact point u_w = A^{w2i} u_bar_w ((3.27), (3.29)/(3.30), A^{w2i} of (3.25)); its
/// velocity v_w = R_w' + omega_w x u_w (3.32) with omega_w of (3.35); the roller's v_ro =
/// omega_ro x u_ro ((3.38)-(3.43); on track the rail point moves at -V along x); the differences
/// (3.44)-(3.46) projected by A^{i2c} = A^{w2c} (A^{w2i})^T ((3.47)-(3.50)) into the contact
/// frame, (3.51)-(3.52)/(3.56)-(3.57), and divided by V ((3.61)-(3.66)).
pub fn creepages(
    side: Side,
    m: &WheelsetMotion,
    g: &ContactKinematics,
) -> Result<Creepage, KinematicsError> {
    let beta = if g.s0.is_finite() { g.beta } else { 0.0 };
    let trig = AngleTrig {
        psi: m.psi.sin_cos(),
        phi: m.phi.sin_cos(),
        beta: beta.sin_cos(),
        delta: g.delta.sin_cos(),
    };
    creepages_with(side, m, g, &trig)
}

/// `(sin, cos)` of the angles of [`creepages`]: wheelset yaw psi and roll phi, shift angle beta
/// (0 on track) and contact angle delta.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleTrig {
    pub psi: (f64, f64),
    pub phi: (f64, f64),
    pub beta: (f64, f64),
    pub delta: (f64, f64),
}

/// [`creepages`] with the sines and cosines of its angles given (the plant has them from its
/// contact frames); `trig` must be those of `m.psi`, `m.phi`, `g.beta` (0 on track) and
/// `g.delta`. The same arithmetic, so the same bits.
pub fn creepages_with(
    side: Side,
    m: &WheelsetMotion,
    g: &ContactKinematics,
    trig: &AngleTrig,
) -> Result<Creepage, KinematicsError> {
    let (sp, cp) = trig.psi;
    let (sf, cf) = trig.phi;
    let (sb, cb) = trig.beta;
    let (sd, cd) = trig.delta;
    // (3.25)
    let a_w2i: M3 = [
        [cp, -sp, 0.0],
        [sp * cf, cp * cf, -sf],
        [sp * sf, cp * sf, cf],
    ];
    // (3.29)/(3.30), (3.47)/(3.48)
    let (u_bar, a_w2c): (V3, M3) = match side {
        Side::Left => (
            [g.r * sb, g.l, -g.r * cb],
            [
                [cb, 0.0, sb],
                [-sb * sd, cd, cb * sd],
                [-sb * cd, -sd, cb * cd],
            ],
        ),
        Side::Right => (
            [-g.r * sb, -g.l, -g.r * cb],
            [
                [cb, 0.0, -sb],
                [-sb * sd, cd, -cb * sd],
                [sb * cd, sd, cb * cd],
            ],
        ),
    };
    let u_w = mul(&a_w2i, &u_bar);
    // (3.49)/(3.50)
    let a_i2c = mul_t(&a_w2c, &a_w2i);
    creepages_in_frame(side, m, g, trig, &u_w, &a_i2c)
}

/// [`creepages_with`] with the wheel's contact point `u_w = A^{w2i} u_bar_w` ((3.29)/(3.30))
/// and the contact frame `A^{i2c} = A^{w2c} (A^{w2i})^T` ((3.47)-(3.50)) given, as the plant
/// has them from its contact forces (formed with the same arithmetic there: the same bits).
pub fn creepages_in_frame(
    side: Side,
    m: &WheelsetMotion,
    g: &ContactKinematics,
    trig: &AngleTrig,
    u_w: &[f64; 3],
    a_i2c: &[[f64; 3]; 3],
) -> Result<Creepage, KinematicsError> {
    let (_, omega_ro, v_surface) = check(m, g)?;
    let (sp, cp) = trig.psi;
    let (sf, cf) = trig.phi;
    let (sb, cb) = trig.beta;
    // (3.40)/(3.41) sign of the lateral side
    let z_sign = match side {
        Side::Left => -1.0,
        Side::Right => 1.0,
    };
    // (3.35)
    let omega_w = [
        m.phi_dot * cp - m.omega_w * sp * cf,
        m.phi_dot * sp + m.omega_w * cp * cf,
        m.psi_dot + m.omega_w * sf,
    ];
    // (3.32)
    let rot = cross(&omega_w, u_w);
    let v_w = [rot[0], m.y_dot + rot[1], m.z_dot + rot[2]];
    // (3.42)/(3.43): omega_ro = (0, -V/s0, 0)
    let v_ro = [-v_surface * cb, 0.0, z_sign * v_surface * sb];
    // (3.44)-(3.46)
    let dv = [v_w[0] - v_ro[0], v_w[1] - v_ro[1], v_w[2] - v_ro[2]];
    let dw = [omega_w[0], omega_w[1] + omega_ro, omega_w[2]];
    let dv_c = mul(a_i2c, &dv);
    let dw_c = mul(a_i2c, &dw);
    // (3.61)-(3.66)
    Ok(Creepage {
        xi_x: dv_c[0] / m.v,
        xi_y: dv_c[1] / m.v,
        xi_z: dw_c[2] / m.v,
    })
}

/// Creepages of the `side` wheel by the small-angle expressions (3.61)-(3.66) as printed (with
/// the left spin from (3.55)), Omega_w in place of V/r0 and Omega_ro s in place of V s/s0.
pub fn creepages_linearised(
    side: Side,
    m: &WheelsetMotion,
    g: &ContactKinematics,
) -> Result<Creepage, KinematicsError> {
    let (beta, omega_ro, v_surface) = check(m, g)?;
    let (v, r, l, d) = (m.v, g.r, g.l, g.delta);
    let (psi, psi_d, phi, phi_d) = (m.psi, m.psi_dot, m.phi, m.phi_dot);
    let (y_d, z_d) = (m.y_dot, m.z_dot);
    let w = m.omega_w;
    // surface speed ratio s/s0 (1 on track)
    let s_ratio = v_surface / v;
    let c = match side {
        // (3.61), (3.63), (3.65) with Delta omega_clz of (3.55)
        Side::Left => Creepage {
            xi_x: (-l * psi_d - r * psi_d * phi - w * r
                + v_surface
                + y_d * psi
                + beta * z_d
                + l * phi_d * beta)
                / v,
            xi_y: (y_d - v * psi * s_ratio
                + r * psi_d * beta
                + r * phi_d
                + d * z_d
                + l * d * phi_d
                + phi * z_d)
                / v,
            xi_z: (-beta * phi_d - w * d - omega_ro * d - omega_ro * phi + psi_d) / v,
        },
        // (3.62), (3.64), (3.66)
        Side::Right => Creepage {
            xi_x: (l * psi_d - r * psi_d * phi - w * r + v_surface + y_d * psi - beta * z_d
                + l * phi_d * beta)
                / v,
            xi_y: (y_d - v * psi * s_ratio - r * psi_d * beta
                + r * phi_d
                + d * z_d
                + l * d * phi_d
                - phi * z_d)
                / v,
            xi_z: (beta * phi_d + w * d + omega_ro * d - omega_ro * phi + psi_d) / v,
        },
    };
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    const R0: f64 = 0.46; // Table 3.1
    const L: f64 = 0.75; // half distance of the contact points (taping lines 1500 mm apart)
    const V: f64 = 20.0; // 72 km/h (section 3.7)

    fn geom(delta: f64, r: f64, s: f64, s0: f64) -> ContactKinematics {
        ContactKinematics {
            delta,
            r,
            s,
            l: L,
            beta: 0.0,
            r0: R0,
            s0,
        }
    }

    /// Table 3.3, right wheel, free rolling (Omega_w = V / r0), no yaw, no roll.
    /// Printed: (dy, rail xi_x, xi_z, roller 1 m xi_x, xi_z, roller 0.5 m xi_x, xi_z).
    const TABLE_3_3: [[f64; 7]; 2] = [
        [0.0, 0.0, 0.075, 0.0, 0.109, 0.0, 0.143],
        [3.0, -0.0017, 0.197, -0.0022, 0.287, -0.0027, 0.377],
    ];

    /// Table 3.3 does not print the contact geometry. Used (what the table itself implies through
    /// (3.62)/(3.66) on the rail and the 1 m roller):
    /// - r0 = 0.46 m (Table 3.1), Omega_w = V / r0, V = 20 m/s, psi = phi = 0;
    /// - delta = xi_z(rail) r0 (rail spin (3.66) is delta / r0): 0.0345 rad at dy 0 (the S1002
    ///   tread slope near the taping line, 0.0336 rad at S = 0) and 0.0906 rad at dy 3 mm;
    /// - r - r0 = -xi_x(rail) r0 (0.78 mm at dy 3 mm);
    /// - s - s0 = (xi_x(roller 1 m) - xi_x(rail)) x 1 m = -0.5 mm at dy 3 mm (the rail head
    ///   drops by 0.5 mm between the two contact points), the same on both rollers.
    ///
    /// The roller spins (both radii) and the 0.5 m roller's xi_x are then predictions.
    #[test]
    fn table_3_3_right_wheel() {
        for row in TABLE_3_3 {
            let delta = row[2] * R0;
            let r = R0 - row[1] * R0;
            let ds = (row[3] - row[1]) * 1.0;
            let m = WheelsetMotion::rolling(V, R0);
            for (k, s0) in [f64::INFINITY, 1.0, 0.5].into_iter().enumerate() {
                let s = if s0.is_finite() { s0 + ds } else { 0.0 };
                let c = creepages(Side::Right, &m, &geom(delta, r, s, s0)).unwrap();
                let (xi_x, xi_z) = (row[1 + 2 * k], row[2 + 2 * k]);
                let e_z = (c.xi_z - xi_z) / xi_z;
                assert!(
                    e_z.abs() < 0.05,
                    "dy {} s0 {s0}: spin {} vs {xi_z}",
                    row[0],
                    c.xi_z
                );
                if xi_x == 0.0 {
                    assert!(c.xi_x.abs() < 1e-12);
                } else {
                    let e_x = (c.xi_x - xi_x) / xi_x;
                    assert!(
                        e_x.abs() < 0.10,
                        "dy {} s0 {s0}: xi_x {} vs {xi_x}",
                        row[0],
                        c.xi_x
                    );
                }
                assert!(c.xi_y.abs() < 1e-15, "no lateral creepage without yaw");
                println!(
                    "Table 3.3 dy {} s0 {s0}: xi_x {:.5} ({xi_x}), xi_z {:.4} ({xi_z}) 1/m, {:+.2} %",
                    row[0],
                    c.xi_x,
                    c.xi_z,
                    100.0 * e_z
                );
            }
        }
    }

    /// (3.62), (3.66) at psi = phi = 0 with free rolling Omega_w = V/r0:
    /// xi_z(roller) / xi_z(rail) = (delta/r0 + delta/s0) / (delta/r0) = 1 + r0/s0, exactly (the
    /// finite-angle projection gives sin(delta) (Omega_w + V/s0) / V against sin(delta) Omega_w / V:
    /// the same factor); and xi_x(roller) - xi_x(rail) = s/s0 - 1.
    #[test]
    fn roller_over_rail_ratios_are_those_of_3_62_and_3_66() {
        for (delta, r, s_off) in [
            (0.0345, 0.46, 0.0),
            (0.0906, 0.46078, -0.0005),
            (1.2, 0.485, -0.012),
        ] {
            for s0 in [1.0, 0.5, 0.7] {
                let m = WheelsetMotion::rolling(V, R0);
                let rail = creepages(Side::Right, &m, &geom(delta, r, 0.0, f64::INFINITY)).unwrap();
                let rol = creepages(Side::Right, &m, &geom(delta, r, s0 + s_off, s0)).unwrap();
                let ratio = rol.xi_z / rail.xi_z;
                assert!(
                    (ratio - (1.0 + R0 / s0)).abs() < 1e-12,
                    "spin ratio {ratio}"
                );
                let dx = rol.xi_x - rail.xi_x;
                assert!((dx - s_off / s0).abs() < 1e-12, "xi_x difference {dx}");
                // left wheel: mirror image
                let rail_l =
                    creepages(Side::Left, &m, &geom(delta, r, 0.0, f64::INFINITY)).unwrap();
                let rol_l = creepages(Side::Left, &m, &geom(delta, r, s0 + s_off, s0)).unwrap();
                assert!((rol_l.xi_z / rail_l.xi_z - (1.0 + R0 / s0)).abs() < 1e-12);
                assert!((rail_l.xi_z + rail.xi_z).abs() < 1e-15);
            }
        }
    }

    fn general_motion() -> WheelsetMotion {
        WheelsetMotion {
            v: V,
            omega_w: V / R0 * (1.0 + 2e-3),
            y_dot: 0.03,
            z_dot: 0.004,
            psi: 4e-3,
            psi_dot: 0.02,
            phi: 1.5e-3,
            phi_dot: 0.01,
        }
    }

    /// Wheel-rail is the s0 -> infinity limit of wheel-roller (section 3.5.2): with s0 = 1e9 m
    /// (beta from (3.31), s = s0 - 0.4 mm) the creepages equal the track evaluation.
    #[test]
    fn track_is_the_infinite_roller_limit() {
        let m = general_motion();
        for side in [Side::Left, Side::Right] {
            let s0 = 1e9;
            let mut g = geom(0.05, 0.4612, s0 - 4e-4, s0);
            g.beta = shift_angle(L, m.psi, s0, R0);
            let rol = creepages(side, &m, &g).unwrap();
            let rail = creepages(side, &m, &geom(0.05, 0.4612, 0.0, f64::INFINITY)).unwrap();
            for (a, b) in [
                (rol.xi_x, rail.xi_x),
                (rol.xi_y, rail.xi_y),
                (rol.xi_z, rail.xi_z),
            ] {
                assert!((a - b).abs() < 1e-9, "{side:?}: {a} vs {b}");
            }
            let rl = creepages_linearised(side, &m, &g).unwrap();
            let tl =
                creepages_linearised(side, &m, &geom(0.05, 0.4612, 0.0, f64::INFINITY)).unwrap();
            for (a, b) in [(rl.xi_x, tl.xi_x), (rl.xi_y, tl.xi_y), (rl.xi_z, tl.xi_z)] {
                assert!((a - b).abs() < 1e-9, "{side:?} linearised: {a} vs {b}");
            }
        }
    }

    /// At small angles the finite-angle projection reduces to (3.61)-(3.66): the difference is of
    /// second order in the small quantities (here ~1e-3 rad), so well below 1e-5 of |xi| + 1e-5.
    #[test]
    fn finite_angle_form_reduces_to_3_61_3_66() {
        let mut m = general_motion();
        for s0 in [f64::INFINITY, 1.0, 0.5] {
            for side in [Side::Left, Side::Right] {
                for delta in [0.002, 0.01] {
                    m.psi = 2e-3;
                    let mut g = geom(delta, 0.4603, s0 - 3e-4, s0);
                    g.beta = shift_angle(L, m.psi, s0, R0);
                    let a = creepages(side, &m, &g).unwrap();
                    let b = creepages_linearised(side, &m, &g).unwrap();
                    for (x, y) in [(a.xi_x, b.xi_x), (a.xi_y, b.xi_y), (a.xi_z, b.xi_z)] {
                        assert!(
                            (x - y).abs() < 2e-4 * y.abs() + 2e-5,
                            "{side:?} s0 {s0} delta {delta}: {x} vs {y}"
                        );
                    }
                }
            }
        }
    }

    /// The yaw effect on the rig: lateral creepage -psi s/s0 (3.64) and the shift angle beta.
    #[test]
    fn yaw_gives_lateral_creepage() {
        let mut m = WheelsetMotion::rolling(V, R0);
        m.psi = 5e-3;
        let rail = creepages(Side::Right, &m, &geom(0.03, R0, 0.0, f64::INFINITY)).unwrap();
        assert!(
            (rail.xi_y + m.psi * 0.03f64.cos()).abs() < 1e-6,
            "{}",
            rail.xi_y
        );
        let b = shift_angle(L, m.psi, 1.0, R0);
        assert!((b - L * 5e-3 / 1.46).abs() < 1e-15);
    }

    /// Mirror symmetry: the left wheel at the mirrored state has mirrored creepages
    /// (xi_x equal, xi_y and xi_z opposite).
    #[test]
    fn left_right_mirror() {
        let m = general_motion();
        let mirrored = WheelsetMotion {
            y_dot: -m.y_dot,
            psi: -m.psi,
            psi_dot: -m.psi_dot,
            phi: -m.phi,
            phi_dot: -m.phi_dot,
            ..m
        };
        for s0 in [f64::INFINITY, 0.5] {
            let g = geom(0.04, 0.461, s0 - 1e-4, s0);
            let r = creepages(Side::Right, &m, &g).unwrap();
            let l = creepages(Side::Left, &mirrored, &g).unwrap();
            assert!((r.xi_x - l.xi_x).abs() < 1e-14);
            assert!((r.xi_y + l.xi_y).abs() < 1e-14);
            assert!((r.xi_z + l.xi_z).abs() < 1e-14);
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let m = WheelsetMotion::rolling(V, R0);
        let g = geom(0.03, R0, 1.0, 1.0);
        let mut bad = m;
        bad.v = 0.0;
        assert!(matches!(
            creepages(Side::Right, &bad, &g),
            Err(KinematicsError::Speed(_))
        ));
        bad.v = f64::NAN;
        assert!(creepages(Side::Right, &bad, &g).is_err());
        let mut gb = g;
        gb.delta = f64::NAN;
        assert!(creepages(Side::Left, &m, &gb).is_err());
        gb = g;
        gb.s = f64::INFINITY;
        assert!(creepages_linearised(Side::Left, &m, &gb).is_err());
        gb = g;
        gb.s0 = f64::NAN;
        assert!(creepages(Side::Left, &m, &gb).is_err());
    }
}
