//! First actuator references R_{i,1}(t) by the physical-based method (thesis section 5.4.1, the
//! simple method of [23] that starts the iteration of Figure 6.2): from the target contact forces
//! and angle of attack, the quasi-static balance of the wheelset and half-bogie on the rig gives
//! what each actuator must do for the rollers to see the target forces.
//!
//! Balance of wheelset + half-bogie on the rig (thesis frame: x forwards, y LEFT, z up; the
//! actuators push the half-bogie down at y = +-b and to the left; W = (m_w + m_b) g; l0 the
//! lateral distance of the tape circles from the wheelset centre, r0 the wheel radius; Q_i, Y_i,
//! X_i the vertical, lateral and longitudinal target forces on wheel i):
//!
//! * vertical: `F_vl + F_vr = Q_l + Q_r - W` (the targets' vertical loads minus the weights);
//! * roll about the axle: `b (F_vl - F_vr) = l0 (Q_l - Q_r) + r0 (Y_l + Y_r)` (the lateral
//!   actuator and the suspension act at axle height in the plant model);
//! * lateral: `F_lat = -(Y_l + Y_r)` (the actuator supplies what the rails would react);
//! * yaw of the wheelset on the primary suspension (yaw stiffness 2 b^2 k_x, (4.2)) under the
//!   contact yaw moment `-l0 (X_l - X_r)`: the half-bogie's yaw reference
//!   `psi_b = alpha + l0 (X_l - X_r) / (2 b^2 k_x)`, alpha the target angle of attack;
//! * roller surface speed `V`; with the differential gear (`rollers.coupling = "differential"`)
//!   the surface-speed difference right minus left that the rails have relative to a wheelset
//!   frame turning at V kappa: `2 V kappa l0` (the outer rail of a curve runs longer).
//!
//! A real test cannot start at the targets' first values: the supervisor's rate limits start
//! every reference at 0 and the interlocks hold traction until both vertical loads reach their
//! minimum and the excitation until the rollers turn. The references therefore begin with a
//! preparation like Figure 5.3's: vertical load to its first values (T1), roller speed to V
//! (Td), lateral force, yaw and speed difference to their first values (Ts31), a hold; each ramp
//! at [`PREP_RATE_FRACTION`] of the rig file's rate limit. Target time t is rig time
//! `t + offset` ([`References::offset`]).

use super::targets::{Component, Targets};
use crate::reference::apply_correction;
use rig_config::diag::Diagnostics;
use rig_config::test_file::{CorrectionFactors, Mode, TestConfig, TestInfo, TimeHistoryRef};
use rig_config::time_history::TimeHistory;
use rig_config::{Channel, LoadedRig, LoadedTest};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Fraction of the rig file's rate limit the preparation ramps use.
pub const PREP_RATE_FRACTION: f64 = 0.8;

/// The name the in-memory time history goes by in messages.
const IN_MEMORY_CSV: &str = "references.csv";

/// Hold between the end of the preparation ramps and the first target sample, s.
pub const PREP_HOLD_S: f64 = 1.0;

#[derive(Debug, Error)]
pub enum ReferencesError {
    #[error("targets have {0} samples; references need at least 2")]
    TooShort(usize),
    #[error("rig file: {what} = {value} must be positive and finite")]
    Rig { what: &'static str, value: f64 },
    #[error("references do not read back as a time history: {0}")]
    Parse(Diagnostics),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Reference time histories for the six channels, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct References {
    /// Rig times, s, from 0, strictly increasing.
    pub time: Vec<f64>,
    /// `values[c][n]`: channel [`Channel::ALL`]`[c]` at `time[n]`.
    pub values: [Vec<f64>; 6],
    /// Rig time of target time 0, s: target sample n is at rig time `targets.time[n] + offset`.
    pub offset: f64,
    /// Index of the first target sample in `time` (the samples before it are the preparation).
    pub first_target: usize,
    /// Whether the speed difference is driven (the rig has a differential gear).
    pub differential: bool,
    /// Index in `time` from which correction factors apply in full ([`References::corrected`]):
    /// the first target sample off the leading tangent (`first_target` if there is none).
    pub full_factors_from: usize,
}

/// What the balance needs of the rig file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Balance {
    /// Weight of wheelset and half-bogie W, N.
    pub weight: f64,
    /// Half distance b of the vertical actuators (and primary suspensions), m.
    pub b: f64,
    /// Tape-circle half distance l0, m.
    pub l0: f64,
    /// Wheel radius r0, m.
    pub r0: f64,
    /// Primary yaw stiffness 2 b^2 k_x, N m/rad.
    pub yaw_stiffness: f64,
}

impl Balance {
    pub fn for_rig(rig: &LoadedRig) -> Result<Balance, ReferencesError> {
        let c = &rig.config;
        let pos = |what: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(value)
            } else {
                Err(ReferencesError::Rig { what, value })
            }
        };
        let b = pos(
            "primary_suspension.half_gauge_b_m",
            c.primary_suspension.half_gauge_b_m,
        )?;
        let kx = pos(
            "primary_suspension.kx_n_per_m",
            c.primary_suspension.kx_n_per_m,
        )?;
        Ok(Balance {
            weight: (c.wheelset.mass_kg + c.half_bogie.mass_kg) * rig_plant::track::G,
            b,
            l0: pos(
                "tape-circle half distance",
                rig_plant::setup::profile_setup(rig).tape_circle_half_distance(),
            )?,
            r0: pos("geometry.wheel_radius_m", c.geometry.wheel_radius_m)?,
            yaw_stiffness: 2.0 * b * b * kx,
        })
    }

    /// The six references at one target sample: `[F_vl, F_vr, F_lat, psi_b, V, dV]` (module
    /// doc); `differential` false gives dV = 0.
    pub fn at(&self, t: &Targets, n: usize, differential: bool) -> [f64; 6] {
        let f = |c: Component| t.forces[c.index()][n];
        let (ql, qr) = (f(Component::VerticalLeft), f(Component::VerticalRight));
        let sum_y = f(Component::LateralLeft) + f(Component::LateralRight);
        let sum = ql + qr - self.weight;
        let diff = (self.l0 * (ql - qr) + self.r0 * sum_y) / self.b;
        let yaw = t.angle_of_attack[n]
            + self.l0 * (f(Component::LongitudinalLeft) - f(Component::LongitudinalRight))
                / self.yaw_stiffness;
        let v = t.speed[n];
        let dv = if differential {
            2.0 * v * t.curvature[n] * self.l0
        } else {
            0.0
        };
        [0.5 * (sum + diff), 0.5 * (sum - diff), -sum_y, yaw, v, dv]
    }
}

/// The physical-based references of `targets` on `rig`, preparation first (module doc).
pub fn physical_based(rig: &LoadedRig, targets: &Targets) -> Result<References, ReferencesError> {
    if targets.len() < 2 {
        return Err(ReferencesError::TooShort(targets.len()));
    }
    let bal = Balance::for_rig(rig)?;
    let differential = matches!(
        rig.config.rollers.coupling,
        rig_config::rig::RollerCoupling::Differential
    );
    let rates = crate::supervisor::rate_limits(&rig.config.rate_limits);
    for (c, r) in Channel::ALL.iter().zip(rates) {
        if !(r.is_finite() && r > 0.0) {
            return Err(ReferencesError::Rig {
                what: match c {
                    Channel::VerticalLeft | Channel::VerticalRight => {
                        "rate_limits.vertical_n_per_s"
                    }
                    Channel::Lateral => "rate_limits.lateral_n_per_s",
                    Channel::Yaw => "rate_limits.yaw_rad_per_s",
                    Channel::Speed => "rate_limits.speed_m_per_s2",
                    Channel::SpeedDifference => "rate_limits.speed_difference_m_per_s2",
                },
                value: r,
            });
        }
    }
    let first = bal.at(targets, 0, differential);
    let ramp = |chs: &[Channel]| {
        chs.iter()
            .map(|c| first[c.index()].abs() / (PREP_RATE_FRACTION * rates[c.index()]))
            .fold(0.0, f64::max)
    };
    let t1 = ramp(&[Channel::VerticalLeft, Channel::VerticalRight]);
    let td = ramp(&[Channel::Speed]);
    let ts = ramp(&[Channel::Lateral, Channel::Yaw, Channel::SpeedDifference]);
    let mut knots: Vec<(f64, [f64; 6])> = vec![(0.0, [0.0; 6])];
    let mut now = [0.0; 6];
    let mut t = 0.0;
    for (dur, chs) in [
        (t1, &[Channel::VerticalLeft, Channel::VerticalRight][..]),
        (td, &[Channel::Speed][..]),
        (
            ts,
            &[Channel::Lateral, Channel::Yaw, Channel::SpeedDifference][..],
        ),
    ] {
        if dur > 0.0 {
            for c in chs {
                now[c.index()] = first[c.index()];
            }
            t += dur;
            knots.push((t, now));
        }
    }
    t += PREP_HOLD_S;
    let offset = t - targets.time[0];
    let tangent = targets
        .curvature
        .iter()
        .take_while(|k| **k == 0.0)
        .count()
        .min(targets.len() - 1);
    let mut r = References {
        time: Vec::with_capacity(knots.len() + targets.len()),
        values: std::array::from_fn(|_| Vec::with_capacity(knots.len() + targets.len())),
        offset,
        first_target: knots.len(),
        differential,
        full_factors_from: knots.len() + tangent,
    };
    for (t, v) in knots {
        r.time.push(t);
        for (col, x) in r.values.iter_mut().zip(v) {
            col.push(x);
        }
    }
    for n in 0..targets.len() {
        let v = bal.at(targets, n, differential);
        r.time.push(targets.time[n] + offset);
        for (col, x) in r.values.iter_mut().zip(v) {
            col.push(x);
        }
    }
    Ok(r)
}

impl References {
    /// R_{i,j}(t) = R_{i,1}(t) F_i (6.2), F_i the product of the factors of all iterations so far
    /// (`f`), applied to the target part of the references ([`crate::reference::apply_correction`]:
    /// vertical left/right, lateral, yaw, speed difference; the roller speed is not corrected).
    ///
    /// The preparation does not depend on `f` (it ends on the first references' values, so it
    /// is run once for all iterations), and the factors are faded in linearly over the targets'
    /// leading tangent, from 1 at the first target sample to `f` at [`Self::full_factors_from`];
    /// from there on, and so over the whole averaging window of (6.1), the references are exactly
    /// R_{i,1} F_i. Targets without a leading tangent get `f` from their first sample (a step
    /// that the supervisor's rate limits shape).
    pub fn corrected(&self, f: &CorrectionFactors) -> References {
        let mut r = self.clone();
        let (a, b) = (self.first_target, self.full_factors_from);
        let (ta, tb) = (self.time[a], self.time[b]);
        let lerp = |x: f64, w: f64| 1.0 + (x - 1.0) * w;
        for n in a..self.time.len() {
            let w = if n >= b || tb <= ta {
                1.0
            } else {
                (self.time[n] - ta) / (tb - ta)
            };
            let fw = CorrectionFactors {
                vertical_left: lerp(f.vertical_left, w),
                vertical_right: lerp(f.vertical_right, w),
                lateral: lerp(f.lateral, w),
                yaw: lerp(f.yaw, w),
                differential: lerp(f.differential, w),
            };
            let mut row: [f64; 6] = std::array::from_fn(|c| self.values[c][n]);
            apply_correction(&mut row, &fw);
            for (col, v) in r.values.iter_mut().zip(row) {
                col[n] = v;
            }
        }
        r
    }

    /// The time history a test file written by [`Self::write_test`] replays, read through the
    /// same CSV parser from the same text (so the numbers are the file's to the bit).
    pub fn time_history(&self) -> Result<TimeHistory, ReferencesError> {
        let names: Vec<String> = self
            .channels()
            .iter()
            .map(|c| c.name().to_string())
            .collect();
        rig_config::time_history::parse(Path::new(IN_MEMORY_CSV), &self.to_csv(), &names)
            .map_err(ReferencesError::Parse)
    }

    /// The test of [`Self::write_test`] in memory (no file is written or read), for batch
    /// virtual tests.
    pub fn test(&self, name: &str) -> Result<LoadedTest, ReferencesError> {
        let th = self.time_history()?;
        let config = TestConfig {
            test: TestInfo {
                name: name.to_string(),
                mode: Mode::TimeHistory,
                duration_s: None,
                log: None,
            },
            correction: CorrectionFactors::default(),
            sequence: None,
            time_history: Some(TimeHistoryRef {
                file: PathBuf::from(IN_MEMORY_CSV),
                channels: th.channels.iter().map(|c| c.name().to_string()).collect(),
            }),
            setup: None,
        };
        Ok(LoadedTest {
            path: PathBuf::from("references.toml"),
            text: self.to_toml(name, IN_MEMORY_CSV, ""),
            config,
            time_history: Some(th),
        })
    }

    /// The channels the time-history file carries (the speed difference only with the
    /// differential gear).
    pub fn channels(&self) -> Vec<Channel> {
        Channel::ALL
            .into_iter()
            .filter(|c| self.differential || *c != Channel::SpeedDifference)
            .collect()
    }

    /// The time-history CSV: `time [s]` and `<channel> [<SI unit>]` (mode 4's form).
    pub fn to_csv(&self) -> String {
        let chs = self.channels();
        let mut s = String::with_capacity(120 * (self.time.len() + 1));
        s.push_str("time [s]");
        for c in &chs {
            let _ = write!(s, ",{} [{}]", c.name(), c.quantity().si_unit());
        }
        s.push('\n');
        for n in 0..self.time.len() {
            let _ = write!(s, "{:e}", self.time[n]);
            for c in &chs {
                let _ = write!(s, ",{:e}", self.values[c.index()][n]);
            }
            s.push('\n');
        }
        s
    }

    /// The test file (TOML) that replays `csv_name` (relative to the test file) in mode 4;
    /// `comment` (lines) goes into its header.
    pub fn to_toml(&self, name: &str, csv_name: &str, comment: &str) -> String {
        let chs: Vec<String> = self
            .channels()
            .iter()
            .map(|c| format!("\"{}\"", c.name()))
            .collect();
        let esc = |s: &str| s.replace('\\', "\\\\").replace('"', "\\\"");
        let mut head = String::new();
        for line in comment.lines() {
            let _ = writeln!(head, "# {line}");
        }
        format!(
            "# References by the physical-based method (thesis 5.4.1), written by the correction \
             engine.\n# Target time t is rig time t + {offset:e} s; preparation before it.\n\
             {head}[test]\nname = \"{}\"\nmode = \"time_history\"\n\n[time_history]\n\
             file = \"{}\"\nchannels = [{}]\n",
            esc(name),
            esc(csv_name),
            chs.join(", "),
            offset = self.offset
        )
    }

    /// Writes `<path>` (TOML) and the CSV beside it (same stem, `.csv`); returns the CSV path.
    pub fn write_test(
        &self,
        path: &Path,
        name: &str,
        comment: &str,
    ) -> Result<PathBuf, ReferencesError> {
        let csv = path.with_extension("csv");
        let csv_name = csv.file_name().map_or_else(
            || "references.csv".into(),
            |s| s.to_string_lossy().into_owned(),
        );
        let w = |p: &Path, text: String| {
            std::fs::write(p, text).map_err(|source| ReferencesError::Write {
                path: p.to_path_buf(),
                source,
            })
        };
        w(&csv, self.to_csv())?;
        w(path, self.to_toml(name, &csv_name, comment))?;
        Ok(csv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two preparation knots, then targets at 10..15 s of which 10..12 s are the leading tangent.
    fn refs() -> References {
        let time = vec![0.0, 5.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0];
        References {
            values: std::array::from_fn(|c| {
                time.iter().map(|t| (c as f64 + 1.0) * (1.0 + t)).collect()
            }),
            time,
            offset: 10.0,
            first_target: 2,
            differential: true,
            full_factors_from: 4,
        }
    }

    /// (6.2) on the target part: the preparation and the first target sample untouched, the
    /// factors faded in linearly over the leading tangent, R_1 F_i exactly from there on, the
    /// roller speed never corrected.
    #[test]
    fn corrected_fades_the_factors_in_over_the_leading_tangent() {
        let r = refs();
        let f = CorrectionFactors {
            vertical_left: 1.1,
            vertical_right: 0.9,
            lateral: 2.0,
            yaw: 0.5,
            differential: 0.0,
        };
        let c = r.corrected(&f);
        let factor = [1.1, 0.9, 2.0, 0.5, 1.0, 0.0];
        for (ch, fc) in factor.iter().enumerate() {
            for n in 0..=2 {
                assert_eq!(c.values[ch][n], r.values[ch][n], "channel {ch} sample {n}");
            }
            // Half way through the fade: half the correction.
            let half = 1.0 + 0.5 * (fc - 1.0);
            assert!((c.values[ch][3] - half * r.values[ch][3]).abs() < 1e-12);
            for n in 4..8 {
                assert!((c.values[ch][n] - fc * r.values[ch][n]).abs() < 1e-12);
            }
        }
        assert_eq!(c.time, r.time);
        assert_eq!(c.offset, r.offset);
    }

    /// The in-memory test is what the written files hold: the same time history, bit for bit.
    #[test]
    fn in_memory_test_equals_the_written_files() {
        let r = refs();
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("r.toml");
        r.write_test(&path, "r", "a comment\nover two lines")
            .expect("written");
        let text = std::fs::read_to_string(&path).expect("toml");
        assert!(text.contains("# a comment\n# over two lines\n"), "{text}");
        let loaded = rig_config::load_test(&path).expect("loads");
        let mem = r.test("r").expect("in memory");
        let (a, b) = (loaded.time_history.unwrap(), mem.time_history.unwrap());
        assert_eq!(
            (a.channels, a.time, a.values),
            (b.channels, b.time, b.values)
        );
        assert_eq!(loaded.config.test.mode, Mode::TimeHistory);
    }
}
