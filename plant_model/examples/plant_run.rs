//! Runs the rig plant of the plant benchmark (`benches/plant.rs`: shipped rig, 30 m/s, 80 / 90 kN,
//! wheelset 2 mm off centre and 2 mrad yawed, constant commands) for a number of 1 ms steps and
//! prints the wall time, the real-time factor and a checksum of the final state. For profiling:
//!
//! ```text
//! cargo run --release -p rig-plant --example plant_run -- ekp 10
//! valgrind --tool=callgrind --toggle-collect='*RigPlant*step*' \
//!     target/release/examples/plant_run ekp 1 coarse
//! ```
//!
//! Arguments: model (`hertz`, `kp`, `ekp`), seconds (default 10), then any of the flags `coarse`
//! (the benchmarks' coarse table grid: the step's cost does not depend on the grid, the build
//! is faster), `full` (50 x 50 patches), `exact` (sections by `sections_at` at every contact
//! evaluation), `cold` (no warm start of the KP/EKP search, `CoreOptions::warm_start` off),
//! `every-step` (the contact core at every 1 ms step instead of every 10th,
//! `CoreOptions::contact_interval` 1), `single` (one contact point per wheel instead of the default two-point
//! contact, `CoreOptions::two_point` off). It also prints the largest wheelset lateral
//! displacement, yaw and left-wheel forces over the second half of the run.

use rig_plant::contact::NormalModel;
use rig_plant::contact::normal::Discretisation;
use rig_plant::geometry::TableGrid;
use rig_plant::plant::Commands;
use rig_plant::rig::{CoreOptions, RigOptions, RigPlant};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let model = match args.get(1).map(String::as_str).unwrap_or("ekp") {
        "hertz" => NormalModel::Hertz,
        "kp" => NormalModel::Kp,
        _ => NormalModel::Ekp,
    };
    let seconds: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let flag = |f: &str| args.iter().skip(3).any(|a| a == f);
    let grid = if flag("coarse") {
        TableGrid {
            y_min: -0.008,
            y_max: 0.008,
            ny: 33,
            psi_min: -0.040,
            psi_max: 0.040,
            npsi: 9,
        }
    } else {
        TableGrid::default()
    };
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let t = Instant::now();
    let mut p = RigPlant::with_options(
        &rig,
        RigOptions {
            core: CoreOptions {
                normal_model: Some(model),
                grid,
                discretisation: if flag("full") {
                    Discretisation::Full
                } else {
                    Discretisation::RealTime
                },
                exact_sections: flag("exact"),
                warm_start: !flag("cold"),
                contact_interval: if flag("every-step") { 1 } else { 10 },
                two_point: !flag("single"),
            },
            ..RigOptions::default()
        },
    )
    .expect("plant");
    eprintln!("build {:.2} s", t.elapsed().as_secs_f64());
    p.preload(80.0e3, 90.0e3);
    p.set_speed(30.0);
    p.set_wheelset(2.0e-3, 2.0e-3);
    let cmd = Commands::default();
    let steps = (seconds * 1000.0).round() as usize;
    let t = Instant::now();
    let mut m = p.step(&cmd, 1e-3);
    // amplitudes over the second half: wheelset lateral, yaw, left lateral and vertical force
    let mut amp = [0.0f64; 4];
    for k in 1..steps {
        m = p.step(&cmd, 1e-3);
        if 2 * k >= steps {
            let c = &m.contact;
            for (a, v) in amp.iter_mut().zip([
                m.wheelset_lateral,
                m.wheelset_yaw,
                c.lateral_left,
                c.vertical_left,
            ]) {
                *a = a.max(v.abs());
            }
        }
    }
    let wall = t.elapsed().as_secs_f64();
    println!(
        "second half: max |y| {:.4e} m, |psi| {:.4e} rad, |Fy_l| {:.1} N, Fz_l {:.1} N",
        amp[0], amp[1], amp[2], amp[3]
    );
    let sum: f64 = p.state().iter().sum();
    println!(
        "{model:?}: {steps} steps in {wall:.3} s, real-time factor {:.1}, y {:.6e} psi {:.6e} Fy_l {:.3} faults {:?} checksum {sum:.12e}",
        seconds / wall,
        m.wheelset_lateral,
        m.wheelset_yaw,
        m.contact.lateral_left,
        p.faults()
    );
}
