//! Target time histories of the correction engine (thesis section 6.3, Figure 6.2): the six
//! wheel-rail contact force components y_k^ref(t), k = 1..6 (vertical, lateral and longitudinal
//! on the left and right wheel), and the wheelset's angle of attack, of the rig's wheelset running
//! on track (Table 6.1's cases: with its half-bogie, [`rig_plant::track_plant::TrackPlant`], or
//! as the leading wheelset of a whole bogie, [`rig_plant::track_bogie::BogiePlant`], see
//! [`VehicleKind`]) or from another MBS tool (CSV).
//!
//! Besides the forces a target file carries the running speed V (m/s) and the signed track
//! curvature kappa (1/m, > 0 for a left-hand curve) at every sample: the physical-based
//! references need V for the roller speed and V kappa for the speed difference, and the
//! deviations (6.1) are averaged over the full curve, found from kappa
//! ([`Targets::full_curve`]).
//!
//! Frames and signs are the track plant's: x along the track tangent, y to the LEFT in the plane
//! of the rails, z normal to it; forces on the wheels, N; angle of attack from the track tangent,
//! rad, positive counter-clockwise.
//!
//! # CSV form
//!
//! The dialect of every table of `rig` ([`rig_config::time_history::csv_reader`]: header line,
//! `#` comments, fields trimmed); the header names every column as `name [unit]`, in any order:
//! `time [s]`, `speed [m/s|km/h]`, `curvature [1/m|1/km]`, `vertical_left`, `vertical_right`,
//! `lateral_left`, `lateral_right`, `longitudinal_left`, `longitudinal_right` (`[N|kN|MN]`) and
//! `angle_of_attack [rad|mrad|deg]`. Every column is required, none may repeat, time increases
//! strictly. Problems are reported with file, line and column.

use rig_config::LoadedRig;
use rig_config::diag::{Diagnostic, Diagnostics};
use rig_config::time_history::{csv_reader, numeric_rows, time_increases};
use rig_plant::geometry::GeometryTable;
use rig_plant::rig::RigPlantError;
use rig_plant::track::{TrackCase, TrackError, TrackRun};
use rig_plant::track_bogie::{BogieFrame, BogiePlant};
use rig_plant::track_plant::{TrackOptions, TrackOutput, TrackPlant};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The six contact force components of (6.1), k = 1..6 in the thesis' order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Component {
    VerticalLeft,
    VerticalRight,
    LateralLeft,
    LateralRight,
    LongitudinalLeft,
    LongitudinalRight,
}

impl Component {
    pub const ALL: [Component; 6] = [
        Component::VerticalLeft,
        Component::VerticalRight,
        Component::LateralLeft,
        Component::LateralRight,
        Component::LongitudinalLeft,
        Component::LongitudinalRight,
    ];

    /// Index 0..6 (k - 1).
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Component::VerticalLeft => "vertical_left",
            Component::VerticalRight => "vertical_right",
            Component::LateralLeft => "lateral_left",
            Component::LateralRight => "lateral_right",
            Component::LongitudinalLeft => "longitudinal_left",
            Component::LongitudinalRight => "longitudinal_right",
        }
    }

    /// The component in a set of contact forces.
    pub fn of(self, f: &rig_plant::plant::ContactForces) -> f64 {
        match self {
            Component::VerticalLeft => f.vertical_left,
            Component::VerticalRight => f.vertical_right,
            Component::LateralLeft => f.lateral_left,
            Component::LateralRight => f.lateral_right,
            Component::LongitudinalLeft => f.longitudinal_left,
            Component::LongitudinalRight => f.longitudinal_right,
        }
    }
}

/// Target time histories, SI units (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Targets {
    /// Sample times, s, strictly increasing.
    pub time: Vec<f64>,
    /// Running speed V, m/s.
    pub speed: Vec<f64>,
    /// Signed track curvature kappa, 1/m (> 0 left-hand).
    pub curvature: Vec<f64>,
    /// `forces[k][n]`: component [`Component::ALL`]`[k]` at `time[n]`, N.
    pub forces: [Vec<f64>; 6],
    /// Angle of attack, rad.
    pub angle_of_attack: Vec<f64>,
}

/// Errors of target generation and target files.
#[derive(Debug, Error)]
pub enum TargetsError {
    #[error("Table 6.1 has cases 1 to 15, not {0}")]
    UnknownCase(usize),
    #[error("track: {0}")]
    Track(#[from] TrackError),
    #[error("track plant: {0}")]
    Plant(#[from] RigPlantError),
    #[error("{what} = {value} is invalid: {expected}")]
    Option {
        what: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("{0}")]
    File(Diagnostics),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// How targets are simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetOptions {
    /// Output sample rate, Hz (the integration step divides the sample period).
    pub sample_rate_hz: f64,
    /// Integration step of the track plant, s.
    pub dt: f64,
    /// Vehicle around the wheelset.
    pub track: TrackOptions,
    /// What holds the wheelset's half-bogie: the whole bogie with its second wheelset, or a yaw
    /// spring ([`TrackPlant`]).
    pub vehicle: Vehicle,
}

/// The vehicle the target wheelset runs in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vehicle {
    /// The wheelset's half-bogie held in yaw by a spring towards a bogie frame's yaw at the
    /// leading axle ([`TrackPlant`]).
    HalfBogie,
    /// The leading wheelset of a whole bogie ([`BogiePlant`]).
    Bogie(BogieFrame),
}

/// The plant that generates targets.
pub enum TargetPlant {
    HalfBogie(Box<TrackPlant>),
    Bogie(Box<BogiePlant>),
}

impl TargetPlant {
    fn step(&mut self, dt: f64) -> TrackOutput {
        match self {
            TargetPlant::HalfBogie(p) => p.step(dt),
            TargetPlant::Bogie(p) => p.step(dt),
        }
    }
}

impl TargetOptions {
    /// 100 Hz samples of a 1 ms integration, the vehicle of [`TrackOptions::for_rig`] around
    /// the wheelset's half-bogie ([`VehicleKind::HalfBogie`]).
    pub fn for_rig(rig: &LoadedRig) -> TargetOptions {
        Self::for_vehicle(rig, VehicleKind::HalfBogie)
    }

    /// [`TargetOptions::for_rig`] with the vehicle `kind`; the bogie's frame is
    /// [`BogieFrame::for_rig`].
    pub fn for_vehicle(rig: &LoadedRig, kind: VehicleKind) -> TargetOptions {
        let track = TrackOptions::for_rig(rig);
        TargetOptions {
            sample_rate_hz: 100.0,
            dt: 1.0e-3,
            track,
            vehicle: match kind {
                VehicleKind::HalfBogie => Vehicle::HalfBogie,
                VehicleKind::Bogie => {
                    Vehicle::Bogie(BogieFrame::for_rig(rig, track.semi_wheelbase))
                }
            },
        }
    }
}

/// Which vehicle a case of Table 6.1 is simulated with (the `--vehicle` flag).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum VehicleKind {
    /// The rig's wheelset and half-bogie, the half-bogie held in yaw by a spring towards the
    /// yaw of a bogie frame at its leading axle ([`TrackPlant`]).
    #[default]
    HalfBogie,
    /// The leading wheelset of a whole bogie: two of the rig's wheelsets under one frame
    /// ([`BogiePlant`]).
    Bogie,
}

/// Case `n` of Table 6.1 (1-15) and its run along the track.
pub fn case(n: usize) -> Result<(TrackCase, TrackRun), TargetsError> {
    let c = TrackCase::table_6_1(n).ok_or(TargetsError::UnknownCase(n))?;
    let run = c.run()?;
    Ok((c, run))
}

/// Simulates case `n` of Table 6.1 from start to end ([`TrackCase::duration`]).
/// `table`: a geometry table built for `Surface::Rail` (None: built here, a few seconds).
pub fn simulate_case(
    rig: &LoadedRig,
    table: Option<GeometryTable>,
    n: usize,
    options: &TargetOptions,
) -> Result<Targets, TargetsError> {
    let (c, run) = case(n)?;
    simulate(rig, table, run, c.duration(), options, |_, _| {})
}

/// Runs the wheelset along `run` for `duration` s and samples the contact forces, the angle of
/// attack, speed and curvature at `options.sample_rate_hz` (first sample one period after the
/// start). `inspect` sees the plant and its output at every sample (for checks of its state).
pub fn simulate(
    rig: &LoadedRig,
    table: Option<GeometryTable>,
    run: TrackRun,
    duration: f64,
    options: &TargetOptions,
    mut inspect: impl FnMut(&TargetPlant, &TrackOutput),
) -> Result<Targets, TargetsError> {
    let bad = |what, value, expected| TargetsError::Option {
        what,
        value,
        expected,
    };
    if !(options.dt.is_finite() && options.dt > 0.0 && options.dt <= 0.01) {
        return Err(bad("dt", options.dt, "0 < dt <= 0.01 s"));
    }
    let rate = options.sample_rate_hz;
    if !(rate.is_finite() && rate > 0.0 && rate <= 1.0 / options.dt) {
        return Err(bad("sample_rate_hz", rate, "0 < rate <= 1/dt"));
    }
    if !(duration.is_finite() && duration > 0.0 && duration <= 3600.0) {
        return Err(bad("duration", duration, "0 < duration <= 3600 s"));
    }
    let per_sample = ((1.0 / rate) / options.dt).round().max(1.0) as u64;
    let samples = (duration * rate).floor() as u64;
    if samples < 2 {
        return Err(bad("duration", duration, "at least two sample periods"));
    }
    let o = options.track;
    let mut plant = match (options.vehicle, table) {
        (Vehicle::HalfBogie, Some(t)) => {
            TargetPlant::HalfBogie(Box::new(TrackPlant::with_table(rig, t, run, o)?))
        }
        (Vehicle::HalfBogie, None) => {
            TargetPlant::HalfBogie(Box::new(TrackPlant::new(rig, run, o)?))
        }
        (Vehicle::Bogie(f), Some(t)) => {
            TargetPlant::Bogie(Box::new(BogiePlant::with_table(rig, t, run, o, f)?))
        }
        (Vehicle::Bogie(f), None) => TargetPlant::Bogie(Box::new(BogiePlant::new(rig, run, o, f)?)),
    };
    let mut t = Targets::with_capacity(samples as usize);
    for _ in 0..samples {
        let mut out = TrackOutput::default();
        for _ in 0..per_sample {
            out = plant.step(options.dt);
        }
        let st = run.at(out.time);
        t.time.push(out.time);
        t.speed.push(out.speed);
        t.curvature.push(st.point.curvature);
        for c in Component::ALL {
            t.forces[c.index()].push(c.of(&out.contact));
        }
        t.angle_of_attack.push(out.angle_of_attack);
        inspect(&plant, &out);
    }
    Ok(t)
}

/// A column of a target file: name, accepted units with their factors to SI.
struct Column {
    name: &'static str,
    units: &'static [(&'static str, f64)],
}

const FORCE: &[(&str, f64)] = &[("N", 1.0), ("kN", 1e3), ("MN", 1e6)];
const ANGLE: &[(&str, f64)] = &[
    ("rad", 1.0),
    ("mrad", 1e-3),
    ("deg", std::f64::consts::PI / 180.0),
];

/// Columns in the order written: time, speed, curvature, the six forces, angle of attack.
const COLUMNS: [Column; 10] = [
    Column {
        name: "time",
        units: &[("s", 1.0)],
    },
    Column {
        name: "speed",
        units: &[("m/s", 1.0), ("km/h", 1.0 / 3.6)],
    },
    Column {
        name: "curvature",
        units: &[("1/m", 1.0), ("1/km", 1e-3)],
    },
    Column {
        name: "vertical_left",
        units: FORCE,
    },
    Column {
        name: "vertical_right",
        units: FORCE,
    },
    Column {
        name: "lateral_left",
        units: FORCE,
    },
    Column {
        name: "lateral_right",
        units: FORCE,
    },
    Column {
        name: "longitudinal_left",
        units: FORCE,
    },
    Column {
        name: "longitudinal_right",
        units: FORCE,
    },
    Column {
        name: "angle_of_attack",
        units: ANGLE,
    },
];

fn units_list(c: &Column) -> String {
    c.units.iter().map(|u| u.0).collect::<Vec<_>>().join(", ")
}

fn diag(file: &Path, line: usize, col: usize, field: &str, message: String) -> Diagnostic {
    Diagnostic {
        file: file.to_path_buf(),
        line,
        col,
        field: field.to_string(),
        message,
        allowed: None,
    }
}

impl Targets {
    fn with_capacity(n: usize) -> Targets {
        Targets {
            time: Vec::with_capacity(n),
            speed: Vec::with_capacity(n),
            curvature: Vec::with_capacity(n),
            forces: std::array::from_fn(|_| Vec::with_capacity(n)),
            angle_of_attack: Vec::with_capacity(n),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// One force component's time history.
    pub fn force(&self, c: Component) -> &[f64] {
        &self.forces[c.index()]
    }

    /// The full curve: the sample indices `a..b` (first and one past the last) of the longest run
    /// of samples whose |kappa| is at least `(1 - 1e-6) max |kappa|` — the circular curve between
    /// the two transitions. `None` for a track without curvature (a tangent).
    pub fn full_curve(&self) -> Option<std::ops::Range<usize>> {
        let kmax = self.curvature.iter().fold(0.0_f64, |m, k| m.max(k.abs()));
        if kmax <= 0.0 {
            return None;
        }
        let inside = |k: &f64| k.abs() >= (1.0 - 1e-6) * kmax;
        let mut best = 0..0;
        let mut start = None;
        for (i, k) in self.curvature.iter().enumerate() {
            match (inside(k), start) {
                (true, None) => start = Some(i),
                (false, Some(a)) => {
                    if i - a > best.len() {
                        best = a..i;
                    }
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(a) = start
            && self.len() - a > best.len()
        {
            best = a..self.len();
        }
        Some(best)
    }

    /// Time mean of `values` over the sample range `r` (plain sample mean: the samples are
    /// equally spaced in the files `rig` writes).
    pub fn mean(values: &[f64], r: std::ops::Range<usize>) -> f64 {
        let s = &values[r.clone()];
        if s.is_empty() {
            0.0
        } else {
            s.iter().sum::<f64>() / s.len() as f64
        }
    }

    /// The CSV text (module doc), SI units, 17 significant digits (round-trips exactly).
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(200 * (self.len() + 1));
        s.push_str("# rig targets: contact forces on the wheels (track frame), angle of attack\n");
        let header: Vec<String> = COLUMNS
            .iter()
            .map(|c| format!("{} [{}]", c.name, c.units[0].0))
            .collect();
        s.push_str(&header.join(","));
        s.push('\n');
        for n in 0..self.len() {
            let mut row = [0.0; 10];
            row[0] = self.time[n];
            row[1] = self.speed[n];
            row[2] = self.curvature[n];
            for k in 0..6 {
                row[3 + k] = self.forces[k][n];
            }
            row[9] = self.angle_of_attack[n];
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                let _ = write!(s, "{v:e}");
            }
            s.push('\n');
        }
        s
    }

    /// Writes [`Targets::to_csv`] to `path`.
    pub fn write(&self, path: &Path) -> Result<(), TargetsError> {
        std::fs::write(path, self.to_csv()).map_err(|source| TargetsError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads and validates a target file.
    pub fn load(path: &Path) -> Result<Targets, TargetsError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            TargetsError::File(Diagnostics::whole_file(
                path,
                format!("cannot read target file: {e}"),
            ))
        })?;
        Self::parse(path, &text)
    }

    /// As [`Targets::load`], from text already read; `file` names the text in messages.
    pub fn parse(file: &Path, text: &str) -> Result<Targets, TargetsError> {
        let mut problems = Diagnostics::default();
        let mut reader = csv_reader(text);
        let headers = match reader.headers() {
            Ok(h) => h.clone(),
            Err(e) => {
                return Err(TargetsError::File(Diagnostics(vec![diag(
                    file,
                    1,
                    1,
                    "",
                    format!("cannot read the header: {e}"),
                )])));
            }
        };
        let header_line = rig_config::time_history::header_line(text);
        let names = COLUMNS.map(|c| c.name).join(", ");
        // Which file column holds each of COLUMNS, with its factor to SI.
        let mut at: [Option<(usize, f64)>; 10] = [None; 10];
        for (i, h) in headers.iter().enumerate() {
            let Some((name, unit)) = rig_config::time_history::split_header(h) else {
                let mut d = diag(
                    file,
                    header_line,
                    i + 1,
                    h,
                    format!("column {} header `{h}` is not `name [unit]`", i + 1),
                );
                d.allowed = Some(names.clone());
                problems.push(d);
                continue;
            };
            let Some(j) = COLUMNS.iter().position(|c| c.name == name) else {
                let mut d = diag(
                    file,
                    header_line,
                    i + 1,
                    name,
                    format!("unknown column `{name}`"),
                );
                d.allowed = Some(names.clone());
                problems.push(d);
                continue;
            };
            if at[j].is_some() {
                problems.push(diag(
                    file,
                    header_line,
                    i + 1,
                    name,
                    "column given twice".into(),
                ));
                continue;
            }
            match COLUMNS[j].units.iter().find(|u| u.0 == unit) {
                Some(&(_, f)) => at[j] = Some((i, f)),
                None => {
                    let mut d = diag(
                        file,
                        header_line,
                        i + 1,
                        name,
                        format!("unit `{unit}` is not a unit of `{name}`"),
                    );
                    d.allowed = Some(units_list(&COLUMNS[j]));
                    problems.push(d);
                }
            }
        }
        let mut missing = Vec::new();
        for (j, c) in COLUMNS.iter().enumerate() {
            if at[j].is_none() && !problems.iter().any(|d| d.field == c.name) {
                missing.push(format!("{} [{}]", c.name, c.units[0].0));
            }
        }
        if !missing.is_empty() {
            problems.push(diag(
                file,
                header_line,
                1,
                "",
                format!("the header lacks the column(s) {}", missing.join(", ")),
            ));
        }
        if !problems.is_empty() {
            return Err(TargetsError::File(problems));
        }
        let cols: [(usize, f64); 10] = at.map(|a| a.unwrap_or((0, 1.0)));
        let mut t = Targets::with_capacity(0);
        numeric_rows(
            &mut reader,
            file,
            &headers,
            &cols,
            &mut problems,
            |line, row, problems| {
                if !time_increases(
                    file,
                    line,
                    cols[0].0,
                    row[0],
                    t.time.last().copied(),
                    problems,
                ) {
                    return;
                }
                t.time.push(row[0]);
                t.speed.push(row[1]);
                t.curvature.push(row[2]);
                for k in 0..6 {
                    t.forces[k].push(row[3 + k]);
                }
                t.angle_of_attack.push(row[9]);
            },
        );
        if problems.is_empty() && t.len() < 2 {
            problems.push(diag(
                file,
                header_line,
                1,
                "",
                format!("{} sample(s); targets need at least 2", t.len()),
            ));
        }
        if problems.is_empty() {
            Ok(t)
        } else {
            Err(TargetsError::File(problems))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Targets {
        Targets {
            time: vec![0.01, 0.02, 0.03],
            speed: vec![45.0; 3],
            curvature: vec![0.0, 1.0 / 2000.0, 1.0 / 2000.0],
            forces: std::array::from_fn(|k| vec![1.0e5 + k as f64, -3.25e3, 0.1 / 3.0]),
            angle_of_attack: vec![0.0, 1.0e-3, -2.5e-4],
        }
    }

    #[test]
    fn csv_round_trips_to_the_bit() {
        let t = sample();
        let back = Targets::parse(Path::new("t.csv"), &t.to_csv()).expect("reads");
        assert_eq!(back, t);
    }

    #[test]
    fn units_convert_and_columns_may_be_reordered() {
        let text = "angle_of_attack [mrad],time [s],speed [km/h],curvature [1/km],\
            vertical_left [kN],vertical_right [N],lateral_left [N],lateral_right [N],\
            longitudinal_left [N],longitudinal_right [MN]\n\
            2,0,162,0.5,100,1,2,3,4,0.001\n3,0.1,162,0.5,100,1,2,3,4,0.001\n";
        let t = Targets::parse(Path::new("t.csv"), text).expect("reads");
        assert_eq!(t.time, vec![0.0, 0.1]);
        assert!((t.speed[0] - 45.0).abs() < 1e-12);
        assert!((t.curvature[0] - 5e-4).abs() < 1e-18);
        assert_eq!(t.force(Component::VerticalLeft)[0], 1.0e5);
        assert_eq!(t.force(Component::LongitudinalRight)[0], 1.0e3);
        assert!((t.angle_of_attack[1] - 3e-3).abs() < 1e-18);
    }

    fn err(text: &str) -> Diagnostics {
        match Targets::parse(Path::new("t.csv"), text) {
            Err(TargetsError::File(d)) => d,
            other => panic!("expected file problems, got {other:?}"),
        }
    }

    #[test]
    fn bad_files_name_file_line_and_column() {
        let good = sample().to_csv();
        // A bad unit: header line 2 (line 1 is the comment), column 4.
        let d = err(&good.replacen("vertical_left [N]", "vertical_left [kg]", 1));
        assert_eq!((d.0[0].line, d.0[0].col), (2, 4), "{d}");
        assert!(
            d.to_string()
                .starts_with("t.csv:2:4: vertical_left: unit `kg`"),
            "{d}"
        );
        // A missing column and an unknown one.
        let d = err(&good.replacen("lateral_right [N]", "lateral_rite [N]", 1));
        let s = d.to_string();
        assert!(s.contains("unknown column `lateral_rite`"), "{s}");
        assert!(s.contains("lacks the column(s) lateral_right [N]"), "{s}");
        // A bad number on data line 4, column 5.
        let mut lines: Vec<String> = good.lines().map(String::from).collect();
        let mut f: Vec<String> = lines[3].split(',').map(String::from).collect();
        f[4] = "abc".into();
        lines[3] = f.join(",");
        let d = err(&lines.join("\n"));
        assert_eq!((d.0[0].line, d.0[0].col), (4, 5), "{d}");
        assert!(
            d.to_string().contains("`abc` is not a finite number"),
            "{d}"
        );
        // Time not increasing.
        let mut lines: Vec<String> = good.lines().map(String::from).collect();
        lines[4] = lines[3].clone();
        let d = err(&lines.join("\n"));
        assert_eq!(
            (d.0[0].line, d.0[0].col, d.0[0].field.as_str()),
            (5, 1, "time"),
            "{d}"
        );
        // Too short a row.
        let d = err(&format!("{good}1,2\n"));
        assert!(d.to_string().contains("row has 2 fields"), "{d}");
    }

    #[test]
    fn full_curve_is_the_longest_run_at_the_largest_curvature() {
        let mut t = sample();
        t.time = (1..=8).map(|k| k as f64).collect();
        t.curvature = vec![0.0, 1e-4, 5e-4, 5e-4, 5e-4, 2e-4, 0.0, 5e-4];
        t.speed = vec![45.0; 8];
        t.forces = std::array::from_fn(|_| vec![0.0; 8]);
        t.angle_of_attack = vec![0.0; 8];
        assert_eq!(t.full_curve(), Some(2..5));
        t.curvature = vec![0.0; 8];
        assert_eq!(t.full_curve(), None);
        assert_eq!(Targets::mean(&[1.0, 2.0, 3.0, 6.0], 1..4), 11.0 / 3.0);
    }
}
