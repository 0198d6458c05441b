//! Plant model of a single-wheelset roller rig: wheel and rail profiles, the contact core
//! (geometry, Hertz/KP/EKP normal problem, creepages, FASTSIM) and, later, the rig dynamics.
//!
//! Pure numerics: no threads, clocks or I/O beyond reading profile files. SI units throughout.
//! Equation numbers refer to the thesis the product is built from (`reference/thesis.md`).

pub mod actuator;
pub mod contact;
pub mod fastsim;
pub mod geometry;
pub mod isa;
pub mod kalker;
pub mod kinematics;
pub mod plant;
pub mod profile;
pub mod rig;
pub mod sensors;
pub mod setup;
pub mod track;
pub mod track_bogie;
pub mod track_plant;

pub use contact::{LocalSections, Patch, Surface};
