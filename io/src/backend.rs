//! The one hardware boundary: the in-process plant and the rig's CAN drives both exchange a
//! tick's commands for the freshest measurements (as ros2_control's real and mock hardware
//! implement one interface).

use crate::log::EventText;
use rig_plant::plant::{Commands, Measurements};
use thiserror::Error;

/// Why a backend could not deliver feedback this tick.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum BackendError {
    /// No fresh feedback before the tick's deadline (the previous measurements stand).
    #[error("no fresh feedback this tick")]
    Stale,
    /// The backend failed for good (bus off, plant diverged).
    #[error("backend fault: {0}")]
    Fault(&'static str),
}

/// Something the backend noticed (a drive's EMCY, a lost heartbeat, an NMT transition, frame
/// counts...), for the run's log: fixed size, made without allocating. The run logs it as an
/// event of kind [`crate::log::EventKind::Backend`] at the tick that popped it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackendEvent {
    /// What happened; the numbers are the backend's (for CAN: [`crate::can::Event::code`]).
    pub code: u16,
    /// Two values, meaning set by the code.
    pub a: f64,
    pub b: f64,
    pub text: EventText,
}

/// Commands in, measurements out, once per tick. Implementations must not block past the
/// tick's deadline, allocate, or lock.
pub trait Backend {
    fn exchange(&mut self, commands: &Commands, dt: f64) -> Result<Measurements, BackendError>;

    /// The oldest event not yet taken, if any; called after every exchange until `None`
    /// (real-time safe: no allocation, no lock, no blocking).
    fn pop_event(&mut self) -> Option<BackendEvent> {
        None
    }

    /// Whether the other side moves on its own clock, so that a late tick reaches it late: the
    /// rig's drives do. The run stops after the rig file's `overrun_alarm_after` overruns in a
    /// row only for such a backend; for one that moves only when the tick steps it (the
    /// in-process plant), a late tick stretches the wall clock but leaves the simulated motion
    /// exactly as it would have been on time, so the overruns are a warning there.
    fn runs_on_its_own_clock(&self) -> bool {
        true
    }

    /// The test is over (after the last exchange, outside the loop's deadlines): e.g. the
    /// drives are stopped. Events it causes are popped and logged after it.
    fn end(&mut self) {}
}
