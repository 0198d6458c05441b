//! Physics tests of the rig plant and the track plant on the shipped rig (section 4.4).

mod common;
use common::{rail_table, rig, roller_table};

use rig_plant::plant::{Commands, Measurements};
use rig_plant::rig::{CoreOptions, RigOptions, RigPlant};
use rig_plant::track::G;
use rig_plant::track::{SpeedProfile, TrackLayout, TrackRun};
use rig_plant::track_plant::{TrackOptions, TrackPlant};
use std::sync::OnceLock;

fn plant(options: RigOptions) -> RigPlant {
    RigPlant::with_table(rig(), roller_table(), options).expect("plant")
}

/// PI regulator (the rig file's gains), u = kp e + ki int e, clamped.
struct Pi {
    kp: f64,
    ki: f64,
    min: f64,
    max: f64,
    i: f64,
}

impl Pi {
    fn from(g: &rig_config::rig::PiGains) -> Pi {
        Pi {
            kp: g.kp,
            ki: g.ki,
            min: g.output_min,
            max: g.output_max,
            i: 0.0,
        }
    }
    fn update(&mut self, e: f64, dt: f64) -> f64 {
        let u = self.kp * e + self.ki * (self.i + e * dt);
        if u > self.min && u < self.max {
            self.i += e * dt;
        }
        u.clamp(self.min, self.max)
    }
}

/// Minimal closed loop: vertical force, lateral force, half-bogie yaw and roller speed.
struct Loop {
    vl: Pi,
    vr: Pi,
    lat: Pi,
    yaw: Pi,
    speed: Pi,
}

impl Loop {
    /// The rig file's gains (its force loops cross over near 120 rad/s, below the 628 rad/s valve
    /// and the 1 kHz loop).
    fn new() -> Loop {
        let r = &rig().config.regulators;
        let force = |g: &rig_config::rig::PiGains| Pi {
            kp: g.kp,
            ki: g.ki,
            min: g.output_min,
            max: g.output_max,
            i: 0.0,
        };
        Loop {
            vl: force(&r.vertical_left),
            vr: force(&r.vertical_right),
            lat: force(&r.lateral),
            yaw: Pi::from(&r.yaw),
            speed: Pi::from(&r.traction),
        }
    }
    fn commands(&mut self, m: &Measurements, refs: [f64; 5], dt: f64) -> Commands {
        Commands {
            vertical_left_current: self.vl.update(refs[0] - m.vertical_left_force, dt),
            vertical_right_current: self.vr.update(refs[1] - m.vertical_right_force, dt),
            lateral_current: self.lat.update(refs[2] - m.lateral_force, dt),
            yaw_torque: self.yaw.update(refs[3] - m.yaw, dt),
            traction_torque: self.speed.update(refs[4] - m.speed, dt),
            differential_torque: 0.0,
        }
    }
}

const DT: f64 = 1e-3;

fn weights() -> f64 {
    (rig().config.wheelset.mass_kg + rig().config.half_bogie.mass_kg) * G
}

/// Runs `seconds` of closed loop towards `refs` (vertical L, R, lateral, yaw, speed).
fn run(p: &mut RigPlant, c: &mut Loop, refs: [f64; 5], seconds: f64) -> Measurements {
    let mut m = p.step(&Commands::default(), DT);
    let n = (seconds / DT).round() as usize;
    for _ in 0..n {
        let cmd = c.commands(&m, refs, DT);
        m = p.step(&cmd, DT);
    }
    m
}

/// At rest, after the force loops have settled: the wheels carry the actuator forces plus the
/// weights of half-bogie and wheelset (vertical balance of the constrained wheelset), and the
/// left/right difference follows the roll balance: (N_L - N_R) l = (F_L - F_R) b.
#[test]
fn static_equilibrium_on_the_rig() {
    let mut p = plant(RigOptions::default());
    let mut c = Loop::new();
    let m = run(&mut p, &mut c, [60.0e3, 90.0e3, 0.0, 0.0, 0.0], 6.0);
    let applied = m.vertical_left_force + m.vertical_right_force;
    let wheels = m.contact.vertical_left + m.contact.vertical_right;
    let expected = applied + weights();
    let err = (wheels - expected).abs() / expected;
    println!(
        "actuators {:.1} + {:.1} kN, weights {:.2} kN, wheels {:.2} kN, error {:.2e}",
        m.vertical_left_force * 1e-3,
        m.vertical_right_force * 1e-3,
        weights() * 1e-3,
        wheels * 1e-3,
        err
    );
    assert!((m.vertical_left_force - 60.0e3).abs() < 300.0, "{m:?}");
    assert!((m.vertical_right_force - 90.0e3).abs() < 300.0, "{m:?}");
    // 1e-3: the bogie's residual oscillation after 6 s; the balance itself is exact at rest.
    assert!(
        err < 1.0e-3,
        "wheel loads {wheels} N, expected {expected} N"
    );
    let l = p.last_eval().entry.l;
    let b = rig().config.primary_suspension.half_gauge_b_m;
    let d_wheels = m.contact.vertical_left - m.contact.vertical_right;
    let d_expected = (m.vertical_left_force - m.vertical_right_force) * b / l;
    println!("load difference {d_wheels:.0} N, roll balance {d_expected:.0} N (l = {l:.4} m)");
    // 3 %: the lateral components of the normals (contact angles ~0.03-0.05 rad) and the
    // contact positions differing from l on the two wheels.
    assert!(
        (d_wheels - d_expected).abs() < 0.03 * d_expected.abs(),
        "{d_wheels} vs {d_expected}"
    );
    assert_eq!(p.faults().wheel_lift, 0);
}

/// Rolling at 20 m/s with a 10 kN lateral actuator force: in steady state the lateral contact
/// forces of both wheels (normal and creep components) balance it.
#[test]
fn lateral_contact_forces_balance_the_lateral_actuator() {
    let mut p = plant(RigOptions::default());
    p.preload(80.0e3, 80.0e3);
    p.set_speed(20.0);
    let mut c = Loop::new();
    let m = run(&mut p, &mut c, [80.0e3, 80.0e3, 10.0e3, 0.0, 20.0], 8.0);
    let contact = m.contact.lateral_left + m.contact.lateral_right;
    println!(
        "lateral actuator {:.1} N, contact sum {:.1} N, wheelset at {:.3} mm, yaw {:.3} mrad",
        m.lateral_force,
        contact,
        m.wheelset_lateral * 1e3,
        m.wheelset_yaw * 1e3
    );
    assert!((m.lateral_force - 10.0e3).abs() < 100.0, "{m:?}");
    assert!(
        (contact + m.lateral_force).abs() < 0.01 * m.lateral_force,
        "contact {contact} N vs actuator {} N",
        m.lateral_force
    );
    assert_eq!(p.faults().contact, 0);
}

/// Centred, equal loads, free rolling at 30 m/s: no longitudinal creep forces, and the lateral
/// creep forces (spin-induced, equal and opposite) cancel.
#[test]
fn free_rolling_gives_no_creep_forces() {
    let mut p = plant(RigOptions::default());
    p.preload(80.0e3, 80.0e3);
    p.set_speed(30.0);
    let mut c = Loop::new();
    let m = run(&mut p, &mut c, [80.0e3, 80.0e3, 0.0, 0.0, 30.0], 3.0);
    let e = p.last_eval();
    let (l, r) = (&e.wheels[0], &e.wheels[1]);
    println!(
        "creep L {:?} R {:?}, N {:.0} {:.0}, traction {:?}",
        l.creep, r.creep, l.n, r.n, m.contact
    );
    let n = l.n + r.n;
    assert!(l.creep[0].abs() < 1e-3 * l.n, "{:?}", l.creep);
    assert!(r.creep[0].abs() < 1e-3 * r.n, "{:?}", r.creep);
    assert!((l.creep[1] + r.creep[1]).abs() < 1e-3 * n);
    assert!(
        m.wheelset_lateral.abs() < 1e-5 && m.wheelset_yaw.abs() < 1e-5,
        "{m:?}"
    );
}

/// The de-crowning moment (4.3): the tilt of the normals of a yawed wheelset on the rollers gives
/// the yaw moment N l^2 psi / (r0 + s0); and it destabilises the yaw motion.
#[test]
fn decrowning_moment_and_its_destabilising_effect() {
    let mut p = plant(RigOptions::default());
    p.preload(80.0e3, 80.0e3);
    p.set_wheelset(0.0, 10.0e-3);
    let e = *p.last_eval();
    let m_dc: f64 = e.wheels.iter().map(|w| w.normal_yaw_moment).sum();
    p.set_decrowning(false);
    let m_off: f64 = p
        .last_eval()
        .wheels
        .iter()
        .map(|w| w.normal_yaw_moment)
        .sum();
    let n = e.wheels[0].n + e.wheels[1].n;
    let g = &rig().config.geometry;
    let expected = n * e.entry.l * e.entry.l * 10.0e-3 / (g.wheel_radius_m + g.roller_radius_m);
    println!("M_dc {m_dc:.1} N m (off: {m_off:.1}), (4.3): {expected:.1} N m");
    assert!(m_dc > 0.0, "de-crowning must turn the wheelset further");
    assert!(((m_dc - m_off) - expected).abs() < 0.1 * expected);

    // Yaw response of the suspended wheelset (half-bogie held) at 60 m/s from a 4 mrad yaw.
    let envelope = |decrowning: bool| {
        let mut p = plant(RigOptions {
            decrowning,
            ..RigOptions::default()
        });
        p.preload(80.0e3, 80.0e3);
        p.clamp_half_bogie(true);
        p.set_speed(60.0);
        p.set_wheelset(0.0, 4.0e-3);
        let mut c = Loop::new();
        let mut m = p.step(&Commands::default(), DT);
        let mut peak: f64 = 0.0;
        for k in 0..3000 {
            let cmd = c.commands(&m, [80.0e3, 80.0e3, 0.0, 0.0, 60.0], DT);
            m = p.step(&cmd, DT);
            if k >= 2000 {
                peak = peak.max(m.wheelset_yaw.abs());
            }
        }
        peak
    };
    let (with, without) = (envelope(true), envelope(false));
    println!(
        "yaw envelope after 2-3 s: with de-crowning {with:.3e} rad, without {without:.3e} rad"
    );
    assert!(with > without, "with {with}, without {without}");
}

fn straight_run(v: f64) -> TrackRun {
    TrackRun {
        layout: TrackLayout::straight(1.0e4).expect("layout"),
        profile: SpeedProfile::constant(v).expect("profile"),
    }
}

/// Largest |y| in the last second of 4 s from a 3 mm lateral offset, suspended wheelset
/// (half-bogie held), 110 kN per wheel, on rollers.
fn rig_amplitude(v: f64) -> f64 {
    let mut p = plant(RigOptions::default());
    let f = 110.0e3 - 0.5 * weights();
    p.preload(f, f);
    p.clamp_half_bogie(true);
    p.set_speed(v);
    p.set_wheelset(3.0e-3, 0.0);
    let mut c = Loop::new();
    let mut m = p.step(&Commands::default(), DT);
    let mut peak: f64 = 0.0;
    for k in 0..4000 {
        let cmd = c.commands(&m, [f, f, 0.0, 0.0, v], DT);
        m = p.step(&cmd, DT);
        if k >= 3000 {
            peak = peak.max(m.wheelset_lateral.abs());
        }
    }
    peak
}

/// The same on straight track.
fn track_amplitude(v: f64) -> f64 {
    let mut p = TrackPlant::with_table(
        rig(),
        rail_table(),
        straight_run(v),
        TrackOptions::for_rig(rig()),
    )
    .expect("track plant");
    p.clamp_half_bogie(true);
    p.set_wheelset(3.0e-3, 0.0);
    let mut peak: f64 = 0.0;
    for k in 0..4000 {
        let o = p.step(DT);
        if k >= 3000 {
            peak = peak.max(o.lateral.abs());
        }
    }
    peak
}

/// Section 4.3.2: the suspended wheelset hunts at a lower speed on the rollers than on track
/// (larger effective conicity, de-crowning, different creep coefficients). Hunting: the 3 mm
/// initial offset has not decayed: a sustained oscillation of more than 0.1 mm after 3-4 s (a
/// stable wheelset is below 1 um by then; the S1002/UIC60 limit cycles start at 0.2-0.3 mm).
///
/// The critical speed on a 5 m/s grid of 40-110 m/s is found by bisection: the lowest speed of
/// the grid that hunts, with the grid speed below it measured stable (above the critical speed
/// a wheelset hunts, below it the offset decays). On the rollers the bracket must lie within
/// the grid; on the track the wheelset must be stable at the rollers' critical speed.
#[test]
fn hunting_starts_at_a_lower_speed_on_rollers_than_on_track() {
    let speeds: Vec<f64> = (8..=22).map(|k| 5.0 * k as f64).collect();
    let hunts = |amp: &dyn Fn(f64) -> f64, name: &str, v: f64| {
        let a = amp(v);
        println!("{name} {v:.0} m/s: amplitude {:.3} mm", a * 1e3);
        a > 1.0e-4
    };
    // Index of the lowest hunting grid speed, the one below it measured stable (None: the
    // highest does not hunt; Some(0): the lowest already does).
    let critical = |amp: &dyn Fn(f64) -> f64, name: &str| -> Option<usize> {
        let (mut lo, mut hi) = (0, speeds.len() - 1);
        if !hunts(amp, name, speeds[hi]) {
            return None;
        }
        if hunts(amp, name, speeds[lo]) {
            return Some(lo);
        }
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if hunts(amp, name, speeds[mid]) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    };
    let rollers = critical(&rig_amplitude, "rollers")
        .expect("the wheelset must hunt on the rollers within the sweep");
    assert!(
        rollers > 0,
        "the rollers hunt already at the sweep's lowest speed"
    );
    let v_r = speeds[rollers];
    println!("critical speed on the rollers: {v_r:.0} m/s");
    assert!(
        !hunts(&track_amplitude, "track", v_r),
        "the wheelset hunts on track at the rollers' critical speed {v_r} m/s"
    );
}

/// Same inputs, same bits (with seeded sensor noise).
#[test]
fn two_runs_give_the_same_bits() {
    let noisy = || {
        let mut models = rig_plant::sensors::SensorModels::exact();
        models.vertical_left_force = rig_plant::sensors::Sensor::new(
            rig_plant::sensors::Noise::gaussian(50.0).expect("noise"),
            None,
        )
        .expect("sensor");
        RigOptions {
            sensors: models,
            seed: 7,
            ..RigOptions::default()
        }
    };
    let go = || {
        let mut p = plant(noisy());
        p.preload(80.0e3, 80.0e3);
        p.set_speed(25.0);
        p.set_wheelset(2.0e-3, 1.0e-3);
        let mut c = Loop::new();
        let mut out = Vec::new();
        let mut m = p.step(&Commands::default(), DT);
        for _ in 0..1500 {
            let cmd = c.commands(&m, [80.0e3, 85.0e3, 3.0e3, 0.0, 25.0], DT);
            m = p.step(&cmd, DT);
            out.push([
                m.vertical_left_force.to_bits(),
                m.contact.lateral_left.to_bits(),
                m.contact.longitudinal_right.to_bits(),
                m.wheelset_lateral.to_bits(),
                m.wheelset_yaw.to_bits(),
                m.speed.to_bits(),
            ]);
        }
        out
    };
    assert_eq!(go(), go());
}

/// The shipped rig with its rollers on the differential gear (Figure 6.1).
fn differential_rig() -> &'static rig_config::LoadedRig {
    static RIG: OnceLock<rig_config::LoadedRig> = OnceLock::new();
    RIG.get_or_init(|| {
        let mut r = rig().clone();
        r.config.rollers.coupling = rig_config::rig::RollerCoupling::Differential;
        r
    })
}

/// Rolls at 20 m/s under the speed loop with a constant secondary-motor torque `t_d` (N m) for
/// `seconds`; returns the last measurements.
fn roll_with_differential(rig: &rig_config::LoadedRig, t_d: f64, seconds: f64) -> Measurements {
    let mut p = RigPlant::with_table(rig, roller_table(), RigOptions::default()).expect("plant");
    p.preload(80.0e3, 80.0e3);
    p.set_speed(20.0);
    let mut c = Loop::new();
    let mut m = p.step(&Commands::default(), DT);
    for _ in 0..(seconds / DT).round() as usize {
        let mut cmd = c.commands(&m, [80.0e3, 80.0e3, 0.0, 0.0, 20.0], DT);
        cmd.differential_torque = t_d;
        m = p.step(&cmd, DT);
    }
    assert_eq!(p.faults().contact, 0);
    m
}

/// Figure 6.1's differential gear: in steady state each roller's torques balance,
/// `J Omega_l' = T_m/2 - T_d + s_l F_x,l = 0` and `J Omega_r' = T_m/2 + T_d + s_r F_x,r = 0`, and
/// the free wheelset's spin balance `r_l F_x,l + r_r F_x,r = 0` leaves T_m ~ 0: the secondary
/// motor's torque shows up as equal and opposite longitudinal contact forces
/// `F_x,r - F_x,l = -2 T_d / s0`, carried by a speed difference of its sign. On the rigid shaft
/// the same command does nothing.
#[test]
fn the_differential_gear_turns_its_torque_into_opposite_longitudinal_forces() {
    let t_d = 2.0e3;
    let s0 = rig().config.geometry.roller_radius_m;
    let m = roll_with_differential(differential_rig(), t_d, 6.0);
    let c = m.contact;
    let expected = -2.0 * t_d / s0;
    println!(
        "T_d {t_d} N m: F_x L {:.1} N, R {:.1} N, difference {:.1} N (expected {expected:.1}), \
         speed difference {:.3e} m/s, wheelset yaw {:.3e} rad",
        c.longitudinal_left,
        c.longitudinal_right,
        c.longitudinal_right - c.longitudinal_left,
        m.speed_difference,
        m.wheelset_yaw
    );
    // 2 %: the rolling radii at the contact differ from s0 by the contact positions (the yawed
    // wheelset moves laterally), and the residual of the speed loop.
    let diff = c.longitudinal_right - c.longitudinal_left;
    assert!(
        (diff - expected).abs() < 0.02 * expected.abs(),
        "F_x,r - F_x,l = {diff} N, expected {expected} N"
    );
    assert!(
        (c.longitudinal_right + c.longitudinal_left).abs() < 0.02 * expected.abs(),
        "the free wheelset carries no net longitudinal force: {c:?}"
    );
    assert!(
        m.speed_difference > 0.0,
        "the right roller is driven forwards: {}",
        m.speed_difference
    );

    let rigid = roll_with_differential(rig(), t_d, 2.0);
    assert_eq!(rigid.speed_difference, 0.0, "one shaft: {rigid:?}");
    assert!(
        (rigid.contact.longitudinal_right - rigid.contact.longitudinal_left).abs()
            < 1e-3 * expected.abs(),
        "{:?}",
        rigid.contact
    );
}

/// Mean angular frequency (rad/s) of a sampled oscillation from its zero crossings (linear
/// interpolation between samples `dt` apart), over whole periods.
fn zero_crossing_frequency(x: &[f64], dt: f64) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut crossings = Vec::new();
    for (k, w) in x.windows(2).enumerate() {
        let (a, b) = (w[0] - mean, w[1] - mean);
        if a < 0.0 && b >= 0.0 {
            crossings.push((k as f64 + a / (a - b)) * dt);
        }
    }
    assert!(
        crossings.len() >= 10,
        "{} upward crossings",
        crossings.len()
    );
    let periods = (crossings.len() - 1) as f64;
    2.0 * std::f64::consts::PI * periods / (crossings[crossings.len() - 1] - crossings[0])
}

/// The de-crowning moment (4.3) is a negative yaw stiffness `K_dc = N l^2 / (r0 + s0)`: the free
/// yaw oscillation of the loaded wheelset at rest (no creep, primary dampers removed) on its
/// primary yaw stiffness is slower with it, by exactly `omega_0^2 - omega_dc^2 = K_dc / I_z`
/// (the geometry's own yaw stiffness is in both runs).
#[test]
fn decrowning_lowers_the_wheelset_yaw_stiffness_by_n_l2_over_r0_plus_s0() {
    let mut undamped = rig().clone();
    let ps = &mut undamped.config.primary_suspension;
    ps.cx_n_s_per_m = 0.0;
    ps.cy_n_s_per_m = 0.0;
    let frequency = |decrowning: bool| {
        let mut p = RigPlant::with_table(
            &undamped,
            roller_table(),
            RigOptions {
                decrowning,
                core: CoreOptions {
                    contact_interval: 1,
                    ..CoreOptions::default()
                },
                ..RigOptions::default()
            },
        )
        .expect("plant");
        p.preload(80.0e3, 80.0e3);
        p.clamp_half_bogie(true);
        p.set_wheelset(0.0, 1.0e-3);
        let mut m = p.step(&Commands::default(), DT);
        let mut c = Loop::new();
        let mut yaw = Vec::new();
        for _ in 0..2000 {
            let cmd = c.commands(&m, [80.0e3, 80.0e3, 0.0, 0.0, 0.0], DT);
            m = p.step(&cmd, DT);
            yaw.push(m.wheelset_yaw);
        }
        let e = p.last_eval();
        (
            zero_crossing_frequency(&yaw, DT),
            e.wheels[0].n + e.wheels[1].n,
            e.entry.l,
        )
    };
    let (w_dc, n, l) = frequency(true);
    let (w_0, _, _) = frequency(false);
    let g = &rig().config.geometry;
    let iz = rig().config.wheelset.yaw_inertia_kg_m2;
    let k_dc = n * l * l / (g.wheel_radius_m + g.roller_radius_m);
    let measured = (w_0 * w_0 - w_dc * w_dc) * iz;
    println!(
        "yaw frequency {w_0:.4} rad/s without, {w_dc:.4} rad/s with de-crowning: stiffness drop \
         {measured:.0} N m/rad against K_dc = {k_dc:.0} N m/rad"
    );
    assert!(w_dc < w_0, "de-crowning must soften the yaw motion");
    // 10 %: (4.3) is the small-angle, centred-contact form; the plant takes the normals' tilt at
    // the contact points the geometry finds (the static check above bounds the same 10 %).
    assert!((measured - k_dc).abs() < 0.1 * k_dc, "{measured} vs {k_dc}");
}

/// The analysis discretisation (the EKP's elastic refinement, which allocates) is refused by
/// both plants, whose contact core runs inside the tick; the other two build.
#[test]
fn plants_refuse_the_allocating_analysis_discretisation() {
    use rig_plant::contact::normal::Discretisation;
    use rig_plant::rig::RigPlantError;
    let core = |discretisation| CoreOptions {
        discretisation,
        ..CoreOptions::default()
    };
    let rig_plant = |d| {
        RigPlant::with_table(
            rig(),
            roller_table(),
            RigOptions {
                core: core(d),
                ..RigOptions::default()
            },
        )
    };
    let run = TrackRun {
        layout: TrackLayout::straight(100.0).expect("layout"),
        profile: SpeedProfile::constant(20.0).expect("speed"),
    };
    let track_plant = |d| {
        TrackPlant::with_table(
            rig(),
            rail_table(),
            run,
            TrackOptions {
                core: core(d),
                ..TrackOptions::for_rig(rig())
            },
        )
    };
    let refused = |r: Result<(), RigPlantError>| {
        matches!(
            r,
            Err(RigPlantError::Discretisation(Discretisation::Analysis))
        )
    };
    assert!(refused(rig_plant(Discretisation::Analysis).map(|_| ())));
    assert!(refused(track_plant(Discretisation::Analysis).map(|_| ())));
    for d in [Discretisation::Full, Discretisation::RealTime] {
        assert!(rig_plant(d).is_ok(), "{d:?}");
        assert!(track_plant(d).is_ok(), "{d:?}");
    }
    let msg = rig_plant(Discretisation::Analysis)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        msg.contains("Analysis") && msg.contains("RealTime or Full"),
        "{msg}"
    );
}
