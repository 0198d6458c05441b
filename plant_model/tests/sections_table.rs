//! The real-time normal problem on the precomputed sections table, as the plants run it: at every
//! (y, psi) a wheelset of the shipped rig can take, between the table's nodes, the EKP finds the
//! approach that carries the wheel load, on both wheels, on the rollers and on the rail.
//!
//! Between nodes the table blends the sections of four nodes. Where a node's section ends (the
//! rail or wheel profile turns away from that node's tangent plane, marked by the geometry's far
//! sentinel), a blend of the sentinel with a real height, or a cubic whose slope takes the
//! sentinel's cliff for the surface's, put a wall or a trench a fraction of a metre deep a few
//! millimetres from the contact, and the yawed sections turned it into interpenetration at zero
//! approach: no approach carried the load. That happened at 154 (rollers) and 136 (rail) of the
//! 6342 points here, from the root to the flange (|dy| 4.5-8 mm) and at dy 3.3 mm, -37 mrad.

use rig_plant::LocalSections;
use rig_plant::contact::case::ContactContext;
use rig_plant::contact::normal::{Discretisation, solve_normal_with};
use rig_plant::contact::{MAX_PATCHES, NormalModel, Patch, Surface};
use rig_plant::geometry::{GeometryTable, SectionsTable, Side, TableGrid, keep_to_region};

/// The shipped rig's contact context, its geometry table on `surface` and the sections table
/// (of the candidates with `candidates`).
fn tables(
    surface: fn(&ContactContext) -> Surface,
    candidates: bool,
) -> (ContactContext, GeometryTable, SectionsTable) {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let ctx = ContactContext::from_rig(&rig).expect("contact context");
    let surface = surface(&ctx);
    let table = GeometryTable::build(&ctx.geometry, surface, TableGrid::default()).expect("table");
    let sections = SectionsTable::build_with(&ctx.geometry, &table, candidates);
    (ctx, table, sections)
}

/// Off the nodes (0.25 mm, 5 mm rad): dy -8.2..8.2 mm towards the right rail, yaw
/// -49.7..50.3 mrad, so that each wheel sees its tread, root and flange.
fn off_node_points() -> impl Iterator<Item = (f64, f64)> {
    (0..=150).flat_map(|i| {
        let y = -0.0082 + 0.0164 * i as f64 / 150.0;
        (0..=20).map(move |j| (y, -0.0497 + 0.1 * j as f64 / 20.0))
    })
}

/// The real-time EKP on `s` at load `n`: a failure, or patches not summing to `n` within
/// 1e-9, is pushed to `failures` with `what`.
fn check_carries(
    ctx: &ContactContext,
    s: &LocalSections,
    n: f64,
    buf: &mut [Patch; MAX_PATCHES],
    what: &dyn Fn() -> String,
    failures: &mut Vec<String>,
) {
    match solve_normal_with(
        NormalModel::Ekp,
        s,
        n,
        &ctx.material,
        Discretisation::RealTime,
        None,
        buf,
    ) {
        Ok(k) => {
            let carried: f64 = buf[..k].iter().map(|p| p.normal_force).sum();
            if k == 0 || (carried / n - 1.0).abs() > 1e-9 {
                failures.push(format!(
                    "{}: {k} patches carry {carried} N of {n} N",
                    what()
                ));
            }
        }
        Err(e) => failures.push(format!("{}: {e}", what())),
    }
}

fn assert_none_fail(failures: &[String], total: usize) {
    assert!(
        failures.is_empty(),
        "{} of {total} solves fail:\n{}",
        failures.len(),
        failures[..failures.len().min(20)].join("\n")
    );
}

fn scan(surface: fn(&ContactContext) -> Surface) {
    let (ctx, _, sections) = tables(surface, false);
    let mut s: LocalSections = sections.lookup(Side::Right, 0.0, 0.0);
    let mut buf: [Patch; MAX_PATCHES] = std::array::from_fn(|_| Patch::empty());
    let (mut failures, mut total) = (Vec::new(), 0);
    for (y, psi) in off_node_points() {
        for (side, n) in [(Side::Right, 40.0e3), (Side::Left, 120.0e3)] {
            total += 1;
            sections.lookup_into(side, y, psi, &mut s);
            let what = || {
                format!(
                    "{side:?} wheel, y {:.3} mm, psi {:.1} mrad",
                    y * 1e3,
                    psi * 1e3
                )
            };
            check_carries(&ctx, &s, n, &mut buf, &what, &mut failures);
        }
    }
    assert_none_fail(&failures, total);
}

#[test]
fn realtime_ekp_carries_the_load_everywhere_on_the_roller_table() {
    scan(|ctx| Surface::Roller { radius: ctx.s0 });
}

#[test]
fn realtime_ekp_carries_the_load_everywhere_on_the_rail_table() {
    scan(|_| Surface::Rail);
}

/// Candidate tables (two-point contact): each candidate in use (gap below 0.2 mm), kept to its
/// own ground (`keep_to_region`), alone carries 5, 40 and 120 kN on its sections. On the full
/// window about 4 % of these solves fail (898 of 21 858 on the rail): the tread candidate near
/// the flange also sees the lower flange region.
fn scan_candidates(surface: fn(&ContactContext) -> Surface) {
    let (ctx, table, sections) = tables(surface, true);
    let mut s: LocalSections = sections.lookup(Side::Right, 0.0, 0.0);
    let mut buf: [Patch; MAX_PATCHES] = std::array::from_fn(|_| Patch::empty());
    let (mut failures, mut total) = (Vec::new(), 0);
    for (y, psi) in off_node_points() {
        let e = table.lookup(y, psi);
        for side in [Side::Right, Side::Left] {
            let cands = match side {
                Side::Right => &e.right_candidates,
                Side::Left => &e.left_candidates,
            };
            for (k, c) in cands.iter().enumerate() {
                if c.gap > 2e-4 {
                    continue;
                }
                let region = sections.lookup_candidate_into(side, k, y, psi, &mut s);
                keep_to_region(&mut s, region);
                for n in [5.0e3, 40.0e3, 120.0e3] {
                    total += 1;
                    let what = || {
                        format!(
                            "{side:?} wheel, candidate {k} (gap {:.3} mm), y {:.3} mm, psi {:.1} mrad, {:.0} kN",
                            c.gap * 1e3,
                            y * 1e3,
                            psi * 1e3,
                            n * 1e-3
                        )
                    };
                    check_carries(&ctx, &s, n, &mut buf, &what, &mut failures);
                }
            }
        }
    }
    assert_none_fail(&failures, total);
}

#[test]
fn realtime_ekp_candidates_carry_their_load_on_the_roller_table() {
    scan_candidates(|ctx| Surface::Roller { radius: ctx.s0 });
}

#[test]
fn realtime_ekp_candidates_carry_their_load_on_the_rail_table() {
    scan_candidates(|_| Surface::Rail);
}

/// Away from another candidate's basin (the primary point of a wheel on its tread, dy within
/// 3 mm, yaw to 45 mrad), keeping a candidate to its own ground changes nothing of its patch:
/// area, peak pressure and approach at 80 kN as on the full window. (A yawed roller's
/// zero-yaw section dips about 0.1 um below the point beside it; a ridge rule that took any
/// fall below the point for another basin cut half of the patch away, 93 mm^2 to 42 mm^2.)
fn own_ground_keeps_the_lone_patch(surface: fn(&ContactContext) -> Surface) {
    let (ctx, table, sections) = tables(surface, true);
    let mut full: LocalSections = sections.lookup(Side::Right, 0.0, 0.0);
    let mut own = full.clone();
    let mut buf: [Patch; MAX_PATCHES] = std::array::from_fn(|_| Patch::empty());
    let n = 80.0e3;
    let mut solve = |s: &LocalSections| -> (f64, f64, f64) {
        let k = solve_normal_with(
            NormalModel::Ekp,
            s,
            n,
            &ctx.material,
            Discretisation::RealTime,
            None,
            &mut buf,
        )
        .expect("solve");
        let area: f64 = buf[..k].iter().map(|p| p.area).sum();
        let p_max = buf[..k].iter().map(|p| p.p_max).fold(0.0, f64::max);
        (area, p_max, buf[0].penetration)
    };
    let mut checked = 0;
    for i in 0..=24 {
        let y = -0.003 + 0.006 * i as f64 / 24.0;
        for psi in [-0.045, -0.025, -0.01, 0.0, 0.015, 0.03, 0.045] {
            let e = table.lookup(y, psi);
            for side in [Side::Right, Side::Left] {
                let cands = match side {
                    Side::Right => &e.right_candidates,
                    Side::Left => &e.left_candidates,
                };
                if cands[0].gap > 1e-9 || cands[1..].iter().any(|c| c.gap < 5e-4) {
                    continue;
                }
                let region = sections.lookup_candidate_into(side, 0, y, psi, &mut full);
                own.clone_from(&full);
                keep_to_region(&mut own, region);
                let (a0, p0, d0) = solve(&full);
                let (a1, p1, d1) = solve(&own);
                let what = format!("{side:?}, y {:.2} mm, psi {:.0} mrad", y * 1e3, psi * 1e3);
                assert!((a1 / a0 - 1.0).abs() < 1e-3, "{what}: area {a0} -> {a1}");
                assert!((p1 / p0 - 1.0).abs() < 1e-3, "{what}: p_max {p0} -> {p1}");
                assert!(
                    (d1 / d0 - 1.0).abs() < 1e-3,
                    "{what}: approach {d0} -> {d1}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn own_ground_keeps_the_lone_patch_on_the_roller_table() {
    own_ground_keeps_the_lone_patch(|ctx| Surface::Roller { radius: ctx.s0 });
}

#[test]
fn own_ground_keeps_the_lone_patch_on_the_rail_table() {
    own_ground_keeps_the_lone_patch(|_| Surface::Rail);
}
