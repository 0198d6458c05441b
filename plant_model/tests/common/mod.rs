//! What the plant's integration tests share: the shipped rig and its geometry tables, each
//! built once per test binary.

#![allow(dead_code)]

use rig_plant::contact::Surface;
use rig_plant::geometry::{GeometryTable, TableGrid};
use std::sync::OnceLock;

/// The shipped rig file.
pub fn rig() -> &'static rig_config::LoadedRig {
    static RIG: OnceLock<rig_config::LoadedRig> = OnceLock::new();
    RIG.get_or_init(
        || match rig_config::load_rig(&rig_config::default_rig_path()) {
            Ok(r) => r,
            Err(e) => panic!("shipped rig: {e}"),
        },
    )
}

fn build(surface: Surface) -> GeometryTable {
    let g = rig_plant::setup::contact_geometry(rig()).expect("geometry");
    GeometryTable::build(&g, surface, TableGrid::default()).expect("table")
}

/// The geometry table on the shipped rig's rollers (default grid).
pub fn roller_table() -> GeometryTable {
    static T: OnceLock<GeometryTable> = OnceLock::new();
    T.get_or_init(|| {
        build(Surface::Roller {
            radius: rig().config.geometry.roller_radius_m,
        })
    })
    .clone()
}

/// The geometry table on the rail (default grid).
pub fn rail_table() -> GeometryTable {
    static T: OnceLock<GeometryTable> = OnceLock::new();
    T.get_or_init(|| build(Surface::Rail)).clone()
}
