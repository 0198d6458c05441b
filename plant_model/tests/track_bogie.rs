//! The whole bogie on track (`track_bogie`): symmetric on a tangent; in Table 6.1's full curves
//! the rails carry the bogie's share of the vehicle (the four wheels' forces against the
//! quasi-static balance of carbody share, frame and both wheelsets), the leading wheelset runs
//! further out and more under-radial than the trailing one, and the two hands of a curve are
//! mirror images.

mod common;
use common::{rail_table, rig};

use rig_plant::track::{G, Hand, SpeedProfile, TrackCase, TrackLayout, TrackRun};
use rig_plant::track_bogie::{BogieFrame, BogiePlant, FY, NBS, NF};
use rig_plant::track_plant::{TrackOptions, TrackPlant};

fn plant(run: TrackRun) -> BogiePlant {
    let o = TrackOptions::for_rig(rig());
    let f = BogieFrame::for_rig(rig(), o.semi_wheelbase);
    BogiePlant::with_table(rig(), rail_table(), run, o, f).expect("plant")
}

/// Total mass the rails carry: the carbody's share over the bogie, the frame, two wheelsets.
fn bogie_mass() -> f64 {
    let o = TrackOptions::for_rig(rig());
    let f = BogieFrame::for_rig(rig(), o.semi_wheelbase);
    2.0 * o.axle_load / G + f.mass + 2.0 * rig().config.wheelset.mass_kg
}

/// On a tangent both wheelsets stay centred and unyawed and every pair of wheels carries equal
/// loads; the four normal loads carry the bogie's weight.
#[test]
fn bogie_on_a_tangent_is_symmetric() {
    let run = TrackRun {
        layout: TrackLayout::straight(200.0).expect("layout"),
        profile: SpeedProfile::constant(30.0).expect("speed"),
    };
    let mut p = plant(run);
    for _ in 0..2000 {
        p.step(1e-3);
    }
    let mut sum = 0.0;
    for w in 0..2 {
        let (y, psi) = p.wheelset(w);
        assert!(
            y.abs() < 1e-12 && psi.abs() < 1e-12,
            "wheelset {w}: {y} {psi}"
        );
        let e = p.last_eval(w);
        let (l, r) = (&e.wheels[0], &e.wheels[1]);
        assert!(
            (l.n - r.n).abs() <= 1e-9 * l.n,
            "wheelset {w}: {} {}",
            l.n,
            r.n
        );
        assert!((l.force[1] + r.force[1]).abs() <= 1e-9 * l.n);
        sum += l.force[2] + r.force[2];
    }
    let (yf, psif) = p.frame();
    assert!(yf.abs() < 1e-12 && psif.abs() < 1e-12, "frame {yf} {psif}");
    // Settled to the weight within 0.1 % after 2 s (the start is the frame's static deflection
    // on rigid wheelsets; the primary dampers take out the rest).
    let weight = bogie_mass() * G;
    assert!(
        (sum - weight).abs() < 1e-3 * weight,
        "sum Q {sum} N, weight {weight} N"
    );
}

/// Means over the second half of a case's full curve.
#[derive(Debug, Clone, Copy)]
struct Curving {
    /// Per wheelset (leading, trailing): lateral displacement (m, +left), angle of attack (rad).
    y: [f64; 2],
    psi: [f64; 2],
    /// Per wheelset and wheel (left, right): lateral contact force in the wheelset's track
    /// frame, N.
    lateral: [[f64; 2]; 2],
    /// The four wheels' lateral forces turned into the frame centre's track frame, summed, and
    /// the balance `M a_nc_plane + k_s y_f + c_s y_f'`, N.
    lateral_sum: f64,
    lateral_balance: f64,
    /// The four normal forces, and `M (g cos phi - V^2 kappa sin phi)`, N.
    normal_sum: f64,
    normal_balance: f64,
    /// Outer (right) minus inner wheel's normal force, summed over both wheelsets, N.
    load_transfer: f64,
    wheel_lift: u64,
}

fn curving(case: TrackCase) -> Curving {
    let run = case.run().expect("run");
    let mut p = plant(run);
    let o = TrackOptions::for_rig(rig());
    let a = o.semi_wheelbase;
    let m = bogie_mass();
    let [_, b2, b3, _, _] = run.layout.section_ends();
    // The frame centre is a behind the leading wheelset: the window starts when the whole
    // bogie is half way into the full curve.
    let (from, to) = (0.5 * (b2 + b3) + 2.0 * a, b3);
    let mut acc = [0.0f64; 14];
    let mut n = 0u32;
    loop {
        let out = p.step(1e-3);
        if out.s >= to {
            break;
        }
        if out.s < from {
            continue;
        }
        let centre = run.at_offset(out.time, -a);
        let q = centre.quasi_static;
        let kappa = centre.point.curvature;
        let s: &[f64; NBS] = p.state();
        let (yf, yfd) = (s[FY], s[NF + FY]);
        let secondary =
            2.0 * (o.secondary_lateral_stiffness * yf + o.secondary_lateral_damping * yfd);
        let mut lateral_sum = 0.0;
        let mut normal_sum = 0.0;
        let mut v = [0.0; 14];
        for (w, x) in [a, -a].into_iter().enumerate() {
            let (sp, cp) = (x * kappa).sin_cos();
            let e = p.last_eval(w);
            for i in 0..2 {
                let f = e.wheels[i].force;
                lateral_sum += f[0] * sp + f[1] * cp;
                normal_sum += f[2];
                v[4 + 2 * w + i] = f[1];
            }
            v[12] += e.wheels[1].force[2] - e.wheels[0].force[2];
            let (y, psi) = p.wheelset(w);
            v[w] = y;
            v[2 + w] = psi;
        }
        v[8] = lateral_sum;
        v[9] = m * q.a_nc_plane + secondary;
        v[10] = normal_sum;
        v[11] = m * (q.frame_acc_z - q.gravity_z);
        for (s, x) in acc.iter_mut().zip(v) {
            *s += x;
        }
        n += 1;
    }
    assert!(n > 1000, "case {}: {n} samples", case.number);
    assert_eq!(p.faults().contact, 0, "case {}", case.number);
    let a = acc.map(|x| x / f64::from(n));
    Curving {
        y: [a[0], a[1]],
        psi: [a[2], a[3]],
        lateral: [[a[4], a[5]], [a[6], a[7]]],
        lateral_sum: a[8],
        lateral_balance: a[9],
        normal_sum: a[10],
        normal_balance: a[11],
        load_transfer: a[12],
        wheel_lift: p.faults().wheel_lift,
    }
}

/// The half-bogie track plant's outer (right) minus inner wheel's normal force, mean over the
/// second half of the full curve, N.
fn half_bogie_load_transfer(case: TrackCase) -> f64 {
    let run = case.run().expect("run");
    let mut p = TrackPlant::with_table(rig(), rail_table(), run, TrackOptions::for_rig(rig()))
        .expect("plant");
    let [_, b2, b3, _, _] = run.layout.section_ends();
    let (mut sum, mut n) = (0.0, 0u32);
    loop {
        let out = p.step(1e-3);
        if out.s >= b3 {
            break;
        }
        if out.s >= 0.5 * (b2 + b3) {
            sum += out.contact.vertical_right - out.contact.vertical_left;
            n += 1;
        }
    }
    sum / f64::from(n)
}

/// Cases 1 (366 mm cant deficiency, R 600 m), 5 (4.82 mm, R 2000 m) and 10 (456 mm, R 600 m):
/// the balances of the bogie's share within 0.1 % normal to the rails and 1 % of the
/// cant-deficiency force (at least 0.1 % of the wheel load) in their plane; in the left-hand
/// curve the leading wheelset runs further towards the outer (right, -y) rail than the trailing
/// one and with its front turned further towards it (the frame's chord lies across the curve:
/// the leading axle under-radial, the trailing one over-radial relative to it); no wheel lifts;
/// the outer wheels' extra load is twice the half-bogie plant's within 3 % (and 2 % of a wheel
/// load).
#[test]
fn bogie_curving_balances_and_ordering() {
    let cases: Vec<TrackCase> = [1, 5, 10]
        .iter()
        .map(|&n| TrackCase::table_6_1(n).expect("case"))
        .collect();
    let results: Vec<(Curving, f64)> = std::thread::scope(|scope| {
        let h: Vec<_> = cases
            .iter()
            .map(|&c| scope.spawn(move || (curving(c), half_bogie_load_transfer(c))))
            .collect();
        h.into_iter().map(|h| h.join().expect("case")).collect()
    });
    for (c, (r, half)) in cases.iter().zip(&results) {
        println!(
            "case {:2}: y lead/trail {:6.2} {:6.2} mm  AoA {:7.3} {:7.3} mrad  Y lead {:7.2} {:7.2} kN  trail {:7.2} {:7.2} kN  sum Y {:8.0} N balance {:8.0} N  sum Q {:8.0} N balance {:8.0} N  lift {}",
            c.number,
            r.y[0] * 1e3,
            r.y[1] * 1e3,
            r.psi[0] * 1e3,
            r.psi[1] * 1e3,
            r.lateral[0][0] * 1e-3,
            r.lateral[0][1] * 1e-3,
            r.lateral[1][0] * 1e-3,
            r.lateral[1][1] * 1e-3,
            r.lateral_sum,
            r.lateral_balance,
            r.normal_sum,
            r.normal_balance,
            r.wheel_lift
        );
        println!(
            "case {:2}: load transfer, both wheelsets {:8.0} N, twice the half-bogie's {:8.0} N",
            c.number,
            r.load_transfer,
            2.0 * half
        );
        assert_eq!(c.hand, Hand::Left);
        assert_eq!(r.wheel_lift, 0, "case {}", c.number);
        // The carbody's roll moment and the wheels' lateral forces load the outer wheels as on
        // the half-bogie (measured within 1.6 % in cases 1 and 10, 1.1 kN of 110 kN in case 5).
        let twice = 2.0 * half;
        assert!(
            (r.load_transfer - twice).abs() < 0.03 * twice.abs() + 0.02 * 0.25 * r.normal_balance,
            "case {}: load transfer {} N against {twice} N",
            c.number,
            r.load_transfer
        );
        assert!(
            (r.normal_sum - r.normal_balance).abs() < 1e-3 * r.normal_balance,
            "case {}: {r:?}",
            c.number
        );
        let tol = (0.01 * r.lateral_balance.abs()).max(1e-3 * 0.25 * r.normal_balance);
        assert!(
            (r.lateral_sum - r.lateral_balance).abs() < tol,
            "case {}: lateral {} against {} (tol {tol})",
            c.number,
            r.lateral_sum,
            r.lateral_balance
        );
        assert!(r.y[0] < r.y[1], "case {}: y {:?}", c.number, r.y);
        assert!(r.psi[0] < r.psi[1], "case {}: psi {:?}", c.number, r.psi);
    }
}

/// Case 1 run as a right-hand curve is the mirror image of the left-hand one: displacements
/// and angles of attack change sign, the wheels' lateral forces swap sides with their signs,
/// to 1e-7 m, 2e-7 rad and 2e-5 of the wheel load (measured: 1.5e-8 m, 5e-8 rad on the
/// leading wheelset's 17 urad, 4e-6 of the wheel load; the mirror is exact only to the
/// rounding of the layout's headings, which the carbody's chord and the axles' places are
/// computed from, and to the geometry table's sampling, see `track_curves.rs`, whose own
/// mirror test allows 1 % of the displacement).
#[test]
fn bogie_curving_mirrors_with_the_hand() {
    let left = TrackCase::table_6_1(1).expect("case 1");
    let right = TrackCase {
        hand: Hand::Right,
        ..left
    };
    let (l, r) = std::thread::scope(|scope| {
        let a = scope.spawn(move || curving(left));
        let b = scope.spawn(move || curving(right));
        (a.join().expect("left"), b.join().expect("right"))
    });
    let wheel = 0.25 * l.normal_balance;
    for w in 0..2 {
        assert!((l.y[w] + r.y[w]).abs() < 1e-7, "{l:?} {r:?}");
        assert!((l.psi[w] + r.psi[w]).abs() < 2e-7, "{l:?} {r:?}");
        for i in 0..2 {
            assert!(
                (l.lateral[w][i] + r.lateral[w][1 - i]).abs() < 2e-5 * wheel,
                "wheelset {w} wheel {i}: {l:?} {r:?}"
            );
        }
    }
}
