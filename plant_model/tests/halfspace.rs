//! The exact half-space normal solution (`contact::halfspace`): its Hertz limit and grid
//! convergence, force equilibrium and complementarity, the FFT convolution against direct
//! summation, and the comparison of Hertz, KP and EKP with it on Table 3.2-type S1002/UIC60 1:40
//! cases (issue 3, point 8: CONTACT's role, played here by the exact solution on the same
//! undeformed separation).

use rig_plant::contact::case::{CaseInput, ContactContext, SHARED_PLANE_ANGLE, SurfaceChoice};
use rig_plant::contact::ekp::{self, CrestPressure};
use rig_plant::contact::halfspace::{
    ExactOptions, ExactSolution, Grid, rectangle_integral, solve_on_grid, solve_sections,
};
use rig_plant::contact::normal::Resolution;
use rig_plant::contact::{
    LocalSections, MAX_PATCHES, Material, NormalModel, Patch, SECTION_SAMPLES, Surface,
    solve_normal,
};
use rig_plant::geometry::{Roll, Side};
use std::f64::consts::PI;
use std::sync::OnceLock;

const STEEL: Material = Material::STEEL;

// ---------------------------------------------------------------------------------------------
// Analytic Hertz (Johnson, Contact Mechanics, section 4.2), independent of `contact::hertz`
// ---------------------------------------------------------------------------------------------

/// Hertz for `h = A x^2 + B y^2`: semi-axes (a along x, b along y), p0 and approach delta.
/// With e^2 = m = 1 - (minor/major)^2: `B/A = ((major/minor)^2 E(m) - K(m)) / (K(m) - E(m))`
/// (larger curvature across the minor axis), `major^3 = 3 N (K - E) / (2 pi E* m c_small)`,
/// `p0 = 3 N / (2 pi a b)`, `delta = p0 minor K(m) / E*`.
fn hertz(a_curv: f64, b_curv: f64, n: f64) -> (f64, f64, f64, f64) {
    let e_star = STEEL.contact_modulus();
    let (c_small, c_large) = (a_curv.min(b_curv), a_curv.max(b_curv));
    let rho = c_large / c_small;
    let (k, kk, ee, m);
    if (rho - 1.0).abs() < 1e-12 {
        // circle: (K - E)/m -> pi/4
        let a = (3.0 * n * (PI / 4.0) / (2.0 * PI * e_star * c_small)).cbrt();
        let p0 = 3.0 * n / (2.0 * PI * a * a);
        return (a, a, p0, p0 * a * (PI / 2.0) / e_star);
    }
    let ratio = |k: f64| {
        let m = 1.0 - k * k;
        let (kk, ee) = ellip::ellipke(m).expect("ellipke");
        ((ee / (k * k)) - kk) / (kk - ee)
    };
    // ratio(k) falls from +inf (k -> 0) to 1 (k -> 1)
    let (mut lo, mut hi) = (1e-4_f64, 1.0 - 1e-12);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if ratio(mid) > rho {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    k = 0.5 * (lo + hi);
    m = 1.0 - k * k;
    (kk, ee) = ellip::ellipke(m).expect("ellipke");
    let major = (3.0 * n * (kk - ee) / (2.0 * PI * e_star * m * c_small)).cbrt();
    let minor = k * major;
    let p0 = 3.0 * n / (2.0 * PI * major * minor);
    let delta = p0 * minor * kk / e_star;
    if a_curv <= b_curv {
        (major, minor, p0, delta)
    } else {
        (minor, major, p0, delta)
    }
}

/// The exact solution for `h = A x^2 + B y^2` on an `n x n` grid over +-1.3 a, +-1.3 b, with an
/// element centred at the origin (n even: element n/2).
fn quadratic_exact(a_curv: f64, b_curv: f64, force: f64, n: usize) -> ExactSolution {
    let (a, b, _, _) = hertz(a_curv, b_curv, force);
    let (dx, dy) = (2.6 * a / n as f64, 2.6 * b / n as f64);
    let half = (n / 2) as f64 + 0.5;
    let grid = Grid::covering(
        -half * dx,
        (n as f64 - half) * dx,
        -half * dy,
        (n as f64 - half) * dy,
        n,
        n,
    );
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let (x, y) = grid.centre(i, j);
            h[i * n + j] = a_curv * x * x + b_curv * y * y;
        }
    }
    let opts = ExactOptions {
        nx: n,
        ny: n,
        ..ExactOptions::default()
    };
    solve_on_grid(grid, h, force, &STEEL, &opts).expect("converges")
}

/// Relative errors (area, p_max, approach) against analytic Hertz.
fn hertz_errors(a_curv: f64, b_curv: f64, force: f64, n: usize) -> [f64; 3] {
    let (a, b, p0, delta) = hertz(a_curv, b_curv, force);
    let s = quadratic_exact(a_curv, b_curv, force, n);
    [
        s.area / (PI * a * b) - 1.0,
        s.p_max / p0 - 1.0,
        s.penetration / delta - 1.0,
    ]
}

/// Wheel-rail-like curvatures: A = 1/(2 0.46 m) along x; B = A (1:1) or 4 A (1:4).
const A_CURV: f64 = 1.0 / (2.0 * 0.46);

#[test]
fn rectangle_integral_has_the_square_centre_value_and_the_point_load_far_field() {
    // centre of a square of side s: 4 s ln(1 + sqrt 2)
    let s = 1.0e-3;
    let c = rectangle_integral(0.5 * s, 0.5 * s, 0.0, 0.0);
    assert!((c / (4.0 * s * (1.0 + 2f64.sqrt()).ln()) - 1.0).abs() < 1e-14);
    // far away: area / distance, with the quadrupole correction O((s/d)^2)
    for (x, y) in [(0.05, 0.0), (-0.03, 0.04), (0.0, -0.1)] {
        let d: f64 = f64::hypot(x, y);
        let far = rectangle_integral(0.5 * s, 0.25 * s, x, y) / (0.5 * s * s / d);
        assert!((far - 1.0).abs() < 2.0 * (s / d).powi(2), "{x} {y}: {far}");
    }
    // symmetric in x and y, and a rectangle of 2 x 1 equals two squares side by side
    let r = rectangle_integral(s, 0.5 * s, 0.3e-3, -0.7e-3);
    let two = rectangle_integral(0.5 * s, 0.5 * s, 0.3e-3 + 0.5 * s, -0.7e-3)
        + rectangle_integral(0.5 * s, 0.5 * s, 0.3e-3 - 0.5 * s, -0.7e-3);
    assert!((r / two - 1.0).abs() < 1e-12, "{r} {two}");
    assert_eq!(
        rectangle_integral(s, 0.5 * s, 0.3e-3, -0.7e-3),
        rectangle_integral(s, 0.5 * s, -0.3e-3, 0.7e-3)
    );
}

/// Hertz limit: circular (1:1) and elliptic (curvatures 1:4) at 80 kN. Errors at 128 x 128
/// elements over +-1.3 semi-axes (about 98 elements across each axis): area within 1 % (the
/// element count along the edge: first order in the element size), p_max and approach within
/// 0.1 %; from 32 to 128 elements every error shrinks, the p_max and approach errors faster
/// than first order (measured: area +2.8 / +0.7 / +0.5 %, p_max 2e-4 / 8e-5 / 2e-5, approach
/// -4e-4 / -7e-5 / -2e-5 at 32 / 64 / 128).
#[test]
fn hertz_limit_and_grid_convergence() {
    for ratio in [1.0, 4.0] {
        let e: Vec<[f64; 3]> = [32, 64, 128]
            .iter()
            .map(|&n| hertz_errors(A_CURV, ratio * A_CURV, 80.0e3, n))
            .collect();
        eprintln!("ratio 1:{ratio}: errors (area, p_max, delta) at 32/64/128: {e:?}");
        let fine = e[2];
        assert!(fine[0].abs() < 0.01, "area {fine:?}");
        assert!(fine[1].abs() < 1e-3, "p_max {fine:?}");
        assert!(fine[2].abs() < 1e-3, "approach {fine:?}");
        for q in 0..3 {
            assert!(
                e[2][q].abs() < e[0][q].abs(),
                "quantity {q} does not converge: {e:?}"
            );
        }
        for q in 1..3 {
            let order = (e[0][q].abs() / e[2][q].abs()).log2() / 2.0;
            assert!(order > 1.0, "quantity {q}: order {order}, {e:?}");
        }
    }
}

/// Two lobes 8 mm apart, the second 5 um higher: FFT displacements equal direct summation,
/// equilibrium, complementarity (p >= 0; g = 0 where p > 0, g >= 0 elsewhere), two patches.
#[test]
fn equilibrium_complementarity_and_fft_against_direct_summation() {
    let n = 40;
    let grid = Grid::covering(-6e-3, 6e-3, -5e-3, 13e-3, n, n);
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let (x, y) = grid.centre(i, j);
            let a = y * y / 0.6;
            let b = (y - 8e-3) * (y - 8e-3) / 0.6 + 5e-6;
            h[i * n + j] = x * x / 0.92 + a.min(b);
        }
    }
    let opts = ExactOptions {
        nx: n,
        ny: n,
        ..ExactOptions::default()
    };
    let force = 60.0e3;
    let s = solve_on_grid(grid, h, force, &STEEL, &opts).expect("converges");
    // direct summation with the same coefficients
    let e_star = STEEL.contact_modulus();
    let mut worst: f64 = 0.0;
    let u_scale = s.penetration;
    for i in 0..n {
        for j in 0..n {
            let mut u = 0.0;
            for k in 0..n {
                for l in 0..n {
                    let p = s.pressure[k * n + l];
                    if p > 0.0 {
                        u += p * rectangle_integral(
                            0.5 * grid.dx,
                            0.5 * grid.dy,
                            (i as f64 - k as f64) * grid.dx,
                            (j as f64 - l as f64) * grid.dy,
                        );
                    }
                }
            }
            u /= PI * e_star;
            worst = worst.max((u - s.displacement[i * n + j]).abs() / u_scale);
        }
    }
    assert!(worst < 1e-10, "FFT against direct: {worst:e}");
    let da = grid.element_area();
    let total: f64 = s.pressure.iter().sum::<f64>() * da;
    assert!((total / force - 1.0).abs() < 1e-9, "force {total}");
    assert!((s.normal_force / force - 1.0).abs() < 1e-9);
    let tol = 1e-6 * s.penetration;
    for k in 0..n * n {
        let g = s.gap(k);
        assert!(s.pressure[k] >= 0.0);
        if s.pressure[k] > 0.0 {
            assert!(g.abs() < tol, "gap {g:e} under pressure at {k}");
        } else {
            assert!(g > -tol, "interpenetration {g:e} at {k}");
        }
    }
    assert_eq!(s.n_patches(), 2, "{:?}", s.patches);
    let shares: f64 = s.patches.iter().map(|p| p.normal_force).sum();
    assert!((shares / force - 1.0).abs() < 1e-9);
    // the lower lobe carries more
    assert!(s.patches[0].centre.1.abs() < 1e-3 && s.patches[1].centre.1 > 6e-3);
}

/// Sections of constant lateral radii, as the normal-problem unit tests build them.
fn quadratic_sections(r_lat: f64, psi: f64) -> LocalSections {
    let mut s = LocalSections {
        y0: [0.0; SECTION_SAMPLES],
        z_wheel: [0.0; SECTION_SAMPLES],
        z_rail: [0.0; SECTION_SAMPLES],
        r_wheel: [0.46; SECTION_SAMPLES],
        r_roller: [f64::INFINITY; SECTION_SAMPLES],
        psi,
        contact_angle: 0.0,
        surface: Surface::Rail,
    };
    for k in 0..SECTION_SAMPLES {
        let y = (k as f64 - 80.0) * 0.5e-3;
        s.y0[k] = y;
        s.z_wheel[k] = y * y / (4.0 * r_lat);
        s.z_rail[k] = y * y / (4.0 * r_lat);
    }
    s
}

/// Through the sections and the KP/EKP separation (rolling circle of 0.46 m, lateral radius
/// 0.115 m: curvatures 1:4), the automatic grid gives Hertz within 1.5 %.
#[test]
fn sections_path_reaches_hertz() {
    let s = quadratic_sections(0.115, 0.0);
    let sol = solve_sections(&s, 80.0e3, &STEEL, &ExactOptions::default())
        .expect("solves")
        .expect("contact");
    let (a, b, p0, delta) = hertz(A_CURV, 1.0 / (2.0 * 0.115), 80.0e3);
    let e = [
        sol.area / (PI * a * b) - 1.0,
        sol.p_max / p0 - 1.0,
        sol.penetration / delta - 1.0,
    ];
    eprintln!("sections path, 1:4: errors {e:?}");
    assert!(e.iter().all(|v| v.abs() < 0.015), "{e:?}");
    assert_eq!(sol.n_patches(), 1);
    assert!(sol.centre.0.abs() < 0.02 * a && sol.centre.1.abs() < 0.02 * b);
}

// ---------------------------------------------------------------------------------------------
// Table 3.2-type cases on the shipped S1002 / UIC60 1:40 rig
// ---------------------------------------------------------------------------------------------

fn geometry() -> &'static rig_plant::geometry::ContactGeometry {
    static G: OnceLock<rig_plant::geometry::ContactGeometry> = OnceLock::new();
    G.get_or_init(|| {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
        rig_plant::setup::contact_geometry(&rig).expect("geometry")
    })
}

/// How the sections of a case were taken (as `ContactContext::evaluate` takes them).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Window {
    /// One geometric point: its window.
    Single,
    /// Two points within `SHARED_PLANE_ANGLE`: one window around the primary point holding both.
    Merged,
    /// Two points at different contact angles, where `evaluate` gives each its window and splits
    /// the force: here one window around the primary point holding both (what `evaluate` falls
    /// back to when an interpenetration runs out of its window), so that every model and the
    /// exact solution see one separation and one force.
    Split,
}

/// The right wheel's sections at dy (m), yaw (rad), roll 0.
fn case_sections(dy: f64, yaw: f64, surface: Surface) -> (LocalSections, Window) {
    let g = geometry();
    let c = g
        .solve(dy, yaw, Roll::Prescribed(0.0), surface)
        .expect("geometry solves");
    let wc = c.wheel(Side::Right);
    if wc.n_points == 1 {
        return (g.local_sections(&c, Side::Right, 0), Window::Single);
    }
    let shared =
        (wc.points[0].contact_angle - wc.points[1].contact_angle).abs() < SHARED_PLANE_ANGLE;
    let s = g.sections_at(
        Side::Right,
        &wc.points[0],
        None,
        c.y,
        c.roll,
        c.height,
        c.psi,
        c.surface,
    );
    (
        s,
        if shared {
            Window::Merged
        } else {
            Window::Split
        },
    )
}

/// A compared model: one of the normal models, or the EKP with (3.22) as printed, on the
/// case's one window; or the EKP through `rig contact`'s path (`ContactContext::evaluate`),
/// which gives a Split case's two points a window each and splits the force between them
/// where their interpenetrations stay apart (on this set every Split case falls back to the
/// merged window: [`assert_rig_contact_is_the_ekp`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Column {
    Model(NormalModel),
    EkpUnrefined,
    EkpThesisCrest,
    RigContact,
}

const COLUMNS: [Column; 6] = [
    Column::Model(NormalModel::Hertz),
    Column::Model(NormalModel::Kp),
    Column::Model(NormalModel::Ekp),
    Column::EkpUnrefined,
    Column::EkpThesisCrest,
    Column::RigContact,
];
const NAMES: [&str; 6] = [
    "Hertz",
    "KP",
    "EKP",
    "EKP unrefined",
    "unrefined (3.22)",
    "rig contact",
];
const HERTZ: usize = 0;
const KP: usize = 1;
const EKP: usize = 2;
const EKP_UNREFINED: usize = 3;
const EKP_THESIS: usize = 4;
const RIG_CONTACT: usize = 5;

/// (area m^2, p_max Pa, patches) of `rig contact --model ekp --roll-mrad 0` on the right wheel.
fn rig_contact(force: f64, dy: f64, yaw: f64, surface: Surface) -> (f64, f64, usize) {
    static C: OnceLock<ContactContext> = OnceLock::new();
    let context = C.get_or_init(|| {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
        ContactContext::from_rig(&rig).expect("context")
    });
    let case = CaseInput {
        side: Side::Right,
        dy,
        yaw,
        normal_force: force,
        roll: Some(0.0),
        surface: match surface {
            Surface::Rail => SurfaceChoice::Rail,
            Surface::Roller { radius } => SurfaceChoice::Roller {
                radius: Some(radius),
            },
        },
        model: Some(NormalModel::Ekp),
        mu: None,
        speed: 100.0 / 3.6,
        creepages: None,
    };
    let r = context.evaluate(&case).expect("rig contact evaluates");
    (r.area_mm2 * 1e-6, r.p_max_mpa * 1e6, r.n_patches)
}

/// (area m^2, p_max Pa, patches) of a model on the sections.
fn model(c: Column, s: &LocalSections, force: f64) -> (f64, f64, usize) {
    let mut out: [Patch; MAX_PATCHES] = std::array::from_fn(|_| Patch::empty());
    let k = match c {
        Column::Model(m) => solve_normal(m, s, force, &STEEL, &mut out),
        Column::RigContact => unreachable!("rig contact runs on the case, not on sections"),
        Column::EkpUnrefined => ekp::solve_with(
            s,
            force,
            &STEEL,
            Resolution::FULL,
            None,
            CrestPressure::Hertz,
            &mut out,
        ),
        Column::EkpThesisCrest => ekp::solve_with(
            s,
            force,
            &STEEL,
            Resolution::FULL,
            None,
            CrestPressure::Thesis,
            &mut out,
        ),
    }
    .expect("model solves");
    let area = out[..k].iter().map(|p| p.area).sum();
    let pm = out[..k].iter().map(|p| p.p_max).fold(0.0, f64::max);
    (area, pm, k)
}

/// Coefficient of determination of `model` against `exact` taken as the regression line
/// (thesis section 3.4.3): `R^2 = 1 - sum (model - exact)^2 / sum (exact - mean exact)^2`.
fn r_squared(exact: &[f64], model: &[f64]) -> f64 {
    let mean = exact.iter().sum::<f64>() / exact.len() as f64;
    let ss_tot: f64 = exact.iter().map(|e| (e - mean).powi(2)).sum();
    let ss_res: f64 = exact.iter().zip(model).map(|(e, m)| (m - e).powi(2)).sum();
    1.0 - ss_res / ss_tot
}

struct Row {
    label: String,
    dy_mm: f64,
    window: Window,
    exact: (f64, f64, usize),
    models: [(f64, f64, usize); 6],
}

fn run_cases(cases: &[(f64, f64, f64, Surface)], opts: &ExactOptions) -> Vec<Row> {
    cases
        .iter()
        .map(|&(force, dy_mm, yaw_mrad, surface)| {
            let (s, window) = case_sections(dy_mm * 1e-3, yaw_mrad * 1e-3, surface);
            let e = solve_sections(&s, force, &STEEL, opts)
                .unwrap_or_else(|e| panic!("{force} {dy_mm} {yaw_mrad}: {e}"))
                .expect("contact");
            let label = format!(
                "{:>4} kN dy {:>2} mm yaw {:>2} mrad {} {:?} it {}",
                force / 1e3,
                dy_mm,
                yaw_mrad,
                match surface {
                    Surface::Rail => "rail  ",
                    Surface::Roller { .. } => "roller",
                },
                window,
                e.iterations
            );
            Row {
                label,
                dy_mm,
                window,
                exact: (e.area, e.p_max, e.n_patches()),
                models: COLUMNS.map(|c| match c {
                    Column::RigContact => {
                        rig_contact(force, dy_mm * 1e-3, yaw_mrad * 1e-3, surface)
                    }
                    _ => model(c, &s, force),
                }),
            }
        })
        .collect()
}

/// R^2 of area and p_max per column ([`COLUMNS`]).
type R2 = [[f64; 2]; 6];

/// R^2 of area and p_max per column on all rows and on the rows of one contact angle (no
/// Split window), printing the table and the worst cases.
fn report(rows: &[Row]) -> (R2, R2) {
    let ex_a: Vec<f64> = rows.iter().map(|r| r.exact.0).collect();
    let ex_p: Vec<f64> = rows.iter().map(|r| r.exact.1).collect();
    let mut head = format!("{:<52} {:>9} {:>8} {:>3}", "case", "exact mm2", "MPa", "n");
    for name in NAMES {
        head += &format!(" | {name:>10} {:>8} {:>3}", "MPa", "n");
    }
    eprintln!("{head}");
    for r in rows {
        let mut line = format!(
            "{:<52} {:>9.1} {:>8.0} {:>3}",
            r.label,
            r.exact.0 * 1e6,
            r.exact.1 * 1e-6,
            r.exact.2
        );
        for m in &r.models {
            line += &format!(" | {:>10.1} {:>8.0} {:>3}", m.0 * 1e6, m.1 * 1e-6, m.2);
        }
        eprintln!("{line}");
    }
    let mut out = [[0.0; 2]; 6];
    for (k, name) in NAMES.iter().enumerate() {
        let a: Vec<f64> = rows.iter().map(|r| r.models[k].0).collect();
        let p: Vec<f64> = rows.iter().map(|r| r.models[k].1).collect();
        out[k] = [r_squared(&ex_a, &a), r_squared(&ex_p, &p)];
        let worst = |sel: &dyn Fn(&Row) -> (f64, f64)| {
            rows.iter()
                .map(|r| {
                    let (m, e) = sel(r);
                    (m / e - 1.0, r.label.clone())
                })
                .max_by(|x, y| x.0.abs().total_cmp(&y.0.abs()))
                .expect("rows")
        };
        let wa = worst(&|r: &Row| (r.models[k].0, r.exact.0));
        let wp = worst(&|r: &Row| (r.models[k].1, r.exact.1));
        eprintln!(
            "{name:>10}: R2 area {:.3}, p_max {:.3}; worst area {:+.1} % ({}), worst p_max {:+.1} % ({})",
            out[k][0],
            out[k][1],
            100.0 * wa.0,
            wa.1,
            100.0 * wp.0,
            wp.1
        );
    }
    let mut single_angle = [[0.0; 2]; 6];
    for (what, keep) in [
        (
            "Table 3.2's own dy (-1, 0, 1, 5 mm)",
            &(|r: &Row| [-1.0, 0.0, 1.0, 5.0].contains(&r.dy_mm)) as &dyn Fn(&Row) -> bool,
        ),
        (
            "one contact angle (no Split window)",
            &(|r: &Row| r.window != Window::Split),
        ),
    ] {
        let sub: Vec<&Row> = rows.iter().filter(|r| keep(r)).collect();
        let ea: Vec<f64> = sub.iter().map(|r| r.exact.0).collect();
        let ep: Vec<f64> = sub.iter().map(|r| r.exact.1).collect();
        let mut line = format!("  {what}, {} cases:", sub.len());
        for (k, name) in NAMES.iter().enumerate() {
            let a: Vec<f64> = sub.iter().map(|r| r.models[k].0).collect();
            let p: Vec<f64> = sub.iter().map(|r| r.models[k].1).collect();
            let r2 = [r_squared(&ea, &a), r_squared(&ep, &p)];
            line += &format!(" {name} {:.3}/{:.3}", r2[0], r2[1]);
            if what.starts_with("one contact angle") {
                single_angle[k] = r2;
            }
        }
        eprintln!("{line}");
    }
    (out, single_angle)
}

fn table_3_2_set(surface: Surface) -> Vec<(f64, f64, f64, Surface)> {
    let mut v = Vec::new();
    for force in [40.0e3, 80.0e3, 120.0e3] {
        for dy in [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0] {
            for yaw in [0.0, 25.0, 50.0] {
                v.push((force, dy, yaw, surface));
            }
        }
    }
    v
}

const ROLLER: Surface = Surface::Roller { radius: 1.0 };

/// Grid convergence of the exact solver on a non-Hertzian S1002/UIC60 case: 80 kN, dy 5 mm,
/// yaw 0, rail, where one window holds the tread and the flange-root point (two patches). From
/// 64 x 64 to 128 x 128 elements over the potential zone, area and p_max change by less than
/// 2 % and the approach by less than 0.1 % (at 192 and 256 the changes from 128 are below
/// 0.5 % and 0.1 %: see the report of the full comparison).
#[test]
fn exact_solver_converges_on_an_s1002_case() {
    let (s, window) = case_sections(5.0e-3, 0.0, Surface::Rail);
    assert_eq!(window, Window::Split);
    let at = |n: usize| {
        let o = ExactOptions {
            nx: n,
            ny: n,
            ..ExactOptions::default()
        };
        solve_sections(&s, 80.0e3, &STEEL, &o)
            .expect("solves")
            .expect("contact")
    };
    let (c, f) = (at(64), at(128));
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    eprintln!(
        "64 -> 128: area {:.2} -> {:.2} mm2, p_max {:.0} -> {:.0} MPa, delta {:.3} -> {:.3} um",
        c.area * 1e6,
        f.area * 1e6,
        c.p_max * 1e-6,
        f.p_max * 1e-6,
        c.penetration * 1e6,
        f.penetration * 1e6
    );
    assert!(rel(c.area, f.area) < 0.02);
    assert!(rel(c.p_max, f.p_max) < 0.02);
    assert!(rel(c.penetration, f.penetration) < 1e-3);
    assert!((f.normal_force / 80.0e3 - 1.0).abs() < 1e-9);
    // the contact lies inside the grid: no loaded element on its border
    let g = f.grid;
    for i in 0..g.nx {
        for j in 0..g.ny {
            if i == 0 || j == 0 || i + 1 == g.nx || j + 1 == g.ny {
                assert_eq!(
                    f.pressure[i * g.ny + j],
                    0.0,
                    "loaded border element {i} {j}"
                );
            }
        }
    }
}

/// The rail half of the set at 64 x 64 elements (the grid that the convergence test bounds
/// within 2 %): KP and EKP, which follow the varying curvature of S1002/UIC60 through the
/// interpenetration, give the area far better than Hertz at O (area R^2 above 0.9, Hertz below
/// 0.5); the EKP's pressure correction (3.12)-(3.13) gives p_max better than the KP's
/// one-parameter pressure (3.11), and with the Hertzian crest pressure
/// ([`CrestPressure::Hertz`], the default) better than with (3.22) as printed, above all where
/// the patch has one contact angle (no Split window: the joined two-crest patches at dy 0-1 mm
/// are what (3.22) over-amplifies).
///
/// Measured (rail, R^2 area / p_max): at 64 x 64 Hertz 0.462 / 0.356, KP 0.915 / 0.316,
/// the unrefined EKP 0.914 / 0.818, unrefined with (3.22) 0.921 / 0.674, and on the 57 cases
/// of one contact angle the unrefined EKP 0.910 / 0.938 against (3.22) 0.917 / 0.547; the EKP
/// with its elastic refinement (the default) 0.999 / 0.992, and 0.999 / 1.000 on one contact
/// angle; at 128 x 128 see `issue_target_ekp_r2_area_0_98_p_max_0_93`. Bounds: area R^2 > 0.9
/// for KP and the unrefined EKP and 0.4 above Hertz; the unrefined EKP's p_max R^2 0.12 above
/// the KP's; the Hertzian crest's p_max R^2 0.1 above (3.22)'s on all cases and, on the cases
/// of one contact angle, above 0.9 and 0.3 above (3.22)'s; the refinement's area and p_max
/// R^2 above 0.96 and 0.05 / 0.12 above the unrefined EKP's; each 0.02-0.09 inside what both
/// grids give. The unrefined EKP against KP on area is not asserted: their R^2 differ by less
/// than the grid changes them.
#[test]
fn kp_and_ekp_follow_the_exact_area_better_than_hertz_and_ekp_the_p_max_better_than_kp() {
    let opts = ExactOptions {
        nx: 64,
        ny: 64,
        ..ExactOptions::default()
    };
    let rows = run_cases(&table_3_2_set(Surface::Rail), &opts);
    let (all, one_angle) = report(&rows);
    let refined = all[EKP];
    let [hz, kp, ekp, thesis] = [all[HERTZ], all[KP], all[EKP_UNREFINED], all[EKP_THESIS]];
    assert!(
        refined[0] > 0.96 && refined[1] > 0.96,
        "refined EKP {refined:?}"
    );
    assert!(
        refined[0] > ekp[0] + 0.05 && refined[1] > ekp[1] + 0.12,
        "refined EKP {refined:?} unrefined {ekp:?}"
    );
    assert!(kp[0] > 0.9 && ekp[0] > 0.9, "area: KP {kp:?} EKP {ekp:?}");
    assert!(kp[0] > hz[0] + 0.4, "area: KP {kp:?} Hertz {hz:?}");
    assert!(ekp[0] > hz[0] + 0.4, "area: EKP {ekp:?} Hertz {hz:?}");
    assert!(ekp[1] > kp[1] + 0.12, "p_max: EKP {ekp:?} KP {kp:?}");
    assert!(
        ekp[1] > thesis[1] + 0.1,
        "p_max: EKP {ekp:?} EKP (3.22) {thesis:?}"
    );
    let (e1, t1) = (one_angle[EKP_UNREFINED], one_angle[EKP_THESIS]);
    assert!(
        e1[1] > 0.9 && e1[1] > t1[1] + 0.3,
        "p_max, one contact angle: EKP {e1:?} EKP (3.22) {t1:?}"
    );
    assert_rig_contact_is_the_ekp(&rows);
}

/// `rig contact` (what a user's or a reference set's cases run through) gives the EKP's
/// patches of the one window: on the Split cases its interpenetration runs out of the tread
/// point's window into the flange root's, and it falls back to the merged window.
fn assert_rig_contact_is_the_ekp(rows: &[Row]) {
    for r in rows {
        let (e, c) = (r.models[EKP], r.models[RIG_CONTACT]);
        assert!(
            (c.0 / e.0 - 1.0).abs() < 1e-9 && (c.1 / e.1 - 1.0).abs() < 1e-9 && c.2 == e.2,
            "{}: rig contact {c:?}, EKP {e:?}",
            r.label
        );
    }
}

/// Issue 3, point 8: EKP area R^2 >= 0.98 and p_max R^2 >= 0.93 against the exact solution on
/// the Table 3.2-type set, through `rig contact`'s path (the EKP column: identical on every case of
/// both sets, each Split window falling back to the merged one). Met on the rail (this test,
/// about 30 s) and on the 1.0 m roller (`issue_target_on_the_roller`). At 128 x 128 (R^2 area
/// / p_max; before the strips' lengths were refined, the EKP's were 0.981 / 0.986 and 0.969 /
/// 0.988):
///
/// | | rail, all 63 | 1.0 m roller, all 63 |
/// |---|---|---|
/// | EKP (default: elastic refinement, `ekp::refine`) | **1.000 / 0.991** | **0.999 / 0.993** |
/// | EKP unrefined (the thesis', Hertzian crest pressure) | 0.919 / 0.823 | 0.918 / 0.831 |
/// | unrefined, with (3.22) as printed | 0.926 / 0.675 | 0.924 / 0.680 |
/// | KP | 0.912 / 0.319 | 0.896 / 0.180 |
///
/// The refinement's largest errors: every area within 4.3 % (the largest at dy 5 mm, where
/// the two-patch windows keep the KP's strip lengths); p_max: the flange-root
/// patch that the merged window misses at 40 kN dy 5 mm, 25 mrad on the rail and 50 mrad on
/// the roller (-20 % and -22 %), the two-patch windows at dy 5 mm, 25 mrad (+3 to +6 %). On
/// Table 3.2's own 36 cases (dy -1, 0, 1, 5 mm) 0.999 / 0.990 and 0.999 / 0.992. What
/// follows is of the unrefined EKP.
///
/// (the thesis reports 0.96 / 0.91 against CONTACT). Before separate patches pressed on each
/// other through the half-space (`kp::sets_force`) the EKP gave 0.918 / 0.702 and
/// 0.915 / 0.781; before a yawed strip's dip below its lateral section was counted in the
/// width (`Yawed::strip_floor`) the EKP with (3.22) gave 0.921 / 0.567 and 0.922 / 0.266;
/// before the compressed curvature of (3.14)/(3.17) was taken on the compressed graph and q of
/// (3.22)-(3.24) was kept between m and the reference, 0.916 / 0.365 and 0.915 / 0.042.
///
/// Where the residuals are. Area (0.082 of the total sum of squares on the rail): the conformal
/// single patches at dy 1-2 mm (EKP -12 to -26 %: the exact contact runs out over the flat
/// shoulder of the separation to f of about 0.7 delta, the KP family's width stops at
/// f = epsilon delta), the convex ones -3 to -7 % each (epsilon 0.5 against 0.55). p_max: with
/// the Hertzian crest the cases of one contact angle are at 0.94; what is left is the Split
/// windows at dy 5 mm (tread and flange root), all short of the flange-root crest: 80 kN dy 5 mm
/// 0 mrad -31 % (the EKP's flange-root patch of 26.3 mm^2 at 1619 MPa, where the exact total
/// area less the EKP's tread patch leaves it about 16 mm^2; 25 mrad is now +7.6 %). Before the
/// patches' interaction 25 mrad was +68 %: the narrow flange-root patch of 1.3 mm, whose exact
/// length is 8.8 mm and whose strips of (3.10) are 5.8 mm long (the KP's are as short; Hertz on
/// its local curvatures gives 11.1 mm). That
/// patch is an ellipse elongated along x, and at one approach Hertz's contact reaches
/// `eps_major delta` along its major axis and `eps_minor delta` along its minor one, with
/// `eps_major + eps_minor = 1` and eps_major 0.56 / 0.61 / 0.66 / 0.70 / 0.73 at curvature
/// ratios 2 / 4 / 8 / 16 / 32: a single epsilon of 0.5 gives it too short (and the conformal
/// patches, elongated along y, too narrow). With (3.22) as printed the joined two-crest
/// patches at dy 0-1 mm were the larger share (+50 to +65 %): at 80 kN dy 0 the exact second
/// crest is 889 MPa, 1.9 times the uncorrected EKP strips there, where (3.22) gives 3.1
/// (`|C_n(y_m)|` is 1.8 at a shallow dip 0.8 mm from that narrow crest); the Hertzian
/// `C_n(y_p)^(1/4)` gives 1.73 (`C_n(y_p)` is 9.1).
#[test]
fn issue_target_ekp_r2_area_0_98_p_max_0_93() {
    issue_target(Surface::Rail);
}

/// The same target on the 1.0 m roller (measured 0.999 / 0.993).
#[test]
fn issue_target_on_the_roller() {
    issue_target(ROLLER);
}

/// Issue 3 point 8's bounds on one surface, through `rig contact`'s path at 128 x 128.
fn issue_target(surface: Surface) {
    let rows = run_cases(&table_3_2_set(surface), &ExactOptions::default());
    let ekp = report(&rows).0[RIG_CONTACT];
    assert!(ekp[0] >= 0.98, "{surface:?}: EKP area R2 {}", ekp[0]);
    assert!(ekp[1] >= 0.93, "{surface:?}: EKP p_max R2 {}", ekp[1]);
}

/// The full Table 3.2-type set (63 cases on the rail, 63 on the 1.0 m roller): prints the
/// comparison. Minutes on 2 cores.
#[test]
#[ignore = "full comparison set, minutes: cargo test -p rig-plant --test halfspace --release -- --ignored --nocapture"]
fn table_3_2_set_against_exact() {
    let opts = ExactOptions::default();
    for surface in [Surface::Rail, ROLLER] {
        let rows = run_cases(&table_3_2_set(surface), &opts);
        let (all, one_angle) = report(&rows);
        eprintln!("{surface:?}: all {all:?}, one contact angle {one_angle:?}");
        assert_rig_contact_is_the_ekp(&rows);
    }
}

/// The rollers' smaller patch (Table 3.4, section 3.7) on the exact half-space: at dy = 3 mm,
/// 80 kN, zero yaw and roll, the exact area falls by 7.9 % on the 1.0 m roller and 13.6 % on
/// the 0.5 m one (measured), less than the thesis' EKP gives (10.7 % and 17.9 % here; its
/// Table 3.4 prints 10.6 % and 17.0 %). The EKP with its elastic refinement follows the exact
/// solution: each reduction within 3 points of it (measured 7.0 % and 11.3 %), the areas within
/// 3 %.
#[test]
fn roller_area_reductions_follow_the_exact_solution() {
    let opts = ExactOptions::default();
    let mut exact = [0.0; 3];
    let mut refined = [0.0; 3];
    for (k, surface) in [Surface::Rail, ROLLER, Surface::Roller { radius: 0.5 }]
        .into_iter()
        .enumerate()
    {
        let (s, _) = case_sections(3.0e-3, 0.0, surface);
        exact[k] = solve_sections(&s, 80e3, &STEEL, &opts)
            .expect("exact")
            .expect("contact")
            .area;
        refined[k] = model(Column::Model(NormalModel::Ekp), &s, 80e3).0;
        assert!(
            (refined[k] / exact[k] - 1.0).abs() < 0.03,
            "{surface:?}: {} vs {}",
            refined[k],
            exact[k]
        );
    }
    for k in 1..3 {
        let (e, r) = (1.0 - exact[k] / exact[0], 1.0 - refined[k] / refined[0]);
        eprintln!(
            "roller {k}: reduction exact {:.1} %, refined EKP {:.1} %",
            100.0 * e,
            100.0 * r
        );
        assert!(e > 0.0 && r > 0.0 && (e - r).abs() < 0.03, "{e} {r}");
    }
}

/// Flange contact (the steep flange, contact angle about 1.2 rad, a patch about 1 mm wide and
/// 20 mm long) against the exact solution at 128 x 128: the EKP's area within 10 % and p_max
/// within 15 % (measured -5.2 / +11.7 %, +2.9 / -0.3 %, +0.8 / +1.9 %). On such patches the
/// refinement keeps the KP's strip lengths (`ekp::refine`): refining them there gave p_max
/// +175 %, +230 % and +327 % on these cases.
#[test]
fn flange_contact_follows_the_exact_solution() {
    for (force, dy_mm, yaw_mrad, surface) in [
        (31.8e3, 6.71, -5.8, Surface::Rail),
        (97.6e3, 6.74, -27.1, Surface::Rail),
        (33.8e3, 6.89, 26.7, ROLLER),
    ] {
        let (s, _) = case_sections(dy_mm * 1e-3, yaw_mrad * 1e-3, surface);
        let e = solve_sections(&s, force, &STEEL, &ExactOptions::default())
            .expect("exact solves")
            .expect("contact");
        let (area, p_max, _) = model(Column::Model(NormalModel::Ekp), &s, force);
        let (da, dp) = (area / e.area - 1.0, p_max / e.p_max - 1.0);
        eprintln!(
            "{} kN dy {dy_mm} mm yaw {yaw_mrad} mrad {surface:?}: area {:+.1} %, p_max {:+.1} %",
            force / 1e3,
            100.0 * da,
            100.0 * dp
        );
        assert!(da.abs() < 0.10, "area {da}");
        assert!(dp.abs() < 0.15, "p_max {dp}");
    }
}

/// Beyond Table 3.2's grid: 60 cases drawn at random (PCG-64, seed 12345) over dy -3..7 mm
/// (tread, flange root and flange), yaw -60..60 mrad, 20-160 kN, the rail and the 1.0 and
/// 0.5 m rollers, against the exact solution at 128 x 128. Measured with the refinement:
/// R^2 area / p_max 0.998 / 0.991 (without the strips' lengths refined 0.982 / 0.988; with
/// them refined on every patch, also the flange contacts, p_max R^2 was negative). One case
/// has no reference (its exact contact leaves the window). About 60 s.
#[test]
#[ignore = "60 exact solutions, about 60 s: cargo test -p rig-plant --test halfspace --release -- --ignored --nocapture random_cases"]
fn random_cases_against_exact() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Uniform};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(12345);
    let u = Uniform::new(0.0, 1.0).expect("range");
    let (mut ex_a, mut ex_p, mut ekp_a, mut ekp_p) = (vec![], vec![], vec![], vec![]);
    let mut skipped = 0;
    for _ in 0..60 {
        let mut draw = || u.sample(&mut rng);
        let dy_mm = -3.0 + 10.0 * draw();
        let yaw_mrad = -60.0 + 120.0 * draw();
        let force = (20.0 + 140.0 * draw()) * 1e3;
        let pick = draw();
        let surface = if pick < 0.4 {
            Surface::Rail
        } else if pick < 0.7 {
            ROLLER
        } else {
            Surface::Roller { radius: 0.5 }
        };
        let (s, _) = case_sections(dy_mm * 1e-3, yaw_mrad * 1e-3, surface);
        // a case whose exact contact runs out of the sections' window has no reference
        let e = match solve_sections(&s, force, &STEEL, &ExactOptions::default()) {
            Ok(Some(e)) => e,
            other => {
                eprintln!("dy {dy_mm:+5.2} mm yaw {yaw_mrad:+6.1} mrad: no reference ({other:?})");
                skipped += 1;
                continue;
            }
        };
        let (area, p_max, n) = model(Column::Model(NormalModel::Ekp), &s, force);
        eprintln!(
            "dy {dy_mm:+5.2} mm yaw {yaw_mrad:+6.1} mrad {:5.1} kN {surface:?}: exact {:6.1} mm^2 \
             {:5.0} MPa n {} | EKP {:6.1} {:5.0} n {n} | {:+6.1} % {:+6.1} %",
            force / 1e3,
            e.area * 1e6,
            e.p_max * 1e-6,
            e.n_patches(),
            area * 1e6,
            p_max * 1e-6,
            100.0 * (area / e.area - 1.0),
            100.0 * (p_max / e.p_max - 1.0)
        );
        ex_a.push(e.area);
        ex_p.push(e.p_max);
        ekp_a.push(area);
        ekp_p.push(p_max);
    }
    let (ra, rp) = (r_squared(&ex_a, &ekp_a), r_squared(&ex_p, &ekp_p));
    eprintln!(
        "random cases: EKP R^2 area {ra:.4}, p_max {rp:.4} over {} ({skipped} without a reference)",
        ex_a.len()
    );
    assert!(skipped <= 6, "{skipped} cases without a reference");
    assert!(ra >= 0.98 && rp >= 0.93, "{ra} {rp}");
}
