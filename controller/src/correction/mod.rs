//! The correction engine of thesis chapter 6 (Figure 6.2): target time histories from a track
//! simulation ([`targets`]), first actuator references by the physical-based method of section
//! 5.4.1 ([`references`]), and batch virtual tests of the controller on the rig plant with the
//! deviations Delta E_k (6.1) of the six contact-force components ([`virtual_test`]); the
//! iteration of Figure 6.2 on one set of targets, its preparation run once ([`engine`]); the
//! partial (6.3)-(6.4) and optimal (6.5) corrections ([`correct`]); the deviation estimate
//! (6.6)-(6.8) ([`estimate`]).

pub mod correct;
pub mod engine;
pub mod estimate;
pub mod references;
pub mod targets;
pub mod virtual_test;
