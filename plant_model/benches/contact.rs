//! Benchmarks of the contact core on the shipped rig (S1002 wheel, UIC60 1:40 profile on rollers
//! of s0 = 1 m): geometry table lookup, the normal problem (Hertz, KP, EKP) on real sections,
//! FASTSIM on the resulting patch, and the contact of both wheels as the real-time plant
//! evaluates it every tick (table lookup -> sections -> normal problem -> creepages -> FASTSIM).
//!
//! Per tick, three variants of both wheels: `both_wheels/*` is the real-time path, what the
//! plants' contact core runs (sections from the precomputed `SectionsTable`, the real-time
//! discretisation: EKP/KP patches on 25 strips, the Hertzian ellipse handed to FASTSIM on
//! 20 strips of 30 elements);
//! `both_wheels_table_50x50/*` the same sections with the default 50 x 50 patch; and
//! `both_wheels_sections_at/*` the earlier path (`sections_at` on the table's scalars, 50 x 50).
//!
//! Cases: lateral displacement 0, 3, 5 mm (towards the right rail), yaw 0 and 25 mrad, 80 kN
//! per wheel. Run with `cargo bench -p rig-plant`; medians are kept in `BENCHMARKS.md`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rig_plant::LocalSections;
use rig_plant::contact::case::ContactContext;
use rig_plant::contact::normal::{Discretisation, WarmStart, solve_normal_with};
use rig_plant::contact::{MAX_PATCHES, Material, NormalModel, Patch, Surface, solve_normal};
use rig_plant::fastsim::{FastsimParams, fastsim};
use rig_plant::geometry::{
    ContactPoint, GeometryTable, Roll, SectionsTable, Side, TableEntry, TableGrid, WheelScalars,
};
use rig_plant::kinematics::{ContactKinematics, Creepage, WheelsetMotion, creepages};
use std::hint::black_box;
use std::time::Duration;

const NORMAL_FORCE: f64 = 80.0e3;
/// Rolling speed of the benchmark, m/s (100 km/h).
const SPEED: f64 = 100.0 / 3.6;
const CASES: [(f64, f64); 6] = [
    (0.0, 0.0),
    (3.0e-3, 0.0),
    (5.0e-3, 0.0),
    (0.0, 25.0e-3),
    (3.0e-3, 25.0e-3),
    (5.0e-3, 25.0e-3),
];
const MODELS: [(NormalModel, &str); 3] = [
    (NormalModel::Hertz, "hertz"),
    (NormalModel::Kp, "kp"),
    (NormalModel::Ekp, "ekp"),
];

fn case_name(dy: f64, psi: f64) -> String {
    format!("dy{:.0}mm_yaw{:.0}mrad", dy * 1e3, psi * 1e3)
}

/// Everything a benchmark needs, built once from the shipped rig file.
struct Rig {
    ctx: ContactContext,
    surface: Surface,
    table: GeometryTable,
    sections: SectionsTable,
    params: FastsimParams,
}

fn rig() -> Rig {
    let loaded = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let ctx = ContactContext::from_rig(&loaded).expect("contact context");
    let surface = Surface::Roller { radius: ctx.s0 };
    // A coarser grid than the default: the lookup cost does not depend on the grid size.
    let grid = TableGrid {
        y_min: -0.008,
        y_max: 0.008,
        ny: 33,
        psi_min: -0.040,
        psi_max: 0.040,
        npsi: 9,
    };
    let table = GeometryTable::build(&ctx.geometry, surface, grid).expect("table");
    let sections = SectionsTable::build(&ctx.geometry, &table);
    eprintln!(
        "sections table: {} nodes, {:.2} MB",
        grid.ny * grid.npsi,
        sections.memory_bytes() as f64 / 1e6
    );
    let params = FastsimParams {
        young: ctx.material.youngs_modulus,
        poisson: ctx.material.poisson_ratio,
        mu: ctx.mu,
        speed: SPEED,
    };
    Rig {
        ctx,
        surface,
        table,
        sections,
        params,
    }
}

fn empty_patches() -> [Patch; MAX_PATCHES] {
    std::array::from_fn(|_| Patch::empty())
}

/// Right wheel's primary sections at (dy, psi) in roll equilibrium, with the full window (no
/// second point: the sections the real-time path uses, and `rig contact` when the two points
/// share a tangent plane).
fn right_sections(rig: &Rig, dy: f64, psi: f64) -> LocalSections {
    let c = rig
        .ctx
        .geometry
        .solve(dy, psi, Roll::Equilibrium, rig.surface)
        .expect("geometry");
    rig.ctx
        .geometry
        .primary_sections(&c, Side::Right, rig.surface)
}

/// The contact point of one wheel from the table's scalars.
fn point(w: &WheelScalars, l: f64) -> ContactPoint {
    ContactPoint {
        wheel_lateral: w.wheel_lateral,
        rail_lateral: w.rail_lateral,
        x: w.x,
        l,
        rolling_radius: w.rolling_radius,
        roller_radius: w.roller_radius,
        contact_angle: w.contact_angle,
        contact_angle_track: w.contact_angle_track,
        beta: w.beta,
        theta: 0.0,
        gap: 0.0,
    }
}

/// Wheelset motion on the rollers at `SPEED` with the yaw and roll of the table entry.
fn motion(rig: &Rig, psi: f64, e: &TableEntry) -> WheelsetMotion {
    let s0 = rig.ctx.s0;
    WheelsetMotion {
        psi,
        phi: e.roll,
        ..WheelsetMotion::on_rollers(SPEED / s0, s0, SPEED / rig.ctx.r0)
    }
}

/// Where a per-tick evaluation takes its sections from, and how finely it discretises.
#[derive(Clone, Copy)]
enum Path {
    /// `SectionsTable` lookup, real-time discretisation (the real-time path).
    Fast,
    /// `SectionsTable` lookup, 50 x 50.
    Table50,
    /// `sections_at` on the table's scalars, 50 x 50 (the earlier path).
    SectionsAt,
}

/// Tangential forces of both wheels as the real-time plant computes them: (Fx, Fy, Mz) summed
/// per wheel in the thesis contact frame. No allocation.
#[allow(clippy::too_many_arguments)]
fn both_wheels(
    rig: &Rig,
    path: Path,
    model: NormalModel,
    y: f64,
    psi: f64,
    normal_force: [f64; 2],
    warm: [Option<WarmStart>; 2],
    sections: &mut LocalSections,
    buf: &mut [Patch; MAX_PATCHES],
) -> Result<([[f64; 3]; 2], [f64; 2]), String> {
    let e = rig.table.lookup(y, psi);
    let m = motion(rig, psi, &e);
    let mut out = [[0.0; 3]; 2];
    let mut penetration = [0.0; 2];
    for (w, (side, scalars)) in [(Side::Right, &e.right), (Side::Left, &e.left)]
        .into_iter()
        .enumerate()
    {
        let p = point(scalars, e.l);
        let discretisation = match path {
            Path::Fast => Discretisation::RealTime,
            Path::Table50 | Path::SectionsAt => Discretisation::Full,
        };
        match path {
            Path::Fast | Path::Table50 => rig.sections.lookup_into(side, y, psi, sections),
            Path::SectionsAt => {
                *sections = rig.ctx.geometry.sections_at(
                    side,
                    &p,
                    None,
                    y,
                    e.roll,
                    e.height,
                    psi,
                    rig.surface,
                )
            }
        }
        let n = solve_normal_with(
            model,
            sections,
            normal_force[w],
            &rig.ctx.material,
            discretisation,
            warm[w],
            buf,
        )
        .map_err(|e| format!("{side:?} wheel: {e}"))?;
        if n > 0 {
            penetration[w] = buf[0].penetration;
        }
        let creep = creepages(
            side,
            &m,
            &ContactKinematics {
                delta: p.contact_angle,
                r: p.rolling_radius,
                s: p.roller_radius,
                l: p.l,
                beta: p.beta,
                r0: rig.ctx.r0,
                s0: rig.ctx.s0,
            },
        )
        .map_err(|e| e.to_string())?;
        // patch frames have y outwards: the right wheel's mirror
        let mirror = if side == Side::Right { -1.0 } else { 1.0 };
        let local = Creepage {
            xi_x: creep.xi_x,
            xi_y: mirror * creep.xi_y,
            xi_z: mirror * creep.xi_z,
        };
        for patch in buf.iter().take(n) {
            let t = fastsim(patch, &local, &rig.params, None).map_err(|e| e.to_string())?;
            out[w][0] += t.fx;
            out[w][1] += mirror * t.fy;
            out[w][2] += mirror * t.mz;
        }
    }
    Ok((out, penetration))
}

fn bench_lookup(c: &mut Criterion, rig: &Rig) {
    c.bench_function("table_lookup", |b| {
        b.iter(|| rig.table.lookup(black_box(3.1e-3), black_box(12.0e-3)))
    });
}

fn bench_sections(c: &mut Criterion, rig: &Rig) {
    let (y, psi) = (3.0e-3, 25.0e-3);
    let e = rig.table.lookup(y, psi);
    let p = point(&e.right, e.l);
    c.bench_function("sections_at/dy3mm_yaw25mrad", |b| {
        b.iter(|| {
            rig.ctx.geometry.sections_at(
                Side::Right,
                black_box(&p),
                None,
                y,
                e.roll,
                e.height,
                psi,
                rig.surface,
            )
        })
    });
}

fn bench_sections_table(c: &mut Criterion, rig: &Rig) {
    let mut out = rig.sections.lookup(Side::Right, 0.0, 0.0);
    c.bench_function("sections_table/dy3mm_yaw25mrad", |b| {
        b.iter(|| {
            rig.sections
                .lookup_into(Side::Right, black_box(3.0e-3), black_box(25.0e-3), &mut out)
        })
    });
}

fn bench_normal(c: &mut Criterion, rig: &Rig) {
    let material: Material = rig.ctx.material;
    for (model, name) in MODELS {
        let mut group = c.benchmark_group(format!("normal/{name}"));
        for (dy, psi) in CASES {
            let s = right_sections(rig, dy, psi);
            let mut out = empty_patches();
            if let Err(e) = solve_normal(model, &s, NORMAL_FORCE, &material, &mut out) {
                eprintln!("normal/{name}/{}: skipped, {e}", case_name(dy, psi));
                continue;
            }
            group.bench_with_input(
                BenchmarkId::from_parameter(case_name(dy, psi)),
                &s,
                |b, s| {
                    b.iter(|| {
                        solve_normal(model, black_box(s), NORMAL_FORCE, &material, &mut out)
                            .expect("normal problem")
                    })
                },
            );
        }
        group.finish();
    }
}

/// `normal/ekp_thesis/*`: the EKP as the thesis, 50 x 50 (`Discretisation::Full`), against
/// `normal/ekp/*`, the default with its elastic refinement (`Discretisation::Analysis`).
fn bench_normal_thesis_ekp(c: &mut Criterion, rig: &Rig) {
    let material: Material = rig.ctx.material;
    let mut group = c.benchmark_group("normal/ekp_thesis");
    for (dy, psi) in CASES {
        let s = right_sections(rig, dy, psi);
        let mut out = empty_patches();
        let full = Discretisation::Full;
        let solve = |s: &LocalSections, out: &mut [Patch; MAX_PATCHES]| {
            solve_normal_with(
                NormalModel::Ekp,
                s,
                NORMAL_FORCE,
                &material,
                full,
                None,
                out,
            )
        };
        if let Err(e) = solve(&s, &mut out) {
            eprintln!("normal/ekp_thesis/{}: skipped, {e}", case_name(dy, psi));
            continue;
        }
        group.bench_with_input(
            BenchmarkId::from_parameter(case_name(dy, psi)),
            &s,
            |b, s| b.iter(|| solve(black_box(s), &mut out).expect("normal problem")),
        );
    }
    group.finish();
}

fn bench_normal_realtime(c: &mut Criterion, rig: &Rig) {
    let material: Material = rig.ctx.material;
    let mut group = c.benchmark_group("normal/ekp_realtime");
    for (dy, psi) in CASES {
        let s = right_sections(rig, dy, psi);
        let mut out = empty_patches();
        let rt = Discretisation::RealTime;
        if let Err(e) = solve_normal_with(
            NormalModel::Ekp,
            &s,
            NORMAL_FORCE,
            &material,
            rt,
            None,
            &mut out,
        ) {
            eprintln!("normal/ekp_realtime/{}: skipped, {e}", case_name(dy, psi));
            continue;
        }
        group.bench_with_input(
            BenchmarkId::from_parameter(case_name(dy, psi)),
            &s,
            |b, s| {
                b.iter(|| {
                    solve_normal_with(
                        NormalModel::Ekp,
                        black_box(s),
                        NORMAL_FORCE,
                        &material,
                        rt,
                        None,
                        &mut out,
                    )
                    .expect("normal problem")
                })
            },
        );
    }
    group.finish();
}

fn bench_fastsim(c: &mut Criterion, rig: &Rig) {
    for (discretisation, name) in [
        (Discretisation::Full, "ekp_patch"),
        (Discretisation::RealTime, "ekp_realtime_patch"),
    ] {
        let mut group = c.benchmark_group(format!("fastsim/{name}"));
        for (dy, psi) in CASES {
            let s = right_sections(rig, dy, psi);
            let mut out = empty_patches();
            if let Err(e) = solve_normal_with(
                NormalModel::Ekp,
                &s,
                NORMAL_FORCE,
                &rig.ctx.material,
                discretisation,
                None,
                &mut out,
            ) {
                eprintln!("fastsim/{name}/{}: skipped, {e}", case_name(dy, psi));
                continue;
            }
            let creep = Creepage {
                xi_x: 1.0e-3,
                xi_y: 1.0e-3,
                xi_z: 0.05,
            };
            group.bench_with_input(
                BenchmarkId::from_parameter(case_name(dy, psi)),
                &out[0],
                |b, patch| b.iter(|| fastsim(black_box(patch), &creep, &rig.params, None)),
            );
        }
        group.finish();
    }
}

fn bench_both_wheels(c: &mut Criterion, rig: &Rig) {
    for (path, prefix, models) in [
        (
            Path::Fast,
            "both_wheels",
            &[(NormalModel::Hertz, "hertz"), (NormalModel::Ekp, "ekp")][..],
        ),
        (
            Path::Table50,
            "both_wheels_table_50x50",
            &[(NormalModel::Ekp, "ekp")][..],
        ),
        (
            Path::SectionsAt,
            "both_wheels_sections_at",
            &[(NormalModel::Hertz, "hertz"), (NormalModel::Ekp, "ekp")][..],
        ),
    ] {
        for &(model, name) in models {
            let mut group = c.benchmark_group(format!("{prefix}/{name}_fastsim"));
            for (dy, psi) in CASES {
                let mut buf = empty_patches();
                let mut sections = rig.sections.lookup(Side::Right, 0.0, 0.0);
                if let Err(e) = both_wheels(
                    rig,
                    path,
                    model,
                    dy,
                    psi,
                    [NORMAL_FORCE; 2],
                    [None; 2],
                    &mut sections,
                    &mut buf,
                ) {
                    eprintln!("{prefix}/{name}/{}: skipped, {e}", case_name(dy, psi));
                    continue;
                }
                group.bench_function(BenchmarkId::from_parameter(case_name(dy, psi)), |b| {
                    b.iter(|| {
                        both_wheels(
                            rig,
                            path,
                            model,
                            black_box(dy),
                            black_box(psi),
                            [NORMAL_FORCE; 2],
                            [None; 2],
                            &mut sections,
                            &mut buf,
                        )
                    })
                });
            }
            group.finish();
        }
    }
}

/// The state one evaluation interval of the plants' contact core (1 ms) before each case: the
/// wheelset 20 um further left and 0.02 mrad less yawed, each wheel 1 % less loaded (a brisk
/// motion: 20 mm/s, 20 mrad/s, 800 kN/s; a 5 mm hunting wave at 0.6 Hz peaks at 19 mm/s).
const TICK_BEFORE: (f64, f64, f64) = (-20.0e-6, -0.02e-3, 0.99);

/// `both_wheels_warm/ekp_fastsim/*`: the real-time path as the plants run it, each wheel's
/// search for the approach continued from its solve at [`TICK_BEFORE`] (the plants keep the
/// previous evaluation's approach and load per contact point, `CreepLaw::delta_ref`).
fn bench_both_wheels_warm(c: &mut Criterion, rig: &Rig) {
    let mut group = c.benchmark_group("both_wheels_warm/ekp_fastsim");
    let (ddy, dpsi, dn) = TICK_BEFORE;
    for (dy, psi) in CASES {
        let mut buf = empty_patches();
        let mut sections = rig.sections.lookup(Side::Right, 0.0, 0.0);
        let before = [NORMAL_FORCE * dn; 2];
        let warm = match both_wheels(
            rig,
            Path::Fast,
            NormalModel::Ekp,
            dy + ddy,
            psi + dpsi,
            before,
            [None; 2],
            &mut sections,
            &mut buf,
        ) {
            Ok((_, pen)) => std::array::from_fn(|w| {
                Some(WarmStart {
                    penetration: pen[w],
                    normal_force: before[w],
                })
            }),
            Err(e) => {
                eprintln!("both_wheels_warm/ekp/{}: skipped, {e}", case_name(dy, psi));
                continue;
            }
        };
        group.bench_function(BenchmarkId::from_parameter(case_name(dy, psi)), |b| {
            b.iter(|| {
                both_wheels(
                    rig,
                    Path::Fast,
                    NormalModel::Ekp,
                    black_box(dy),
                    black_box(psi),
                    [NORMAL_FORCE; 2],
                    warm,
                    &mut sections,
                    &mut buf,
                )
            })
        });
    }
    group.finish();
}

fn contact(c: &mut Criterion) {
    let rig = rig();
    bench_lookup(c, &rig);
    bench_sections(c, &rig);
    bench_sections_table(c, &rig);
    bench_normal(c, &rig);
    bench_normal_thesis_ekp(c, &rig);
    bench_normal_realtime(c, &rig);
    bench_fastsim(c, &rig);
    bench_both_wheels(c, &rig);
    bench_both_wheels_warm(c, &rig);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = contact
}
criterion_main!(benches);
