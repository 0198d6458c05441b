//! The normal contact problem (Hertz, KP, EKP) and the types the contact core passes between
//! its stages:
//!
//! ```text
//! geometry ──LocalSections──> hertz | kp | ekp ──Patch──> fastsim (with creepages from kinematics)
//! ```
//!
//! Frames: the contact frame O x y z of section 3.4.2: x along the rolling direction, z normal to
//! the contacting surfaces (into the wheel... see [`LocalSections`]), y completing it, in the
//! common tangent plane. Wheel-rail is the limit of wheel-roller with s0 -> infinity and beta = 0
//! (section 3.5.2): one code path, parameterised by [`Surface`].

pub mod case;
mod case_input;
pub mod ekp;
pub mod halfspace;
pub mod hertz;
pub mod kp;
pub mod normal;
mod patch;

pub use normal::{ContactError, MAX_PATCHES, Material, NormalModel, solve_normal};
pub(crate) use patch::ELEMENT_CENTRES;
pub use patch::{ELEMENTS, Patch, PatchError, STRIPS};

/// What the wheel runs on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// Track: the rail's rolling section is a straight line (s0 -> infinity, beta = 0).
    Rail,
    /// A roller of nominal radius `radius` (s0, m); its rolling section is a circle.
    Roller { radius: f64 },
}

impl Surface {
    /// Nominal radius s0 of the rolling surface, m (infinite for the rail).
    pub fn nominal_radius(&self) -> f64 {
        match *self {
            Surface::Rail => f64::INFINITY,
            Surface::Roller { radius } => radius,
        }
    }
}

/// Number of samples of a lateral section handed from the geometry to the normal problem.
pub const SECTION_SAMPLES: usize = 161;

/// Undeformed lateral sections of wheel and rail/roller around one geometric point of contact O,
/// expressed in the contact frame at zero yaw, O x0 y0 z0 (section 3.4.2): the output of the
/// geometry stage and the input of the normal problem.
///
/// `y0[k]` is the lateral coordinate in the common tangent plane (m, increasing, with
/// `y0 = 0` at O). `z_wheel[k]` and `z_rail[k]` are the signed distances (m, both 0 at O) of the
/// wheel and rail/roller surfaces from the common tangent plane, measured along the common
/// normal away from the other body, so that the separation of (3.1)/(3.2) is
/// `f = z_wheel + z_rail` (minimum 0 at O). One of them is negative where its surface is concave
/// (a hollow wheel tread, a conformal contact); only their sum is >= 0.
/// `r_wheel[k]` is the radius R_cw of the wheel's rolling section (3.4) on that line, the
/// section by the contact frame's xz plane: r / cos(delta) for rolling radius r and contact angle
/// delta; `r_roller[k]` the roller's R_cr of (3.6)-(3.9) likewise, `f64::INFINITY` on the rail.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalSections {
    pub y0: [f64; SECTION_SAMPLES],
    pub z_wheel: [f64; SECTION_SAMPLES],
    pub z_rail: [f64; SECTION_SAMPLES],
    pub r_wheel: [f64; SECTION_SAMPLES],
    pub r_roller: [f64; SECTION_SAMPLES],
    /// Yaw angle psi of the wheelset relative to the rail/roller at this contact, rad.
    pub psi: f64,
    /// Contact angle delta at O, rad (positive when the normal leans towards the flange side).
    pub contact_angle: f64,
    /// What the wheel runs on.
    pub surface: Surface,
}
