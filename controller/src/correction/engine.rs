//! The iteration of Figure 6.2 on one set of targets: the first references R_{i,1} (5.4.1), a
//! batch virtual test per set of correction factors F_i (6.2), and the deviations Delta E_k (6.1)
//! and figure of merit J (6.5) of its contact forces.
//!
//! Every virtual test of an iteration shares the references' preparation (the build-up of
//! Figure 5.3 does not depend on the factors, [`References::corrected`]): the engine runs it once,
//! keeps the controller and rig plant as they are at the first target sample ([`BatchRun`] is
//! `Clone`), and runs each iteration from a clone of that state to the end of the averaging window
//! of (6.1), the contact forces collected in memory by the tick of [`crate::run::run`] itself. A
//! run continued from the clone is the same run as one from 0 on the same references, to the bit
//! (tested).

use super::references::{References, ReferencesError};
use super::targets::{Component, Targets};
use super::virtual_test::{Deviation, Response, VirtualTestError, deviations, window};
use crate::run::{BatchRun, RunError};
use rig_config::LoadedRig;
use rig_config::test_file::CorrectionFactors;
use rig_plant::geometry::GeometryTable;
use rig_plant::rig::{RigOptions, RigPlant, RigPlantError};
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum EngineError {
    #[error("references: {0}")]
    References(#[from] ReferencesError),
    #[error("rig plant: {0}")]
    Plant(#[from] RigPlantError),
    #[error("run: {0}")]
    Run(#[from] RunError),
    #[error("virtual test: {0}")]
    VirtualTest(#[from] VirtualTestError),
    #[error("the run stopped at {t} s, before the end of the averaging window: {cause}")]
    EndedEarly { t: f64, cause: String },
    #[error("the targets have no sample in the averaging window of (6.1)")]
    EmptyWindow,
    #[error("the budget of {0} virtual tests is spent")]
    OutOfRuns(usize),
}

/// Ticks run past the last target sample of the averaging window (the response is interpolated
/// between ticks there).
const TAIL_TICKS: u64 = 2;

/// The factors of no correction, the thesis' start of (6.5): every reference as the
/// physical-based method gives it and the rollers turning together (F_5 = 0).
pub const NO_CORRECTION: CorrectionFactors = CorrectionFactors {
    vertical_left: 1.0,
    vertical_right: 1.0,
    lateral: 1.0,
    yaw: 1.0,
    differential: 0.0,
};

/// One virtual test: its factors, deviations and J.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// F_i applied to the first references (the product of every iteration's factors).
    pub factors: CorrectionFactors,
    /// Delta E_k, k = 1..6 (6.1).
    pub deviations: [Deviation; 6],
    /// J (6.5), %.
    pub j_pct: f64,
    /// The contact forces from the first target sample to the end of the window.
    pub response: Response,
}

impl Evaluation {
    /// Delta E_k of component `c`, %.
    pub fn pct(&self, c: Component) -> f64 {
        self.deviations[c.index()].percent
    }
}

/// J (6.5): the Euclidean norm of the six deviations, %.
pub fn figure_of_merit(d: &[Deviation; 6]) -> f64 {
    d.iter().map(|x| x.percent * x.percent).sum::<f64>().sqrt()
}

fn ended_early(run: &BatchRun<RigPlant>) -> EngineError {
    EngineError::EndedEarly {
        t: run.next_tick() as f64 * run.controller().dt(),
        cause: run
            .stop_cause()
            .unwrap_or_else(|| run.controller().state().name().to_string()),
    }
}

/// The prepared virtual test of one set of targets on one rig (module doc).
pub struct Engine {
    targets: Targets,
    first: References,
    /// The run at tick `resume_k`, before the first target sample.
    prepared: BatchRun<RigPlant>,
    /// One past the last tick each iteration runs.
    end_k: u64,
    plant_runs: AtomicU64,
}

impl Engine {
    /// First references of `targets` on `rig` and their preparation run (once) on a rig plant
    /// built on `table` (for `Surface::Roller`).
    pub fn new(
        rig: &LoadedRig,
        targets: Targets,
        table: GeometryTable,
        options: RigOptions,
    ) -> Result<Engine, EngineError> {
        let first = super::references::physical_based(rig, &targets)?;
        let w = window(&targets);
        if w.is_empty() {
            return Err(EngineError::EmptyWindow);
        }
        let test = first.corrected(&NO_CORRECTION).test("correction engine")?;
        let plant = RigPlant::with_table(rig, table, options)?;
        let mut prepared = BatchRun::new(rig, &test, plant, None)?;
        let dt = prepared.controller().dt();
        // Every tick before the first target sample sees only the preparation and the
        // interpolation towards the first sample, neither of which the factors change.
        let t_first = first.time[first.first_target];
        let resume_k = (t_first / dt + 1e-9).floor() as u64;
        let t_last = targets.time[w.end - 1] + first.offset;
        let end_k = prepared.tick_at(t_last) + TAIL_TICKS;
        if prepared.run_to_tick(resume_k, &mut ()) || prepared.stop_cause().is_some() {
            return Err(ended_early(&prepared));
        }
        Ok(Engine {
            targets,
            first,
            prepared,
            end_k,
            plant_runs: AtomicU64::new(1),
        })
    }

    pub fn targets(&self) -> &Targets {
        &self.targets
    }

    /// The first references R_{i,1} (5.4.1).
    pub fn first_references(&self) -> &References {
        &self.first
    }

    /// Whether the rig drives the speed difference (has a differential gear).
    pub fn differential(&self) -> bool {
        self.first.differential
    }

    /// Batch runs on the plant so far (the preparation counts as one).
    pub fn plant_runs(&self) -> u64 {
        self.plant_runs.load(Ordering::Relaxed)
    }

    /// The virtual test of the references corrected by `f` (from the prepared state).
    pub fn evaluate(&self, f: &CorrectionFactors) -> Result<Evaluation, EngineError> {
        let refs = self.first.corrected(f);
        let th = refs.time_history()?;
        let mut run = self.prepared.clone();
        run.controller_mut().replace_time_history(&th);
        let mut response = Response::with_capacity((self.end_k - run.next_tick()) as usize);
        let ended = run.run_to_tick(self.end_k, &mut response);
        self.plant_runs.fetch_add(1, Ordering::Relaxed);
        // A stop (an alarm, an interlock) before the window's end leaves no test to compare.
        if (ended && run.next_tick() < self.end_k) || run.stop_cause().is_some() {
            return Err(ended_early(&run));
        }
        let d = deviations(&self.targets, &response, self.first.offset)?;
        Ok(Evaluation {
            factors: f.clone(),
            j_pct: figure_of_merit(&d),
            deviations: d,
            response,
        })
    }
}
