//! Batch virtual test (thesis section 5.5, one pass of Figure 6.2): the controller's tick
//! ([`crate::run::run`], batch, injected clock) against the rig plant
//! ([`rig_plant::rig::RigPlant`]) on a time-history test, the contact forces read back from the
//! run's MCAP log, and the deviations Delta E_k (6.1) of the six force components from their
//! targets.
//!
//! # The averaging window of (6.1)
//!
//! `mu(.)` is the plain mean over the target samples of the full curve
//! ([`Targets::full_curve`]: the longest run of samples at the largest |kappa|, i.e. from the end
//! of the entry transition to the start of the exit transition), the rig's output taken at the
//! same instants (rig time = target time + [`References::offset`], linear interpolation between
//! the logged ticks). A tangent-only target has no full curve: its window is every sample.

use super::references::References;
use super::targets::{Component, Targets};
use crate::run::{RecordSink, RunError, RunOptions, Summary, run};
use rig_config::{LoadedRig, LoadedTest};
use rig_io::log::{LogError, Record};
use rig_plant::geometry::GeometryTable;
use rig_plant::rig::{RigOptions, RigPlant, RigPlantError};
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum VirtualTestError {
    #[error("rig plant: {0}")]
    Plant(#[from] RigPlantError),
    #[error("run: {0}")]
    Run(#[from] RunError),
    #[error("log {path}: {source}")]
    Log {
        path: PathBuf,
        #[source]
        source: LogError,
    },
    #[error("the run logged no record")]
    Empty,
    #[error("the run ended at {end} s, before the last target sample of the window at {needed} s")]
    TooShort { end: f64, needed: f64 },
}

/// The contact forces of a batch run at every tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Controller time of each tick, s.
    pub time: Vec<f64>,
    /// `forces[k][n]`: component [`Component::ALL`]`[k]`, N.
    pub forces: [Vec<f64>; 6],
    /// Wheelset yaw (angle of attack on the rig), rad.
    pub wheelset_yaw: Vec<f64>,
}

impl Response {
    /// Empty, room for `n` ticks.
    pub fn with_capacity(n: usize) -> Response {
        Response {
            time: Vec::with_capacity(n),
            forces: std::array::from_fn(|_| Vec::with_capacity(n)),
            wheelset_yaw: Vec::with_capacity(n),
        }
    }

    /// From the records of a run's log.
    pub fn from_records(records: &[Record]) -> Response {
        Response {
            time: records.iter().map(|r| r.time).collect(),
            forces: Component::ALL
                .map(|c| records.iter().map(|r| c.of(&r.feedback.contact)).collect()),
            wheelset_yaw: records.iter().map(|r| r.feedback.wheelset_yaw).collect(),
        }
    }

    /// Component `k` at time `t` (linear between ticks, held beyond the ends).
    pub fn at(&self, k: Component, t: f64) -> f64 {
        let f = &self.forces[k.index()];
        let n = self.time.partition_point(|&x| x < t);
        if n == 0 {
            return f.first().copied().unwrap_or(0.0);
        }
        if n >= self.time.len() {
            return f.last().copied().unwrap_or(0.0);
        }
        let (t0, t1) = (self.time[n - 1], self.time[n]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        f[n - 1] + w * (f[n] - f[n - 1])
    }

    /// The rig's output as targets: sampled at the target times shifted by `offset`, with the
    /// targets' speed and curvature (for comparing a run with its own output).
    pub fn as_targets(&self, like: &Targets, offset: f64) -> Targets {
        Targets {
            time: like.time.clone(),
            speed: like.speed.clone(),
            curvature: like.curvature.clone(),
            forces: Component::ALL
                .map(|c| like.time.iter().map(|t| self.at(c, t + offset)).collect()),
            angle_of_attack: like.angle_of_attack.clone(),
        }
    }
}

/// A batch run's records collected in memory ([`crate::run::BatchRun`]): what
/// [`Response::from_records`] reads from the log, without the log.
impl RecordSink for Response {
    fn record(&mut self, r: Record) {
        self.time.push(r.time);
        for c in Component::ALL {
            self.forces[c.index()].push(c.of(&r.feedback.contact));
        }
        self.wheelset_yaw.push(r.feedback.wheelset_yaw);
    }

    fn event(&mut self, _: rig_io::log::Event) {}
}

/// Delta E_k of one component (6.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deviation {
    pub component: Component,
    /// mu(y_k^ref), N.
    pub mean_target: f64,
    /// mu(y_k - y_k^ref), N.
    pub mean_error: f64,
    /// Delta E_k = mu(y_k - y_k^ref) / mu(y_k^ref) x 100 %; 0 when both means are 0, +-inf
    /// when only the target's is.
    pub percent: f64,
}

/// The averaging window of (6.1) over the target samples (module doc).
pub fn window(targets: &Targets) -> std::ops::Range<usize> {
    targets.full_curve().unwrap_or(0..targets.len())
}

/// Delta E_k (6.1), k = 1..6, of `response` against `targets` over [`window`]; target time t is
/// response time `t + offset`.
pub fn deviations(
    targets: &Targets,
    response: &Response,
    offset: f64,
) -> Result<[Deviation; 6], VirtualTestError> {
    let w = window(targets);
    let end = response
        .time
        .last()
        .copied()
        .ok_or(VirtualTestError::Empty)?;
    if let Some(&last) = targets.time.get(w.end.saturating_sub(1))
        && last + offset > end + 1e-9
    {
        {
            return Err(VirtualTestError::TooShort {
                end,
                needed: last + offset,
            });
        }
    }
    Ok(Component::ALL.map(|c| {
        let y_ref = targets.force(c);
        let err: Vec<f64> = targets
            .time
            .iter()
            .zip(y_ref)
            .map(|(t, r)| response.at(c, t + offset) - r)
            .collect();
        let mean_target = Targets::mean(y_ref, w.clone());
        let mean_error = Targets::mean(&err, w.clone());
        let percent = if mean_target != 0.0 {
            100.0 * mean_error / mean_target
        } else if mean_error == 0.0 {
            0.0
        } else {
            f64::INFINITY.copysign(mean_error)
        };
        Deviation {
            component: c,
            mean_target,
            mean_error,
            percent,
        }
    }))
}

/// A finished batch virtual test.
#[derive(Debug, Clone)]
pub struct VirtualTest {
    pub summary: Summary,
    pub response: Response,
}

/// Runs `test` in batch on a rig plant built on `table` (for `Surface::Roller { s0 }`), logging
/// to `log`, and reads the contact forces back from the log. `duration_s`: as
/// [`RunOptions::duration_s`].
pub fn run_batch(
    rig: &LoadedRig,
    test: &LoadedTest,
    table: GeometryTable,
    options: RigOptions,
    log: &Path,
    duration_s: Option<f64>,
) -> Result<VirtualTest, VirtualTestError> {
    let mut plant = RigPlant::with_table(rig, table, options)?;
    let opts = RunOptions {
        batch: true,
        duration_s,
        log: Some(log.to_path_buf()),
        stdin_commands: false,
        socket: None,
        scripted: Vec::new(),
    };
    let summary = run(rig, test, &mut plant, "plant", &opts)?;
    let file = rig_io::log::read(log).map_err(|source| VirtualTestError::Log {
        path: log.to_path_buf(),
        source,
    })?;
    let records = file.records().map_err(|source| VirtualTestError::Log {
        path: log.to_path_buf(),
        source,
    })?;
    Ok(VirtualTest {
        summary,
        response: Response::from_records(&records),
    })
}

/// The duration a batch run of `refs` needs: to the last reference sample, s.
pub fn duration_for(refs: &References) -> f64 {
    refs.time.last().copied().unwrap_or(0.0)
}
