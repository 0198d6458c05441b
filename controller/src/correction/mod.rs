//! The correction engine of thesis chapter 6 (Figure 6.2): target time histories from a track
//! simulation ([`targets`]), first actuator references by the physical-based method of section
//! 5.4.1 ([`references`]), and batch virtual tests of the controller on the rig plant with the
//! deviations Delta E_k (6.1) of the six contact-force components ([`virtual_test`]).

pub mod correct;
pub mod engine;
pub mod estimate;
pub mod references;
pub mod targets;
pub mod virtual_test;
