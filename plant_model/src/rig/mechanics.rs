//! The mechanics shared by the rig plant and the track plant: a half-bogie (vertical, lateral,
//! yaw and roll DOF) on the primary suspension over a wheelset (longitudinal, lateral, yaw and
//! spin DOF) whose height and roll follow the rigid contact constraint of the geometry table,
//! and the wheel-roller (wheel-rail) contact forces of both wheels (section 4.4.1).
//!
//! # Frames, DOF and signs (SI)
//!
//! One frame for everything, the thesis frame of section 3.5.1: x along the rolling direction
//! (the wheelset runs towards +x relative to the roller surface / rail), y to the LEFT, z up.
//! On the rig it is the inertial (roller) frame; on track it is the track frame at the wheelset
//! (rolled by the cant, turning at the yaw rate V kappa; its inertial effects enter as body
//! forces, see `Environment`). Yaw psi positive counter-clockwise about z, roll phi about x
//! (a positive roll lifts the left side), (3.25).
//!
//! State vector `[f64; NM]` (index constants below):
//!
//! | index | DOF | meaning |
//! |---|---|---|
//! | `ZB`, `YB`, `PSB`, `PHB` | half-bogie vertical z_b, lateral y_b, yaw psi_b, roll phi_b | from the reference where the primary springs are free and the wheelset is centred |
//! | `ZBD` .. `PHBD` | their rates | |
//! | `XW`, `YW`, `PSW` | wheelset longitudinal x_w, lateral y_w, yaw psi_w | x_w from the reference where the x springs are free |
//! | `XWD`, `YWD`, `PSWD` | their rates | |
//! | `OMW` | wheelset spin Omega_w about its axle | > 0 rolling forwards (V / r0 at free rolling) |
//!
//! Not integrated: the wheelset height z_w and roll phi_w, `z_w = h(y_w, psi_w) - h(0, 0)` and
//! `phi_w = phi(y_w, psi_w)` from the geometry table (the two constraints of the rigid contact);
//! their rates by the chain rule through the table's local slopes (central differences over
//! +-1e-5 on the bilinear table, which inside a cell are its bilinear slopes and are taken so,
//! from the one lookup of the entry: [`GeometryTable::lookup_with_slopes`]).
//!
//! # Primary suspension
//!
//! One spring-damper set per side j (sigma_j = +1 left, -1 right) between the half-bogie and the
//! axle box at y = sigma_j b: deflections (bogie point minus wheelset point)
//! `dx_j = -sigma_j b psi_b - (x_w - sigma_j b psi_w)`, `dy_j = y_b - y_w`,
//! `dz_j = z_b + sigma_j b phi_b - (z_w + sigma_j b phi_w)`; force on the wheelset
//! `F_j = (k_x dx_j + c_x dx_j', k_y dy_j + c_y dy_j', k_z dz_j + c_z dz_j')`, the opposite on the
//! half-bogie (whose x is fixed). The yaw stiffness 2 b^2 K_x and damping of (4.2) and the
//! lateral K_y, C_y of (4.1) come out of these. All suspension points are taken at one height
//! (no lever arms of lateral forces about x).
//!
//! # Contact
//!
//! For each wheel i (sigma_i = +1 left, -1 right) the table gives the rolling radius r_i, the
//! contact angle delta_i (to the wheelset axle), the shift angle beta_i (3.31), the roller
//! radius s_i and the lateral position on the wheel (l_i = b_tape + wheel_lateral). The contact
//! frame is A^{i2c} = A^{w2c}(delta_i, beta_i) A^{w2i}(psi, phi)^T, (3.25), (3.47)-(3.50): its
//! third row is the contact normal n_i; the contact point is u_i = A^{w2i} u_bar_i, (3.29)/(3.30).
//! The force on wheel i is `N_i n_i + F_x,i x_c,i + F_y,i y_c,i`, plus the spin moment
//! `M_z,i n_i`.
//!
//! * Gravitational stiffness is not a separate term: it is the lateral component
//!   `-sigma_i N_i sin(delta_i + sigma_i phi)` of the normal forces, from the contact angles of the
//!   table ((4.1)'s `m g lambda y / l` and (4.2)'s `m g lambda l psi` to first order).
//! * De-crowning (4.3): on the roller the normal of a yawed wheelset is tilted by beta_i about y
//!   (the x component of n_i is `-sigma_i beta_i`), so the normal forces give the yaw moment
//!   `sum_i N_i l_i beta_i = N l^2 psi / (r0 + s0)`, which is (4.3). It can be switched off
//!   ([`Mechanics::decrowning`]) to show its effect; beta = 0 on the rail.
//! * Normal loads from the constraint: the wheelset is not free in z and roll, so N_L, N_R are
//!   what keeps its vertical and roll balance: `sum_i N_i (n_i + t_i)_z = -(F_susp,z + m a_z)` and
//!   `sum_i N_i [u_i x (n_i + t_i) + m_i n_i]_x = -M_susp,x - I_y Omega_w psi_abs'` (the
//!   gyroscopic moment of the spinning wheelset turning at psi_abs'), with t_i, m_i the
//!   tangential force and spin moment per newton of normal load of the creep law at the step's
//!   start. The wheelset's own vertical and roll inertia (m z_w'', I_x phi_w'') is left out: its
//!   constraint accelerations are products of the table slopes and the lateral/yaw
//!   accelerations, not available without solving the coupled system; for a 5 mm, 5 Hz
//!   hunting cycle on the shipped rig the height varies by about 0.2 mm (m z'' ~ 0.3 kN) and the
//!   roll by about 1 mrad (I_x phi'' ~ 0.8 kN m, 1 kN of load transfer), 0.3-1 % of the 110 kN
//!   wheel load. A negative N_i (a wheel lifting) is set to 0 and counted (the plant does not
//!   model lift-off).
//! * Two-point contact ([`Mechanics::two_point`], on by default in the plants' options; with
//!   it every Table 6.1 curve runs steady, see `tests/track_curves.rs`): each wheel's
//!   load N_i is carried by its candidate points k (`geometry` module doc, "Candidate points"),
//!   each with its own contact angle, radii, position, beta, frame, creepages and creep law; the
//!   fractions `N_ik / N_i` come from [`load_split`] (Hertz's law `N_k = E* kappa_k
//!   (delta - g_k)_+^(3/2)` with the common approach delta), so a point takes load continuously
//!   as its gap closes and the lateral force `sum_k N_ik sin(delta_k + ...)` varies continuously.
//!   The balance above is solved with the per-point columns summed with these fractions, first
//!   at the step's start load (`n_prev`), then again at the resulting loads; the wheel's forces
//!   and moments are the sums over its points. Without it (or where every other candidate's gap
//!   exceeds the approach of the lowest alone: fractions exactly 1 and 0) everything is on one
//!   point, as on the single-point path.
//! * Creep forces: the contact core (each wheel's primary-point sections blended from the
//!   [`SectionsTable`] precomputed at the geometry table's nodes, its interpolation error stated
//!   in `geometry`'s test `sections_table_interpolation_error_off_nodes`; the normal problem of
//!   the rig file's model in the [`Discretisation`] of the plant options, by default
//!   [`Discretisation::RealTime`]: KP/EKP on 25 strips of 20 elements, the normal force to
//!   1e-3 in the search for the approach, its error against 50 x 50 stated in
//!   `contact::normal`'s test `realtime_discretisation_error_against_50x50`;
//!   Hertz's ellipse handed to FASTSIM on 20 strips of 30 elements, FASTSIM's error against
//!   50 x 50 and Kalker's linear theory stated in `contact::hertz`'s test
//!   `realtime_grid_fastsim_error` (area, p_max and semi-axes are analytic);
//!   FASTSIM on the patches) is evaluated every `contact_interval` steps at the current
//!   normal load and creepages ([`ContactCore::update`]); between evaluations, and inside the
//!   integrator's stages, the forces follow Kalker's linear law on the core's patch
//!   (`F = -G c^2 C xi`, c = sqrt(a b), Hertzian scaling c ~ N^(1/3)) saturated by
//!   Shen-Hedrick-Elkins, plus the frozen difference between FASTSIM and that law at the
//!   evaluation point (scaled with N): at each evaluation the forces are FASTSIM's, and their
//!   slope in the creepages (the creep damping that makes the equations stiff) is Kalker's.
//!   Creepages from [`crate::kinematics::creepages`] with the actual wheelset spin and roller
//!   surface speed; below [`CREEP_SPEED_MIN`] the creep forces fade out (creepages are undefined
//!   at standstill).

#![allow(clippy::needless_range_loop)]

use crate::contact::ContactError;
use crate::contact::normal::{Discretisation, WarmStart, solve_normal_with};
use crate::contact::{LocalSections, MAX_PATCHES, Material, NormalModel, Patch, Surface};
use crate::fastsim::{FastsimError, FastsimParams, fastsim};
use crate::geometry::{
    CellAt, ContactGeometry, GeometryTable, NCAND, SectionsTable, Side, TableEntry, TableGrid,
    WheelScalars, keep_to_region,
};
use crate::kalker::{KalkerError, KalkerTable};
use crate::kinematics::{
    AngleTrig, ContactKinematics, Creepage, WheelsetMotion, creepages_in_frame,
};
use crate::rig::RigPlantError;
use rig_config::LoadedRig;
use std::sync::Arc;

/// Number of mechanical states.
pub const NM: usize = 15;
pub const ZB: usize = 0;
pub const YB: usize = 1;
pub const PSB: usize = 2;
pub const PHB: usize = 3;
pub const ZBD: usize = 4;
pub const YBD: usize = 5;
pub const PSBD: usize = 6;
pub const PHBD: usize = 7;
pub const XW: usize = 8;
pub const YW: usize = 9;
pub const PSW: usize = 10;
pub const XWD: usize = 11;
pub const YWD: usize = 12;
pub const PSWD: usize = 13;
pub const OMW: usize = 14;

/// Below this rolling speed (m/s) there are no creep forces; they fade in linearly up to
/// twice this speed.
pub const CREEP_SPEED_MIN: f64 = 0.5;

/// Normal load (N) below which the creep law's per-newton forces are taken at this load.
const N_FLOOR: f64 = 1.0e3;

/// Step of the central differences on the geometry table (m and rad).
const SLOPE_STEP: f64 = 1.0e-5;

/// Masses, inertias, suspension and nominal radii (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyParams {
    pub m_w: f64,
    pub ix_w: f64,
    pub iy_w: f64,
    pub iz_w: f64,
    pub m_b: f64,
    pub ix_b: f64,
    pub iz_b: f64,
    pub kx: f64,
    pub ky: f64,
    pub kz: f64,
    pub cx: f64,
    pub cy: f64,
    pub cz: f64,
    /// Half distance b between the primary suspensions (and the vertical actuators), m.
    pub b: f64,
    /// Nominal wheel radius r0, m.
    pub r0: f64,
    /// Tape-circle half distance, m (l_i = b_tape + lateral contact position on the wheel).
    pub b_tape: f64,
}

/// What the surroundings impose on the wheelset and half-bogie for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Environment {
    /// Surface speed of the left and right roller (rail) at the nominal radius s0, m/s
    /// (Omega_ro s0, (3.39); V on track).
    pub v_left: f64,
    pub v_right: f64,
    /// Yaw rate and yaw acceleration of the frame (0 on the rig; V kappa on track).
    pub frame_yaw_rate: f64,
    pub frame_yaw_acc: f64,
    /// Body force per unit mass in the frame (gravity and the frame's inertial force), m/s^2:
    /// (0, -g) on the rig; (-a_nc_plane, -(g cos phi_t - V^2 kappa sin phi_t)) on track.
    pub acc_y: f64,
    pub acc_z: f64,
}

/// External loads on the half-bogie for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BogieLoads {
    /// Vertical forces at y = +b (left) and -b (right), positive pushing DOWN, N.
    pub down_left: f64,
    pub down_right: f64,
    /// Lateral force, positive to the left, N.
    pub lateral: f64,
    /// Yaw moment, N m.
    pub yaw: f64,
    /// Additional roll moment, N m.
    pub roll: f64,
}

/// Contact core failures (counted by the plants; the previous law is kept).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    #[error("normal problem: {0}")]
    Normal(#[from] ContactError),
    #[error("tangential problem: {0}")]
    Tangential(#[from] FastsimError),
    #[error("Kalker coefficients: {0}")]
    Kalker(#[from] KalkerError),
}

/// The creep-force law of one wheel between two evaluations of the contact core (module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CreepLaw {
    /// Normal load of the last evaluation, N (0: no evaluation yet, linear law on `c_ref`).
    pub n_ref: f64,
    /// sqrt(a b) of the patch at `n_ref`, m.
    pub c_ref: f64,
    /// Approach delta of the normal solution at `n_ref`, m (0: none, or a Hertzian one): the
    /// next evaluation's warm start ([`WarmStart`]).
    pub delta_ref: f64,
    /// Shear modulus G, Pa.
    pub g: f64,
    pub c11: f64,
    pub c22: f64,
    pub c23: f64,
    pub c33: f64,
    pub mu: f64,
    /// FASTSIM minus the saturated linear law at the evaluation point, per newton of normal
    /// load: (F_x, F_y, M_z) in the thesis contact frame.
    pub correction: [f64; 3],
}

impl CreepLaw {
    /// Saturated linear law (Kalker's coefficients, Shen-Hedrick-Elkins) at normal load `n`:
    /// (F_x, F_y, M_z) on the wheel in the thesis contact frame (y to the left).
    #[inline]
    pub fn linear(&self, xi: &Creepage, n: f64) -> [f64; 3] {
        self.linear_scaled(xi, n, self.scale(n))
    }

    /// The Hertzian scale `(n / n_ref)^(1/3)` of the patch size c at load `n` (1 before the
    /// first evaluation).
    #[inline]
    pub fn scale(&self, n: f64) -> f64 {
        if self.n_ref > 0.0 {
            (n / self.n_ref).cbrt()
        } else {
            1.0
        }
    }

    /// [`CreepLaw::linear`] with `scale` = [`CreepLaw::scale`]`(n)` given.
    #[inline]
    pub fn linear_scaled(&self, xi: &Creepage, n: f64, scale: f64) -> [f64; 3] {
        if n <= 0.0 || self.c_ref <= 0.0 {
            return [0.0; 3];
        }
        let c = self.c_ref * scale;
        let gc2 = self.g * c * c;
        let fx = -gc2 * self.c11 * xi.xi_x;
        let fy = -gc2 * (self.c22 * xi.xi_y + c * self.c23 * xi.xi_z);
        let mz = -gc2 * c * (-self.c23 * xi.xi_y + c * self.c33 * xi.xi_z);
        let f = fx.hypot(fy);
        let limit = self.mu * n;
        let factor = if f <= 0.0 || limit <= 0.0 {
            1.0
        } else {
            let u = f / limit;
            if u < 3.0 {
                1.0 - u / 3.0 + u * u / 27.0
            } else {
                1.0 / u
            }
        };
        [fx * factor, fy * factor, mz * factor]
    }

    /// The law's forces at load `n`: the saturated linear law plus the FASTSIM correction.
    #[inline]
    pub fn forces(&self, xi: &Creepage, n: f64) -> [f64; 3] {
        self.forces_scaled(xi, n, self.scale(n))
    }

    /// [`CreepLaw::forces`] with `scale` = [`CreepLaw::scale`]`(n)` given.
    #[inline]
    pub fn forces_scaled(&self, xi: &Creepage, n: f64, scale: f64) -> [f64; 3] {
        let f = self.linear_scaled(xi, n, scale);
        [
            f[0] + self.correction[0] * n,
            f[1] + self.correction[1] * n,
            f[2] + self.correction[2] * n,
        ]
    }

    /// Linear longitudinal/lateral creep coefficient G c^2 max(C11, C22) at load `n`, N.
    pub fn stiffness(&self, n: f64) -> f64 {
        let scale = if self.n_ref > 0.0 && n > 0.0 {
            (n / self.n_ref).cbrt()
        } else {
            1.0
        };
        let c = self.c_ref * scale;
        self.g * c * c * self.c11.max(self.c22)
    }
}

/// Results of one wheel in one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelOut {
    /// Normal load N_i, N.
    pub n: f64,
    /// Total contact force on the wheel in the frame (x, y, z), N.
    pub force: [f64; 3],
    /// Tangential creep force on the wheel in the frame, N.
    pub tangential: [f64; 3],
    /// Creep forces in the contact frame (F_x, F_y, M_z), N and N m.
    pub creep: [f64; 3],
    /// Creepages.
    pub xi: Creepage,
    /// Rolling speed used, m/s (0 where the creep forces are off).
    pub v: f64,
    /// Fade factor of the creep forces (0..1).
    pub fade: f64,
    /// Yaw moment of the normal force about the wheelset centre (de-crowning part), N m.
    pub normal_yaw_moment: f64,
    /// Normal load of each point, N: (primary, 0), or with `two_point` (tread-side candidate,
    /// flange-side candidate); they sum to `n`.
    pub point_n: [f64; NCAND],
    /// Sum over the points of `s_k t_x,k`: each point's tangential force along x times the
    /// roller radius at that point, N m (what the wheel's contacts load the roller's axis
    /// with; 0 on the rail).
    pub roller_moment: f64,
    /// Creepages of each point.
    pub point_xi: [Creepage; NCAND],
}

/// One evaluation of the right-hand side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Eval {
    pub rate: [f64; NM],
    /// Left (index 0) and right (1) wheel.
    pub wheels: [WheelOut; 2],
    /// The wheelset's constrained height (from the centred height) and roll, and their rates.
    pub z_w: f64,
    pub phi_w: f64,
    pub z_w_dot: f64,
    pub phi_w_dot: f64,
    /// The table entry used (without [`Mechanics::two_point`] its candidates are not
    /// interpolated and left at their defaults; with it, the scalars other than gap and Hertz
    /// factor of the candidates left out of the right-hand side are).
    pub entry: TableEntry,
    /// True when a normal load came out negative and was set to 0.
    pub lift: bool,
    /// Primary suspension force on the wheelset per side (left, right), N.
    pub suspension: [[f64; 3]; 2],
}

impl Eval {
    /// The six contact forces on the wheels in the frame (x along the rolling direction, y to
    /// the left, z up), N.
    pub fn contact_forces(&self) -> crate::plant::ContactForces {
        let (l, r) = (&self.wheels[0], &self.wheels[1]);
        crate::plant::ContactForces {
            vertical_left: l.force[2],
            vertical_right: r.force[2],
            lateral_left: l.force[1],
            lateral_right: r.force[1],
            longitudinal_left: l.force[0],
            longitudinal_right: r.force[0],
        }
    }
}

/// Wheel index 0 = left, 1 = right; sigma = +1, -1.
const SIDES: [(Side, f64); 2] = [(Side::Left, 1.0), (Side::Right, -1.0)];

type M3 = [[f64; 3]; 3];

#[inline]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
fn mul(m: &M3, v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// (3.25), from `(sin, cos)` of psi and phi.
#[inline]
fn a_w2i((sp, cp): (f64, f64), (sf, cf): (f64, f64)) -> M3 {
    [
        [cp, -sp, 0.0],
        [sp * cf, cp * cf, -sf],
        [sp * sf, cp * sf, cf],
    ]
}

/// A^{i2c} = A^{w2c} A^{i2w}, (3.47)-(3.50): rows are the contact axes in the frame; from
/// `(sin, cos)` of delta and beta.
#[inline]
fn a_i2c(side: Side, (sd, cd): (f64, f64), (sb, cb): (f64, f64), w2i: &M3) -> M3 {
    let w2c: M3 = match side {
        Side::Left => [
            [cb, 0.0, sb],
            [-sb * sd, cd, cb * sd],
            [-sb * cd, -sd, cb * cd],
        ],
        Side::Right => [
            [cb, 0.0, -sb],
            [-sb * sd, cd, -cb * sd],
            [sb * cd, sd, cb * cd],
        ],
    };
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, o) in row.iter_mut().enumerate() {
            // (w2c * w2i^T)[i][j] = sum_k w2c[i][k] w2i[j][k]
            *o = w2c[i][0] * w2i[j][0] + w2c[i][1] * w2i[j][1] + w2c[i][2] * w2i[j][2];
        }
    }
    out
}

/// The wheelset, half-bogie and contact of one plant.
#[derive(Debug, Clone)]
pub struct Mechanics {
    pub p: BodyParams,
    pub table: GeometryTable,
    /// Nominal roller radius s0 (infinite on the rail).
    pub s0: f64,
    /// Centred height h(0, 0) of the wheelset, m.
    pub h0: f64,
    /// Include the de-crowning component of the normal forces (4.3).
    pub decrowning: bool,
    /// Hold the half-bogie where it is (its four DOF are not integrated).
    pub clamp_bogie: bool,
    /// The creep laws of the left and right wheel (of the primary point, or with `two_point`
    /// of the tread-side candidate).
    pub laws: [CreepLaw; 2],
    /// With `two_point`, the creep laws of the other candidates (1..NCAND) of each wheel.
    pub flange_laws: [[CreepLaw; NCAND - 1]; 2],
    /// Normal loads at the start of the step (for the per-newton creep forces).
    pub n_prev: [f64; 2],
    /// Quasi-elastic two-point contact (module doc): each wheel's load split between its two
    /// candidate points by elastic compatibility; otherwise all on the primary point.
    pub two_point: bool,
    /// Contact modulus E* of the material, Pa.
    pub e_star: f64,
    /// Per wheel, the primary law's `n_ref`, a reference load and the law's
    /// [`CreepLaw::scale`] there ([`Mechanics::prepare_step`]): the step's stages reuse the
    /// cube root while law and load are these (the same bits; anything else computes it).
    pub scale_cache: [[f64; 3]; 2],
}

impl Mechanics {
    pub fn new(p: BodyParams, table: GeometryTable, mu: f64, material: &Material) -> Self {
        let s0 = table.surface().nominal_radius();
        let h0 = table.lookup(0.0, 0.0).height;
        let g = material.youngs_modulus / (2.0 * (1.0 + material.poisson_ratio));
        // Until the contact core is first evaluated: a 6 mm circle, C of a/b = 1 at nu = 0.3.
        let law = CreepLaw {
            n_ref: 0.0,
            delta_ref: 0.0,
            c_ref: 6.0e-3,
            g,
            c11: 4.12,
            c22: 3.67,
            c23: 1.47,
            c33: 1.0,
            mu,
            correction: [0.0; 3],
        };
        let w = 0.5 * (p.m_w + p.m_b) * crate::track::G;
        Mechanics {
            p,
            table,
            s0,
            h0,
            decrowning: true,
            clamp_bogie: false,
            laws: [law; 2],
            flange_laws: [[law; NCAND - 1]; 2],
            n_prev: [w; 2],
            two_point: false,
            e_star: material.contact_modulus(),
            scale_cache: [[f64::NAN; 3]; 2],
        }
    }

    /// Caches the primary laws' [`CreepLaw::scale`] at the single-point reference loads
    /// `max(n_prev, N_FLOOR)` for the stages of a step (call after setting `n_prev` and the
    /// laws; a stale cache is never used, it only costs the cube roots).
    pub fn prepare_step(&mut self) {
        for i in 0..2 {
            let nref = self.n_prev[i].max(N_FLOOR);
            let law = &self.laws[i];
            self.scale_cache[i] = [law.n_ref, nref, law.scale(nref)];
        }
    }

    /// The creep law of point `k` of wheel `i` (0 left, 1 right).
    #[inline]
    pub fn law(&self, i: usize, k: usize) -> &CreepLaw {
        if k == 0 {
            &self.laws[i]
        } else {
            &self.flange_laws[i][k - 1]
        }
    }

    /// Geometry at the thesis-frame lateral displacement `y` (left positive) and yaw `psi`.
    #[inline]
    pub fn lookup(&self, y: f64, psi: f64) -> TableEntry {
        self.table.lookup(-y, psi)
    }

    /// Height (from the centred one) and roll with their partial derivatives in (y, psi).
    /// Central differences over +-[`SLOPE_STEP`]; inside a table cell they are the bilinear
    /// slopes of the cell, taken from one lookup ([`GeometryTable::lookup_with_slopes`]).
    #[inline]
    fn constraint(&self, y: f64, psi: f64) -> (TableEntry, [f64; 2], [f64; 2], CellAt) {
        // The table's lateral coordinate is -y: d/dy = -d/dy_table. The single-point path reads
        // no candidates: they are not interpolated; the two-point path reads their gaps and
        // Hertz factors here and the other scalars of those in use from the cell (the same
        // bits for everything read).
        let (e, dh, dphi, at) = if self.two_point {
            self.table.lookup_gaps_with_slopes(-y, psi, SLOPE_STEP)
        } else {
            let (e, dh, dphi) = self.table.lookup_primary_with_slopes(-y, psi, SLOPE_STEP);
            (e, dh, dphi, CellAt::default())
        };
        (e, [-dh[0], dh[1]], [-dphi[0], dphi[1]], at)
    }

    /// The right-hand side of the mechanics (module doc).
    pub fn eval(&self, s: &[f64; NM], env: &Environment, loads: &BogieLoads) -> Eval {
        self.eval_inline(s, env, loads)
    }

    /// [`Mechanics::eval`] inlined into the caller, for the integrator's stages, which read
    /// only the rates (the compiler drops the rest of the [`Eval`]).
    #[inline(always)]
    pub(crate) fn eval_inline(&self, s: &[f64; NM], env: &Environment, loads: &BogieLoads) -> Eval {
        let p = &self.p;
        let (y, psi) = (s[YW], s[PSW]);
        let (yd, psid) = (s[YWD], s[PSWD]);
        let (mut entry, dh, dphi, at) = self.constraint(y, psi);
        let z_w = entry.height - self.h0;
        let phi = entry.roll;
        let z_w_dot = dh[0] * yd + dh[1] * psid;
        let phi_dot = dphi[0] * yd + dphi[1] * psid;
        let psi_abs_dot = psid + env.frame_yaw_rate;

        // Primary suspension, force on the wheelset at each axle box.
        let mut susp = [[0.0; 3]; 2];
        let mut susp_m = [0.0; 3];
        let mut susp_f = [0.0; 3];
        for (j, &(_, sg)) in SIDES.iter().enumerate() {
            let sb = sg * p.b;
            let dx = -sb * s[PSB] - (s[XW] - sb * psi);
            let dxd = -sb * s[PSBD] - (s[XWD] - sb * psid);
            let dy = s[YB] - y;
            let dyd = s[YBD] - yd;
            let dz = s[ZB] + sb * s[PHB] - (z_w + sb * phi);
            let dzd = s[ZBD] + sb * s[PHBD] - (z_w_dot + sb * phi_dot);
            let f = [
                p.kx * dx + p.cx * dxd,
                p.ky * dy + p.cy * dyd,
                p.kz * dz + p.cz * dzd,
            ];
            susp[j] = f;
            for k in 0..3 {
                susp_f[k] += f[k];
            }
            // r_j = (0, sigma b, 0): M = r x F
            susp_m[0] += sb * f[2];
            susp_m[2] -= sb * f[0];
        }

        // Contact geometry, frames and per-newton creep forces of each wheel's points: the
        // primary point, or with `two_point` the two candidates (module doc).
        let (trig_psi, trig_phi) = (psi.sin_cos(), phi.sin_cos());
        let w2i = a_w2i(trig_psi, trig_phi);
        let axle = [w2i[0][1], w2i[1][1], w2i[2][1]];
        let npts = if self.two_point { NCAND } else { 1 };
        let mut frames = [[[[0.0; 3]; 3]; NCAND]; 2];
        let mut u = [[[0.0; 3]; NCAND]; 2];
        let mut per_n = [[[0.0; 3]; NCAND]; 2];
        let mut fade = [0.0; 2];
        let mut speed = [0.0; 2];
        let mut xis = [[Creepage::default(); NCAND]; 2];
        let mut normals = [[[0.0; 3]; NCAND]; 2];
        // Gaps and Hertz constants E* kappa of the candidates.
        let mut gaps = [[0.0; NCAND]; 2];
        let mut hertz = [[0.0; NCAND]; 2];
        let mut single = [0.0; NCAND];
        single[0] = 1.0;
        // Each wheel's split of its load over its points at the step's start load.
        let mut split_ref = [single; 2];
        for (i, &(side, sg)) in SIDES.iter().enumerate() {
            let v = if sg > 0.0 { env.v_left } else { env.v_right };
            let f = ((v - CREEP_SPEED_MIN) / CREEP_SPEED_MIN).clamp(0.0, 1.0);
            fade[i] = f;
            let cands = match side {
                Side::Left => &mut entry.left_candidates,
                Side::Right => &mut entry.right_candidates,
            };
            for k in 0..NCAND {
                gaps[i][k] = cands[k].gap;
                hertz[i][k] = self.e_star * cands[k].hertz;
            }
            if self.two_point {
                // Points that cannot carry load below POINT_LOAD_CAP are left out (exactly, up
                // to that load): their gaps exceed the approach of the lowest point alone there.
                let mut lo = 0;
                for k in 1..NCAND {
                    if gaps[i][k] < gaps[i][lo] {
                        lo = k;
                    }
                }
                // rel >= (POINT_LOAD_CAP / hertz_lo)^(2/3), without the power: the lowest point
                // alone carries POINT_LOAD_CAP at the approach rel.
                let h_lo = hertz[i][lo];
                for k in 0..NCAND {
                    let rel = gaps[i][k] - gaps[i][lo];
                    if k != lo && (rel.is_nan() || h_lo * rel * rel.sqrt() >= POINT_LOAD_CAP) {
                        hertz[i][k] = 0.0;
                    } else {
                        cands[k].scalars = self.table.candidate_scalars(&at, side, k);
                    }
                }
            }
            if self.two_point {
                split_ref[i] = load_split(gaps[i], hertz[i], self.n_prev[i].max(N_FLOOR));
            }
            for k in 0..npts {
                if self.two_point && hertz[i][k] == 0.0 {
                    continue;
                }
                let ws: &WheelScalars = match (self.two_point, side) {
                    (true, Side::Left) => &entry.left_candidates[k].scalars,
                    (true, Side::Right) => &entry.right_candidates[k].scalars,
                    (false, Side::Left) => &entry.left,
                    (false, Side::Right) => &entry.right,
                };
                let beta = if self.s0.is_finite() { ws.beta } else { 0.0 };
                let l_i = p.b_tape + ws.wheel_lateral;
                let r = ws.rolling_radius;
                let trig = AngleTrig {
                    psi: trig_psi,
                    phi: trig_phi,
                    beta: beta.sin_cos(),
                    delta: ws.contact_angle.sin_cos(),
                };
                let a = a_i2c(side, trig.delta, trig.beta, &w2i);
                frames[i][k] = a;
                let (sbe, cbe) = trig.beta;
                // (3.29)/(3.30): left (r sin b, l, -r cos b), right (-r sin b, -l, -r cos b).
                let ubar = [sg * r * sbe, sg * l_i, -r * cbe];
                u[i][k] = mul(&w2i, &ubar);
                let mut n = a[2];
                if !self.decrowning {
                    n[0] = 0.0;
                }
                normals[i][k] = n;
                if f > 0.0 {
                    let motion = WheelsetMotion {
                        v,
                        omega_w: s[OMW],
                        y_dot: yd,
                        z_dot: z_w_dot,
                        psi,
                        psi_dot: psi_abs_dot,
                        phi,
                        phi_dot,
                    };
                    let geo = ContactKinematics {
                        delta: ws.contact_angle,
                        r,
                        s: if self.s0.is_finite() {
                            ws.roller_radius
                        } else {
                            f64::INFINITY
                        },
                        l: l_i,
                        beta,
                        r0: p.r0,
                        s0: self.s0,
                    };
                    if let Ok(xi) = creepages_in_frame(side, &motion, &geo, &trig, &u[i][k], &a) {
                        let nref = (split_ref[i][k] * self.n_prev[i]).max(N_FLOOR);
                        let law = self.law(i, k);
                        let cache = &self.scale_cache[i];
                        let scale = if k == 0 && cache[0] == law.n_ref && cache[1] == nref {
                            cache[2]
                        } else {
                            law.scale(nref)
                        };
                        let c = law.forces_scaled(&xi, nref, scale);
                        per_n[i][k] = [f * c[0] / nref, f * c[1] / nref, f * c[2] / nref];
                        xis[i][k] = xi;
                        speed[i] = v;
                    }
                }
            }
        }

        // Normal loads from the vertical and roll balance of the constrained wheelset: per
        // point and newton of its load the vertical force and roll moment, summed over the
        // points with the fractions of the wheel load they carry.
        let mut cols = [[[0.0; 2]; NCAND]; 2];
        for i in 0..2 {
            for k in 0..npts {
                let a = &frames[i][k];
                let pn = &per_n[i][k];
                let nn = &normals[i][k];
                let t = [
                    pn[0] * a[0][0] + pn[1] * a[1][0],
                    pn[0] * a[0][1] + pn[1] * a[1][1],
                    pn[0] * a[0][2] + pn[1] * a[1][2],
                ];
                let f = [nn[0] + t[0], nn[1] + t[1], nn[2] + t[2]];
                let m = cross(&u[i][k], &f);
                cols[i][k] = [f[2], m[0] + pn[2] * nn[0]];
            }
        }
        let rhs_z = -(susp_f[2] + p.m_w * env.acc_z);
        let rhs_x = -susp_m[0] - p.iy_w * s[OMW] * psi_abs_dot;
        // The first pass splits at the step's start load: the split the creep laws' reference
        // loads were taken with above.
        let mut split = split_ref;
        let mut lift = false;
        let mut loads_n = [0.0; 2];
        // Two passes with two points: the split at the step's start load, then at the loads.
        for pass in 0..npts {
            let mut col = [[0.0; 2]; 2];
            for i in 0..2 {
                col[i] = cols[i][0];
                if split[i][0] != 1.0 {
                    col[i] = [0.0; 2];
                    for k in 0..npts {
                        if split[i][k] > 0.0 {
                            col[i][0] += split[i][k] * cols[i][k][0];
                            col[i][1] += split[i][k] * cols[i][k][1];
                        }
                    }
                }
            }
            let det = col[0][0] * col[1][1] - col[1][0] * col[0][1];
            let mut nl = (rhs_z * col[1][1] - col[1][0] * rhs_x) / det;
            let mut nr = (col[0][0] * rhs_x - col[0][1] * rhs_z) / det;
            lift = false;
            if !(nl.is_finite() && nr.is_finite()) {
                nl = 0.0;
                nr = 0.0;
                lift = true;
            } else if nl < 0.0 {
                nl = 0.0;
                nr = (rhs_z / col[1][0]).max(0.0);
                lift = true;
            } else if nr < 0.0 {
                nr = 0.0;
                nl = (rhs_z / col[0][0]).max(0.0);
                lift = true;
            }
            loads_n = [nl, nr];
            if pass + 1 < npts {
                let before = split;
                for i in 0..2 {
                    split[i] = load_split(gaps[i], hertz[i], loads_n[i].max(N_FLOOR));
                }
                // An unchanged split gives the same loads again: the passes left would repeat
                // this one to the bit.
                if split == before {
                    break;
                }
            }
        }

        // Forces and moments of the contacts on the wheelset.
        let mut wheels = [WheelOut::default(); 2];
        let mut cf = [0.0; 3];
        let mut cm = [0.0; 3];
        let mut axle_moment = 0.0;
        for i in 0..2 {
            let mut out = WheelOut {
                v: speed[i],
                fade: fade[i],
                ..WheelOut::default()
            };
            let mut first = true;
            for k in 0..npts {
                let n = split[i][k] * loads_n[i];
                out.point_n[k] = n;
                out.point_xi[k] = xis[i][k];
                if split[i][k] <= 0.0 {
                    continue;
                }
                let a = &frames[i][k];
                let nn = &normals[i][k];
                let pn = &per_n[i][k];
                let c = [pn[0] * n, pn[1] * n, pn[2] * n];
                let t = [
                    c[0] * a[0][0] + c[1] * a[1][0],
                    c[0] * a[0][1] + c[1] * a[1][1],
                    c[0] * a[0][2] + c[1] * a[1][2],
                ];
                let nf = [n * nn[0], n * nn[1], n * nn[2]];
                let f = [nf[0] + t[0], nf[1] + t[1], nf[2] + t[2]];
                let spin = [c[2] * nn[0], c[2] * nn[1], c[2] * nn[2]];
                if self.s0.is_finite() {
                    let ws = match (self.two_point, i) {
                        (true, 0) => &entry.left_candidates[k].scalars,
                        (true, _) => &entry.right_candidates[k].scalars,
                        (false, 0) => &entry.left,
                        (false, _) => &entry.right,
                    };
                    out.roller_moment += ws.roller_radius * t[0];
                }
                let mt = cross(&u[i][k], &t);
                let mn = cross(&u[i][k], &nf);
                for q in 0..3 {
                    cf[q] += f[q];
                    cm[q] += mt[q] + mn[q] + spin[q];
                }
                // Spin about the axle: tangential forces and spin moment only (the normal of a
                // surface of revolution meets its axis).
                axle_moment += (mt[0] + spin[0]) * axle[0]
                    + (mt[1] + spin[1]) * axle[1]
                    + (mt[2] + spin[2]) * axle[2];
                if first {
                    out.force = f;
                    out.tangential = t;
                    out.creep = c;
                    out.normal_yaw_moment = mn[2];
                    out.xi = xis[i][k];
                    first = false;
                } else {
                    for q in 0..3 {
                        out.force[q] += f[q];
                        out.tangential[q] += t[q];
                        out.creep[q] += c[q];
                    }
                    out.normal_yaw_moment += mn[2];
                    if split[i][k] > 0.5 {
                        out.xi = xis[i][k];
                    }
                }
            }
            out.n = loads_n[i];
            wheels[i] = out;
        }
        let mut rate = [0.0; NM];
        rate[XW] = s[XWD];
        rate[YW] = yd;
        rate[PSW] = psid;
        rate[XWD] = (cf[0] + susp_f[0]) / p.m_w;
        rate[YWD] = (cf[1] + susp_f[1] + p.m_w * env.acc_y) / p.m_w;
        rate[PSWD] = (cm[2] + susp_m[2] - p.iy_w * s[OMW] * phi_dot) / p.iz_w - env.frame_yaw_acc;
        rate[OMW] = axle_moment / p.iy_w;
        if !self.clamp_bogie {
            rate[ZB] = s[ZBD];
            rate[YB] = s[YBD];
            rate[PSB] = s[PSBD];
            rate[PHB] = s[PHBD];
            let mut roll = loads.roll - p.b * loads.down_left + p.b * loads.down_right;
            let mut yaw = loads.yaw;
            for (j, &(_, sg)) in SIDES.iter().enumerate() {
                roll -= sg * p.b * susp[j][2];
                yaw += sg * p.b * susp[j][0];
            }
            rate[ZBD] =
                (-susp_f[2] - loads.down_left - loads.down_right + p.m_b * env.acc_z) / p.m_b;
            rate[YBD] = (-susp_f[1] + loads.lateral + p.m_b * env.acc_y) / p.m_b;
            rate[PSBD] = yaw / p.iz_b - env.frame_yaw_acc;
            rate[PHBD] = roll / p.ix_b;
        }
        Eval {
            rate,
            wheels,
            z_w,
            phi_w: phi,
            z_w_dot,
            phi_w_dot: phi_dot,
            entry,
            lift,
            suspension: susp,
        }
    }

    /// Fastest creep-damping rate at the loads and speeds of `e`, 1/s: for each wheel
    /// f_i / V_i (1/m + l^2/I_z + r^2/I_y + s^2/J_roller), f_i the linear creep coefficient.
    pub fn creep_rate(&self, e: &Eval, roller_inertia: f64) -> f64 {
        let p = &self.p;
        let mut rate = 0.0;
        for i in 0..2 {
            let w = &e.wheels[i];
            if w.fade <= 0.0 || w.v <= 0.0 {
                continue;
            }
            let f = if self.two_point {
                let mut f = 0.0;
                for k in 0..NCAND {
                    if w.point_n[k] > 0.0 {
                        f += self.law(i, k).stiffness(w.point_n[k]);
                    }
                }
                f * w.fade
            } else {
                self.laws[i].stiffness(w.n) * w.fade
            };
            let r2 = p.r0 * p.r0;
            let l2 = p.b_tape * p.b_tape;
            let s2 = if self.s0.is_finite() {
                self.s0 * self.s0
            } else {
                0.0
            };
            rate += f / w.v * (1.0 / p.m_w + l2 / p.iz_w + r2 / p.iy_w + s2 / roller_inertia);
        }
        rate
    }
}

/// Fractions of a wheel's normal load `n` (N) carried by its candidate points of gaps `gaps`
/// (m, from the wheelset's rigid position) and Hertz constants `hertz` (E* kappa, N/m^1.5): by
/// elastic compatibility each carries `N_k = hertz_k (delta - g_k)_+^(3/2)`, the common
/// approach delta such that they sum to `n` (Newton from above on the convex, increasing sum:
/// monotone convergence). Points whose gaps exceed the approach of the lowest one alone carry
/// exactly nothing (fractions exactly 1 and 0). Allocation-free.
// Negated comparisons on purpose: they reject NaN along with out-of-range values.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn load_split<const K: usize>(gaps: [f64; K], hertz: [f64; K], n: f64) -> [f64; K] {
    let mut p = 0;
    for k in 1..K {
        if gaps[k] < gaps[p] {
            p = k;
        }
    }
    let mut only = [0.0; K];
    only[p] = 1.0;
    let hp = hertz[p];
    if !(n > 0.0 && hp > 0.0) {
        return only;
    }
    // Gaps relative to the lowest point; a point is reached when its gap is below the approach
    // d1 = (n / hp)^(2/3) of the lowest point alone, i.e. when hp g^(3/2) < n (no power
    // evaluated unless one is).
    let mut g = [0.0; K];
    let mut others = false;
    for k in 0..K {
        g[k] = gaps[k] - gaps[p];
        if k != p && hp * g[k] * g[k].sqrt() < n && hertz[k] > 0.0 {
            others = true;
        } else if k != p {
            g[k] = f64::INFINITY;
        }
    }
    if !others {
        return only;
    }
    let mut d = (n / hp).powf(2.0 / 3.0);
    for _ in 0..60 {
        let (mut f, mut df) = (-n, 0.0);
        for k in 0..K {
            let e = d - g[k];
            if e > 0.0 {
                let r = e.sqrt();
                f += hertz[k] * e * r;
                df += 1.5 * hertz[k] * r;
            }
        }
        let step = f / df;
        d -= step;
        if !(step.abs() > 1e-13 * d) {
            break;
        }
    }
    let mut loads = [0.0; K];
    let mut sum = 0.0;
    for k in 0..K {
        let e = d - g[k];
        if e > 0.0 {
            loads[k] = hertz[k] * e * e.sqrt();
            sum += loads[k];
        }
    }
    let mut out = [0.0; K];
    for k in 0..K {
        out[k] = loads[k] / sum;
    }
    out
}

/// Options of the contact core and its schedule, one set for the rig plant
/// ([`crate::rig::RigOptions`]) and the track plant ([`crate::track_plant::TrackOptions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoreOptions {
    /// Steps between evaluations of the contact core (1: every step).
    pub contact_interval: u32,
    /// Grid of the geometry table.
    pub grid: TableGrid,
    /// Normal model; `None`: the rig file's.
    pub normal_model: Option<NormalModel>,
    /// Patch discretisation in the contact core (default [`Discretisation::RealTime`]: KP/EKP
    /// on 25 x 20 elements, its error against 50 x 50 stated in `contact::normal`'s test
    /// `realtime_discretisation_error_against_50x50`; the Hertzian ellipse on 20 x 30
    /// elements, `contact::hertz`'s test `realtime_grid_fastsim_error`).
    pub discretisation: Discretisation,
    /// The contact core's sections by `ContactGeometry::sections_at` at every evaluation (the
    /// earlier path: 70-100 us per wheel, closer to the exact geometry between the table's
    /// nodes) instead of the precomputed sections table (default, 0.3 us; its interpolation
    /// error is stated in `geometry`'s test `sections_table_interpolation_error_off_nodes`).
    /// For studies near a stability limit, where the difference can decide (BENCHMARKS.md).
    pub exact_sections: bool,
    /// Warm start of the KP/EKP search for the approach (default on): each contact point's
    /// search continues from its previous evaluation's approach and load
    /// (`contact::normal::continue_penetration`: 3.0 force evaluations per solve against the
    /// cold search's 5.1 on a plant run near the centre, BENCHMARKS.md) and falls back to the
    /// cold search where that does not converge. Off: every evaluation searches from the
    /// Hertzian guess for the smallest root. The two agree to the search's force tolerance
    /// except where the force has two roots: the warm start then follows the one the contact
    /// was on.
    pub warm_start: bool,
    /// Quasi-elastic multi-point contact (default on): each wheel's load split between its
    /// candidate points by elastic compatibility (`rig::mechanics` module doc; `geometry`
    /// module doc, "Candidate points"); off: all on the rigid contact point, which jumps near
    /// the flange root (the wheelset then chatters in flange contact).
    pub two_point: bool,
}

impl Default for CoreOptions {
    fn default() -> Self {
        CoreOptions {
            contact_interval: 10,
            grid: TableGrid::default(),
            normal_model: None,
            discretisation: Discretisation::RealTime,
            exact_sections: false,
            warm_start: true,
            two_point: true,
        }
    }
}

impl CoreOptions {
    /// The contact core of `rig` on `table` (built for the plant's surface) with these options,
    /// and the plant's mechanics on the same table; a zero `contact_interval` is refused.
    pub fn build(
        &self,
        rig: &LoadedRig,
        p: BodyParams,
        table: GeometryTable,
    ) -> Result<(ContactCore, Mechanics), RigPlantError> {
        if self.contact_interval == 0 {
            return Err(RigPlantError::Parameter {
                name: "contact_interval",
                value: 0.0,
                expected: ">= 1",
            });
        }
        if self.discretisation.resolution().elastic {
            // the EKP's elastic refinement allocates: not inside a tick
            return Err(RigPlantError::Discretisation(self.discretisation));
        }
        let material = crate::setup::material(rig);
        let mu = rig.config.contact.friction_coefficient;
        let model = self
            .normal_model
            .unwrap_or_else(|| crate::setup::normal_model(rig));
        let geometry = crate::setup::contact_geometry(rig)?;
        let mut core =
            ContactCore::new_with(&geometry, &table, material, model, mu, self.two_point);
        core.discretisation = self.discretisation;
        core.exact_sections = self.exact_sections;
        core.warm_start = self.warm_start;
        let mut mech = Mechanics::new(p, table, mu, &material);
        mech.two_point = self.two_point;
        Ok((core, mech))
    }
}

/// Buffers and settings of the contact core evaluation (allocated once).
#[derive(Clone)]
pub struct ContactCore {
    pub material: Material,
    pub model: NormalModel,
    pub mu: f64,
    /// Patch discretisation ([`Discretisation::RealTime`] in the plants by default).
    pub discretisation: Discretisation,
    /// The primary point's sections at the table's nodes, shared by the clones of a plant.
    pub sections_table: Arc<SectionsTable>,
    /// Compute each evaluation's sections with [`ContactGeometry::sections_at`] on the table's
    /// interpolated scalars (70-100 us per wheel, closer to the exact geometry off the nodes)
    /// instead of blending them from `sections_table`; needs `geometry`.
    pub exact_sections: bool,
    /// Start each point's search for the approach from its previous evaluation
    /// (`CoreOptions::warm_start`).
    pub warm_start: bool,
    /// The geometry the tables were built with (for `exact_sections`).
    pub geometry: Option<Arc<ContactGeometry>>,
    pub sections: Box<LocalSections>,
    pub patches: Box<[Patch; MAX_PATCHES]>,
}

impl ContactCore {
    /// The core on the sections of `table`'s nodes (built here, `geometry` must be the one the
    /// table was built with: about 0.2 ms per node; 10.3 kB per node on rollers, 7.7 kB on
    /// rail: 37.4 MB for the default grid on 1 m rollers, 3625 nodes with the table's
    /// subdivided cells).
    pub fn new(
        geometry: &ContactGeometry,
        table: &GeometryTable,
        material: Material,
        model: NormalModel,
        mu: f64,
    ) -> Self {
        Self::new_with(geometry, table, material, model, mu, false)
    }

    /// As [`ContactCore::new`]; with `two_point` on the sections of the [`NCAND`] candidate
    /// points of each wheel and the lateral ranges of their regions (for
    /// [`Mechanics::two_point`]; 31.0 kB per node on rollers, 23.3 kB on rail: 112 MB on 1 m
    /// rollers, 98 MB on rail for the default grid, and three times the build time).
    pub fn new_with(
        geometry: &ContactGeometry,
        table: &GeometryTable,
        material: Material,
        model: NormalModel,
        mu: f64,
        two_point: bool,
    ) -> Self {
        let mut core = Self::with_sections(
            Arc::new(SectionsTable::build_with(geometry, table, two_point)),
            material,
            model,
            mu,
        );
        core.geometry = Some(Arc::new(geometry.clone()));
        core
    }

    /// The core on an already built sections table (of the plant's geometry table).
    pub fn with_sections(
        sections_table: Arc<SectionsTable>,
        material: Material,
        model: NormalModel,
        mu: f64,
    ) -> Self {
        // Parse the Kalker table and ask the processor for AVX2 now, not in the real-time step.
        let _ = KalkerTable::get();
        let _ = crate::isa::has_avx2();
        let sections = Box::new(LocalSections {
            y0: [0.0; crate::contact::SECTION_SAMPLES],
            z_wheel: [0.0; crate::contact::SECTION_SAMPLES],
            z_rail: [0.0; crate::contact::SECTION_SAMPLES],
            r_wheel: [1.0; crate::contact::SECTION_SAMPLES],
            r_roller: [1.0; crate::contact::SECTION_SAMPLES],
            psi: 0.0,
            contact_angle: 0.0,
            surface: Surface::Rail,
        });
        ContactCore {
            material,
            model,
            mu,
            discretisation: Discretisation::RealTime,
            sections_table,
            exact_sections: false,
            warm_start: true,
            geometry: None,
            sections,
            patches: Box::new(std::array::from_fn(|_| Patch::empty())),
        }
    }

    /// The contact core's schedule, one for the rig and the track plant: at every
    /// `interval`-th step (`tick`) the core is evaluated at the step's start `e`; a failure is
    /// counted in `faults` and the previous laws are kept. Returns whether it ran (the caller
    /// then evaluates the step's start again with the new laws).
    #[allow(clippy::too_many_arguments)]
    pub fn refresh(
        &mut self,
        tick: u64,
        interval: u32,
        mech: &mut Mechanics,
        y: f64,
        psi: f64,
        e: &Eval,
        faults: &mut u64,
    ) -> bool {
        if !tick.is_multiple_of(u64::from(interval)) {
            return false;
        }
        if self.update(mech, y, psi, e).is_err() {
            *faults += 1;
        }
        mech.n_prev = [e.wheels[0].n, e.wheels[1].n];
        true
    }

    /// Evaluates the contact core for both wheels at the state of `e` (normal loads, creepages,
    /// geometry) and writes the new creep laws into `mech.laws`. Allocation-free. On an error the
    /// wheel's previous law is kept and the error returned (after the other wheel is done).
    pub fn update(
        &mut self,
        mech: &mut Mechanics,
        y: f64,
        psi: f64,
        e: &Eval,
    ) -> Result<(), CoreError> {
        let mut result = Ok(());
        for (i, &(side, _)) in SIDES.iter().enumerate() {
            if let Err(err) = self.update_wheel(mech, i, side, y, psi, e) {
                result = Err(err);
            }
        }
        result
    }

    fn update_wheel(
        &mut self,
        mech: &mut Mechanics,
        i: usize,
        side: Side,
        y: f64,
        psi: f64,
        e: &Eval,
    ) -> Result<(), CoreError> {
        let w = &e.wheels[i];
        if w.n <= 0.0 {
            return Ok(());
        }
        if !mech.two_point {
            self.fill_sections(mech, side, y, psi, e, None);
            if let Some(law) = self.point_law(&mech.laws[i], w.n, &w.xi, w, side)? {
                mech.laws[i] = law;
            }
            return Ok(());
        }
        // A candidate's contact core only where it carries load.
        let mut result = Ok(());
        for k in 0..NCAND {
            let n = w.point_n[k];
            if n.is_nan() || n <= POINT_CORE_MIN_LOAD {
                continue;
            }
            self.fill_sections(mech, side, y, psi, e, Some(k));
            match self.point_law(mech.law(i, k), n, &w.point_xi[k], w, side) {
                Ok(Some(law)) => {
                    if k == 0 {
                        mech.laws[i] = law;
                    } else {
                        mech.flange_laws[i][k - 1] = law;
                    }
                }
                Ok(None) => {}
                Err(err) => result = Err(err),
            }
        }
        result
    }

    /// The sections of `side`'s primary point (`candidate` None) or of a candidate into
    /// `self.sections`; a candidate's kept to its region of the profile for KP and EKP
    /// ([`keep_to_region`]; Hertz reads only the curvatures about the point, and its secant
    /// needs the full window).
    fn fill_sections(
        &mut self,
        mech: &Mechanics,
        side: Side,
        y: f64,
        psi: f64,
        e: &Eval,
        candidate: Option<usize>,
    ) {
        let ws = match side {
            Side::Left => &e.entry.left,
            Side::Right => &e.entry.right,
        };
        let point = |ws: &WheelScalars, gap: f64| ws.point(mech.p.b_tape + ws.wheel_lateral, gap);
        let region = match (&self.geometry, self.exact_sections, candidate) {
            (Some(geometry), true, None) => {
                *self.sections = geometry.sections_at(
                    side,
                    &point(ws, 0.0),
                    None,
                    -y,
                    e.entry.roll,
                    e.entry.height,
                    psi,
                    mech.table.surface(),
                );
                None
            }
            (Some(geometry), true, Some(k)) => {
                let full = mech.table.lookup(-y, psi);
                let c = match side {
                    Side::Left => &full.left_candidates[k],
                    Side::Right => &full.right_candidates[k],
                };
                let (sections, region) = geometry.candidate_sections_at(
                    side,
                    &point(&c.scalars, c.gap),
                    k,
                    -y,
                    e.entry.roll,
                    e.entry.height,
                    psi,
                    mech.table.surface(),
                );
                *self.sections = sections;
                Some(region)
            }
            // The table's lateral coordinate is -y (towards the right rail).
            (_, _, None) => {
                self.sections_table
                    .lookup_into(side, -y, psi, &mut self.sections);
                None
            }
            (_, _, Some(k)) => Some(self.sections_table.lookup_candidate_into(
                side,
                k,
                -y,
                psi,
                &mut self.sections,
            )),
        };
        if let Some(region) = region
            && self.model != NormalModel::Hertz
        {
            keep_to_region(&mut self.sections, region);
        }
    }

    /// The creep law from the normal problem on `self.sections` at load `n` and FASTSIM at the
    /// creepages `xi` (`None` when there is no patch; `base` gives the law's other fields).
    fn point_law(
        &mut self,
        base: &CreepLaw,
        n: f64,
        xi: &Creepage,
        w: &WheelOut,
        side: Side,
    ) -> Result<Option<CreepLaw>, CoreError> {
        // the search for the approach continues from the previous evaluation of this point
        let warm =
            (self.warm_start && base.n_ref > 0.0 && base.delta_ref > 0.0).then_some(WarmStart {
                penetration: base.delta_ref,
                normal_force: base.n_ref,
            });
        let k = solve_normal_with(
            self.model,
            &self.sections,
            n,
            &self.material,
            self.discretisation,
            warm,
            &mut self.patches,
        )?;
        let params = FastsimParams {
            young: self.material.youngs_modulus,
            poisson: self.material.poisson_ratio,
            mu: self.mu,
            speed: w.v.max(CREEP_SPEED_MIN),
        };
        // Patch frames have y outwards: -y of the thesis frame on the right wheel.
        let mirror = match side {
            Side::Right => -1.0,
            Side::Left => 1.0,
        };
        let local = Creepage {
            xi_x: xi.xi_x,
            xi_y: mirror * xi.xi_y,
            xi_z: mirror * xi.xi_z,
        };
        let (mut fx, mut fy, mut mz) = (0.0, 0.0, 0.0);
        let mut main = 0;
        for j in 0..k {
            if self.patches[j].normal_force > self.patches[main].normal_force {
                main = j;
            }
            let t = fastsim(&self.patches[j], &local, &params, None)?;
            fx += t.fx;
            fy += mirror * t.fy;
            mz += mirror * t.mz;
        }
        if k == 0 {
            return Ok(None);
        }
        let pm = &self.patches[main];
        let coef = KalkerTable::get()?.lookup(pm.a / pm.b, self.material.poisson_ratio)?;
        let mut law = *base;
        law.n_ref = n;
        law.delta_ref = pm.penetration;
        law.c_ref = (pm.a * pm.b).sqrt();
        law.c11 = coef.c11;
        law.c22 = coef.c22;
        law.c23 = coef.c23;
        law.c33 = coef.c33;
        law.correction = [0.0; 3];
        if w.fade > 0.0 {
            let lin = law.linear(xi, n);
            law.correction = [(fx - lin[0]) / n, (fy - lin[1]) / n, (mz - lin[2]) / n];
        }
        Ok(Some(law))
    }
}

/// Wheel load (N) up to which a candidate's exclusion from the right-hand side is exact: one
/// whose gap exceeds the approach of the wheel's lowest point alone at this load carries
/// nothing below it (10 times the static wheel load of the shipped rig).
const POINT_LOAD_CAP: f64 = 1.0e6;

/// Least load (N) of a candidate point for its contact core to run.
const POINT_CORE_MIN_LOAD: f64 = 1.0;

impl Mechanics {
    /// One plant step `dt` from `s` in `n` RK4 substeps of the rates `f`; the half-bogie is
    /// held where it was when [`Mechanics::clamp_bogie`] is set. The rig and the track plant
    /// step through this, each with its own rates and substep count, on a state whose first
    /// [`NM`] entries are the mechanics' (the rig plant's goes on with its actuators).
    pub fn advance<const N: usize>(
        &self,
        s: &[f64; N],
        dt: f64,
        n: u32,
        mut f: impl FnMut(&[f64; N]) -> [f64; N],
    ) -> [f64; N] {
        const { assert!(N >= NM) };
        let h = dt / f64::from(n.max(1));
        let mut x = *s;
        for _ in 0..n.max(1) {
            x = rk4(&x, h, &mut f);
        }
        if self.clamp_bogie {
            for k in [ZB, YB, PSB, PHB] {
                x[k] = s[k];
            }
        }
        x
    }
}

/// One classical RK4 step `h` of `x' = f(x)` on a fixed-size state.
#[inline]
pub fn rk4<const N: usize>(
    x: &[f64; N],
    h: f64,
    mut f: impl FnMut(&[f64; N]) -> [f64; N],
) -> [f64; N] {
    let k1 = f(x);
    let mut t = [0.0; N];
    for i in 0..N {
        t[i] = x[i] + 0.5 * h * k1[i];
    }
    let k2 = f(&t);
    for i in 0..N {
        t[i] = x[i] + 0.5 * h * k2[i];
    }
    let k3 = f(&t);
    for i in 0..N {
        t[i] = x[i] + h * k3[i];
    }
    let k4 = f(&t);
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::load_split;

    /// E* kappa of a typical tread (1e11 N/m^1.5: 110 kN at an approach of about 0.05 mm).
    const H: f64 = 1.0e11;

    #[test]
    fn load_split_single_point_limit_is_exact() {
        // The other point's gap beyond the approach of the primary alone: nothing on it.
        let d1 = (110e3 / H).powf(2.0 / 3.0);
        for g in [d1 * 1.0001, 1e-3, 1.0] {
            assert_eq!(load_split([0.0, g], [H, 0.5 * H], 110e3), [1.0, 0.0]);
            assert_eq!(load_split([g, 0.0], [0.5 * H, H], 110e3), [0.0, 1.0]);
        }
    }

    #[test]
    fn load_split_rigid_two_point_contact_loads_both_by_hertz() {
        // Both touch (g = 0): N_k ~ kappa_k, the common approach carries the sum.
        let w = load_split([0.0, 0.0], [H, 3.0 * H], 100e3);
        assert!(
            (w[0] - 0.25).abs() < 1e-12 && (w[1] - 0.75).abs() < 1e-12,
            "{w:?}"
        );
        // A small gap: both loaded, the nearer more, compatibility holds.
        let (g, n) = (1e-5, 100e3);
        let w = load_split([0.0, g], [H, H], n);
        assert!(w[0] > w[1] && w[1] > 0.0, "{w:?}");
        let d0 = (w[0] * n / H).powf(2.0 / 3.0);
        let d1 = (w[1] * n / H).powf(2.0 / 3.0);
        assert!(
            (d0 - (d1 + g)).abs() < 1e-12,
            "approaches {d0} and {d1} + {g}"
        );
        assert!((w[0] + w[1] - 1.0).abs() < 1e-15);
    }

    /// The secondary's share grows continuously as its gap closes: steps of 0.01 um in the gap
    /// change the fractions by less than 1e-3.
    #[test]
    fn load_split_is_continuous_in_the_gap() {
        let n = 110e3;
        let mut prev = load_split([0.0, 2e-4], [H, 2.0 * H], n);
        for i in (0..=20_000).rev() {
            let g = 1e-8 * i as f64;
            let w = load_split([0.0, g], [H, 2.0 * H], n);
            assert!(
                (w[1] - prev[1]).abs() < 1e-3,
                "gap {g}: {w:?} after {prev:?}"
            );
            assert!(w[1] >= prev[1]);
            prev = w;
        }
        // Mirror: swapping the points swaps the fractions.
        let a = load_split([0.0, 3e-5], [H, 2.0 * H], n);
        let b = load_split([3e-5, 0.0], [2.0 * H, H], n);
        assert_eq!(a, [b[1], b[0]]);
    }
}
