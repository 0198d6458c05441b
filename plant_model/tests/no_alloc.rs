//! `RigPlant::step`, `TrackPlant::step` and `BogiePlant::step` allocate nothing (allocations
//! counted on the test's thread).

use rig_plant::contact::NormalModel;
use rig_plant::plant::Commands;
use rig_plant::rig::{CoreOptions, RigOptions, RigPlant};
use rig_plant::track::TrackCase;
use rig_plant::track_bogie::{BogieFrame, BogiePlant};
use rig_plant::track_plant::{TrackOptions, TrackPlant};

fn grid() -> rig_plant::geometry::TableGrid {
    // A coarse grid: the step's cost and allocations do not depend on it.
    rig_plant::geometry::TableGrid {
        y_min: -0.008,
        y_max: 0.008,
        ny: 17,
        psi_min: -0.02,
        psi_max: 0.02,
        npsi: 5,
    }
}

/// Steps with every part at work (contact core every step, loads, lateral force, yaw, speed,
/// wheelset displaced) and counts allocations; Hertz and EKP.
#[test]
fn steps_allocate_nothing() {
    // The counter is live in this binary.
    let probe = allocation_counter::measure(|| drop(std::hint::black_box(vec![0u8; 8])));
    assert_eq!(probe.count_total, 1);
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("rig");
    for model in [NormalModel::Hertz, NormalModel::Ekp] {
        let mut p = RigPlant::with_options(
            &rig,
            RigOptions {
                core: CoreOptions {
                    contact_interval: 1,
                    normal_model: Some(model),
                    grid: grid(),
                    ..CoreOptions::default()
                },
                ..RigOptions::default()
            },
        )
        .expect("plant");
        p.preload(80.0e3, 90.0e3);
        p.set_speed(30.0);
        p.set_wheelset(2.0e-3, 2.0e-3);
        let cmd = Commands {
            vertical_left_current: 1.0e-3,
            vertical_right_current: -1.0e-3,
            lateral_current: 2.0e-3,
            yaw_torque: 1.0e3,
            traction_torque: 500.0,
            differential_torque: 0.0,
        };
        p.step(&cmd, 1e-3);
        let info = allocation_counter::measure(|| {
            for _ in 0..200 {
                std::hint::black_box(p.step(&cmd, 1e-3));
            }
        });
        assert_eq!(info.count_total, 0, "{model:?}: RigPlant::step allocated");
    }
    let case = TrackCase::table_6_1(1).expect("case 1");
    let mut options = TrackOptions::for_rig(&rig);
    options.core.grid = grid();
    options.core.contact_interval = 1;
    let mut t = TrackPlant::new(&rig, case.run().expect("run"), options).expect("track plant");
    t.step(1e-3);
    let info = allocation_counter::measure(|| {
        for _ in 0..200 {
            std::hint::black_box(t.step(1e-3));
        }
    });
    assert_eq!(info.count_total, 0, "TrackPlant::step allocated");
    let frame = BogieFrame::for_rig(&rig, options.semi_wheelbase);
    let mut b = BogiePlant::new(&rig, case.run().expect("run"), options, frame).expect("bogie");
    b.step(1e-3);
    let info = allocation_counter::measure(|| {
        for _ in 0..200 {
            std::hint::black_box(b.step(1e-3));
        }
    });
    assert_eq!(info.count_total, 0, "BogiePlant::step allocated");
}
