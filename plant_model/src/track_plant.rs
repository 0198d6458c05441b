//! The target side of the correction engine (sections 4.3.2, 6.4, Table 6.1): the rig's wheelset
//! and primary suspension on track (`Surface::Rail`, s0 -> infinity, beta = 0: no de-crowning),
//! its half-bogie carried along a [`TrackLayout`] at a speed profile.
//!
//! Same mechanics as the rig ([`crate::rig::mechanics`]), written in the track frame at the
//! wheelset (x along the track tangent, y to the LEFT in the plane of the rails, z normal to it),
//! which turns at psi_t' = V kappa and is rolled by the cant. Its inertial effects are body forces
//! per unit mass on every body, quasi-static from [`crate::track`]: in the plane of the rails
//! `-a_nc_plane = -(V^2 kappa cos phi_t + g sin phi_t)` (centrifugal minus the cant's gravity
//! component: the cant-deficiency force), normal to it `-(g cos phi_t - V^2 kappa sin phi_t)`;
//! the frame's yaw rate enters the creepages (the wheelset turns at V kappa + psi' relative to
//! the ground, which gives the inner and outer wheel their different rolling distances) and its
//! yaw acceleration the yaw equations. The rails move at V under the wheelset (the speed
//! profile); the wheelset's spin is free (no traction).
//!
//! How the half-bogie is held, as on a vehicle (the carbody follows the track centre line):
//!
//! * vertically: the axle-load share [`TrackOptions::axle_load`] (N, the carbody's share over this
//!   wheelset, scaled by the normal body force per unit mass over g) pushes the half-bogie down,
//!   split between the sides with the quasi-static load transfer of the carbody's
//!   cant-deficiency force `M_c a_nc_plane` (M_c = axle_load / g) acting
//!   [`TrackOptions::carbody_height`] above the half-bogie;
//! * laterally: a secondary spring and damper (`secondary_lateral_stiffness`, `_damping`) to the
//!   carbody, plus the carbody's cant-deficiency force `-M_c a_nc_plane` transmitted through the
//!   secondary suspension;
//! * in yaw: a yaw spring and damper (`bogie_yaw_stiffness`, `_damping`, standing for the other
//!   wheelset of the bogie and the secondary yaw restraint) towards the yaw a bogie frame has at
//!   its leading axle in a curve, `-a kappa` relative to the local tangent (a =
//!   `semi_wheelbase`): the leading wheelset runs with its front towards the outer rail. The
//!   bogie with its second wheelset as a body is [`crate::track_bogie`].
//!
//! Outputs ([`TrackOutput`]): the six contact forces in the track frame, the angle of attack
//! (wheelset yaw from the track tangent), the lateral displacement, the normal loads.
//!
//! Integrator: RK4 as on the rig (the same criteria, justified there); no actuators, so the
//! substeps follow the creep damping (`THETA_CREEP`) and the suspension modes (`THETA_OSC`; the
//! fastest, the wheelset yaw on 2 b^2 k_x, 158 rad/s) only. Deterministic and allocation-free
//! in `step`.

use crate::contact::Surface;
use crate::geometry::GeometryTable;
use crate::plant::ContactForces;
use crate::rig::mechanics::{
    BogieLoads, ContactCore, CoreOptions, Environment, Eval, Mechanics, NM, OMW, PHB, PSB, PSBD,
    PSW, YB, YBD, YW, ZB,
};
use crate::rig::{
    PlantFaults, RigPlantError, THETA_CREEP, THETA_OSC, body_params, check_body, check_positive,
    substeps_for,
};
use crate::track::{G, TrackRun, TrackState};
use rig_config::LoadedRig;

/// Options of the track plant (the vehicle around the wheelset).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOptions {
    /// Vertical force of the carbody share on the half-bogie, N (default: 110 kN per wheel in
    /// total, less the wheelset and half-bogie weights).
    pub axle_load: f64,
    /// Height of the carbody's centre of mass above the half-bogie, m.
    pub carbody_height: f64,
    /// Secondary lateral stiffness and damping between half-bogie and carbody, N/m, N s/m.
    pub secondary_lateral_stiffness: f64,
    pub secondary_lateral_damping: f64,
    /// Yaw restraint of the half-bogie, N m/rad and N m s/rad.
    pub bogie_yaw_stiffness: f64,
    pub bogie_yaw_damping: f64,
    /// Half the bogie wheelbase a, m.
    pub semi_wheelbase: f64,
    /// The contact core's options and schedule (as the rig plant's).
    pub core: CoreOptions,
}

impl TrackOptions {
    /// Defaults for the rig file's wheelset: ETR470-like bogie (2.7 m wheelbase), carbody centre
    /// 1.2 m above the bogie, 0.2 MN/m secondary lateral stiffness per half-bogie, yaw restraint
    /// 2 b^2 k_x of a second wheelset.
    pub fn for_rig(rig: &LoadedRig) -> TrackOptions {
        let c = &rig.config;
        let w = (c.wheelset.mass_kg + c.half_bogie.mass_kg) * G;
        let ps = &c.primary_suspension;
        TrackOptions {
            axle_load: 2.0 * 110.0e3 - w,
            carbody_height: 1.2,
            secondary_lateral_stiffness: 2.0e5,
            secondary_lateral_damping: 2.0e4,
            bogie_yaw_stiffness: 2.0 * ps.half_gauge_b_m * ps.half_gauge_b_m * ps.kx_n_per_m,
            bogie_yaw_damping: 2.0e5,
            semi_wheelbase: 1.35,
            core: CoreOptions::default(),
        }
    }
}

impl TrackOptions {
    /// Refuses a table not built for the rail and a vehicle number of both track plants
    /// (this one and [`crate::track_bogie::BogiePlant`]) that is not positive and finite.
    pub(crate) fn check(&self, table: &GeometryTable) -> Result<(), RigPlantError> {
        if table.surface() != Surface::Rail {
            return Err(RigPlantError::Parameter {
                name: "geometry table",
                value: table.surface().nominal_radius(),
                expected: "built for the rail (infinite radius)",
            });
        }
        for (name, v) in [
            ("axle_load", self.axle_load),
            ("carbody_height", self.carbody_height),
            (
                "secondary_lateral_stiffness",
                self.secondary_lateral_stiffness,
            ),
            ("semi_wheelbase", self.semi_wheelbase),
        ] {
            check_positive(name, v)?;
        }
        Ok(())
    }
}

/// What the track plant gives after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackOutput {
    pub time: f64,
    /// Distance run, m, and speed, m/s.
    pub s: f64,
    pub speed: f64,
    /// The six contact forces in the track frame (x forwards, y left, z normal to the rails), N.
    pub contact: ContactForces,
    /// Angle of attack: wheelset yaw from the track tangent, rad (positive counter-clockwise).
    pub angle_of_attack: f64,
    /// Wheelset lateral displacement from the track centre, m, positive to the LEFT.
    pub lateral: f64,
    /// Normal loads left, right, N.
    pub normal: [f64; 2],
}

impl TrackOutput {
    /// The output at `time` of a wheelset at `ts` with the evaluation `e`, lateral displacement
    /// `y` (m, positive LEFT) and angle of attack `psi` (rad).
    pub(crate) fn of(time: f64, ts: &TrackState, e: &Eval, y: f64, psi: f64) -> TrackOutput {
        let (l, r) = (&e.wheels[0], &e.wheels[1]);
        TrackOutput {
            time,
            s: ts.s,
            speed: ts.speed,
            contact: e.contact_forces(),
            angle_of_attack: psi,
            lateral: y,
            normal: [l.n, r.n],
        }
    }
}

/// What the track imposes on a body following it at `ts` (module doc): the rails' speed, the
/// track frame's yaw rate and acceleration, and the body forces per unit mass in the plane of
/// the rails (`-a_nc_plane`) and normal to it (`-(g cos phi_t - V^2 kappa sin phi_t)`).
pub(crate) fn environment(ts: &TrackState) -> Environment {
    let q = &ts.quasi_static;
    Environment {
        v_left: ts.speed,
        v_right: ts.speed,
        frame_yaw_rate: q.yaw_rate,
        frame_yaw_acc: ts.yaw_acc,
        acc_y: -q.a_nc_plane,
        acc_z: q.gravity_z - q.frame_acc_z,
    }
}

/// The wheelset on track (module doc).
pub struct TrackPlant {
    mech: Mechanics,
    core: ContactCore,
    run: TrackRun,
    options: TrackOptions,
    osc_rate: f64,
    state: [f64; NM],
    time: f64,
    tick: u64,
    last: Eval,
    faults: PlantFaults,
}

impl TrackPlant {
    /// Builds the rail geometry table (a few seconds) and the plant.
    pub fn new(
        rig: &LoadedRig,
        run: TrackRun,
        options: TrackOptions,
    ) -> Result<TrackPlant, RigPlantError> {
        let geometry = crate::setup::contact_geometry(rig)?;
        let table = GeometryTable::build(&geometry, Surface::Rail, options.core.grid)?;
        Self::with_table(rig, table, run, options)
    }

    /// The plant on a table already built for `Surface::Rail`.
    pub fn with_table(
        rig: &LoadedRig,
        table: GeometryTable,
        run: TrackRun,
        options: TrackOptions,
    ) -> Result<TrackPlant, RigPlantError> {
        options.check(&table)?;
        check_positive("bogie_yaw_stiffness", options.bogie_yaw_stiffness)?;
        let p = body_params(rig);
        check_body(&p)?;
        let (core, mech) = options.core.build(rig, p, table)?;
        let osc_rate = (2.0 * p.b * p.b * p.kx / p.iz_w)
            .max(2.0 * p.kx / p.m_w)
            .max(2.0 * p.ky / p.m_w)
            .max(2.0 * p.kz / p.m_b)
            .max(options.bogie_yaw_stiffness / p.iz_b)
            .sqrt();
        let mut plant = TrackPlant {
            mech,
            core,
            run,
            options,
            osc_rate,
            state: [0.0; NM],
            time: 0.0,
            tick: 0,
            last: Eval::default(),
            faults: PlantFaults::default(),
        };
        plant.settle();
        Ok(plant)
    }

    /// Static start: the half-bogie on its springs under the axle load, the wheelset where it is,
    /// rolling freely at the profile's initial speed.
    fn settle(&mut self) {
        let p = self.mech.p;
        let e = self.mech.lookup(self.state[YW], self.state[PSW]);
        let z_w = e.height - self.mech.h0;
        let s = &mut self.state;
        s[ZB] = z_w - (self.options.axle_load + p.m_b * G) / (2.0 * p.kz);
        s[PHB] = e.roll;
        let v = self.run.at(self.time).speed;
        s[OMW] = v / p.r0;
        let w = (p.m_w + p.m_b) * G + self.options.axle_load;
        self.mech.n_prev = [0.5 * w; 2];
        let ts = self.run.at(self.time);
        let (env, loads) = self.surroundings(&self.state, &ts);
        self.last = self.mech.eval(&self.state, &env, &loads);
    }

    /// Sets the wheelset's lateral displacement (m, positive LEFT) and yaw from the tangent (rad).
    pub fn set_wheelset(&mut self, y: f64, psi: f64) {
        if y.is_finite() && psi.is_finite() {
            self.state[YW] = y;
            self.state[PSW] = psi;
        }
    }

    /// Holds the half-bogie where it is (suspended wheelset on a fixed frame, section 4.3.2).
    pub fn clamp_half_bogie(&mut self, clamp: bool) {
        self.mech.clamp_bogie = clamp;
    }

    pub fn state(&self) -> &[f64; NM] {
        &self.state
    }

    pub fn last_eval(&self) -> &Eval {
        &self.last
    }

    pub fn faults(&self) -> PlantFaults {
        self.faults
    }

    fn surroundings(&self, s: &[f64; NM], ts: &TrackState) -> (Environment, BogieLoads) {
        let o = &self.options;
        let env = environment(ts);
        let m_c = o.axle_load / G;
        let f_c = m_c * env.acc_y;
        let down = -m_c * env.acc_z;
        let psi_ref = -o.semi_wheelbase * ts.point.curvature;
        let loads = BogieLoads {
            down_left: 0.5 * down,
            down_right: 0.5 * down,
            lateral: -o.secondary_lateral_stiffness * s[YB] - o.secondary_lateral_damping * s[YBD]
                + f_c,
            // the reference turns with the curvature: its rate -a V kappa' in a transition
            yaw: -o.bogie_yaw_stiffness * (s[PSB] - psi_ref)
                - o.bogie_yaw_damping
                    * (s[PSBD] + o.semi_wheelbase * ts.speed * ts.point.curvature_slope),
            roll: -o.carbody_height * f_c,
        };
        (env, loads)
    }

    /// Advances by `dt` (s) along the track. Allocation-free.
    pub fn step(&mut self, dt: f64) -> TrackOutput {
        if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
            self.faults.input += 1;
            return self.output();
        }
        // Track quantities at the middle of the step, held over it.
        let ts = self.run.at(self.time + 0.5 * dt);
        let s = self.state;
        let (env, loads) = self.surroundings(&s, &ts);
        let mut e0 = self.mech.eval(&s, &env, &loads);
        if self.core.refresh(
            self.tick,
            self.options.core.contact_interval,
            &mut self.mech,
            s[YW],
            s[PSW],
            &e0,
            &mut self.faults.contact,
        ) {
            e0 = self.mech.eval(&s, &env, &loads);
        }
        self.mech.n_prev = [e0.wheels[0].n, e0.wheels[1].n];
        self.mech.prepare_step();
        let n = substeps_for(dt, self.osc_rate, THETA_OSC).max(substeps_for(
            dt,
            self.mech.creep_rate(&e0, f64::INFINITY),
            THETA_CREEP,
        ));
        let x = self.mech.advance(&s, dt, n, |z| {
            let (env, loads) = self.surroundings(z, &ts);
            self.mech.eval(z, &env, &loads).rate
        });
        self.state = x;
        self.time += dt;
        self.tick += 1;
        let (env, loads) = self.surroundings(&self.state, &ts);
        self.last = self.mech.eval(&self.state, &env, &loads);
        if self.last.lift {
            self.faults.wheel_lift += 1;
        }
        self.output()
    }

    fn output(&self) -> TrackOutput {
        TrackOutput::of(
            self.time,
            &self.run.at(self.time),
            &self.last,
            self.state[YW],
            self.state[PSW],
        )
    }
}
