//! The track plant on Table 6.1's curves (sections 4.3.2, 6.4): the quasi-static balances of the
//! wheelset's share of the vehicle in the full curve, the load transfer and the angle of attack
//! ordered as the cant deficiency and the curvature are, and mirror symmetry of the two hands.

mod common;
use common::{rail_table, rig};

use rig_plant::rig::mechanics::{YB, YBD, YWD};
use rig_plant::track::{G, Hand, TrackCase};
use rig_plant::track_plant::{TrackOptions, TrackPlant};
use std::sync::OnceLock;

/// Means over the second half of the full curve (the entry transient has settled).
#[derive(Debug, Clone, Copy)]
struct Curving {
    case: u8,
    cant_deficiency: f64,
    curvature: f64,
    /// Sum of the lateral contact forces, and what the balance asks for, N.
    lateral_sum: f64,
    lateral_balance: f64,
    /// Sum of the contact forces normal to the rails, and the balance, N.
    normal_sum: f64,
    normal_balance: f64,
    /// Outer minus inner wheel's force normal to the rails, N.
    load_transfer: f64,
    vertical: [f64; 2],
    lateral: [f64; 2],
    longitudinal: [f64; 2],
    /// Angle of attack, rad, and wheelset lateral displacement, m (track frame, +left).
    angle_of_attack: f64,
    displacement: f64,
    /// Extremes of the instantaneous lateral residual sum Y - balance, N.
    residual: [f64; 2],
    /// Lateral momentum of wheelset and half-bogie, change over the window divided by its
    /// duration, N.
    momentum_rate: f64,
    /// Steps on which a wheel lifted (its normal load reached zero).
    wheel_lift: u64,
}

fn curving(case: TrackCase) -> Curving {
    // The quasi-elastic two-point contact, the plant's default.
    let o = TrackOptions::for_rig(rig());
    assert!(o.core.two_point);
    let run = case.run().expect("run");
    let mut p = TrackPlant::with_table(rig(), rail_table(), run, o).expect("plant");
    let m = o.axle_load / G + rig().config.wheelset.mass_kg + rig().config.half_bogie.mass_kg;
    let [_, b2, b3, _, _] = run.layout.section_ends();
    let (from, to) = (0.5 * (b2 + b3), b3);
    let dt = 1e-3;
    let mut acc = [0.0f64; 13];
    let mut n = 0u32;
    let mut curvature = 0.0;
    let mut residual = [f64::INFINITY, f64::NEG_INFINITY];
    let (m_w, m_b) = (
        rig().config.wheelset.mass_kg,
        rig().config.half_bogie.mass_kg,
    );
    let momentum = |s: &[f64; 15]| m_w * s[YWD] + m_b * s[YBD];
    let mut window: Option<(f64, f64)> = None;
    let mut last = (0.0, 0.0);
    loop {
        let out = p.step(dt);
        if out.s >= to {
            break;
        }
        if out.s < from {
            continue;
        }
        let st = run.at(out.time);
        let q = st.quasi_static;
        curvature = st.point.curvature;
        let s = p.state();
        if window.is_none() {
            window = Some((out.time, momentum(s)));
        }
        last = (out.time, momentum(s));
        let c = out.contact;
        let secondary =
            o.secondary_lateral_stiffness * s[YB] + o.secondary_lateral_damping * s[YBD];
        let (outer, inner) = match case.hand {
            Hand::Left => (c.vertical_right, c.vertical_left),
            Hand::Right => (c.vertical_left, c.vertical_right),
        };
        let v = [
            c.lateral_left + c.lateral_right,
            m * q.a_nc_plane + secondary,
            c.vertical_left + c.vertical_right,
            m * (q.frame_acc_z - q.gravity_z),
            outer - inner,
            c.vertical_left,
            c.vertical_right,
            c.lateral_left,
            c.lateral_right,
            c.longitudinal_left,
            c.longitudinal_right,
            out.angle_of_attack,
            out.lateral,
        ];
        residual = [residual[0].min(v[0] - v[1]), residual[1].max(v[0] - v[1])];
        for (a, x) in acc.iter_mut().zip(v) {
            *a += x;
        }
        n += 1;
    }
    assert!(
        n > 1000,
        "case {}: {n} samples in the full curve",
        case.number
    );
    assert_eq!(p.faults().contact, 0, "case {}", case.number);
    let a = acc.map(|x| x / f64::from(n));
    Curving {
        case: case.number,
        cant_deficiency: case.cant_deficiency,
        curvature,
        lateral_sum: a[0],
        lateral_balance: a[1],
        normal_sum: a[2],
        normal_balance: a[3],
        load_transfer: a[4],
        vertical: [a[5], a[6]],
        lateral: [a[7], a[8]],
        longitudinal: [a[9], a[10]],
        angle_of_attack: a[11],
        displacement: a[12],
        residual,
        wheel_lift: p.faults().wheel_lift,
        momentum_rate: window.map_or(0.0, |(t0, p0)| (last.1 - p0) / (last.0 - t0)),
    }
}

fn all_cases() -> &'static [Curving] {
    static ALL: OnceLock<Vec<Curving>> = OnceLock::new();
    ALL.get_or_init(|| {
        let cases: Vec<TrackCase> = TrackCase::TABLE_6_1.to_vec();
        std::thread::scope(|scope| {
            let handles: Vec<_> = cases
                .chunks(cases.len().div_ceil(2))
                .map(|chunk| {
                    scope.spawn(move || chunk.iter().map(|&c| curving(c)).collect::<Vec<_>>())
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().expect("case thread"))
                .collect()
        })
    })
}

/// In every case's full curve the rails carry the wheelset's share of the vehicle: normal to
/// the rails `sum Q = M (g cos phi - V^2 kappa sin phi)`, in their plane
/// `sum Y = M a_nc_plane + k_s y_b + c_s y_b' + d(m_w y_w' + m_b y_b')/dt` (M = M_c + m_w + m_b;
/// the carbody share's cant-deficiency force, the secondary suspension towards the track centre
/// line, and the change of lateral momentum over the window, which the flange-near cases'
/// oscillation leaves). The lateral balance assumes both wheels stay on their rails: a case in
/// which the plant lifts a wheel is reported and left out of it (see
/// `flange_contact_is_steady_in_every_full_curve`).
#[test]
fn every_table_6_1_curve_balances_the_quasi_static_forces() {
    let mut failures = Vec::new();
    for c in all_cases() {
        println!(
            "case {:2}: D {:5.1} mm  Q L/R {:6.1} {:6.1} kN  Y L/R {:6.2} {:6.2} kN  X L/R {:6.2} \
             {:6.2} kN  AoA {:6.3} mrad  y {:6.2} mm  (sum Y {:7.0} N, balance {:7.0} N, residual {:.0} .. {:.0} N, dP/T {:.0} N, lift {})",
            c.case,
            c.cant_deficiency * 1e3,
            c.vertical[0] * 1e-3,
            c.vertical[1] * 1e-3,
            c.lateral[0] * 1e-3,
            c.lateral[1] * 1e-3,
            c.longitudinal[0] * 1e-3,
            c.longitudinal[1] * 1e-3,
            c.angle_of_attack * 1e3,
            c.displacement * 1e3,
            c.lateral_sum,
            c.lateral_balance,
            c.residual[0],
            c.residual[1],
            c.momentum_rate,
            c.wheel_lift
        );
        // 0.1 %: the means over the half curve leave only the residual oscillation.
        if (c.normal_sum - c.normal_balance).abs() >= 1e-3 * c.normal_balance {
            failures.push(format!(
                "case {}: sum Q {} N against {} N",
                c.case, c.normal_sum, c.normal_balance
            ));
        }
        if c.wheel_lift > 0 {
            println!("case {}: a wheel lifted on {} steps", c.case, c.wheel_lift);
            continue;
        }
        // 1 % of the cant-deficiency force, at least 0.1 % of the wheel load (cases 5 and 9 are
        // near their balanced speed): the forces are sampled at the step ends, the oscillation of
        // the flange-near cases within the steps is not.
        let tol = (0.01 * c.lateral_balance.abs()).max(1e-3 * 0.5 * c.normal_balance);
        let expected = c.lateral_balance + c.momentum_rate;
        if (c.lateral_sum - expected).abs() >= tol {
            failures.push(format!(
                "case {}: sum Y {} N against {} N",
                c.case, c.lateral_sum, expected
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    let balanced = all_cases().iter().filter(|c| c.wheel_lift == 0).count();
    assert!(
        balanced >= 12,
        "only {balanced} of 15 cases keep both wheels on the rails"
    );
}

/// Above the balanced speed the outer wheel carries more, the more so the larger the cant
/// deficiency (all 15 cases ordered by D); the leading wheelset's angle of attack grows with the
/// curvature (cases 5 -> 1 at 45 m/s: R 2000 -> 600 m); the rails push the wheelset towards the
/// centre of the curve.
#[test]
fn load_transfer_and_angle_of_attack_follow_cant_deficiency_and_curvature() {
    let mut by_d: Vec<&Curving> = all_cases().iter().collect();
    by_d.sort_by(|a, b| a.cant_deficiency.total_cmp(&b.cant_deficiency));
    for c in &by_d {
        assert!(c.load_transfer > 0.0, "case {}: {:?}", c.case, c);
        assert!(
            c.lateral_sum > 0.0,
            "case {} (left-hand curves): {:?}",
            c.case,
            c
        );
    }
    for w in by_d.windows(2) {
        assert!(
            w[1].load_transfer > w[0].load_transfer,
            "load transfer: case {} (D {} mm) {} N, case {} (D {} mm) {} N",
            w[0].case,
            w[0].cant_deficiency * 1e3,
            w[0].load_transfer,
            w[1].case,
            w[1].cant_deficiency * 1e3,
            w[1].load_transfer
        );
    }
    let sweep: Vec<&Curving> = (1..=5).rev().map(|k| &all_cases()[k - 1]).collect();
    for w in sweep.windows(2) {
        assert!(w[1].curvature > w[0].curvature);
        assert!(
            w[1].angle_of_attack.abs() > w[0].angle_of_attack.abs(),
            "angle of attack: case {} {} rad, case {} {} rad",
            w[0].case,
            w[0].angle_of_attack,
            w[1].case,
            w[1].angle_of_attack
        );
    }
}

/// A right-hand curve is the mirror image of the left-hand one: left and right wheels swap,
/// lateral forces, displacement and angle of attack change sign (case 1: flange-near contact on
/// the outer wheel, 366 mm cant deficiency).
#[test]
fn a_right_hand_curve_mirrors_the_left_hand_one() {
    let left = all_cases()[0];
    let right = curving(TrackCase {
        hand: Hand::Right,
        ..TrackCase::table_6_1(1).expect("case 1")
    });
    let scale = 0.5 * left.normal_balance;
    // 0.1 % of the wheel load: the geometry table's grid and the profiles' spline fit are
    // mirrored only to their sampling.
    let close = |a: f64, b: f64, what: &str| {
        assert!((a - b).abs() < 1e-3 * scale, "{what}: {a} against {b}");
    };
    close(left.vertical[0], right.vertical[1], "Q left / right");
    close(left.vertical[1], right.vertical[0], "Q right / left");
    close(left.lateral[0], -right.lateral[1], "Y left / -right");
    close(left.lateral[1], -right.lateral[0], "Y right / -left");
    close(
        left.longitudinal[0],
        right.longitudinal[1],
        "X left / right",
    );
    close(
        left.longitudinal[1],
        right.longitudinal[0],
        "X right / left",
    );
    assert!(
        (left.angle_of_attack + right.angle_of_attack).abs() < 0.01 * left.angle_of_attack.abs(),
        "{} and {}",
        left.angle_of_attack,
        right.angle_of_attack
    );
    assert!(
        (left.displacement + right.displacement).abs() < 0.01 * left.displacement.abs() + 1e-6,
        "{} and {}",
        left.displacement,
        right.displacement
    );
}

/// With one contact point per wheel the point jumps near the flange root between tread
/// (contact angle ~0.13 rad), flange root (~0.3 rad) and flange (~1.2 rad), and a wheelset that
/// runs there chatters against the outer rail with a period of a few tens of milliseconds (7 of
/// the 15 cases swung by 1-16 kN in the instantaneous lateral balance). The quasi-elastic
/// two-point contact (`geometry` module doc, "Candidate points") on the geometry table refined
/// where a candidate slides or jumps (`GeometryTable`: case 1 runs at the slide through the
/// root fillet, about 6.1 mm, case 13 where the tread's local minimum vanishes, about 5.3 mm;
/// on the 0.25 mm grid alone they swung by about 8 and 3 kN) keeps every case steady: the
/// instantaneous lateral residual within 2 % of the wheel load, and no wheel lifts.
#[test]
fn flange_contact_is_steady_in_every_full_curve() {
    let unsteady: Vec<String> = all_cases()
        .iter()
        .filter(|c| {
            let swing = c.residual[1].max(-c.residual[0]);
            swing > 0.02 * 0.5 * c.normal_balance || c.wheel_lift > 0
        })
        .map(|c| {
            format!(
                "case {}: lateral residual {:.0} .. {:.0} N, wheel lift on {} steps",
                c.case, c.residual[0], c.residual[1], c.wheel_lift
            )
        })
        .collect();
    assert!(unsteady.is_empty(), "{unsteady:#?}");
}
