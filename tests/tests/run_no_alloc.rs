//! The whole tick of a run (operator requests, controller, supervisor, regulators, the plant
//! step and the log hand-off) allocates nothing: a batch run of 3 s makes exactly as many
//! allocations on its thread as one of 1 s (setup and summary are the same; the logger's own
//! thread is not counted). Its own test binary: it installs a counting global allocator.

use rig_controller::run::{RunOptions, run};
use rig_plant::contact::Surface;
use rig_plant::geometry::{GeometryTable, TableGrid};
use rig_plant::rig::{RigOptions, RigPlant};
#[test]
fn a_run_tick_allocates_nothing() {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).unwrap();
    let test = rig_config::load_test(&rig_config::default_test_path()).unwrap();
    let g = rig_plant::setup::contact_geometry(&rig).unwrap();
    let table =
        GeometryTable::build(&g, Surface::Roller { radius: 1.0 }, TableGrid::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut counts = Vec::new();
    for (i, seconds) in [1.0, 3.0].into_iter().enumerate() {
        let mut plant = RigPlant::with_table(&rig, table.clone(), RigOptions::default()).unwrap();
        let opts = RunOptions {
            batch: true,
            duration_s: Some(seconds),
            log: Some(dir.path().join(format!("run{i}.mcap"))),
            stdin_commands: false,
            socket: None,
            scripted: vec![],
        };
        let mut summary = None;
        let info = allocation_counter::measure(|| {
            summary = Some(run(&rig, &test, &mut plant, "plant", &opts).unwrap());
        });
        counts.push(info.count_total);
        let summary = summary.expect("the run returned");
        assert_eq!(summary.ticks, (seconds * 1000.0) as u64);
        assert_eq!(summary.dropped_log_records, 0);
    }
    assert!(counts[0] > 0, "the counter counts the run's set-up");
    assert_eq!(
        counts[0], counts[1],
        "allocations on the tick thread: {} for 1 s, {} for 3 s",
        counts[0], counts[1]
    );
}
