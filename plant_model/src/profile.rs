//! Wheel and rail profiles: loading (SIMPACK `.prw`/`.prr`, plain two-column `y z` files in mm),
//! validation, a smooth C2 representation z(y) with its derivatives and curvature, and the
//! placement parameters of the wheelset on its rails or rollers ([`ProfileSetup`]).
//!
//! # Profile frame (after loading)
//!
//! Every profile is held in the frame of the **right** wheel / right rail of a track whose lateral
//! axis points to the right rail:
//!
//! * `y` (m): lateral, positive towards the field side (outwards). A wheel has its flange at
//!   negative `y` (the standard's coordinate S of EN 13715: `y = S`, origin at the tape circle);
//!   a rail has its gauge face at negative `y`.
//! * `z` (m): vertical, positive **downwards**. For a wheel `z` is the radius increment,
//!   `r(y) = r0 + z(y)` (the flange has `z > 0`); for a rail `z` is the depth below the
//!   profile's origin (the head's top, `z >= 0` there).
//!
//! The left wheel and rail are the mirror images (see [`ProfileSetup`] and `geometry`).
//!
//! # SIMPACK files
//!
//! The header's `type` (0 rail, 1 wheel) names the kind; the `point.begin`..`point.end` block
//! holds `y z [weight]` lines in the file's length unit (`units.len.f` user units per metre).
//! The processing flags are applied in SIMPACK's numbered order: shift (`shift.y`, `shift.z`),
//! rotation about x (`rotate`, in `units.ang.f` units, positive from +y towards +z), bounds
//! (`bound.y.min/max`, `bound.z.min/max`, active only when min < max), mirroring (`mirror.y`,
//! `mirror.z`: the coordinate changes sign), inversion (the point order is reversed), units.
//! The shipped S1002 file stores `y = -S` (flange at +y) with `mirror.y = 1`: mirroring brings it
//! to `y = S`, flange at -y, the same frame as the UIC60 file (gauge face at -y, no mirroring).
//! Any loaded wheel must end with its flange at negative `y`; a file that does not is rejected
//! (load it with [`LoadOptions::mirror_y`] if it is drawn the other way round).
//!
//! # Smooth representation
//!
//! An interpolating natural cubic spline z(y) (C2) through the points; no smoothing (the shipped
//! data agree with the analytic S1002 to 2e-6 mm, so none is needed; `approx.smooth` is recorded
//! but not applied). Parts of the profile steeper than [`MAX_SLOPE`] (the rail's vertical gauge
//! and field faces below the head, the wheel's flange back) are outside the spline's range: a
//! function z(y) cannot represent them and no contact happens there (the steepest S1002 flank is
//! 70 degrees, slope 2.75). Evaluation ([`Profile::eval`]) is a binary search and a cubic: no
//! allocation.

// Negated comparisons are used on purpose: they reject NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::nonminimal_bool)]

use std::fmt;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Steepest slope |dz/dy| kept in the spline range (about 87 degrees).
pub const MAX_SLOPE: f64 = 20.0;
/// Fewest points a profile may have.
pub const MIN_POINTS: usize = 10;
/// Plausible total width of a profile, m (checked when it is read in mm).
pub const WIDTH_RANGE: (f64, f64) = (0.020, 0.300);

/// Which body a profile belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProfileKind {
    Wheel,
    Rail,
}

impl fmt::Display for ProfileKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProfileKind::Wheel => write!(f, "wheel"),
            ProfileKind::Rail => write!(f, "rail"),
        }
    }
}

/// What is wrong with a profile file or point set. `line` is 1-based; 0 when the fault belongs to
/// the whole file.
#[derive(Debug, Error)]
pub enum ProfileError {
    #[error("{path}: cannot read profile: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    #[error(
        "{file}:{line}: lateral coordinate not strictly monotonic after the file's flags: y = {y_mm} mm follows y = {prev_mm} mm"
    )]
    NonMonotonic {
        file: String,
        line: usize,
        y_mm: f64,
        prev_mm: f64,
    },
    #[error("{file}: only {count} profile points (at least {MIN_POINTS} needed)")]
    TooFewPoints { file: String, count: usize },
    #[error(
        "{file}: total width {width_mm} mm (read as mm) is outside 20..300 mm: wrong length unit?"
    )]
    Units { file: String, width_mm: f64 },
    #[error("{file}: {message}")]
    Shape { file: String, message: String },
}

fn parse_err(file: &str, line: usize, message: impl Into<String>) -> ProfileError {
    ProfileError::Parse {
        file: file.to_string(),
        line,
        message: message.into(),
    }
}

/// Options of [`Profile::load`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoadOptions {
    /// Kind of profile; `None`: from the SIMPACK header, else from the extension (`.prw` wheel,
    /// `.prr` rail). A plain `y z` file needs it.
    pub kind: Option<ProfileKind>,
    /// Mirror y once more after the file's own flags (a profile drawn flange at +y).
    pub mirror_y: bool,
    /// Rail inclination (tan) already built into the data, e.g. `Some(1.0 / 40.0)` for the shipped
    /// UIC60 file. `None`: estimated from the head's symmetry ([`estimate_rail_inclination`]) for
    /// rails, 0 for wheels.
    pub built_in_inclination: Option<f64>,
}

/// Value, slope and second derivative of a profile at one lateral position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileEval {
    /// z(y), m (positive downwards).
    pub z: f64,
    /// dz/dy.
    pub dz: f64,
    /// d2z/dy2, 1/m.
    pub d2z: f64,
}

impl ProfileEval {
    /// Signed curvature of the section z(y), 1/m: z'' / (1 + z'^2)^(3/2).
    pub fn curvature(&self) -> f64 {
        self.d2z / (1.0 + self.dz * self.dz).powf(1.5)
    }
}

/// Interpolating natural cubic spline (C2) through strictly increasing knots.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
    /// Interval search: `bins[j]` is the last knot at or before `x[0] + j / bin_scale`, so the
    /// interval of `t` is found from its bin by a short forward scan (knots are dense where a
    /// profile is curved, but a bisection over hundreds of them for every point of every
    /// contact search is what the table build spent most of its time on).
    bins: Vec<usize>,
    bin_scale: f64,
}

impl CubicSpline {
    /// Natural spline (zero second derivative at both ends) through `x` (strictly increasing)
    /// and `y`. Returns `None` for fewer than 3 knots or non-increasing `x`.
    pub fn natural(x: &[f64], y: &[f64]) -> Option<Self> {
        let n = x.len();
        if n < 3 || y.len() != n || x.windows(2).any(|w| !(w[1] > w[0])) {
            return None;
        }
        // Tridiagonal system for the interior second derivatives (Thomas algorithm).
        let mut m = vec![0.0; n];
        let mut c_prime = vec![0.0; n];
        let mut d_prime = vec![0.0; n];
        for i in 1..n - 1 {
            let h0 = x[i] - x[i - 1];
            let h1 = x[i + 1] - x[i];
            let a = h0;
            let b = 2.0 * (h0 + h1);
            let c = h1;
            let d = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
            let denom = b - a * c_prime[i - 1];
            c_prime[i] = c / denom;
            d_prime[i] = (d - a * d_prime[i - 1]) / denom;
        }
        for i in (1..n - 1).rev() {
            m[i] = d_prime[i] - c_prime[i] * m[i + 1];
        }
        let nbins = 2 * n;
        let bin_scale = nbins as f64 / (x[n - 1] - x[0]);
        let bins = (0..=nbins)
            .map(|j| {
                let t = x[0] + j as f64 / bin_scale;
                x.partition_point(|&v| v <= t).clamp(1, n - 1) - 1
            })
            .collect();
        Some(CubicSpline {
            x: x.to_vec(),
            y: y.to_vec(),
            m,
            bins,
            bin_scale,
        })
    }

    /// The interval `k` of `t` strictly inside the knots: the last knot at or before `t`, at
    /// most the last but one.
    fn interval(&self, t: f64) -> usize {
        let n = self.x.len();
        let j = (((t - self.x[0]) * self.bin_scale) as usize).min(self.bins.len() - 1);
        let mut k = self.bins[j];
        // The bin's start is rounded: step back if it lies past t, forwards while the next
        // knot is at or before t.
        while k > 0 && self.x[k] > t {
            k -= 1;
        }
        while k + 2 < n && self.x[k + 1] <= t {
            k += 1;
        }
        k
    }

    /// Range of the knots.
    pub fn range(&self) -> (f64, f64) {
        (self.x[0], self.x[self.x.len() - 1])
    }

    /// Value and derivatives at `t`; outside the knots the end cubic is extended linearly
    /// (value and slope continuous, zero second derivative). Allocation-free.
    pub fn eval(&self, t: f64) -> ProfileEval {
        let n = self.x.len();
        let (lo, hi) = self.range();
        if t <= lo || t >= hi {
            let (i, e) = if t <= lo { (0, lo) } else { (n - 1, hi) };
            let at = self.eval_interval(if i == 0 { 0 } else { n - 2 }, e);
            return ProfileEval {
                z: at.z + at.dz * (t - e),
                dz: at.dz,
                d2z: if t == e { at.d2z } else { 0.0 },
            };
        }
        self.eval_interval(self.interval(t), t)
    }

    fn eval_interval(&self, k: usize, t: f64) -> ProfileEval {
        let h = self.x[k + 1] - self.x[k];
        let a = (self.x[k + 1] - t) / h;
        let b = (t - self.x[k]) / h;
        let (m0, m1) = (self.m[k], self.m[k + 1]);
        let (y0, y1) = (self.y[k], self.y[k + 1]);
        let z = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let dz =
            (y1 - y0) / h - (3.0 * a * a - 1.0) / 6.0 * h * m0 + (3.0 * b * b - 1.0) / 6.0 * h * m1;
        let d2z = a * m0 + b * m1;
        ProfileEval { z, dz, d2z }
    }
}

/// A wheel or rail profile in the profile frame of the module doc.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    kind: ProfileKind,
    source: String,
    /// Points (y, z), m, increasing y, after all flags.
    points: Vec<[f64; 2]>,
    spline: CubicSpline,
    inclination: f64,
    smoothing_requested: f64,
}

impl Profile {
    /// Loads a SIMPACK `.prw`/`.prr` file or a plain `y z` file (mm; whitespace or comma
    /// separated; `#` comments). The format is recognised by a `point.begin` line.
    pub fn load(path: &Path, options: LoadOptions) -> Result<Self, ProfileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let name = path.display().to_string();
        let by_ext = match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("prw") => Some(ProfileKind::Wheel),
            Some(e) if e.eq_ignore_ascii_case("prr") => Some(ProfileKind::Rail),
            _ => None,
        };
        if text.lines().any(|l| l.trim().starts_with("point.begin")) {
            Self::parse_simpack(
                &text,
                &name,
                LoadOptions {
                    kind: options.kind.or(by_ext),
                    ..options
                },
            )
        } else {
            let kind = options.kind.or(by_ext).ok_or_else(|| ProfileError::Shape {
                file: name.clone(),
                message: "plain y z profile: its kind (wheel or rail) must be given".into(),
            })?;
            Self::parse_plain(&text, &name, kind, options)
        }
    }

    /// Parses a SIMPACK profile text (`file` names it in errors).
    pub fn parse_simpack(
        text: &str,
        file: &str,
        options: LoadOptions,
    ) -> Result<Self, ProfileError> {
        #[derive(Clone, Copy, PartialEq)]
        enum Block {
            Outside,
            Header,
            Spline,
            Points,
            Done,
        }
        let mut block = Block::Outside;
        let mut header_type: Option<(usize, i64)> = None;
        let mut par = SimpackParams::default();
        let mut raw: Vec<(usize, f64, f64)> = Vec::new();
        for (i, full) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = full.split('!').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            match line {
                "header.begin" => {
                    block = Block::Header;
                    continue;
                }
                "header.end" | "spline.end" => {
                    block = Block::Outside;
                    continue;
                }
                "spline.begin" => {
                    block = Block::Spline;
                    continue;
                }
                "point.begin" => {
                    block = Block::Points;
                    continue;
                }
                "point.end" => {
                    block = Block::Done;
                    continue;
                }
                _ => {}
            }
            match block {
                Block::Points => {
                    let mut it = line.split_whitespace();
                    let y = parse_num(it.next(), file, line_no, "y")?;
                    let z = parse_num(it.next(), file, line_no, "z")?;
                    raw.push((line_no, y, z));
                }
                Block::Header | Block::Spline => {
                    let Some((key, value)) = line.split_once('=') else {
                        return Err(parse_err(
                            file,
                            line_no,
                            format!("expected `key = value`, found `{line}`"),
                        ));
                    };
                    let key = key.trim();
                    let value = value.trim();
                    if block == Block::Header {
                        if key == "type" {
                            header_type = Some((line_no, parse_int(value, file, line_no, key)?));
                        }
                    } else {
                        par.set(key, value, file, line_no)?;
                    }
                }
                Block::Outside | Block::Done => {}
            }
        }
        if block == Block::Points {
            return Err(parse_err(file, 0, "`point.begin` without `point.end`"));
        }
        let header_kind = match header_type {
            Some((_, 0)) => Some(ProfileKind::Rail),
            Some((_, 1)) => Some(ProfileKind::Wheel),
            Some((line, t)) => {
                return Err(parse_err(
                    file,
                    line,
                    format!("header type = {t}: 0 (rail) or 1 (wheel) expected"),
                ));
            }
            None => None,
        };
        let kind = match (header_kind, options.kind) {
            (Some(h), Some(o)) if h != o => {
                return Err(ProfileError::Shape {
                    file: file.into(),
                    message: format!("header says {h} profile, {o} profile expected"),
                });
            }
            (Some(h), _) => h,
            (None, Some(o)) => o,
            (None, None) => {
                return Err(ProfileError::Shape {
                    file: file.into(),
                    message: "no header type and no kind given".into(),
                });
            }
        };
        if !(par.len_f.is_finite() && par.len_f > 0.0)
            || !(par.ang_f.is_finite() && par.ang_f > 0.0)
        {
            return Err(ProfileError::Shape {
                file: file.into(),
                message: "units.len.f and units.ang.f must be positive".into(),
            });
        }
        // SIMPACK order: 2 shift, 3 rotate, 4 bounds, 5 mirror, 6 inversion, 7 units.
        let rot = par.rotate / par.ang_f;
        let (sr, cr) = rot.sin_cos();
        let mut pts: Vec<(usize, f64, f64)> = Vec::with_capacity(raw.len());
        for &(line, y, z) in &raw {
            let (y, z) = (y + par.shift_y, z + par.shift_z);
            let (y, z) = (cr * y - sr * z, sr * y + cr * z);
            if par.bound_y.0 < par.bound_y.1 && !(y >= par.bound_y.0 && y <= par.bound_y.1) {
                continue;
            }
            if par.bound_z.0 < par.bound_z.1 && !(z >= par.bound_z.0 && z <= par.bound_z.1) {
                continue;
            }
            let y = if par.mirror_y { -y } else { y };
            let z = if par.mirror_z { -z } else { z };
            pts.push((line, y, z));
        }
        if par.inversion {
            pts.reverse();
        }
        let scale = 1.0 / par.len_f;
        for p in &mut pts {
            p.1 *= scale;
            p.2 *= scale;
        }
        Self::from_tagged(pts, file, kind, options, par.smooth)
    }

    /// Parses a plain profile: one `y z` pair in mm per line (whitespace or comma separated),
    /// `#` starts a comment. Coordinates in the profile frame of the module doc.
    pub fn parse_plain(
        text: &str,
        file: &str,
        kind: ProfileKind,
        options: LoadOptions,
    ) -> Result<Self, ProfileError> {
        let mut pts = Vec::new();
        for (i, full) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = full.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let mut it = line
                .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
                .filter(|s| !s.is_empty());
            let y = parse_num(it.next(), file, line_no, "y")?;
            let z = parse_num(it.next(), file, line_no, "z")?;
            if let Some(extra) = it.next() {
                return Err(parse_err(
                    file,
                    line_no,
                    format!("two columns (y z, mm) expected, found extra `{extra}`"),
                ));
            }
            pts.push((line_no, y * 1e-3, z * 1e-3));
        }
        Self::from_tagged(pts, file, kind, options, 0.0)
    }

    /// A profile from points (y, z) in m in the profile frame, strictly monotonic in y.
    pub fn from_points(
        points: &[[f64; 2]],
        kind: ProfileKind,
        source: &str,
        options: LoadOptions,
    ) -> Result<Self, ProfileError> {
        let pts = points
            .iter()
            .enumerate()
            .map(|(i, p)| (i + 1, p[0], p[1]))
            .collect();
        Self::from_tagged(pts, source, kind, options, 0.0)
    }

    fn from_tagged(
        mut pts: Vec<(usize, f64, f64)>,
        file: &str,
        kind: ProfileKind,
        options: LoadOptions,
        smoothing_requested: f64,
    ) -> Result<Self, ProfileError> {
        for &(line, y, z) in &pts {
            if !y.is_finite() || !z.is_finite() {
                return Err(parse_err(file, line, "non-finite coordinate"));
            }
        }
        if pts.len() < MIN_POINTS {
            return Err(ProfileError::TooFewPoints {
                file: file.into(),
                count: pts.len(),
            });
        }
        if options.mirror_y {
            for p in &mut pts {
                p.1 = -p.1;
            }
        }
        // Strict monotonicity in the direction set by the first pair.
        let dir = (pts[1].1 - pts[0].1).signum();
        for w in pts.windows(2) {
            let d = w[1].1 - w[0].1;
            if dir == 0.0 || d.signum() != dir || d == 0.0 {
                return Err(ProfileError::NonMonotonic {
                    file: file.into(),
                    line: w[1].0,
                    y_mm: w[1].1 * 1e3,
                    prev_mm: w[0].1 * 1e3,
                });
            }
        }
        if dir < 0.0 {
            pts.reverse();
        }
        let width = pts[pts.len() - 1].1 - pts[0].1;
        if !(width >= WIDTH_RANGE.0 && width <= WIDTH_RANGE.1) {
            return Err(ProfileError::Units {
                file: file.into(),
                width_mm: width * 1e3,
            });
        }
        let points: Vec<[f64; 2]> = pts.iter().map(|p| [p.1, p.2]).collect();
        if kind == ProfileKind::Wheel {
            // The flange (largest z, radius) must be at negative y (inner side of the right wheel).
            let (imax, _) =
                points
                    .iter()
                    .enumerate()
                    .fold((0, f64::NEG_INFINITY), |acc, (i, p)| {
                        if p[1] > acc.1 { (i, p[1]) } else { acc }
                    });
            let y_flange = points[imax][0];
            if !(y_flange < 0.0) {
                return Err(ProfileError::Shape {
                    file: file.into(),
                    message: format!(
                        "wheel flange (largest z) at y = {:.3} mm: it must be at negative y (load with mirror_y if the profile is drawn flange at +y)",
                        y_flange * 1e3
                    ),
                });
            }
            if !(points[0][0] < 0.0 && points[points.len() - 1][0] > 0.0) {
                return Err(ProfileError::Shape {
                    file: file.into(),
                    message: "wheel profile must span its origin (the tape circle, y = 0)".into(),
                });
            }
        }
        let (lo, hi) = spline_range(&points).ok_or_else(|| ProfileError::Shape {
            file: file.into(),
            message: format!("no part of the profile with slope below {MAX_SLOPE} and at least {MIN_POINTS} points"),
        })?;
        let xs: Vec<f64> = points[lo..=hi].iter().map(|p| p[0]).collect();
        let zs: Vec<f64> = points[lo..=hi].iter().map(|p| p[1]).collect();
        let spline = CubicSpline::natural(&xs, &zs).ok_or_else(|| ProfileError::Shape {
            file: file.into(),
            message: "cannot build the spline".into(),
        })?;
        let mut profile = Profile {
            kind,
            source: file.to_string(),
            points,
            spline,
            inclination: 0.0,
            smoothing_requested,
        };
        if kind == ProfileKind::Rail {
            profile.inclination = match options.built_in_inclination {
                Some(v) if v.is_finite() => v,
                Some(_) => {
                    return Err(ProfileError::Shape {
                        file: file.into(),
                        message: "built-in inclination must be finite".into(),
                    });
                }
                None => estimate_rail_inclination(&profile).unwrap_or(0.0),
            };
        }
        Ok(profile)
    }

    /// Wheel or rail.
    pub fn kind(&self) -> ProfileKind {
        self.kind
    }

    /// File (or name) the profile came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Points (y, z), m, increasing y.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Rail inclination (tan) built into the data; 0 for wheels.
    pub fn inclination(&self) -> f64 {
        self.inclination
    }

    /// The file's `approx.smooth` value (recorded, not applied).
    pub fn smoothing_requested(&self) -> f64 {
        self.smoothing_requested
    }

    /// Lateral range (m) where the smooth representation holds.
    pub fn range(&self) -> (f64, f64) {
        self.spline.range()
    }

    /// Whether `y` lies inside [`Profile::range`].
    pub fn contains(&self, y: f64) -> bool {
        let (lo, hi) = self.range();
        y >= lo && y <= hi
    }

    /// z(y), dz/dy, d2z/dy2 (linearly extended outside [`Profile::range`]). Allocation-free.
    pub fn eval(&self, y: f64) -> ProfileEval {
        self.spline.eval(y)
    }

    /// z(y), m.
    pub fn z(&self, y: f64) -> f64 {
        self.spline.eval(y).z
    }

    /// Curvature of the section at `y`, 1/m.
    pub fn curvature(&self, y: f64) -> f64 {
        self.spline.eval(y).curvature()
    }

    /// Lowest z of the smooth profile (a rail's top) and its y, found on the points.
    pub fn top(&self) -> (f64, f64) {
        let (lo, hi) = self.range();
        let mut best = (0.0, f64::INFINITY);
        for p in self.points.iter().filter(|p| p[0] >= lo && p[0] <= hi) {
            if p[1] < best.1 {
                best = (p[0], p[1]);
            }
        }
        // Refine on the spline: dz = 0 near the best point by Newton.
        let mut y = best.0;
        for _ in 0..20 {
            let e = self.eval(y);
            if e.d2z <= 0.0 {
                break;
            }
            let step = e.dz / e.d2z;
            y = (y - step).clamp(lo, hi);
            if step.abs() < 1e-12 {
                break;
            }
        }
        let z = self.z(y);
        if z < best.1 { (y, z) } else { best }
    }

    /// A rail profile inclined by `target` (tan): rotated about its origin by the difference from
    /// the inclination already in the data, towards the track centre (negative y) for a positive
    /// difference, then shifted vertically so that its highest point is at z = 0. A wheel is
    /// returned unchanged.
    pub fn with_inclination(&self, target: f64) -> Result<Self, ProfileError> {
        if self.kind == ProfileKind::Wheel {
            return Ok(self.clone());
        }
        let d = target.atan() - self.inclination.atan();
        if d == 0.0 {
            return Ok(self.clone());
        }
        let (s, c) = d.sin_cos();
        // Inclining inwards lowers the gauge side: in (y, z-down) the point (y, z) goes to
        // (y c + z s, z c - y s).
        let rotated: Vec<[f64; 2]> = self
            .points
            .iter()
            .map(|p| [p[0] * c + p[1] * s, p[1] * c - p[0] * s])
            .collect();
        // Near-vertical faces below the head can fold back when turned: keep the run that is
        // strictly increasing in y around the top (contact never reaches those faces).
        let itop = rotated
            .iter()
            .enumerate()
            .min_by(|a, b| a.1[1].total_cmp(&b.1[1]))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let mut first = itop;
        while first > 0 && rotated[first - 1][0] < rotated[first][0] {
            first -= 1;
        }
        let mut last = itop;
        while last + 1 < rotated.len() && rotated[last + 1][0] > rotated[last][0] {
            last += 1;
        }
        let rotated = &rotated[first..=last];
        let mut out = Profile::from_points(
            rotated,
            ProfileKind::Rail,
            &self.source,
            LoadOptions {
                built_in_inclination: Some(target),
                ..LoadOptions::default()
            },
        )?;
        let (_, ztop) = out.top();
        for p in &mut out.points {
            p[1] -= ztop;
        }
        let again = Profile::from_points(
            &out.points,
            ProfileKind::Rail,
            &self.source,
            LoadOptions {
                built_in_inclination: Some(target),
                ..LoadOptions::default()
            },
        )?;
        out.spline = again.spline;
        Ok(out)
    }

    /// Lateral position (m) where the profile, followed from its top towards negative y, first
    /// reaches the depth `depth` below its top (the gauge point of a rail), on the raw points.
    pub fn inner_point_at_depth(&self, depth: f64) -> Option<f64> {
        let (ytop, ztop) = self.top();
        let target = ztop + depth;
        let start = self.points.partition_point(|p| p[0] < ytop);
        let mut k = start.min(self.points.len() - 1);
        while k > 0 {
            let (a, b) = (self.points[k - 1], self.points[k]);
            if a[1] >= target && b[1] <= target {
                let t = if a[1] == b[1] {
                    0.0
                } else {
                    (target - b[1]) / (a[1] - b[1])
                };
                return Some(b[0] + t * (a[0] - b[0]));
            }
            k -= 1;
        }
        None
    }
}

/// The index range [lo, hi] of the points kept in the spline: the longest run of consecutive
/// chords with slope at most [`MAX_SLOPE`] containing the flattest chord.
fn spline_range(points: &[[f64; 2]]) -> Option<(usize, usize)> {
    let n = points.len();
    let slope =
        |i: usize| ((points[i + 1][1] - points[i][1]) / (points[i + 1][0] - points[i][0])).abs();
    let flat = (0..n - 1).min_by(|&a, &b| slope(a).total_cmp(&slope(b)))?;
    if slope(flat) > MAX_SLOPE {
        return None;
    }
    let mut lo = flat;
    while lo > 0 && slope(lo - 1) <= MAX_SLOPE {
        lo -= 1;
    }
    let mut hi = flat + 1;
    while hi < n - 1 && slope(hi) <= MAX_SLOPE {
        hi += 1;
    }
    if hi - lo + 1 < MIN_POINTS {
        None
    } else {
        Some((lo, hi))
    }
}

/// Estimates the inclination (tan) built into a rail profile from the symmetry of its head: the
/// angle by which the points must be turned back so that the midpoints of the head's horizontal
/// chords (2 to 12 mm below the top) line up vertically (least variance, golden-section search
/// over -0.1..0.1). `None` when the head cannot be followed that deep on both sides.
pub fn estimate_rail_inclination(rail: &Profile) -> Option<f64> {
    let spread = |a: f64| -> Option<f64> {
        let (s, c) = (-a.atan()).sin_cos();
        let pts: Vec<[f64; 2]> = rail
            .points()
            .iter()
            .map(|p| [p[0] * c + p[1] * s, p[1] * c - p[0] * s])
            .collect();
        let mut mids = [0.0; 21];
        for (i, m) in mids.iter_mut().enumerate() {
            *m = chord_midpoint(&pts, 0.002 + 0.0005 * i as f64)?;
        }
        let mean = mids.iter().sum::<f64>() / mids.len() as f64;
        Some(mids.iter().map(|m| (m - mean).powi(2)).sum::<f64>())
    };
    let (mut lo, mut hi) = (-0.1f64, 0.1f64);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (spread(x1)?, spread(x2)?);
    while hi - lo > 1e-6 {
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = spread(x1)?;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = spread(x2)?;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Midpoint of the horizontal chord `depth` below the lowest-z point, on the polyline `pts`.
fn chord_midpoint(pts: &[[f64; 2]], depth: f64) -> Option<f64> {
    let (itop, top) = pts
        .iter()
        .enumerate()
        .min_by(|a, b| a.1[1].total_cmp(&b.1[1]))?;
    let target = top[1] + depth;
    let mut inner = None;
    for k in (0..itop).rev() {
        let (a, b) = (pts[k], pts[k + 1]);
        if a[1] >= target && b[1] <= target {
            let t = if a[1] == b[1] {
                0.0
            } else {
                (target - b[1]) / (a[1] - b[1])
            };
            inner = Some(b[0] + t * (a[0] - b[0]));
            break;
        }
    }
    let mut outer = None;
    for k in itop..pts.len().saturating_sub(1) {
        let (a, b) = (pts[k], pts[k + 1]);
        if a[1] <= target && b[1] >= target {
            let t = if a[1] == b[1] {
                0.0
            } else {
                (target - a[1]) / (b[1] - a[1])
            };
            outer = Some(a[0] + t * (b[0] - a[0]));
            break;
        }
    }
    Some(0.5 * (inner? + outer?))
}

#[derive(Debug, Clone, Copy)]
struct SimpackParams {
    shift_y: f64,
    shift_z: f64,
    rotate: f64,
    bound_y: (f64, f64),
    bound_z: (f64, f64),
    mirror_y: bool,
    mirror_z: bool,
    inversion: bool,
    len_f: f64,
    ang_f: f64,
    smooth: f64,
}

impl Default for SimpackParams {
    fn default() -> Self {
        SimpackParams {
            shift_y: 0.0,
            shift_z: 0.0,
            rotate: 0.0,
            bound_y: (1.0, 0.0),
            bound_z: (1.0, 0.0),
            mirror_y: false,
            mirror_z: false,
            inversion: false,
            len_f: 1000.0,
            ang_f: 1.0,
            smooth: 0.0,
        }
    }
}

impl SimpackParams {
    fn set(&mut self, key: &str, value: &str, file: &str, line: usize) -> Result<(), ProfileError> {
        let num = || parse_num(Some(value), file, line, key);
        let flag = || -> Result<bool, ProfileError> {
            match parse_int(value, file, line, key)? {
                0 => Ok(false),
                1 => Ok(true),
                v => Err(parse_err(
                    file,
                    line,
                    format!("{key} = {v}: 0 or 1 expected"),
                )),
            }
        };
        match key {
            "shift.y" => self.shift_y = num()?,
            "shift.z" => self.shift_z = num()?,
            "rotate" => self.rotate = num()?,
            "bound.y.min" => self.bound_y.0 = num()?,
            "bound.y.max" => self.bound_y.1 = num()?,
            "bound.z.min" => self.bound_z.0 = num()?,
            "bound.z.max" => self.bound_z.1 = num()?,
            "mirror.y" => self.mirror_y = flag()?,
            "mirror.z" => self.mirror_z = flag()?,
            "inversion" => self.inversion = flag()?,
            "units.len.f" => self.len_f = num()?,
            "units.ang.f" => self.ang_f = num()?,
            "approx.smooth" => self.smooth = num()?,
            _ => {}
        }
        Ok(())
    }
}

fn parse_num(tok: Option<&str>, file: &str, line: usize, what: &str) -> Result<f64, ProfileError> {
    let tok = tok.ok_or_else(|| parse_err(file, line, format!("missing {what}")))?;
    let v: f64 = tok
        .trim()
        .parse()
        .map_err(|_| parse_err(file, line, format!("{what}: `{tok}` is not a number")))?;
    if !v.is_finite() {
        return Err(parse_err(
            file,
            line,
            format!("{what}: `{tok}` is not finite"),
        ));
    }
    Ok(v)
}

fn parse_int(tok: &str, file: &str, line: usize, what: &str) -> Result<i64, ProfileError> {
    tok.trim()
        .parse()
        .map_err(|_| parse_err(file, line, format!("{what}: `{tok}` is not an integer")))
}

/// Placement of the profiles on the wheelset and on the rails or rollers, SI (plain numbers, so
/// that this crate does not depend on the rig-file types).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileSetup {
    /// Wheel radius r0 at the tape circle, m.
    pub wheel_radius: f64,
    /// Lateral distance from the tape circle to the flange back, m (70 mm).
    pub tape_to_flange_back: f64,
    /// Distance between the flange backs, m (1360 mm).
    pub flange_back_spacing: f64,
    /// Track or roller gauge, m (1435 mm), measured [`ProfileSetup::gauge_depth`] below the top.
    pub gauge: f64,
    /// Depth below the top of the rail where the gauge is measured, m (14 mm).
    pub gauge_depth: f64,
    /// Rail (roller profile) inclination towards the track centre, tan (1/40, 1/20).
    pub rail_inclination: f64,
}

impl Default for ProfileSetup {
    /// Thesis Table 3.1: r0 460 mm, 70 mm, 1360 mm, 1435 mm at 14 mm, 1:40.
    fn default() -> Self {
        ProfileSetup {
            wheel_radius: 0.460,
            tape_to_flange_back: 0.070,
            flange_back_spacing: 1.360,
            gauge: 1.435,
            gauge_depth: 0.014,
            rail_inclination: 1.0 / 40.0,
        }
    }
}

impl ProfileSetup {
    /// Lateral distance of each tape circle from the wheelset centre, m (750 mm).
    pub fn tape_circle_half_distance(&self) -> f64 {
        0.5 * self.flange_back_spacing + self.tape_to_flange_back
    }

    /// Checks that every field is finite and plausible.
    pub fn validate(&self) -> Result<(), String> {
        let checks = [
            ("wheel_radius", self.wheel_radius, 0.1, 1.5),
            ("tape_to_flange_back", self.tape_to_flange_back, 0.03, 0.12),
            ("flange_back_spacing", self.flange_back_spacing, 0.8, 1.8),
            ("gauge", self.gauge, 0.9, 1.9),
            ("gauge_depth", self.gauge_depth, 0.0, 0.03),
            ("rail_inclination", self.rail_inclination, -0.2, 0.2),
        ];
        for (name, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("{name} = {v} outside {lo}..{hi}"));
            }
        }
        Ok(())
    }
}

/// The shipped data and analytic definitions.
pub mod standard {
    /// Path of the shipped S1002 file relative to the workspace root.
    pub const S1002_FILE: &str = "config/profiles/MBench_S1002_v3.prw";
    /// Path of the shipped UIC60 file (already inclined 1:40) relative to the workspace root.
    pub const UIC60_FILE: &str = "config/profiles/MBench_UIC60_v3.prr";

    /// Analytic S1002 (EN 13715, Netter et al.): profile height F(S), mm, for S in mm measured
    /// from the tape circle (flange at S < 0), positive towards larger radius (the flange has
    /// F > 0, the field-side tread F < 0). `None` outside -70..60 mm. (The profile notes say
    /// "positive downwards": in a z-down frame the wheel's lowest line is at z = r, so larger F is
    /// larger radius; the data file agrees.)
    pub fn s1002_height_mm(s: f64) -> Option<f64> {
        let f = if (32.15796..=60.0).contains(&s) {
            1.364323640 - 0.066666667 * s
        } else if (-26.0..32.15796).contains(&s) {
            let c = [
                0.0,
                -3.358537058e-2,
                1.565681624e-3,
                -2.810427944e-5,
                5.844240864e-8,
                -1.562379023e-8,
                5.309217349e-15,
                -5.957839843e-12,
                2.646656573e-13,
            ];
            poly(&c, s)
        } else if (-35.0..-26.0).contains(&s) {
            let c = [
                4.320221063e3,
                1.038384026e3,
                1.065501873e2,
                6.051367875,
                2.054332446e-1,
                4.169739389e-3,
                4.687195829e-5,
                2.252755540e-7,
            ];
            -poly(&c, s)
        } else if (-38.426669071..-35.0).contains(&s) {
            16.446 - (13.0f64.powi(2) - (s + 26.210665).powi(2)).max(0.0).sqrt()
        } else if (-39.764473993..-38.426669071).contains(&s) {
            -93.576667419 - 2.747477419 * s
        } else if (-49.662510381..-39.764473993).contains(&s) {
            8.834924130
                + (20.0f64.powi(2) - (s + 58.558326413).powi(2))
                    .max(0.0)
                    .sqrt()
        } else if (-62.764705882..-49.662510381).contains(&s) {
            16.0 + (12.0f64.powi(2) - (s + 55.0).powi(2)).max(0.0).sqrt()
        } else if (-70.0..-62.764705882).contains(&s) {
            9.519259302 + (20.5f64.powi(2) - (s + 49.5).powi(2)).max(0.0).sqrt()
        } else {
            return None;
        };
        Some(f)
    }

    fn poly(c: &[f64], s: f64) -> f64 {
        c.iter().rev().fold(0.0, |acc, &k| acc * s + k)
    }
}

#[cfg(test)]
mod tests {
    use super::standard::*;
    use super::*;

    fn root() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
    }

    /// The binned interval search finds the interval a bisection finds, for knots spaced
    /// unevenly (dense patches among sparse ones, as measured profiles are) and any t inside.
    mod interval {
        use super::super::CubicSpline;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn binned_search_is_the_bisection(
                steps in proptest::collection::vec(prop_oneof![1.0e-6..1.0e-5, 1.0e-3..2.0e-2], 3..400),
                ts in proptest::collection::vec(0.0..1.0f64, 50),
            ) {
                let mut x: Vec<f64> = vec![-0.07];
                for h in &steps {
                    x.push(x[x.len() - 1] + h);
                }
                let y: Vec<f64> = x.iter().map(|v: &f64| (40.0 * v).sin() * 1e-3).collect();
                let s = CubicSpline::natural(&x, &y).expect("spline");
                let n = x.len();
                let mut at = ts.iter().map(|u| x[0] + u * (x[n - 1] - x[0])).collect::<Vec<_>>();
                at.extend(&x[1..n - 1]);
                for t in at {
                    if t <= x[0] || t >= x[n - 1] {
                        continue;
                    }
                    let bisection = x.partition_point(|&v| v <= t).clamp(1, n - 1) - 1;
                    prop_assert_eq!(s.interval(t), bisection, "t = {}", t);
                }
            }
        }
    }

    pub(crate) fn s1002() -> Profile {
        Profile::load(&root().join(S1002_FILE), LoadOptions::default())
            .expect("shipped S1002 loads")
    }

    pub(crate) fn uic60() -> Profile {
        Profile::load(
            &root().join(UIC60_FILE),
            LoadOptions {
                built_in_inclination: Some(1.0 / 40.0),
                ..LoadOptions::default()
            },
        )
        .expect("shipped UIC60 loads")
    }

    #[test]
    fn s1002_file_has_flange_at_negative_y_and_matches_the_analytic_profile() {
        let w = s1002();
        assert_eq!(w.kind(), ProfileKind::Wheel);
        // Tape circle at the origin.
        assert!(w.z(0.0).abs() < 1e-8, "z(0) = {}", w.z(0.0));
        // Flange tip (S1002 flange height 28 mm above the tape circle at S = -55..-50 mm).
        let tip = w.z(-0.055);
        assert!((tip - 0.028).abs() < 1e-4, "flange tip z = {tip}");
        // Agreement with the analytic definition at the midpoints between data points (the
        // farthest from the knots); slopes away from the section joints, where the analytic
        // curvature jumps and no C2 curve through the points can follow it.
        const JOINTS_MM: [f64; 7] = [
            32.15796,
            -26.0,
            -35.0,
            -38.426669071,
            -39.764473993,
            -49.662510381,
            -62.764705882,
        ];
        let (lo, hi) = w.range();
        let (mut max_err, mut max_slope_err, mut max_slope_err_joint): (f64, f64, f64) =
            (0.0, 0.0, 0.0);
        for p in w.points().windows(2) {
            let y = 0.5 * (p[0][0] + p[1][0]);
            let s = y * 1e3;
            if y < lo || y > hi || s < -69.0 {
                continue;
            }
            let (Some(f), Some(fp), Some(fm)) = (
                s1002_height_mm(s),
                s1002_height_mm(s + 1e-4),
                s1002_height_mm(s - 1e-4),
            ) else {
                continue;
            };
            max_err = max_err.max((w.z(y) - f * 1e-3).abs());
            let df = (fp - fm) / 2e-4;
            let e = (w.eval(y).dz - df).abs();
            if s < -62.0 {
                // The flange back (towards its vertical tangent at -70 mm) is never in contact.
                continue;
            }
            if JOINTS_MM.iter().any(|j| (s - j).abs() < 1.5) {
                max_slope_err_joint = max_slope_err_joint.max(e);
            } else {
                max_slope_err = max_slope_err.max(e);
            }
        }
        eprintln!(
            "S1002 spline vs analytic: |dz| {max_err:e} m, slope {max_slope_err:e} (joints {max_slope_err_joint:e})"
        );
        // Measured: 2.6 um, slope 2.2e-5 (1.6e-2 within 1.5 mm of a joint).
        assert!(max_err < 5e-6, "max |z - F| = {max_err} m");
        assert!(max_slope_err < 1e-4, "max slope error {max_slope_err}");
    }

    #[test]
    fn uic60_file_is_upright_towards_the_field_and_inclined_1_40() {
        let r = uic60();
        assert_eq!(r.kind(), ProfileKind::Rail);
        let (ytop, ztop) = r.top();
        // The file's origin is where the canted head is horizontal.
        assert!(
            ytop.abs() < 1e-3 && ztop.abs() < 1e-6,
            "top at {ytop}, {ztop}"
        );
        // Gauge face at negative y: 14 mm below the top, about 36 + 7.5 mm inwards.
        let g = r.inner_point_at_depth(0.014).expect("gauge point");
        assert!(g < -0.040 && g > -0.046, "gauge point {g}");
        // The head's crown (R300 centre) is inwards of the origin by 300 mm x tan: the estimate of
        // the built-in inclination from the head's symmetry.
        let est = estimate_rail_inclination(&r).expect("estimate");
        eprintln!("estimated built-in inclination of the UIC60 file: {est}");
        assert!(
            (est - 1.0 / 40.0).abs() < 0.008,
            "estimated inclination {est}"
        );
    }

    #[test]
    fn inclination_is_applied_as_a_difference() {
        let r = uic60();
        let same = r.with_inclination(1.0 / 40.0).expect("same");
        for y in [-0.03, -0.01, 0.0, 0.01, 0.02] {
            assert!((same.z(y) - r.z(y)).abs() < 1e-12);
        }
        let r20 = r.with_inclination(1.0 / 20.0).expect("1:20");
        assert!((r20.inclination() - 0.05).abs() < 1e-15);
        let (y20, z20) = r20.top();
        assert!(z20.abs() < 1e-9);
        // The top moves outwards onto the R80 arc where its slope is 1/20 in the upright frame:
        // crown + 80 mm x 0.05 + 7.5 mm (R80 centre offset) = -7.5 + 11.5 = +4 mm.
        assert!((y20 - 0.004).abs() < 1e-3, "top of the 1:20 rail at {y20}");
    }

    #[test]
    fn derivatives_and_curvature_are_consistent() {
        let w = s1002();
        for y in [-0.045, -0.02, 0.0, 0.015, 0.04] {
            let e = w.eval(y);
            let h = 1e-6;
            let dz = (w.z(y + h) - w.z(y - h)) / (2.0 * h);
            let d2 = (w.eval(y + h).dz - w.eval(y - h).dz) / (2.0 * h);
            assert!((dz - e.dz).abs() < 1e-6, "dz at {y}");
            assert!(
                (d2 - e.d2z).abs() < 1e-3 * (1.0 + e.d2z.abs()),
                "d2z at {y}"
            );
        }
        // Tread near the tape circle: S1002 curvature 2 * 1.5657e-3 /mm = 3.13 /m (concave up).
        let k = w.curvature(0.0);
        assert!((k - 3.13).abs() < 0.1, "curvature {k}");
    }

    const GOOD_PLAIN: &str = "# y z in mm\n-30, 1.0\n-20 0.5\n-10 0.2\n0 0\n5 0.05\n10 0.2\n15 0.4\n20 0.8\n25 1.3\n30 2.0\n";

    #[test]
    fn plain_files_load_and_bad_ones_are_reported_with_their_line() {
        let p = Profile::parse_plain(
            GOOD_PLAIN,
            "t.txt",
            ProfileKind::Rail,
            LoadOptions::default(),
        )
        .expect("loads");
        assert_eq!(p.points().len(), 10);
        assert!((p.points()[0][0] + 0.030).abs() < 1e-15);

        let nan = GOOD_PLAIN.replace("-10 0.2", "-10 NaN");
        match Profile::parse_plain(&nan, "t.txt", ProfileKind::Rail, LoadOptions::default()) {
            Err(ProfileError::Parse { line, .. }) => assert_eq!(line, 4),
            other => panic!("expected parse error, got {other:?}"),
        }
        let word = GOOD_PLAIN.replace("5 0.05", "5 abc");
        match Profile::parse_plain(&word, "t.txt", ProfileKind::Rail, LoadOptions::default()) {
            Err(e @ ProfileError::Parse { line: 6, .. }) => {
                assert!(e.to_string().contains("t.txt:6"))
            }
            other => panic!("expected parse error on line 6, got {other:?}"),
        }
        let back = GOOD_PLAIN.replace("15 0.4", "9 0.4");
        match Profile::parse_plain(&back, "t.txt", ProfileKind::Rail, LoadOptions::default()) {
            Err(ProfileError::NonMonotonic { line, .. }) => assert_eq!(line, 8),
            other => panic!("expected non-monotonic, got {other:?}"),
        }
        let few = "0 0\n1 1\n2 4\n";
        assert!(matches!(
            Profile::parse_plain(few, "t.txt", ProfileKind::Rail, LoadOptions::default()),
            Err(ProfileError::TooFewPoints { count: 3, .. })
        ));
        // Coordinates in metres in a mm file: 60 um wide.
        let metres: String = (0..12)
            .map(|i| format!("{} {}\n", -0.03 + 0.005 * i as f64, 0.0))
            .collect();
        assert!(matches!(
            Profile::parse_plain(&metres, "t.txt", ProfileKind::Rail, LoadOptions::default()),
            Err(ProfileError::Units { .. })
        ));
    }

    #[test]
    fn simpack_flags_are_honoured_and_bad_files_do_not_panic() {
        let body = |f: &dyn Fn(f64) -> f64| -> String {
            (0..=20)
                .map(|i| {
                    let y = 30.0 - 3.0 * i as f64;
                    format!("{y:.3} {:.6}\n", f(y))
                })
                .collect()
        };
        let file = |mirror: i32, inv: i32, unit: &str, kind: i32, body: &str| {
            format!(
                "header.begin\n type = {kind}\nheader.end\nspline.begin\n mirror.y = {mirror}\n inversion = {inv}\n units.len.f = {unit}\n point.begin\n{body} point.end\nspline.end\n"
            )
        };
        let sym = body(&|y| 0.001 * y * y);
        let a = Profile::parse_simpack(
            &file(0, 0, "1000", 0, &sym),
            "a.prr",
            LoadOptions::default(),
        )
        .expect("plain order");
        let b = Profile::parse_simpack(
            &file(1, 1, "1000", 0, &sym),
            "b.prr",
            LoadOptions::default(),
        )
        .expect("mirrored");
        // Symmetric data on symmetric knots: mirroring gives the same profile.
        assert!((a.z(0.01) - b.z(0.01)).abs() < 1e-12);
        assert!((a.z(0.01) - 1e-4).abs() < 1e-6);
        // Asymmetric data: mirroring flips it.
        let skew = body(&|y| 0.001 * y * y + 0.01 * y);
        let c = Profile::parse_simpack(
            &file(0, 0, "1000", 0, &skew),
            "c.prr",
            LoadOptions::default(),
        )
        .expect("skew");
        let d = Profile::parse_simpack(
            &file(1, 0, "1000", 0, &skew),
            "d.prr",
            LoadOptions::default(),
        )
        .expect("skew mirrored");
        assert!((c.z(0.01) - d.z(-0.01)).abs() < 1e-12);
        assert!((c.z(0.01) - d.z(0.01)).abs() > 1e-4);
        // Units: the same numbers read as metres (factor 1) are 60 m wide -> rejected.
        assert!(matches!(
            Profile::parse_simpack(&file(0, 0, "1", 0, &sym), "e.prr", LoadOptions::default()),
            Err(ProfileError::Units { .. })
        ));
        // A wheel whose largest z is at +y has its flange on the wrong side.
        let rising = body(&|y| 0.01 * (y + 30.0));
        assert!(matches!(
            Profile::parse_simpack(
                &file(0, 0, "1000", 1, &rising),
                "f.prw",
                LoadOptions::default()
            ),
            Err(ProfileError::Shape { .. })
        ));
        assert!(
            Profile::parse_simpack(
                &file(1, 0, "1000", 1, &rising),
                "g.prw",
                LoadOptions::default()
            )
            .is_ok()
        );
        // Garbage never panics.
        for text in [
            "",
            "point.begin\n",
            "header.begin\ntype = 7\nheader.end\n",
            "point.begin\n1 2\npoint.end\n",
            "spline.begin\nunits.len.f = x\n",
        ] {
            assert!(Profile::parse_simpack(text, "g.prr", LoadOptions::default()).is_err());
        }
    }

    #[test]
    fn the_shipped_wheel_without_its_mirror_flag_is_rejected() {
        let text = std::fs::read_to_string(root().join(S1002_FILE)).expect("read");
        let unmirrored = text.replace("mirror.y       =  1", "mirror.y       =  0");
        assert!(unmirrored != text);
        assert!(matches!(
            Profile::parse_simpack(&unmirrored, "s.prw", LoadOptions::default()),
            Err(ProfileError::Shape { .. })
        ));
    }
}
