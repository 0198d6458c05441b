//! The target side of the correction engine with a whole bogie (section 6.4: "the leading
//! wheelset of the first bogie of the vehicle"): two of the rig file's wheelsets, each on its
//! primary suspension ([`crate::rig::mechanics`]), under one rigid bogie frame, run along a
//! [`TrackLayout`](crate::track::TrackLayout) at a speed profile on the rail.
//!
//! [`crate::track_plant::TrackPlant`] holds a single wheelset's half-bogie in yaw by a spring
//! towards the yaw of a bogie frame at its leading axle. Here the frame is a body: what turns it
//! is the second wheelset's contact, so the leading wheelset's angle of attack and longitudinal
//! couple come out of the bogie's own curving balance (the flanging leading wheelset under-radial,
//! the trailing one near the centre line), as on a vehicle.
//!
//! # Frames
//!
//! The run's position s(t) is the LEADING wheelset's: the targets' distance and curvature are
//! the wheelset's under test. The frame's centre is at s - a, the trailing wheelset at s - 2 a
//! (a = [`TrackOptions::semi_wheelbase`]).
//!
//! * Each wheelset's [`Mechanics`] works in the track frame at that wheelset (as the track plant
//!   does at its one wheelset): its lateral displacement and yaw are from its own rails, its
//!   body forces, frame yaw rate and acceleration are the quasi-static ones there.
//! * The frame's DOF are in the track frame at its centre: lateral y_f, yaw psi_f (from the
//!   centre's tangent, positive counter-clockwise), vertical z_f, roll phi_f and pitch theta_f
//!   (about y, a positive pitch lowers the front). Seen from the wheelset at x_w = +a (leading)
//!   or -a (trailing) along the centre's tangent, the frame's point above the axle has
//!   `y_b = y_f + x_w psi_f - y_off(x_w)`, `psi_b = psi_f - (psi_t(x_w) - psi_t(0))`,
//!   `z_b = z_f - x_w theta_f`, `phi_b = phi_f - (phi_t(x_w) - phi_t(0))`: the centre line's
//!   lateral offset y_off and the changes of the tangent's heading psi_t and of the cant angle
//!   phi_t between centre and wheelset. y_off = int_0^x sin(psi_t(u) - psi_t(0)) du, by
//!   Simpson's rule on the layout's closed-form heading (within 1e-12 m on a circular curve
//!   and 1e-9 m on a clothoid, `axle_places_follow_the_layout`). The twist of the track
//!   between centre and wheelset is taken as a roll of the frame's point (phi_off) only: the
//!   sideways shift it gives a point above the rails (about 0.2 mm at axle height in a
//!   transition of case 1) is left out.
//! * That point's state is the wheelset's half-bogie state of [`Mechanics`], held (not
//!   integrated: [`Mechanics::clamp_bogie`]); the primary suspension forces it returns act on the
//!   frame at the axle boxes (x_w, +-b), turned from the wheelset's track frame into the
//!   centre's by the heading difference.
//!
//! # Loads on the frame (the carbody over this bogie)
//!
//! The carbody follows the track centre line; its share over the bogie is twice
//! [`TrackOptions::axle_load`]. As in the track plant, per bogie: the carbody's weight split
//! between the sides with the load transfer of its cant-deficiency force acting
//! [`TrackOptions::carbody_height`] above the frame; laterally the secondary suspension (twice
//! the track plant's per half-bogie) and the carbody's cant-deficiency force; in yaw the
//! secondary yaw restraint [`BogieFrame::secondary_yaw_stiffness`] and `_damping` towards the
//! carbody's yaw at the bogie pivot and its rate (`carbody_yaw`: the chord between its two
//! pivots 2 L apart, L = [`BogieFrame::pivot_half_distance`]; `-kappa L` relative to the
//! centre's tangent in a circular curve). No longitudinal loads: the bogie's x runs with the
//! track. The carbody's lateral force is taken at the bogie centre's cant deficiency, as the
//! track plant does.
//!
//! Integrator: RK4 on the whole state (frame and both wheelsets), substeps as in the track
//! plant, each wheelset's contact core evaluated every `contact_interval` steps. Deterministic
//! and allocation-free in `step`.

#![allow(clippy::needless_range_loop)]

use crate::contact::Surface;
use crate::geometry::GeometryTable;
use crate::rig::mechanics::{
    BogieLoads, ContactCore, Eval, Mechanics, NM, OMW, PHB, PHBD, PSB, PSBD, PSW, PSWD, XW, XWD,
    YB, YBD, YW, YWD, ZB, ZBD, rk4,
};
use crate::rig::{
    PlantFaults, RigPlantError, THETA_CREEP, THETA_OSC, body_params, check_body, check_positive,
    substeps_for,
};
use crate::track::{G, TrackRun, TrackState};
use crate::track_plant::{TrackOptions, TrackOutput, environment};
use rig_config::LoadedRig;

/// The bogie frame and its secondary yaw restraint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BogieFrame {
    /// Mass of the frame, kg.
    pub mass: f64,
    /// Roll, pitch and yaw inertia of the frame about its centre, kg m^2.
    pub roll_inertia: f64,
    pub pitch_inertia: f64,
    pub yaw_inertia: f64,
    /// Secondary yaw restraint between frame and carbody, N m/rad and N m s/rad.
    pub secondary_yaw_stiffness: f64,
    pub secondary_yaw_damping: f64,
    /// Half the distance between the carbody's two bogie pivots, m.
    pub pivot_half_distance: f64,
}

impl BogieFrame {
    /// A frame as heavy as two of the rig file's half-bogies (the rig's loading frame stands for
    /// half a bogie frame), with a radius of gyration of 0.8 a in pitch and, with the two
    /// half-bogies' own yaw inertia added, in yaw (a welded H frame's mass lies mostly in its
    /// side beams, out to the axle boxes); ETR470-like carbody:
    /// pivots 19 m apart, secondary yaw stiffness 2 b_s^2 k_s of two flexicoil springs 1 m
    /// either side of the centre at 0.2 MN/m longitudinal, yaw dampers 5e5 N m s/rad.
    pub fn for_rig(rig: &LoadedRig, semi_wheelbase: f64) -> BogieFrame {
        let h = &rig.config.half_bogie;
        let gyration = 0.8 * semi_wheelbase;
        let mass = 2.0 * h.mass_kg;
        BogieFrame {
            mass,
            roll_inertia: 2.0 * h.roll_inertia_kg_m2,
            pitch_inertia: mass * gyration * gyration,
            yaw_inertia: mass * gyration * gyration + 2.0 * h.yaw_inertia_kg_m2,
            secondary_yaw_stiffness: 2.0 * 1.0 * 1.0 * 2.0e5,
            secondary_yaw_damping: 5.0e5,
            pivot_half_distance: 9.5,
        }
    }
}

/// Frame DOF in the state: z_f, y_f, psi_f, phi_f, theta_f, then their rates (`NF + ..`).
pub const FZ: usize = 0;
pub const FY: usize = 1;
pub const FPS: usize = 2;
pub const FPH: usize = 3;
pub const FTH: usize = 4;
pub const NF: usize = 5;
/// Wheelset DOF per wheelset, in this order: x, y, psi, their rates, spin.
const WDOF: [usize; 7] = [XW, YW, PSW, XWD, YWD, PSWD, OMW];
/// State length: the frame's 10, then 7 per wheelset (leading, trailing).
pub const NBS: usize = 2 * NF + 2 * WDOF.len();

/// Index in the state of wheelset `w`'s DOF `k` (a [`Mechanics`] index of [`WDOF`]).
#[inline]
fn wi(w: usize, k: usize) -> usize {
    let pos = match k {
        XW => 0,
        YW => 1,
        PSW => 2,
        XWD => 3,
        YWD => 4,
        PSWD => 5,
        OMW => 6,
        _ => unreachable!("not a wheelset DOF: {k}"),
    };
    2 * NF + w * WDOF.len() + pos
}

/// Where wheelset `w` is along the bogie, and its track against the centre's, for one step.
#[derive(Debug, Clone, Copy, Default)]
struct AxlePlace {
    /// x_w along the centre's tangent, m (+a leading, -a trailing).
    x: f64,
    /// Lateral offset of the track centre line at x_w from the centre's tangent, m, and rate.
    y_off: f64,
    y_off_dot: f64,
    /// Heading of the tangent at x_w minus the centre's, rad, and rate.
    psi_off: f64,
    psi_off_dot: f64,
    /// Cant angle at x_w minus the centre's, rad, and rate.
    phi_off: f64,
    phi_off_dot: f64,
}

/// The track around the bogie for one step: the centre's state, each wheelset's place and
/// surroundings.
#[derive(Debug, Clone, Copy)]
struct Around {
    centre: TrackState,
    /// The carbody's yaw at the pivot relative to the centre's tangent, rad, and its rate.
    carbody: (f64, f64),
    wheelsets: [TrackState; 2],
    places: [AxlePlace; 2],
}

/// The track around a bogie of semi-wheelbase `a` whose leading wheelset is at the run's
/// position at time `t` (module doc, "Frames").
fn around(run: &TrackRun, a: f64, pivot_half_distance: f64, t: f64) -> Around {
    let centre = run.at_offset(t, -a);
    let wheelsets = [run.at(t), run.at_offset(t, -2.0 * a)];
    let mut places = [AxlePlace::default(); 2];
    for (w, x) in [a, -a].into_iter().enumerate() {
        let ts = &wheelsets[w];
        let mid = run.at_offset(t, -a + 0.5 * x);
        let (h0, v) = (centre.point.heading, centre.speed);
        // Simpson on sin(heading difference) over the chord 0..x.
        let d_mid = mid.point.heading - h0;
        let d_end = ts.point.heading - h0;
        let k0 = centre.point.curvature;
        places[w] = AxlePlace {
            x,
            y_off: x / 6.0 * (4.0 * d_mid.sin() + d_end.sin()),
            y_off_dot: v * x / 6.0
                * (4.0 * (mid.point.curvature - k0) * d_mid.cos()
                    + (ts.point.curvature - k0) * d_end.cos()),
            psi_off: d_end,
            psi_off_dot: v * (ts.point.curvature - k0),
            phi_off: ts.point.cant_angle - centre.point.cant_angle,
            phi_off_dot: ts.cant_angle_rate - centre.cant_angle_rate,
        };
    }
    Around {
        carbody: carbody_yaw(run, t, a, &centre, pivot_half_distance),
        centre,
        wheelsets,
        places,
    }
}

/// Wheelset `w`'s [`Mechanics`] state at `place`: its own DOF, and the frame's point above its
/// axle as its half-bogie (module doc, "Frames").
fn wheelset_state(w: usize, x: &[f64; NBS], pl: &AxlePlace) -> [f64; NM] {
    let mut s = [0.0; NM];
    for &k in &WDOF {
        s[k] = x[wi(w, k)];
    }
    s[YB] = x[FY] + pl.x * x[FPS] - pl.y_off;
    s[YBD] = x[NF + FY] + pl.x * x[NF + FPS] - pl.y_off_dot;
    // The frame's yaw and its rate in the wheelset's track frame: from the centre's tangent
    // less the heading difference and its rate.
    s[PSB] = x[FPS] - pl.psi_off;
    s[PSBD] = x[NF + FPS] - pl.psi_off_dot;
    s[ZB] = x[FZ] - pl.x * x[FTH];
    s[ZBD] = x[NF + FZ] - pl.x * x[NF + FTH];
    s[PHB] = x[FPH] - pl.phi_off;
    s[PHBD] = x[NF + FPH] - pl.phi_off_dot;
    s
}

/// The carbody's yaw at the bogie pivot relative to the pivot's tangent, and its rate: the
/// chord from the rear pivot, 2 L behind, to this one, `(1 / 2 L) int_{-2L}^0 (psi_t(s_c + v)
/// - psi_t(s_c)) dv` to first order in the angles (-kappa L in a circular curve), by Simpson's
/// rule on [`CHORD_INTERVALS`] intervals of the layout's closed-form heading; its rate
/// `V ((psi_t(s_c) - psi_t(s_c - 2 L)) / 2 L - kappa(s_c))`, 0 in a circular curve.
fn carbody_yaw(run: &TrackRun, t: f64, a: f64, centre: &TrackState, l: f64) -> (f64, f64) {
    let h0 = centre.point.heading;
    let n = CHORD_INTERVALS;
    let step = 2.0 * l / n as f64;
    let mut sum = 0.0;
    let mut rear = h0;
    for k in 1..=n {
        // v = -k step behind the pivot; Simpson's weights 4, 2, ..., 4, 1 (the pivot's own
        // term is 0).
        let h = run.at_offset(t, -a - k as f64 * step);
        let d = h.point.heading - h0;
        let w = if k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += w * d;
        rear = h.point.heading;
    }
    let mean = sum * step / 3.0 / (2.0 * l);
    let rate = centre.speed * ((h0 - rear) / (2.0 * l) - centre.point.curvature);
    (mean, rate)
}

/// Simpson intervals over the carbody's chord (even).
const CHORD_INTERVALS: usize = 8;

/// The leading bogie of a vehicle on track (module doc).
pub struct BogiePlant {
    mechs: [Mechanics; 2],
    cores: [ContactCore; 2],
    run: TrackRun,
    options: TrackOptions,
    frame: BogieFrame,
    osc_rate: f64,
    state: [f64; NBS],
    time: f64,
    tick: u64,
    last: [Eval; 2],
    faults: PlantFaults,
}

impl BogiePlant {
    /// Builds the rail geometry table (a few seconds) and the plant.
    pub fn new(
        rig: &LoadedRig,
        run: TrackRun,
        options: TrackOptions,
        frame: BogieFrame,
    ) -> Result<BogiePlant, RigPlantError> {
        let geometry = crate::setup::contact_geometry(rig)?;
        let table = GeometryTable::build(&geometry, Surface::Rail, options.core.grid)?;
        Self::with_table(rig, table, run, options, frame)
    }

    /// The plant on a table already built for `Surface::Rail`.
    pub fn with_table(
        rig: &LoadedRig,
        table: GeometryTable,
        run: TrackRun,
        options: TrackOptions,
        frame: BogieFrame,
    ) -> Result<BogiePlant, RigPlantError> {
        options.check(&table)?;
        for (name, v) in [
            ("frame mass", frame.mass),
            ("frame roll inertia", frame.roll_inertia),
            ("frame pitch inertia", frame.pitch_inertia),
            ("frame yaw inertia", frame.yaw_inertia),
            ("secondary_yaw_stiffness", frame.secondary_yaw_stiffness),
            ("pivot_half_distance", frame.pivot_half_distance),
        ] {
            check_positive(name, v)?;
        }
        let p = body_params(rig);
        check_body(&p)?;
        let (core, mut mech) = options.core.build(rig, p, table)?;
        mech.clamp_bogie = true;
        let a = options.semi_wheelbase;
        let (b, kx, ky, kz) = (p.b, p.kx, p.ky, p.kz);
        let osc_rate = (2.0 * b * b * kx / p.iz_w)
            .max(2.0 * kx / p.m_w)
            .max(2.0 * ky / p.m_w)
            .max(4.0 * ky / frame.mass)
            .max(4.0 * kz / frame.mass)
            .max((4.0 * b * b * kx + 4.0 * a * a * ky) / frame.yaw_inertia)
            .max(4.0 * kz * a * a / frame.pitch_inertia)
            .max(4.0 * kz * b * b / frame.roll_inertia)
            .sqrt();
        let mut plant = BogiePlant {
            mechs: [mech.clone(), mech],
            cores: [core.clone(), core],
            run,
            options,
            frame,
            osc_rate,
            state: [0.0; NBS],
            time: 0.0,
            tick: 0,
            last: [Eval::default(); 2],
            faults: PlantFaults::default(),
        };
        plant.settle();
        Ok(plant)
    }

    /// Static start: the frame on its springs under the carbody's load, the wheelsets centred,
    /// rolling freely at the profile's initial speed.
    fn settle(&mut self) {
        let p = self.mechs[0].p;
        let e = self.mechs[0].lookup(0.0, 0.0);
        let z_w = e.height - self.mechs[0].h0;
        let v = self.run.at(self.time).speed;
        let load = 2.0 * self.options.axle_load + self.frame.mass * G;
        self.state[FZ] = z_w - load / (4.0 * p.kz);
        for w in 0..2 {
            self.state[wi(w, OMW)] = v / p.r0;
            self.mechs[w].n_prev = [0.25 * load + 0.5 * p.m_w * G; 2];
        }
        let around = self.around(self.time);
        let s = self.state;
        for w in 0..2 {
            self.last[w] = self.eval_wheelset(w, &s, &around);
        }
    }

    /// The leading (0) and trailing (1) wheelset's last evaluation.
    pub fn last_eval(&self, w: usize) -> &Eval {
        &self.last[w.min(1)]
    }

    pub fn state(&self) -> &[f64; NBS] {
        &self.state
    }

    /// Lateral displacement (m, positive LEFT) and yaw from its own tangent (rad) of wheelset
    /// `w` (0 leading, 1 trailing).
    pub fn wheelset(&self, w: usize) -> (f64, f64) {
        let w = w.min(1);
        (self.state[wi(w, YW)], self.state[wi(w, PSW)])
    }

    /// The frame's lateral displacement (m) and yaw (rad) in the track frame at its centre.
    pub fn frame(&self) -> (f64, f64) {
        (self.state[FY], self.state[FPS])
    }

    pub fn faults(&self) -> PlantFaults {
        self.faults
    }

    fn around(&self, t: f64) -> Around {
        around(
            &self.run,
            self.options.semi_wheelbase,
            self.frame.pivot_half_distance,
            t,
        )
    }

    fn eval_wheelset(&self, w: usize, x: &[f64; NBS], around: &Around) -> Eval {
        let s = wheelset_state(w, x, &around.places[w]);
        let env = environment(&around.wheelsets[w]);
        self.mechs[w].eval(&s, &env, &BogieLoads::default())
    }

    /// The right-hand side of the whole state, and the two wheelsets' evaluations.
    #[inline]
    fn rates(&self, x: &[f64; NBS], around: &Around) -> ([f64; NBS], [Eval; 2]) {
        let mut rate = [0.0; NBS];
        let evals = [
            self.eval_wheelset(0, x, around),
            self.eval_wheelset(1, x, around),
        ];
        let b = self.mechs[0].p.b;
        let (mut fy, mut fz, mut mx, mut my, mut mz) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (w, e) in evals.iter().enumerate() {
            for &k in &WDOF {
                rate[wi(w, k)] = e.rate[k];
            }
            let pl = &around.places[w];
            let (sp, cp) = pl.psi_off.sin_cos();
            for (j, sg) in [1.0, -1.0].into_iter().enumerate() {
                let f = &e.suspension[j];
                // On the frame: minus the force on the wheelset, in the centre's frame.
                let gx = -(f[0] * cp - f[1] * sp);
                let gy = -(f[0] * sp + f[1] * cp);
                let gz = -f[2];
                fy += gy;
                fz += gz;
                // Moments about the centre of the force at (x_w, sigma b, 0).
                mx += sg * b * gz;
                my -= pl.x * gz;
                mz += pl.x * gy - sg * b * gx;
            }
        }
        let o = &self.options;
        let fr = &self.frame;
        let env = environment(&around.centre);
        let m_c = 2.0 * o.axle_load / G;
        let f_c = m_c * env.acc_y;
        let down = -m_c * env.acc_z;
        let (psi_c, psi_c_dot) = around.carbody;
        let k_s = 2.0 * o.secondary_lateral_stiffness;
        let c_s = 2.0 * o.secondary_lateral_damping;
        rate[..NF].copy_from_slice(&x[NF..2 * NF]);
        rate[NF + FY] = (fy - k_s * x[FY] - c_s * x[NF + FY] + f_c) / fr.mass + env.acc_y;
        rate[NF + FZ] = (fz - down) / fr.mass + env.acc_z;
        rate[NF + FPS] = (mz
            - fr.secondary_yaw_stiffness * (x[FPS] - psi_c)
            - fr.secondary_yaw_damping * (x[NF + FPS] - psi_c_dot))
            / fr.yaw_inertia
            - env.frame_yaw_acc;
        rate[NF + FPH] = (mx - o.carbody_height * f_c) / fr.roll_inertia;
        rate[NF + FTH] = my / fr.pitch_inertia;
        (rate, evals)
    }

    /// Advances by `dt` (s) along the track. Allocation-free. The output is the leading
    /// wheelset's.
    pub fn step(&mut self, dt: f64) -> TrackOutput {
        if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
            self.faults.input += 1;
            return self.output();
        }
        // Track quantities at the middle of the step, held over it.
        let around = self.around(self.time + 0.5 * dt);
        let x0 = self.state;
        let (_, mut e0) = self.rates(&x0, &around);
        let mut refreshed = false;
        for w in 0..2 {
            let (y, psi) = (x0[wi(w, YW)], x0[wi(w, PSW)]);
            refreshed |= self.cores[w].refresh(
                self.tick,
                self.options.core.contact_interval,
                &mut self.mechs[w],
                y,
                psi,
                &e0[w],
                &mut self.faults.contact,
            );
        }
        if refreshed {
            e0 = self.rates(&x0, &around).1;
        }
        let mut creep: f64 = 0.0;
        for w in 0..2 {
            self.mechs[w].n_prev = [e0[w].wheels[0].n, e0[w].wheels[1].n];
            self.mechs[w].prepare_step();
            creep = creep.max(self.mechs[w].creep_rate(&e0[w], f64::INFINITY));
        }
        let n =
            substeps_for(dt, self.osc_rate, THETA_OSC).max(substeps_for(dt, creep, THETA_CREEP));
        let h = dt / f64::from(n);
        let mut x = x0;
        for _ in 0..n {
            x = rk4(&x, h, |z| self.rates(z, &around).0);
        }
        self.state = x;
        self.time += dt;
        self.tick += 1;
        let s = self.state;
        let (_, last) = self.rates(&s, &around);
        self.last = last;
        if last[0].lift || last[1].lift {
            self.faults.wheel_lift += 1;
        }
        self.output()
    }

    fn output(&self) -> TrackOutput {
        TrackOutput::of(
            self.time,
            &self.run.at(self.time),
            &self.last[0],
            self.state[wi(0, YW)],
            self.state[wi(0, PSW)],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::TrackCase;

    /// In a circular curve the centre line at x_w from the frame centre is (1 - cos kappa x) /
    /// kappa off its tangent and turned by kappa x: Simpson's rule on the closed-form heading
    /// gives both (to 1e-12 m and 1e-15 rad), for the leading and the trailing axle, and the
    /// rates vanish; on the entry transition the heading's difference is the clothoid's
    /// kappa' x (s_c + x / 2) and the lateral offset's the cubic's.
    #[test]
    fn axle_places_follow_the_layout() {
        let c = TrackCase::table_6_1(1).expect("case 1");
        let run = c.run().expect("run");
        let [b1, b2, b3, _, _] = run.layout.section_ends();
        let a = 1.35;
        let t = run.profile.time_at_distance(0.5 * (b2 + b3)).expect("time");
        let r = around(&run, a, 9.5, t);
        let kappa = r.centre.point.curvature;
        assert!(kappa > 0.0);
        for (w, x) in [a, -a].into_iter().enumerate() {
            let pl = &r.places[w];
            assert_eq!(pl.x, x);
            let y = (1.0 - (kappa * x).cos()) / kappa;
            assert!((pl.y_off - y).abs() < 1e-12, "{w}: {} {y}", pl.y_off);
            assert!(
                (pl.psi_off - kappa * x).abs() < 1e-15,
                "{w}: {}",
                pl.psi_off
            );
            assert!(pl.y_off_dot.abs() < 1e-15 && pl.psi_off_dot.abs() < 1e-15);
            assert_eq!(pl.phi_off, 0.0);
        }
        // Inside the entry transition, kappa(s) = kappa' (s - b1).
        let sc = b1 + 0.5 * (b2 - b1);
        let t = run.profile.time_at_distance(sc + a).expect("time");
        let r = around(&run, a, 9.5, t);
        let k1 = r.centre.point.curvature_slope;
        assert!(k1 > 0.0);
        for (w, x) in [a, -a].into_iter().enumerate() {
            let pl = &r.places[w];
            let u0 = sc - b1;
            let heading = k1 * x * (u0 + 0.5 * x);
            // int_0^x sin(heading(u)) du to third order: the heading is small (1e-3 rad).
            let y = k1 * (u0 * x * x / 2.0 + x * x * x / 6.0);
            assert!(
                (pl.psi_off - heading).abs() < 1e-12,
                "{w}: {} {heading}",
                pl.psi_off
            );
            assert!((pl.y_off - y).abs() < 1e-9, "{w}: {} {y}", pl.y_off);
            assert!((pl.psi_off_dot - r.centre.speed * k1 * x).abs() < 1e-12);
        }
        // The carbody's chord from 2 L behind: (1 / 2 L) int_{-2L}^0 kappa' v (u0 + v / 2) dv
        // = kappa' (2 L^2 / 3 - u0 L), with both pivots in the transition.
        let l = 9.5;
        assert!(sc - 2.0 * l > b1);
        let chord = k1 * (2.0 * l * l / 3.0 - (sc - b1) * l);
        assert!(
            (r.carbody.0 - chord).abs() < 1e-12,
            "{:?} {chord}",
            r.carbody
        );
        // its rate: V (mean curvature over the chord - kappa) = V kappa' (-L)
        assert!((r.carbody.1 + r.centre.speed * k1 * l).abs() < 1e-12);
    }

    /// The frame centred and unyawed in a circular curve: the half-bogie slots of both
    /// wheelsets hold the centre line's offset at the axle, -(1 - cos kappa a) / kappa (the
    /// frame's chord lies inside the curve at its ends), and the frame's yaw from each axle's
    /// tangent, -kappa a at the leading and +kappa a at the trailing one; the carbody's chord
    /// is at -kappa L from the pivot's tangent, still.
    #[test]
    fn frame_seen_from_each_axle_and_the_carbody() {
        let c = TrackCase::table_6_1(1).expect("case 1");
        let run = c.run().expect("run");
        let [_, b2, b3, _, _] = run.layout.section_ends();
        let (a, l) = (1.35, 9.5);
        let t = run.profile.time_at_distance(0.5 * (b2 + b3)).expect("time");
        let r = around(&run, a, l, t);
        let kappa = r.centre.point.curvature;
        let x = [0.0; NBS];
        for (w, sign) in [(0, 1.0), (1, -1.0)] {
            let s = wheelset_state(w, &x, &r.places[w]);
            let y = -(1.0 - (kappa * a).cos()) / kappa;
            assert!((s[YB] - y).abs() < 1e-12, "{w}: {}", s[YB]);
            assert!((s[PSB] + sign * kappa * a).abs() < 1e-15, "{w}: {}", s[PSB]);
            assert_eq!((s[YBD], s[PSBD], s[ZB], s[PHB]), (0.0, 0.0, 0.0, 0.0));
        }
        assert!(0.5 * (b3 - b2) > 2.0 * l + a);
        assert!((r.carbody.0 + kappa * l).abs() < 1e-12 * kappa * l + 1e-15);
        assert!(r.carbody.1.abs() < 1e-15);
    }
}
