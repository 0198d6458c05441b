//! Benchmarks of the rig plant on the shipped rig: one `RigPlant::step` with Hertz and with EKP
//! (contact core every `contact_interval` steps as shipped, 10), and a 10 s batch run (10 000
//! steps of 1 ms) whose median gives the real-time factor 10 s / t; each also on the
//! single-point path and for EKP 5 mm off centre (see `benches`). The wheelset rolls at 30 m/s
//! with 80 / 90 kN on the vertical actuators, 2 mm off centre and 2 mrad yawed, under constant
//! valve currents and drive torques; the default options (geometry and sections tables on the
//! default grid, real-time discretisation). Medians are kept in `BENCHMARKS.md` ("Plant"). The
//! example `plant_run` runs the same case once, for callgrind.

use criterion::{Criterion, criterion_group, criterion_main};
use rig_plant::contact::NormalModel;
use rig_plant::plant::Commands;
use rig_plant::rig::{CoreOptions, RigOptions, RigPlant};
use std::hint::black_box;
use std::time::Duration;

const DT: f64 = 1e-3;

const CMD: Commands = Commands {
    vertical_left_current: 0.0,
    vertical_right_current: 0.0,
    lateral_current: 0.0,
    yaw_torque: 0.0,
    traction_torque: 0.0,
    differential_torque: 0.0,
};

fn plant(model: NormalModel, two_point: bool, y: f64) -> RigPlant {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let mut p = RigPlant::with_options(
        &rig,
        RigOptions {
            core: CoreOptions {
                normal_model: Some(model),
                two_point,
                ..CoreOptions::default()
            },
            ..RigOptions::default()
        },
    )
    .expect("plant");
    p.preload(80.0e3, 90.0e3);
    p.set_speed(30.0);
    p.set_wheelset(y, 2.0e-3);
    p
}

/// The shipped case (`hertz`, `ekp`) with two-point contact on; the same on the single-point
/// path, the default (`*_single_point`); and EKP started 5 mm off centre, near the flange root,
/// where a second point can carry load (`ekp_5mm*`).
fn benches(c: &mut Criterion) {
    for (model, name, two_point, y) in [
        (NormalModel::Hertz, "hertz", true, 2.0e-3),
        (NormalModel::Ekp, "ekp", true, 2.0e-3),
        (NormalModel::Hertz, "hertz_single_point", false, 2.0e-3),
        (NormalModel::Ekp, "ekp_single_point", false, 2.0e-3),
        (NormalModel::Ekp, "ekp_5mm", true, 5.0e-3),
        (NormalModel::Ekp, "ekp_5mm_single_point", false, 5.0e-3),
    ] {
        let fresh = plant(model, two_point, y);
        let mut p = plant(model, two_point, y);
        c.bench_function(&format!("plant/step/{name}"), |b| {
            b.iter(|| black_box(p.step(black_box(&CMD), DT)))
        });
        c.bench_function(&format!("plant/run_10s/{name}"), |b| {
            b.iter_batched_ref(
                || plant_clone(&fresh),
                |p| {
                    for _ in 0..10_000 {
                        black_box(p.step(&CMD, DT));
                    }
                },
                criterion::BatchSize::PerIteration,
            )
        });
    }
}

fn plant_clone(p: &RigPlant) -> RigPlant {
    p.clone()
}

criterion_group! {
    name = plant_benches;
    config = Criterion::default().sample_size(10).measurement_time(Duration::from_secs(20));
    targets = benches
}
criterion_main!(plant_benches);
