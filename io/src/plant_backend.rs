//! The in-process plant behind the backend boundary (virtual commissioning without a bus).

use crate::backend::{Backend, BackendError};
use rig_plant::plant::{Commands, Measurements};
use rig_plant::rig::RigPlant;

impl Backend for RigPlant {
    /// One plant step of `dt` with the commands; the plant always answers.
    fn exchange(&mut self, commands: &Commands, dt: f64) -> Result<Measurements, BackendError> {
        Ok(self.step(commands, dt))
    }

    /// The plant moves only when it is stepped: a late tick leaves its motion unchanged.
    fn runs_on_its_own_clock(&self) -> bool {
        false
    }
}
