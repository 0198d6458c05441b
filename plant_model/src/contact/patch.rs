//! A contact patch discretised in strips and elements: the normal problem's output, FASTSIM's input.

use thiserror::Error;

/// Invalid input for building a patch.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PatchError {
    #[error("semi-axes must be finite and positive (a = {a} m, b = {b} m)")]
    SemiAxes { a: f64, b: f64 },
    #[error("normal force must be finite and non-negative (N = {0} N)")]
    NormalForce(f64),
}

/// Strips across a patch (the thesis divides the contact zone into 50 x 50 elements).
pub const STRIPS: usize = 50;
/// Elements along each strip.
pub const ELEMENTS: usize = 50;

/// `j + 1/2` for `j < ELEMENTS`: the element centres along a strip in units of the element
/// length (a table, so the loops over the elements need no integer-to-float conversion).
pub(crate) const ELEMENT_CENTRES: [f64; ELEMENTS] = {
    let mut c = [0.0; ELEMENTS];
    let mut j = 0;
    while j < ELEMENTS {
        c[j] = j as f64 + 0.5;
        j += 1;
    }
    c
};

/// One contact patch, discretised for the tangential problem: `n_strips` strips parallel to x,
/// strip `i` centred at `y[i]` with width `dy`, running from `x_trail[i]` to `x_lead[i]`
/// (x_lead >= x_trail; both 0 for an empty strip), each cut into `n_elements` (at most
/// [`ELEMENTS`]) equal elements whose pressure is `p[i][j]` (Pa, `j < n_elements`; the rest of
/// the row unused) at the element centre
/// `x_j = x_trail + (j + 0.5) (x_lead - x_trail) / n_elements`.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    pub n_strips: usize,
    pub y: [f64; STRIPS],
    pub dy: f64,
    pub x_lead: [f64; STRIPS],
    pub x_trail: [f64; STRIPS],
    pub p: [[f64; ELEMENTS]; STRIPS],
    /// Elements along each strip, 1..=[`ELEMENTS`] ([`ELEMENTS`] unless a coarser grid was
    /// asked for, e.g. the real-time Hertzian ellipse, `contact::hertz::patch_grid_into`).
    pub n_elements: usize,
    /// Normal force carried by the patch, N (the integral of p).
    pub normal_force: f64,
    /// Area, m^2.
    pub area: f64,
    /// Largest element pressure, Pa.
    pub p_max: f64,
    /// Centroid of the area in the contact frame (x, y), m.
    pub centre: (f64, f64),
    /// Semi-axes of the equivalent ellipse (a along x, b along y), m, used for Kalker's
    /// coefficients and the FASTSIM flexibilities.
    pub a: f64,
    pub b: f64,
    /// Penetration delta (approach of the bodies) that carries `normal_force`, m.
    pub penetration: f64,
}

impl Patch {
    /// An empty patch (no contact).
    pub fn empty() -> Self {
        Patch {
            n_strips: 0,
            y: [0.0; STRIPS],
            dy: 0.0,
            x_lead: [0.0; STRIPS],
            x_trail: [0.0; STRIPS],
            p: [[0.0; ELEMENTS]; STRIPS],
            n_elements: ELEMENTS,
            normal_force: 0.0,
            area: 0.0,
            p_max: 0.0,
            centre: (0.0, 0.0),
            a: 0.0,
            b: 0.0,
            penetration: 0.0,
        }
    }
    /// Hertzian elliptic patch with semi-axes `a` (along x, rolling) and `b` (along y), m,
    /// carrying `normal_force` N: strips of equal width `2b / STRIPS` centred at
    /// y_i = -b + (i + 1/2) dy, each spanning x = +-a sqrt(1 - y_i^2 / b^2), with the Hertz
    /// pressure p = 3N / (2 pi a b) sqrt(1 - x^2/a^2 - y^2/b^2) sampled at the element centres and
    /// then scaled by one common factor so that the discrete force sum_i sum_j p_ij dx_i dy
    /// equals `normal_force` exactly (the factor differs from 1 by the quadrature error, well under
    /// 1 % at 50 x 50). `area` is the discrete area sum_i 2 a_i dy (-> pi a b), `centre` is (0, 0),
    /// `penetration` is 0 (not fixed by a, b and N alone; the Hertz solver sets it).
    pub fn ellipse(a: f64, b: f64, normal_force: f64) -> Result<Self, PatchError> {
        Self::ellipse_with_strips(a, b, normal_force, STRIPS)
    }

    /// As [`Patch::ellipse`] with `n_strips` (1..=STRIPS, clamped) strips across the patch: a
    /// coarser lateral mesh, for convergence studies.
    pub fn ellipse_with_strips(
        a: f64,
        b: f64,
        normal_force: f64,
        n_strips: usize,
    ) -> Result<Self, PatchError> {
        let n = n_strips.clamp(1, STRIPS);
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b > 0.0) {
            return Err(PatchError::SemiAxes { a, b });
        }
        if !(normal_force.is_finite() && normal_force >= 0.0) {
            return Err(PatchError::NormalForce(normal_force));
        }
        let mut patch = Patch::empty();
        patch.n_strips = n;
        patch.dy = 2.0 * b / n as f64;
        patch.a = a;
        patch.b = b;
        let p0 = 3.0 * normal_force / (2.0 * std::f64::consts::PI * a * b);
        let mut force = 0.0;
        let mut area = 0.0;
        for i in 0..n {
            let y = -b + (i as f64 + 0.5) * patch.dy;
            let half = a * (1.0 - (y / b).powi(2)).max(0.0).sqrt();
            patch.y[i] = y;
            patch.x_lead[i] = half;
            patch.x_trail[i] = -half;
            let dx = 2.0 * half / ELEMENTS as f64;
            area += 2.0 * half * patch.dy;
            for j in 0..ELEMENTS {
                let x = -half + (j as f64 + 0.5) * dx;
                let q = 1.0 - (x / a).powi(2) - (y / b).powi(2);
                let p = p0 * q.max(0.0).sqrt();
                patch.p[i][j] = p;
                force += p * dx * patch.dy;
            }
        }
        let scale = if force > 0.0 {
            normal_force / force
        } else {
            0.0
        };
        let mut p_max: f64 = 0.0;
        for row in patch.p.iter_mut() {
            for p in row.iter_mut() {
                *p *= scale;
                p_max = p_max.max(*p);
            }
        }
        patch.normal_force = normal_force;
        patch.area = area;
        patch.p_max = p_max;
        patch.centre = (0.0, 0.0);
        Ok(patch)
    }

    /// Length of element row `i` along x (0 for strips beyond `n_strips`), m.
    pub fn element_length(&self, i: usize) -> f64 {
        if i >= self.n_strips.min(STRIPS) {
            return 0.0;
        }
        let len = self.x_lead[i] - self.x_trail[i];
        if len.is_finite() && len > 0.0 {
            len / self.elements() as f64
        } else {
            0.0
        }
    }

    /// Elements per strip in use: `n_elements` clamped to 1..=[`ELEMENTS`].
    pub fn elements(&self) -> usize {
        self.n_elements.clamp(1, ELEMENTS)
    }

    /// Centre x of element `j` of strip `i`, m.
    pub fn element_x(&self, i: usize, j: usize) -> f64 {
        self.x_trail[i] + (j as f64 + 0.5) * self.element_length(i)
    }

    /// Discrete normal force sum_ij p_ij dx_i dy, N.
    pub fn pressure_integral(&self) -> f64 {
        let mut f = 0.0;
        for i in 0..self.n_strips.min(STRIPS) {
            let da = self.element_length(i) * self.dy;
            f += self.p[i][..self.elements()].iter().sum::<f64>() * da;
        }
        f
    }
}
