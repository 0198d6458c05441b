//! The whole contact chain (rig file -> profiles -> geometry -> normal problem -> creepages ->
//! FASTSIM) on the shipped S1002 / UIC60 1:40 rig, against thesis Tables 3.3 and 3.4 and the
//! properties the physics fixes (mirror symmetry, yaw asymmetry, linear theory).
//!
//! Table 3.3 (right wheel, psi = 0, 80 kN, 72 km/h, mu 0.35, r0 = 460 mm):
//!
//! | dy   | rail xi_x, xi_z | roller 1.0 m xi_x, xi_z | roller 0.5 m xi_x, xi_z |
//! |------|-----------------|-------------------------|-------------------------|
//! | 0 mm | 0, 0.075        | 0, 0.109                | 0, 0.143                |
//! | 3 mm | -0.0017, 0.197  | -0.0022, 0.287          | -0.0027, 0.377          |
//!
//! Measured here (s0 = the roller's radius under the centred wheelset's tape circle, see
//! `geometry.rs`): dy 3 mm: xi_x -0.001697 / -0.002248 / -0.002799 (-0.2 %, +2.2 %, +3.7 %),
//! xi_z 0.1998 / 0.2919 / 0.3840 (+1.4 %, +1.7 %, +1.8 %); s - s0 = -0.551 mm against the
//! -0.50 +- 0.05 mm the table implies (with s0 at the centred contact's primary point it was
//! -0.647 mm, and the 0.5 m roller's xi_x +10.8 %).

use rig_plant::contact::case::{CaseInput, ContactContext, ContactReport};
use rig_plant::contact::normal::Discretisation;
use rig_plant::kalker;
use std::sync::OnceLock;

fn ctx() -> &'static ContactContext {
    static CTX: OnceLock<ContactContext> = OnceLock::new();
    CTX.get_or_init(|| {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
        ContactContext::from_rig(&rig).expect("shipped rig's contact core")
    })
}

/// The chain with the EKP as the thesis (50 x 50, no elastic refinement): what Tables 3.3
/// and 3.4 were computed with.
fn thesis_ctx() -> &'static ContactContext {
    static CTX: OnceLock<ContactContext> = OnceLock::new();
    CTX.get_or_init(|| {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
        let mut c = ContactContext::from_rig(&rig).expect("shipped rig's contact core");
        c.discretisation = Discretisation::Full;
        c
    })
}

/// One case of the chain from named fields (the CLI's names).
fn run(fields: &[(&str, &str)]) -> ContactReport {
    run_on(ctx(), fields)
}

fn run_on(c: &ContactContext, fields: &[(&str, &str)]) -> ContactReport {
    let input = CaseInput::from_named(fields.iter().copied())
        .unwrap_or_else(|p| panic!("case {fields:?}: {p:?}"));
    c.evaluate(&input)
        .unwrap_or_else(|e| panic!("case {fields:?}: {e}"))
}

/// The Section 3.7 conditions: 80 kN, mu 0.35, 72 km/h, psi = 0, normal model `model`.
fn sec37(model: &str, dy_mm: &str, surface: Surface3) -> ContactReport {
    sec37_on(ctx(), model, dy_mm, surface)
}

fn sec37_on(c: &ContactContext, model: &str, dy_mm: &str, surface: Surface3) -> ContactReport {
    let mut f: Vec<(&str, &str)> = vec![
        ("side", "right"),
        ("dy_mm", dy_mm),
        ("yaw_mrad", "0"),
        ("fn_kn", "80"),
        ("mu", "0.35"),
        ("speed_kmh", "72"),
        ("model", model),
    ];
    match surface {
        Surface3::Rail => f.push(("surface", "rail")),
        Surface3::Roller1 => f.extend([("surface", "roller"), ("roller_radius_m", "1.0")]),
        Surface3::Roller05 => f.extend([("surface", "roller"), ("roller_radius_m", "0.5")]),
    }
    run_on(c, &f)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Surface3 {
    Rail,
    Roller1,
    Roller05,
}

const SURFACES: [Surface3; 3] = [Surface3::Rail, Surface3::Roller1, Surface3::Roller05];

impl Surface3 {
    fn s0(self) -> f64 {
        match self {
            Surface3::Rail => f64::INFINITY,
            Surface3::Roller1 => 1.0,
            Surface3::Roller05 => 0.5,
        }
    }
}

/// Nominal wheel radius of the shipped rig (thesis Table 3.1: 460 mm).
fn r0() -> f64 {
    let r0 = ctx().r0;
    assert_eq!(r0, 0.46, "the shipped rig has the thesis' wheel");
    r0
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// Creepages of a free-rolling wheelset at psi = 0 and no rates, as the projections
/// (3.32)-(3.52)/(3.56)-(3.57) give them exactly for the contact angle delta, roll phi, wheel
/// radius r and roller radius s found (the small-angle form is (3.62) and (3.66)):
/// xi_x = s/s0 - r/r0 (rail: 1 - r/r0), xi_z = sin(delta)/r0 + sin(delta - phi)/s0 (rail:
/// sin(delta)/r0). With Omega_w = V/r0 and the roller at V/s0 the wheel's angular velocity
/// projected on the contact normal (0, sin(delta - phi), cos(delta - phi)) is
/// Omega_w sin(delta), the roller's -V/s0 sin(delta - phi).
fn expected_creepages(r: &ContactReport, s0: f64) -> (f64, f64) {
    let r0 = r0();
    let d = r.contact_angle_rad;
    let phi = r.roll_mrad * 1e-3;
    if s0.is_finite() {
        let s = r
            .roller_radius_at_contact_m
            .expect("roller radius at the contact");
        (
            s / s0 - r.rolling_radius_m / r0,
            d.sin() / r0 + (d - phi).sin() / s0,
        )
    } else {
        assert!(r.roller_radius_at_contact_m.is_none());
        (1.0 - r.rolling_radius_m / r0, d.sin() / r0)
    }
}

/// Table 3.3 at dy = 3 mm (the nearly elliptic, single-point case): spin within 5 % and the
/// longitudinal creepage within 10 % of the printed values on every surface;
/// on every surface the creepages (and so the roller/rail ratios) are exactly those
/// (3.61)-(3.66) give for the contact angle and radii found.
#[test]
fn table_3_3_dy_3_mm() {
    let printed = [(-0.0017, 0.197), (-0.0022, 0.287), (-0.0027, 0.377)];
    let reps: Vec<ContactReport> = SURFACES.iter().map(|&s| sec37("ekp", "3", s)).collect();
    for ((rep, surface), (px, pz)) in reps.iter().zip(SURFACES).zip(printed) {
        eprintln!(
            "dy 3 {surface:?}: delta {:.5} r-r0 {:.4} mm s-s0 {:?} mm roll {:.4} mrad xi_x {:.6} \
             ({:+.1} %) xi_y {:.2e} xi_z {:.4} ({:+.1} %)",
            rep.contact_angle_rad,
            (rep.rolling_radius_m - r0()) * 1e3,
            rep.roller_radius_at_contact_m
                .map(|s| (s - surface.s0()) * 1e3),
            rep.roll_mrad,
            rep.xi_x,
            100.0 * (rep.xi_x / px - 1.0),
            rep.xi_y,
            rep.phi_per_m,
            100.0 * (rep.phi_per_m / pz - 1.0)
        );
        assert_eq!(rep.n_points, 1, "dy 3 mm is a single-point tread contact");
        assert!(!rep.creepages_given);
        // Spin within 5 % on every surface.
        assert!(
            rel(rep.phi_per_m, pz) < 0.05,
            "{surface:?}: spin {} vs printed {pz}",
            rep.phi_per_m
        );
        // No yaw, no lateral velocity: (3.64) gives xi_y = 0 (Table 3.3).
        assert!(rep.xi_y.abs() < 1e-12, "xi_y {}", rep.xi_y);
        // Exactly (3.62) / (3.66) for the geometry found.
        let (ex, ez) = expected_creepages(rep, surface.s0());
        assert!(
            rel(rep.xi_x, ex) < 1e-9,
            "{surface:?}: xi_x {} vs {ex}",
            rep.xi_x
        );
        assert!(
            rel(rep.phi_per_m, ez) < 1e-9,
            "{surface:?}: xi_z {} vs {ez}",
            rep.phi_per_m
        );
    }
    // Longitudinal creepage within 10 % on every surface.
    for k in 0..3 {
        assert!(
            rel(reps[k].xi_x, printed[k].0) < 0.10,
            "{:?}: xi_x {} vs printed {}",
            SURFACES[k],
            reps[k].xi_x,
            printed[k].0
        );
    }
    // At zero yaw the rigid contact does not depend on the roller radius (section 3.3): the
    // same contact angle, rolling radius and roll on the rail and both rollers.
    for rep in &reps[1..] {
        assert!((rep.contact_angle_rad - reps[0].contact_angle_rad).abs() < 1e-12);
        assert!((rep.rolling_radius_m - reps[0].rolling_radius_m).abs() < 1e-12);
        assert!((rep.roll_mrad - reps[0].roll_mrad).abs() < 1e-9);
    }
    // The roller/rail ratios as (3.62) and (3.66) fix them for that geometry: the roller adds
    // s/s0 - 1 to xi_x and sin(delta - phi)/s0 to the spin, so its xi_x excess over the rail is
    // twice as large on the 0.5 m roller as on the 1.0 m one (the same profile point is touched,
    // the same s - s0).
    let (d, phi) = (reps[0].contact_angle_rad, reps[0].roll_mrad * 1e-3);
    let ds = |k: usize| reps[k].roller_radius_at_contact_m.unwrap() - SURFACES[k].s0();
    assert!(
        (ds(1) - ds(2)).abs() < 1e-12,
        "s - s0 {} vs {}",
        ds(1),
        ds(2)
    );
    for k in 1..3 {
        let s0 = SURFACES[k].s0();
        let ratio_x = reps[k].xi_x / reps[0].xi_x;
        let fixed_x = (1.0 + ds(k) / s0 - reps[0].rolling_radius_m / r0())
            / (1.0 - reps[0].rolling_radius_m / r0());
        assert!(
            rel(ratio_x, fixed_x) < 1e-9,
            "xi_x ratio {ratio_x} vs {fixed_x}"
        );
        let ratio_z = reps[k].phi_per_m / reps[0].phi_per_m;
        let fixed_z = 1.0 + r0() * (d - phi).sin() / (s0 * d.sin());
        assert!(
            rel(ratio_z, fixed_z) < 1e-9,
            "spin ratio {ratio_z} vs {fixed_z}"
        );
    }
    let excess = |k: usize| reps[k].xi_x - reps[0].xi_x;
    assert!(rel(excess(2), 2.0 * excess(1)) < 1e-9);
    // The roller's radius falls away from the nominal point towards the gauge corner: the
    // roller surface is slower there and xi_x more negative than on the rail (the sign of the
    // table's -0.0022 / -0.0027 against -0.0017).
    assert!(ds(1) < 0.0 && excess(1) < 0.0);
}

/// Table 3.3 at dy = 0. The centred S1002 / UIC60 1:40 contact is conformal: the geometry finds
/// two points within a few um of separation (delta 0.024 and 0.063 rad) that share the load,
/// and the thesis' single "highly non-elliptic" patch spans both; its printed spin
/// 0.075 1/m = delta / r0 implies delta = 0.0345 rad, between the two. The spin of either
/// point is therefore not compared with the printed value. What is asserted: the printed
/// delta lies between the two contact angles found; xi_x (printed 0 on all three surfaces) is
/// 1 - r/r0 on the rail, small (|r - r0| < 0.2 mm), and on the rollers larger by
/// (s - s0) / s0, the height of the contact point above the nominal point under the tape
/// circle (under 0.2 mm, measured 0.10 mm: xi_x 2.0e-4 / 3.0e-4 / 4.0e-4 on the rail and the
/// 1.0 / 0.5 m rollers, the thesis' centred contact lying under the tape circle, where its
/// printed spin puts it: delta 0.0345 rad); the spin ratios are exactly
/// 1 + r0/s0 (zero roll at the centred position), which the printed ratios
/// 0.109/0.075 and 0.143/0.075 confirm to their rounding.
#[test]
fn table_3_3_dy_0() {
    let printed_spin = [0.075, 0.109, 0.143];
    let reps: Vec<ContactReport> = SURFACES.iter().map(|&s| sec37("hertz", "0", s)).collect();
    let delta_printed = printed_spin[0] * r0();
    let rail = &reps[0];
    assert_eq!(rail.n_points, 2, "centred contact: tread point pair");
    let (d0, d1) = (
        rail.points[0].contact_angle_rad,
        rail.points[1].contact_angle_rad,
    );
    eprintln!(
        "dy 0: contact angles {d0:.5}, {d1:.5} (printed spin implies {delta_printed:.5}); \
         {} patch(es)",
        rail.n_patches
    );
    assert!(
        d0.min(d1) < delta_printed && delta_printed < d0.max(d1),
        "printed delta {delta_printed} outside [{d0}, {d1}]"
    );
    assert!(rail.roll_mrad.abs() < 1e-9, "centred: no roll");
    assert!((rail.rolling_radius_m - r0()).abs() < 2e-4);
    for (k, rep) in reps.iter().enumerate() {
        let s0 = SURFACES[k].s0();
        eprintln!(
            "dy 0 {:?}: xi_x {:.6} xi_z {:.4} (printed {})",
            SURFACES[k], rep.xi_x, rep.phi_per_m, printed_spin[k]
        );
        if s0.is_finite() {
            // the contact point lies above the nominal point under the tape circle, as the
            // wheel's lies inside its tape circle (|r - r0| < 0.2 mm): by less than 0.2 mm, the
            // same on both rollers (the same profile point), and the rollers' xi_x exceeds the
            // rail's by (s - s0) / s0 ((3.62))
            let ds = rep.roller_radius_at_contact_m.unwrap() - s0;
            let ds1 = reps[1].roller_radius_at_contact_m.unwrap() - SURFACES[1].s0();
            assert!(ds > 0.0 && ds < 2e-4, "s - s0 {ds}");
            assert!((ds - ds1).abs() < 1e-12, "s - s0 {ds} vs {ds1}");
            assert!(
                (rep.xi_x - rail.xi_x - ds / s0).abs() < 1e-12,
                "xi_x {}",
                rep.xi_x
            );
        }
        let (ex, ez) = expected_creepages(rep, s0);
        assert!((rep.xi_x - ex).abs() < 1e-12);
        assert!(rel(rep.phi_per_m, ez) < 1e-9);
        if k > 0 {
            let fixed = 1.0 + r0() / s0;
            assert!(rel(rep.phi_per_m / rail.phi_per_m, fixed) < 1e-9);
            // The thesis' own ratio, to its three-digit rounding (+-0.0005 / 0.075).
            assert!(
                rel(printed_spin[k] / printed_spin[0], fixed) < 0.01,
                "printed ratio {} vs 1 + r0/s0 = {fixed}",
                printed_spin[k] / printed_spin[0]
            );
        }
    }
    assert!(rail.xi_x.abs() < 5e-4, "xi_x {}", rail.xi_x);
}

/// Table 3.4's trends at 80 kN, mu 0.35, 72 km/h. The table prints, per case, the contact
/// area, Fx, Fy, Mz, A_slip / A_c and the frictional power:
///
/// | dy   | area rail / 1.0 m / 0.5 m | power rail / 1.0 m / 0.5 m | slip %             |
/// |------|---------------------------|----------------------------|--------------------|
/// | 0 mm | 183 / 158 / 142 mm^2      | 87.2 / 165.6 / 234.1 W     | 8.3 / 13.3 / 15.3  |
/// | 3 mm | 94 / 84 / 78 mm^2         | 608.5 / 847.4 / 1119.0 W   | 26.3 / 27.4 / 29.4 |
///
/// Area ratios roller/rail: 0.863 / 0.776 (case 1), 0.894 / 0.830 (case 2); the text rounds
/// them to "approximately 10 % and 20 %" less for both cases. Asserted: the ordering; the
/// reductions within 5 points of 10 % and 20 % (the thesis' own cases lie at 10.6-13.7 % and
/// 17.0-22.4 %); for case 2, where the geometry here matches the thesis (contact angle 0.092 vs
/// 0.0906 rad, r - r0 = 0.78 mm in both), the ratios within 3 % of the printed ones (their
/// integer areas alone carry +-1.2 %; the thesis' two cases differ by 3.4 % and 6.5 %). Power
/// and slip fraction rise rail < 1.0 m < 0.5 m, the 0.5 m roller dissipating at least 1.5
/// times the rail's power (thesis: 2.7 and 1.8 times). p_max rises as the area falls (the text
/// of section 3.7). Case 2: Fx positive and rising (16.46 < 17.03 < 17.87 kN) and Fy changing
/// by less than 10 % (the thesis: "limited", at most 4.4 %).
///
/// Run on the thesis' EKP ([`thesis_ctx`]). The default EKP, with its elastic refinement,
/// follows the exact half-space solution instead, whose reductions at dy = 3 mm are 8 % and
/// 14 % (`tests/halfspace.rs`, `roller_area_reductions_follow_the_exact_solution`).
fn table_3_4_trends(model: &str, case: usize) {
    let printed_area = [[183.0, 158.0, 142.0], [94.0, 84.0, 78.0]];
    let dy = ["0", "3"][case];
    let reps: Vec<ContactReport> = SURFACES
        .iter()
        .map(|&s| sec37_on(thesis_ctx(), model, dy, s))
        .collect();
    for (k, r) in reps.iter().enumerate() {
        eprintln!(
            "Table 3.4 {model} case {} {:?}: area {:.2} mm^2 (ratio {:.4}; printed {:.4}) p_max {:.0} \
             MPa Fx {:.0} N Fy {:.0} N Mz {:.2} N m slip {:.1} % power {:.1} W",
            case + 1,
            SURFACES[k],
            r.area_mm2,
            r.area_mm2 / reps[0].area_mm2,
            printed_area[case][k] / printed_area[case][0],
            r.p_max_mpa,
            r.fx_n,
            r.fy_n,
            r.mz_nm,
            100.0 * r.slip_fraction,
            r.friction_power_w
        );
    }
    let area: Vec<f64> = reps.iter().map(|r| r.area_mm2).collect();
    assert!(area[0] > area[1] && area[1] > area[2], "areas {area:?}");
    let red1 = 1.0 - area[1] / area[0];
    let red05 = 1.0 - area[2] / area[0];
    assert!((0.05..=0.15).contains(&red1), "1.0 m reduction {red1}");
    assert!((0.15..=0.25).contains(&red05), "0.5 m reduction {red05}");
    if case == 1 {
        for k in 1..3 {
            let ours = area[k] / area[0];
            let thesis = printed_area[case][k] / printed_area[case][0];
            assert!(rel(ours, thesis) < 0.03, "area ratio {ours} vs {thesis}");
        }
    }
    let power: Vec<f64> = reps.iter().map(|r| r.friction_power_w).collect();
    assert!(
        power[0] < power[1] && power[1] < power[2],
        "power {power:?}"
    );
    assert!(power[2] > 1.5 * power[0], "power {power:?}");
    let slip: Vec<f64> = reps.iter().map(|r| r.slip_fraction).collect();
    assert!(slip[0] < slip[1] && slip[1] < slip[2], "slip {slip:?}");
    let p_max: Vec<f64> = reps.iter().map(|r| r.p_max_mpa).collect();
    assert!(
        p_max[0] < p_max[1] && p_max[1] < p_max[2],
        "p_max {p_max:?}"
    );
    if case == 1 {
        let fx: Vec<f64> = reps.iter().map(|r| r.fx_n).collect();
        assert!(0.0 < fx[0] && fx[0] < fx[1] && fx[1] < fx[2], "Fx {fx:?}");
        for r in &reps[1..] {
            assert!(r.fy_n < 0.0);
            assert!(
                rel(r.fy_n, reps[0].fy_n) < 0.10,
                "Fy {} vs {}",
                r.fy_n,
                reps[0].fy_n
            );
        }
    }
}

/// Table 3.4, case 2 (dy = 3 mm) with EKP, the thesis' model.
#[test]
fn table_3_4_case_2_ekp() {
    table_3_4_trends("ekp", 1);
}

/// Table 3.4, both cases with the shipped rig's model (Hertz + FASTSIM, thesis 4.4.1).
#[test]
fn table_3_4_rig_model_hertz() {
    assert_eq!(ctx().model, rig_plant::contact::NormalModel::Hertz);
    table_3_4_trends("hertz", 0);
    table_3_4_trends("hertz", 1);
}

/// Table 3.4, case 1 (dy = 0) with EKP. The centred contact is a tread pair whose lateral
/// sections are cut at half the distance between the two points; on the rollers (wider patch,
/// section 3.7) the EKP/KP interpenetration reaches the end of those sections and the normal
/// problem refuses the case (KP already on the 1.0 m roller, EKP on the 0.5 m one). Kept as a
/// stated defect of the normal problem's section window.
#[test]

fn table_3_4_case_1_ekp() {
    table_3_4_trends("ekp", 0);
}

fn assert_close(what: &str, a: f64, b: f64, tol: f64, scale: f64) {
    assert!(
        (a - b).abs() <= tol * scale.max(a.abs()).max(b.abs()),
        "{what}: {a} vs {b}"
    );
}

/// Left wheel at (dy, psi) is the mirror image (y -> -y in the x-z plane) of the right wheel at
/// (-dy, -psi): scalars (area, p_max, contact angle, rolling radius, Fx, xi_x, power) equal,
/// the y components and the z rotations (Fy, xi_y, Mz, spin) and the roll change sign.
#[test]
fn left_right_mirror_of_the_whole_chain() {
    for surface in ["rail", "roller"] {
        for (dy, psi) in [
            (3.0, 0.0),
            (3.0, 10.0),
            (-2.0, -20.0),
            (1.0, 25.0),
            (0.0, 15.0),
        ] {
            let case = |side: &str, dy: f64, psi: f64| {
                let (dy, psi) = (format!("{dy}"), format!("{psi}"));
                let mut f = vec![
                    ("side", side),
                    ("dy_mm", dy.as_str()),
                    ("yaw_mrad", psi.as_str()),
                    ("fn_kn", "80"),
                    ("surface", surface),
                    ("mu", "0.35"),
                    ("speed_kmh", "72"),
                    ("model", "ekp"),
                ];
                if surface == "roller" {
                    f.push(("roller_radius_m", "1.0"));
                }
                run(&f)
            };
            let l = case("left", dy, psi);
            let r = case("right", -dy, -psi);
            let what = format!("{surface} left ({dy}, {psi}) vs right ({}, {})", -dy, -psi);
            assert_eq!(l.n_patches, r.n_patches, "{what}");
            let tol = 1e-6;
            assert_close("area", l.area_mm2, r.area_mm2, tol, 1.0);
            assert_close("p_max", l.p_max_mpa, r.p_max_mpa, tol, 1.0);
            assert_close("angle", l.contact_angle_rad, r.contact_angle_rad, tol, 1e-3);
            assert_close("r", l.rolling_radius_m, r.rolling_radius_m, 1e-12, 1.0);
            assert_close("roll", l.roll_mrad, -r.roll_mrad, tol, 1e-3);
            assert_close("|Fx|", l.fx_n.abs(), r.fx_n.abs(), tol, 1.0);
            assert_close("Fx", l.fx_n, r.fx_n, tol, 1.0);
            assert_close("xi_x", l.xi_x, r.xi_x, tol, 1e-6);
            assert_close("xi_y", l.xi_y, -r.xi_y, tol, 1e-6);
            assert_close("phi", l.phi_per_m, -r.phi_per_m, tol, 1e-3);
            assert_close("Fy", l.fy_n, -r.fy_n, tol, 1.0);
            assert_close("Mz", l.mz_nm, -r.mz_nm, tol, 1e-3);
            assert_close("power", l.friction_power_w, r.friction_power_w, tol, 1e-3);
            if psi != 0.0 {
                assert!(l.xi_y.abs() > 1e-4, "{what}: yaw gives lateral creepage");
            }
        }
    }
}

/// Largest |x_lead + x_trail| over the strips of the report's patches, relative to the longest
/// strip: 0 for a patch symmetric about its y axis (leading and trailing edges mirror images).
fn fore_aft_asymmetry(r: &ContactReport) -> f64 {
    let mut asym: f64 = 0.0;
    let mut len: f64 = 0.0;
    for p in &r.patch_data {
        for i in 0..p.n_strips {
            asym = asym.max((p.x_lead[i] + p.x_trail[i]).abs());
            len = len.max(p.x_lead[i] - p.x_trail[i]);
        }
    }
    assert!(len > 0.0);
    asym / len
}

/// Yaw turns the EKP patch out of symmetry about its y axis (the rolling sections (3.4)-(3.10)
/// lean with psi, so leading and trailing edges differ); at psi = 0 it is exactly symmetric.
/// The asymmetry grows with |psi|, and the patch at -psi is the fore-aft mirror of the one at
/// +psi (x -> -x turns psi into -psi; the normal problem does not know the rolling direction).
/// On the thesis' EKP, where the mirror holds to rounding (the elastic refinement keeps it to
/// its edge search's resolution: `contact::normal`'s
/// `yaw_makes_the_ekp_patch_asymmetric_and_its_mirror_mirrors_it`).
#[test]
fn yaw_makes_the_ekp_patch_fore_aft_asymmetric_only_when_nonzero() {
    for surface in ["rail", "roller"] {
        for dy in ["3", "-1"] {
            let at = |psi: &str| {
                let mut f = vec![
                    ("dy_mm", dy),
                    ("yaw_mrad", psi),
                    ("fn_kn", "80"),
                    ("surface", surface),
                    ("model", "ekp"),
                ];
                if surface == "roller" {
                    f.push(("roller_radius_m", "0.5"));
                }
                run_on(thesis_ctx(), &f)
            };
            let zero = fore_aft_asymmetry(&at("0"));
            let small = fore_aft_asymmetry(&at("10"));
            let plus = at("20");
            let minus = at("-20");
            let (pos, neg) = (fore_aft_asymmetry(&plus), fore_aft_asymmetry(&minus));
            eprintln!(
                "{surface} dy {dy}: asymmetry psi 0 {zero:.2e}, 10 {small:.4}, +20 {pos:.4}, -20 {neg:.4}"
            );
            assert!(zero < 1e-12, "{surface} dy {dy}: psi 0 asymmetry {zero}");
            assert!(
                small > 1e-3,
                "{surface} dy {dy}: psi 10 mrad asymmetry {small}"
            );
            assert!(
                pos > small,
                "{surface} dy {dy}: asymmetry {pos} at 20 mrad vs {small}"
            );
            assert_eq!(plus.patch_data.len(), minus.patch_data.len());
            for (p, m) in plus.patch_data.iter().zip(&minus.patch_data) {
                assert_eq!(p.n_strips, m.n_strips);
                let len = (0..p.n_strips)
                    .map(|i| p.x_lead[i] - p.x_trail[i])
                    .fold(0.0, f64::max);
                for i in 0..p.n_strips {
                    assert!(
                        (p.x_lead[i] + m.x_trail[i]).abs() < 1e-6 * len
                            && (p.x_trail[i] + m.x_lead[i]).abs() < 1e-6 * len,
                        "{surface} dy {dy} strip {i}: +psi [{}, {}] vs -psi [{}, {}]",
                        p.x_trail[i],
                        p.x_lead[i],
                        m.x_trail[i],
                        m.x_lead[i]
                    );
                }
            }
        }
    }
}

/// Every case of thesis Table 3.2's kind (40/80/120 kN, dy -1, 0, 1, 3, 5 mm, yaw 0/25/50
/// mrad, rail) evaluates with EKP. At present the conformal cases at 120 kN (dy 0 at psi 0 and
/// 25 mrad, dy 1 at 50 mrad) are refused: the interpenetration reaches the end of the lateral
/// sections, which are cut at half the distance to the wheel's other contact point. Kept as a
/// stated defect of the section window / normal problem.
#[test]

fn table_3_2_kind_cases_all_evaluate_with_ekp() {
    let mut failed = Vec::new();
    for fn_kn in ["40", "80", "120"] {
        for dy in ["-1", "0", "1", "3", "5"] {
            for psi in ["0", "25", "50"] {
                let input = CaseInput::from_named([
                    ("dy_mm", dy),
                    ("yaw_mrad", psi),
                    ("fn_kn", fn_kn),
                    ("surface", "rail"),
                    ("model", "ekp"),
                ])
                .expect("case");
                if let Err(e) = ctx().evaluate(&input) {
                    failed.push(format!("{fn_kn} kN, dy {dy}, psi {psi}: {e}"));
                }
            }
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

/// Explicit zero creepage gives zero creep forces, no slip and no dissipation, whatever the
/// patch.
#[test]
fn zero_creepage_gives_zero_creep_forces() {
    for surface in ["rail", "roller"] {
        for (dy, psi) in [("3", "0"), ("0", "0"), ("2", "20")] {
            let r = run(&[
                ("dy_mm", dy),
                ("yaw_mrad", psi),
                ("fn_kn", "80"),
                ("surface", surface),
                ("xi_x", "0"),
                ("xi_y", "0"),
                ("phi_per_m", "0"),
            ]);
            assert!(r.creepages_given);
            assert_eq!((r.xi_x, r.xi_y, r.phi_per_m), (0.0, 0.0, 0.0));
            assert!(r.area_mm2 > 0.0);
            assert_eq!(
                (r.fx_n, r.fy_n, r.mz_nm),
                (0.0, 0.0, 0.0),
                "{surface} {dy} {psi}"
            );
            assert_eq!(r.slip_fraction, 0.0);
            assert_eq!(r.friction_power_w, 0.0);
        }
    }
}

/// Small explicit creepage on the Hertz patch of a real case (dy = 3 mm, 80 kN, rail and
/// roller): FASTSIM with its three flexibilities reproduces Kalker's linear theory,
/// Fx = -G c^2 C11 xi_x, Fy = -G c^2 C22 xi_y, Fy = -G c^3 C23 phi (c^2 = a b, thesis frame of
/// the report), to the 50-strip quadrature (0.5 %), in full adhesion.
#[test]
fn small_creepage_fastsim_is_kalker_linear_theory_on_a_real_hertz_patch() {
    let m = ctx().material;
    let g = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio));
    for surface in ["rail", "roller"] {
        let at = |xi: [&str; 3]| {
            run(&[
                ("dy_mm", "3"),
                ("yaw_mrad", "0"),
                ("fn_kn", "80"),
                ("surface", surface),
                ("model", "hertz"),
                ("xi_x", xi[0]),
                ("xi_y", xi[1]),
                ("phi_per_m", xi[2]),
            ])
        };
        let rx = at(["1e-6", "0", "0"]);
        assert_eq!(rx.patch_data.len(), 1);
        let p = &rx.patch_data[0];
        let c = kalker::coefficients(p.a / p.b, m.poisson_ratio).expect("Kalker coefficients");
        let c2 = p.a * p.b;
        let fx_lin = -g * c2 * c.c11 * 1e-6;
        assert_eq!(rx.slip_fraction, 0.0);
        assert!(rel(rx.fx_n, fx_lin) < 5e-3, "Fx {} vs {fx_lin}", rx.fx_n);
        assert!(rx.fy_n.abs() < 1e-6 * fx_lin.abs());

        let ry = at(["0", "1e-6", "0"]);
        let fy_lin = -g * c2 * c.c22 * 1e-6;
        assert_eq!(ry.slip_fraction, 0.0);
        assert!(rel(ry.fy_n, fy_lin) < 5e-3, "Fy {} vs {fy_lin}", ry.fy_n);

        let rz = at(["0", "0", "1e-4"]);
        let fy_spin = -g * c2 * c2.sqrt() * c.c23 * 1e-4;
        assert_eq!(rz.slip_fraction, 0.0);
        assert!(
            rel(rz.fy_n, fy_spin) < 5e-3,
            "Fy(spin) {} vs {fy_spin}",
            rz.fy_n
        );
        eprintln!(
            "{surface}: a {:.2} mm b {:.2} mm: Fx/lin {:.5} Fy/lin {:.5} Fy_spin/lin {:.5}",
            p.a * 1e3,
            p.b * 1e3,
            rx.fx_n / fx_lin,
            ry.fy_n / fy_lin,
            rz.fy_n / fy_spin
        );
    }
}
