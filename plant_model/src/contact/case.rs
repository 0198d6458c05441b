//! One contact case through the whole contact core: geometry -> normal problem -> creepages ->
//! FASTSIM, for `rig contact` and for checks of the core against reference solutions.
//!
//! Frames of the report: forces and creepages in the thesis contact frame of the wheel (x along
//! the rolling direction, y towards the left rail, z normal), the convention of Table 3.3;
//! `dy_mm` positive towards the right rail as on the command line. Patch centres are in the
//! patch's own frame (x rolling, y outwards from the track centre, origin at the geometric
//! contact point).

use super::normal::{Discretisation, solve_normal_with};
use super::{ContactError, LocalSections, MAX_PATCHES, Material, NormalModel, Patch, Surface};
use crate::fastsim::{FastsimError, FastsimParams, fastsim};
use crate::geometry::{ContactGeometry, GeometryError, Roll, Side, WheelsetContact};
use crate::kinematics::{ContactKinematics, Creepage, KinematicsError, WheelsetMotion, creepages};
use rig_config::{Diagnostics, LoadedRig};
use serde::Serialize;
use thiserror::Error;

pub use super::case_input::{CaseInput, DEFAULT_SPEED_KMH, FieldProblem, SurfaceChoice};

/// Why a case could not be evaluated.
#[derive(Debug, Error)]
pub enum CaseError {
    #[error("geometry: {0}")]
    Geometry(#[from] GeometryError),
    #[error("normal problem: {0}")]
    Normal(#[from] ContactError),
    #[error("creepages: {0}")]
    Kinematics(#[from] KinematicsError),
    #[error("tangential problem: {0}")]
    Tangential(#[from] FastsimError),
}

/// Two contact points of one wheel whose contact angles differ by less than this (rad) share one
/// tangent plane and one window of lateral sections (cos 0.1 = 0.995).
pub const SHARED_PLANE_ANGLE: f64 = 0.1;

/// What the contact core needs of a rig, built once.
pub struct ContactContext {
    pub geometry: ContactGeometry,
    pub material: Material,
    pub mu: f64,
    pub model: NormalModel,
    /// Discretisation of the KP-family patches (default [`Discretisation::Analysis`]: the EKP
    /// with its elastic refinement; [`Discretisation::Full`] is the EKP as the thesis).
    pub discretisation: Discretisation,
    /// Nominal wheel and roller radii r0, s0, m.
    pub r0: f64,
    pub s0: f64,
}

/// One patch of the report (mm, MPa, kN).
#[derive(Debug, Clone, Serialize)]
pub struct PatchReport {
    pub area_mm2: f64,
    pub p_max_mpa: f64,
    /// Centroid (x, y) in the patch frame, mm.
    pub centre_mm: [f64; 2],
    /// Longest strip (extent along x), mm.
    pub length_mm: f64,
    /// Extent across the strips, mm.
    pub width_mm: f64,
    pub normal_force_kn: f64,
    /// Contact angle of the geometric point this patch belongs to, rad.
    pub contact_angle_rad: f64,
}

/// One geometric contact point of the wheel (mm, rad).
#[derive(Debug, Clone, Serialize)]
pub struct PointReport {
    pub contact_angle_rad: f64,
    pub rolling_radius_m: f64,
    /// On the wheel from the tape circle, outwards positive, mm.
    pub wheel_lateral_mm: f64,
    /// On the rail/roller from its top, outwards positive, mm.
    pub rail_lateral_mm: f64,
    /// Rigid separation at this point when the wheelset touches, um.
    pub gap_um: f64,
}

/// Result of one case.
#[derive(Debug, Clone, Serialize)]
pub struct ContactReport {
    pub side: &'static str,
    pub dy_mm: f64,
    pub yaw_mrad: f64,
    pub fn_kn: f64,
    pub roll_mrad: f64,
    pub surface: &'static str,
    /// Roller radius s0 (nominal), m; null on the rail.
    pub roller_radius_m: Option<f64>,
    pub model: &'static str,
    pub mu: f64,
    pub speed_kmh: f64,
    pub n_points: usize,
    /// The geometric contact points, lowest first.
    pub points: Vec<PointReport>,
    pub n_patches: usize,
    pub area_mm2: f64,
    pub p_max_mpa: f64,
    /// Of the primary (lowest) contact point.
    pub contact_angle_rad: f64,
    pub rolling_radius_m: f64,
    /// Roller radius at the contact, m; null on the rail.
    pub roller_radius_at_contact_m: Option<f64>,
    /// Lateral contact position on the wheel from the tape circle, outwards positive, mm.
    pub wheel_lateral_mm: f64,
    pub xi_x: f64,
    pub xi_y: f64,
    pub phi_per_m: f64,
    /// The creepages were given, not computed from the kinematics.
    pub creepages_given: bool,
    pub fx_n: f64,
    pub fy_n: f64,
    pub mz_nm: f64,
    pub slip_fraction: f64,
    pub friction_power_w: f64,
    pub patches: Vec<PatchReport>,
    /// The discretised patches (for drawing), not serialised.
    #[serde(skip)]
    pub patch_data: Vec<Patch>,
}

impl ContactReport {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }

    pub fn to_text(&self) -> String {
        let mut s = format!(
            "{} wheel on {}{} at dy {} mm, yaw {} mrad, roll {:.3} mrad, N {} kN ({} model, mu {})\n",
            self.side,
            self.surface,
            self.roller_radius_m
                .map_or(String::new(), |r| format!(" (s0 {r} m)")),
            self.dy_mm,
            self.yaw_mrad,
            self.roll_mrad,
            self.fn_kn,
            self.model,
            self.mu
        );
        s += &format!(
            "  contact angle {:.4} rad, rolling radius {:.5} m, {} point(s), {} patch(es)\n",
            self.contact_angle_rad, self.rolling_radius_m, self.n_points, self.n_patches
        );
        s += &format!(
            "  area {:.2} mm^2, p_max {:.1} MPa\n",
            self.area_mm2, self.p_max_mpa
        );
        for (i, p) in self.patches.iter().enumerate() {
            s += &format!(
                "    patch {}: {:.1} kN, {:.2} mm^2, p_max {:.1} MPa, {:.2} x {:.2} mm at ({:.2}, {:.2}) mm\n",
                i + 1,
                p.normal_force_kn,
                p.area_mm2,
                p.p_max_mpa,
                p.length_mm,
                p.width_mm,
                p.centre_mm[0],
                p.centre_mm[1]
            );
        }
        s += &format!(
            "  creepages{}: xi_x {:.6}, xi_y {:.6}, phi {:.5} 1/m\n",
            if self.creepages_given { " (given)" } else { "" },
            self.xi_x,
            self.xi_y,
            self.phi_per_m
        );
        s += &format!(
            "  Fx {:.1} N, Fy {:.1} N, Mz {:.2} N m, slip {:.1} %, frictional power {:.1} W\n",
            self.fx_n,
            self.fy_n,
            self.mz_nm,
            100.0 * self.slip_fraction,
            self.friction_power_w
        );
        s
    }
}

fn model_name(m: NormalModel) -> &'static str {
    match m {
        NormalModel::Hertz => "hertz",
        NormalModel::Kp => "kp",
        NormalModel::Ekp => "ekp",
    }
}

/// The patches of one wheel that carry `normal_force` together.
struct WheelPatches {
    patches: [Patch; 2 * MAX_PATCHES],
    /// Index of the geometric point each patch belongs to.
    point_of: [usize; 2 * MAX_PATCHES],
    n: usize,
}

impl WheelPatches {
    fn empty() -> Self {
        WheelPatches {
            patches: std::array::from_fn(|_| Patch::empty()),
            point_of: [0; 2 * MAX_PATCHES],
            n: 0,
        }
    }
}

impl ContactContext {
    /// Everything from the rig file; profile problems are reported at the rig file's fields.
    pub fn from_rig(rig: &LoadedRig) -> Result<Self, Diagnostics> {
        Ok(ContactContext {
            geometry: crate::setup::contact_geometry(rig)?,
            material: crate::setup::material(rig),
            mu: rig.config.contact.friction_coefficient,
            model: crate::setup::normal_model(rig),
            discretisation: Discretisation::Analysis,
            r0: rig.config.geometry.wheel_radius_m,
            s0: rig.config.geometry.roller_radius_m,
        })
    }

    /// The normal problem of one window at this context's discretisation.
    fn solve(
        &self,
        model: NormalModel,
        sections: &LocalSections,
        normal_force: f64,
        out: &mut [Patch; MAX_PATCHES],
    ) -> Result<usize, ContactError> {
        solve_normal_with(
            model,
            sections,
            normal_force,
            &self.material,
            self.discretisation,
            None,
            out,
        )
    }

    /// Solves the normal problem of one wheel (see [`Self::solve_wheel_split`] and
    /// [`Self::solve_wheel_merged`] for the two ways).
    ///
    /// Two points of nearly the same contact angle (two crests of one tread, as on the centred
    /// S1002/UIC60) lie in one tangent plane: one window holds both, and the normal problem keeps
    /// their patches apart while giving them one approach. Points further apart in angle get a
    /// window each; when the interpenetration of one runs into the other's window (a conformal
    /// zone joining them), the single window of the primary point is used instead.
    fn solve_wheel(
        &self,
        model: NormalModel,
        contact: &WheelsetContact,
        side: Side,
        normal_force: f64,
    ) -> Result<WheelPatches, CaseError> {
        let wc = contact.wheel(side);
        if wc.n_points == 2
            && (wc.points[0].contact_angle - wc.points[1].contact_angle).abs() < SHARED_PLANE_ANGLE
        {
            return self.solve_wheel_merged(model, contact, side, normal_force);
        }
        match self.solve_wheel_split(model, contact, side, normal_force) {
            Err(CaseError::Normal(ContactError::SectionsTooShort)) if wc.n_points == 2 => {
                self.solve_wheel_merged(model, contact, side, normal_force)
            }
            r => r,
        }
    }

    /// One window of lateral sections around the primary point, as wide as
    /// [`crate::geometry::SECTION_HALF_WIDTH`] each way, holding every point within it.
    fn solve_wheel_merged(
        &self,
        model: NormalModel,
        contact: &WheelsetContact,
        side: Side,
        normal_force: f64,
    ) -> Result<WheelPatches, CaseError> {
        let wc = contact.wheel(side);
        let mut out = WheelPatches::empty();
        let merged = self.geometry.sections_at(
            side,
            &wc.points[0],
            None,
            contact.y,
            contact.roll,
            contact.height,
            contact.psi,
            contact.surface,
        );
        let mut buf: [Patch; MAX_PATCHES] = std::array::from_fn(|_| Patch::empty());
        let k = self.solve(model, &merged, normal_force, &mut buf)?;
        for p in buf.into_iter().take(k.min(out.patches.len())) {
            out.patches[out.n] = p;
            out.n += 1;
        }
        Ok(out)
    }

    /// A window of sections for each geometric point. With two points (tread and flange) the
    /// wheel's rigid vertical approach Delta_z is shared: point i is compressed by
    /// Delta_z cos(gamma_i) - gap_i (gamma_i its contact angle to the track), and the split of
    /// `normal_force` between the points is found so that both see the same Delta_z.
    fn solve_wheel_split(
        &self,
        model: NormalModel,
        contact: &WheelsetContact,
        side: Side,
        normal_force: f64,
    ) -> Result<WheelPatches, CaseError> {
        let wc = contact.wheel(side);
        let mut out = WheelPatches::empty();
        let sections: [LocalSections; 2] = [
            self.geometry.local_sections(contact, side, 0),
            self.geometry
                .local_sections(contact, side, 1.min(wc.n_points - 1)),
        ];
        let mut buf = std::array::from_fn(|_| Patch::empty());
        let push = |point: usize, n: usize, buf: &[Patch; MAX_PATCHES], out: &mut WheelPatches| {
            for p in buf.iter().take(n) {
                if out.n < out.patches.len() {
                    out.patches[out.n] = p.clone();
                    out.point_of[out.n] = point;
                    out.n += 1;
                }
            }
        };
        // Vertical approach of point i carrying force n_i.
        let approach = |i: usize,
                        n_i: f64,
                        buf: &mut [Patch; MAX_PATCHES]|
         -> Result<(f64, usize), CaseError> {
            let k = self.solve(model, &sections[i], n_i, buf)?;
            let pen = if k == 0 { 0.0 } else { buf[0].penetration };
            let p = &wc.points[i];
            Ok((
                (pen + p.gap) / p.contact_angle_track.cos().abs().max(1e-3),
                k,
            ))
        };
        if wc.n_points < 2 {
            let k = self.solve(model, &sections[0], normal_force, &mut buf)?;
            push(0, k, &buf, &mut out);
            return Ok(out);
        }
        // Does the second point touch when the first carries everything?
        let (dz_all, k_all) = approach(0, normal_force, &mut buf)?;
        let (dz_second, _) = approach(1, 0.0, &mut buf.clone())?;
        if dz_all <= dz_second {
            let k = self.solve(model, &sections[0], normal_force, &mut buf)?;
            debug_assert_eq!(k, k_all);
            push(0, k, &buf, &mut out);
            return Ok(out);
        }
        let (dz_first0, _) = approach(0, 0.0, &mut buf.clone())?;
        let (dz_other_all, _) = approach(1, normal_force, &mut buf.clone())?;
        if dz_other_all <= dz_first0 {
            let k = self.solve(model, &sections[1], normal_force, &mut buf)?;
            push(1, k, &buf, &mut out);
            return Ok(out);
        }
        // Bisection on the share f carried by the second point: the first point's approach falls
        // and the second's rises with f.
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..40 {
            let f = 0.5 * (lo + hi);
            let (d1, _) = approach(0, (1.0 - f) * normal_force, &mut buf.clone())?;
            let (d2, _) = approach(1, f * normal_force, &mut buf.clone())?;
            if d2 < d1 {
                lo = f;
            } else {
                hi = f;
            }
            if hi - lo < 1e-6 {
                break;
            }
        }
        let f = 0.5 * (lo + hi);
        for (i, n_i) in [(0, (1.0 - f) * normal_force), (1, f * normal_force)] {
            let k = self.solve(model, &sections[i], n_i, &mut buf)?;
            push(i, k, &buf, &mut out);
        }
        Ok(out)
    }

    /// Evaluates one case.
    pub fn evaluate(&self, case: &CaseInput) -> Result<ContactReport, CaseError> {
        let surface = case.surface.resolve(self.s0);
        let roll = case.roll.map_or(Roll::Equilibrium, Roll::Prescribed);
        let model = case.model.unwrap_or(self.model);
        let mu = case.mu.unwrap_or(self.mu);
        let contact = self.geometry.solve(case.dy, case.yaw, roll, surface)?;
        let wheel = self.solve_wheel(model, &contact, case.side, case.normal_force)?;
        let wc = contact.wheel(case.side);
        let params = FastsimParams {
            young: self.material.youngs_modulus,
            poisson: self.material.poisson_ratio,
            mu,
            speed: case.speed,
        };
        let s0 = surface.nominal_radius();
        let motion = match surface {
            Surface::Rail => WheelsetMotion::rolling(case.speed, self.r0),
            Surface::Roller { radius } => {
                WheelsetMotion::on_rollers(case.speed / radius, radius, case.speed / self.r0)
            }
        };
        let motion = WheelsetMotion {
            psi: contact.psi,
            phi: contact.roll,
            ..motion
        };
        // Patch frames have y outwards: towards -y_thesis on the right wheel. Spin and lateral
        // quantities change sign in that mirror.
        let mirror = match case.side {
            Side::Right => -1.0,
            Side::Left => 1.0,
        };
        let (mut fx, mut fy, mut mz, mut power, mut slip_area, mut area) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut p_max: f64 = 0.0;
        let mut primary_creep = Creepage::default();
        let mut patches = Vec::with_capacity(wheel.n);
        for k in 0..wheel.n {
            let patch = &wheel.patches[k];
            let point = &wc.points[wheel.point_of[k]];
            let creep = match case.creepages {
                Some([xi_x, xi_y, phi]) => Creepage {
                    xi_x,
                    xi_y,
                    xi_z: phi,
                },
                None => creepages(
                    case.side,
                    &motion,
                    &ContactKinematics {
                        delta: point.contact_angle,
                        r: point.rolling_radius,
                        s: point.roller_radius,
                        l: point.l,
                        beta: point.beta,
                        r0: self.r0,
                        s0,
                    },
                )?,
            };
            if k == 0 {
                primary_creep = creep;
            }
            let local = Creepage {
                xi_x: creep.xi_x,
                xi_y: mirror * creep.xi_y,
                xi_z: mirror * creep.xi_z,
            };
            let t = fastsim(patch, &local, &params, None)?;
            fx += t.fx;
            fy += mirror * t.fy;
            mz += mirror * t.mz;
            power += t.friction_power;
            slip_area += t.slip_fraction * patch.area;
            area += patch.area;
            p_max = p_max.max(patch.p_max);
            let length = (0..patch.n_strips)
                .map(|i| patch.x_lead[i] - patch.x_trail[i])
                .fold(0.0, f64::max);
            patches.push(PatchReport {
                area_mm2: patch.area * 1e6,
                p_max_mpa: patch.p_max * 1e-6,
                centre_mm: [patch.centre.0 * 1e3, patch.centre.1 * 1e3],
                length_mm: length * 1e3,
                width_mm: patch.n_strips as f64 * patch.dy * 1e3,
                normal_force_kn: patch.normal_force * 1e-3,
                contact_angle_rad: point.contact_angle,
            });
        }
        let primary = wc.primary();
        let roller = |v: f64| if v.is_finite() { Some(v) } else { None };
        Ok(ContactReport {
            side: match case.side {
                Side::Right => "right",
                Side::Left => "left",
            },
            dy_mm: case.dy * 1e3,
            yaw_mrad: case.yaw * 1e3,
            fn_kn: case.normal_force * 1e-3,
            roll_mrad: contact.roll * 1e3,
            surface: match case.surface {
                SurfaceChoice::Rail => "rail",
                SurfaceChoice::Roller { .. } => "roller",
            },
            roller_radius_m: roller(s0),
            model: model_name(model),
            mu,
            speed_kmh: case.speed * 3.6,
            n_points: wc.n_points,
            points: wc
                .active()
                .iter()
                .map(|p| PointReport {
                    contact_angle_rad: p.contact_angle,
                    rolling_radius_m: p.rolling_radius,
                    wheel_lateral_mm: p.wheel_lateral * 1e3,
                    rail_lateral_mm: p.rail_lateral * 1e3,
                    gap_um: p.gap * 1e6,
                })
                .collect(),
            n_patches: wheel.n,
            area_mm2: area * 1e6,
            p_max_mpa: p_max * 1e-6,
            contact_angle_rad: primary.contact_angle,
            rolling_radius_m: primary.rolling_radius,
            roller_radius_at_contact_m: roller(primary.roller_radius),
            wheel_lateral_mm: primary.wheel_lateral * 1e3,
            xi_x: primary_creep.xi_x,
            xi_y: primary_creep.xi_y,
            phi_per_m: primary_creep.xi_z,
            creepages_given: case.creepages.is_some(),
            fx_n: fx,
            fy_n: fy,
            mz_nm: mz,
            slip_fraction: if area > 0.0 { slip_area / area } else { 0.0 },
            friction_power_w: power,
            patches,
            patch_data: wheel.patches[..wheel.n].to_vec(),
        })
    }
}
