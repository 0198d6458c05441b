//! The rig plant: the BU300-type single-wheelset roller rig of thesis section 4.4 at a fixed step,
//! `RigPlant::step(&Commands, dt) -> Measurements`, for virtual commissioning and the batch
//! virtual tests of the correction engine (section 5.5).
//!
//! # Bodies and DOF (section 4.4.1, Figure 4.3)
//!
//! * Portal: fixed (the inertial frame, the roller frame of section 3.5.1: x rolling direction,
//!   y to the LEFT, z up).
//! * Half-bogie: vertical z_b, lateral y_b, yaw psi_b, roll phi_b, moved by the actuators
//!   against the portal: two vertical hydraulic actuators at y = +-b (pushing down), one lateral
//!   hydraulic actuator (pushing to the left), the electromechanical yaw module (a moment).
//! * Primary suspension: x, y, z springs and dampers at +-b to the axle boxes.
//! * Wheelset: longitudinal x_w, lateral y_w, yaw psi_w, spin Omega_w; height and roll follow the
//!   contact constraint from the geometry table (built once for `Surface::Roller { s0 }`).
//! * Rollers: spin about their common axis. `coupling = "rigid"`: one shaft, both at Omega_ro,
//!   `2 J Omega_ro' = T_m + s_l F_x,l + s_r F_x,r`; `"differential"` (Figure 6.1): the main motor
//!   drives the differential's input, whose torque splits equally, the secondary motor adds
//!   +T_d to the right roller and -T_d to the left (unit gear ratios, gear inertia in J):
//!   `J Omega_l' = T_m/2 - T_d + s_l F_x,l`, `J Omega_r' = T_m/2 + T_d + s_r F_x,r`. Roller
//!   speeds Omega > 0 move the roller top towards -x (the wheelset rolls forwards), (3.39); F_x,i
//!   is the tangential contact force on wheel i along x, s_i the roller radius at the contact.
//!
//! Mechanics, contact, creep law and normal loads: [`mechanics`]. Actuators: [`crate::actuator`]
//! (third-order hydraulics (4.4)-(4.5) with valve saturation and end-stops; torque sources with
//! limits, held over the step). Sensors: [`crate::sensors`] (exact unless configured).
//!
//! Actuator strokes: vertical j (sigma = +1 left, -1 right) `y_hyd = -(z_b + sigma b phi_b -
//! z_mid)`, extending downwards, mid-stroke `z_mid` where the bogie sits statically when each
//! wheel carries [`RigOptions::nominal_wheel_load`] (the rig is built around its working point);
//! lateral `y_hyd = y_b`, extending to the left. Load cells read `A P_k` plus the end-stop force.
//!
//! # Integrator and substeps
//!
//! Classical RK4 on the whole state (15 mechanical, 2 roller speeds, 3 x 3 hydraulic), `n` equal
//! substeps per step, the inputs (valve currents, drive torques) held over the step, the creep
//! law's per-newton forces and the contact core's patch frozen over the step (module doc of
//! [`mechanics`]). `n = max(n_osc, n_creep)`:
//!
//! * oscillatory modes, `|lambda| h <= 0.65` ([`THETA_OSC`]): the stiffest is the oil column of
//!   a vertical actuator with its moving mass (half the half-bogie, 1000 kg) pressing on its
//!   end-stop: `sqrt((k_h + 2 k_z + k_stop) / m)` with `k_h = 2 beta A^2 / V0 = 7.70e7 N/m`,
//!   `k_stop = 10 k_h`: 920 rad/s undamped; with the end-stop's damping the plant's fastest root
//!   is 1235 rad/s (`osc_rate`, [`Hydraulic::stiffest_rate`] over the three actuators, as the
//!   test `substeps_keep_every_mode_inside_rk4_stability` prints; the valve is 628 rad/s, the
//!   lateral actuator 745 rad/s, the primary suspension's fastest mode, wheelset yaw on
//!   2 b^2 k_x, 158 rad/s)
//!   -> 2 substeps per 1 ms (|z| = 0.62). RK4 at |z| = 0.65 on the imaginary axis loses
//!   8e-4 of amplitude per radian (|R| = 1 - z^6/144) and lags 1.5e-3 in phase (z^4/120),
//!   far inside its stability limit 2.83; that mode exists only while an end-stop is hit;
//! * creep damping (real, fast decaying modes; RK4 is stable to |z| = 2.79 on the negative
//!   axis, and decays monotonically there: R(z) > 0 on the real axis), `|lambda| h <= 2`
//!   ([`THETA_CREEP`]): `lambda = sum_i f_i / V (1/m + l^2/I_z + r0^2/I_y + s0^2/J)` with
//!   f_i = G c^2 max(C11, C22) of the current patch. Measured on the shipped rig (test
//!   `substeps_keep_every_mode_inside_rk4_stability`: eigenvalues of the plant's Jacobian at
//!   80 / 90 kN, 30 / 10 / 3 / 1.2 m/s, Hertz and EKP): this estimate is 2.0-2.1x the fastest
//!   real decay rate (2877 against 1383 1/s at 30 m/s, 72029 against 39521 1/s at 1.2 m/s), so
//!   the modes themselves see |z| <= 1.0; every decaying mode is inside RK4's stability region
//!   with the chosen h and with 1.3 h. Substeps: 2 at 30 m/s, 5 at 10 m/s, 15 at 3 m/s, 37-38 at
//!   1.2 m/s (capped at [`MAX_SUBSTEPS`]; below 0.5 m/s there is no creep). Against the twice
//!   finer criteria used before (0.5 and 1: 3 substeps at 30 m/s, 9 at 10 m/s) the contact
//!   forces differ by at most 20 N (0.05 % of mu N), the wheelset by 33 nm and 46 nrad over
//!   0.3 s from an offset start (test `substeps_agree_with_the_finer_criteria`).
//! * The contact constraint itself adds no stiff mode: the wheelset's height and roll are
//!   algebraic (table), the normal loads come from the balance, not from a contact spring.
//!
//! Deterministic (fixed arithmetic, substep counts from the state by a fixed formula, seeded
//! noise) and allocation-free in `step` (buffers are allocated in `new`).

pub mod mechanics;

use crate::actuator::{ActuatorError, Electromechanical, Hydraulic, HydraulicState};
use crate::contact::Surface;
use crate::geometry::{GeometryError, GeometryTable};
use crate::plant::{Commands, Measurements};
use crate::sensors::{SensorModels, Sensors};
use crate::track::G;
pub use mechanics::CoreOptions;
use mechanics::{
    BodyParams, BogieLoads, ContactCore, Environment, Eval, Mechanics, NM, OMW, PHB, PHBD, PSB,
    PSBD, PSW, XW, YB, YBD, YW, ZB, ZBD,
};
use rig_config::LoadedRig;
use rig_config::rig::RollerCoupling;
use thiserror::Error;

/// Largest |lambda h| of an oscillatory mode per substep.
pub const THETA_OSC: f64 = 0.65;
/// Largest |lambda h| of the creep-damping modes per substep.
pub const THETA_CREEP: f64 = 2.0;
/// Most substeps per step.
pub const MAX_SUBSTEPS: u32 = 256;

/// Full state length: mechanics, two roller speeds, three hydraulic actuators.
pub const NS: usize = NM + 2 + 9;
/// Index of the left and right roller speed.
pub const ROL: usize = NM;
pub const ROR: usize = NM + 1;
/// First index of the hydraulic states (vertical left, vertical right, lateral).
pub const HYD: usize = NM + 2;

/// Why a rig plant cannot be built.
#[derive(Debug, Error)]
pub enum RigPlantError {
    #[error("rig file: {0}")]
    Setup(#[from] rig_config::Diagnostics),
    #[error("geometry table: {0}")]
    Geometry(#[from] GeometryError),
    #[error("actuator: {0}")]
    Actuator(#[from] ActuatorError),
    #[error("{name} = {value} is invalid: {expected}")]
    Parameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error(
        "contact discretisation {0:?} allocates (the EKP's elastic refinement) and is not for a \
         plant's tick: use RealTime or Full"
    )]
    Discretisation(crate::contact::normal::Discretisation),
}

/// Plant options not in the rig file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigOptions {
    /// The contact core's options and schedule (as the track plant's).
    pub core: CoreOptions,
    /// Include the de-crowning moment (4.3) (from the tilt of the normals by beta).
    pub decrowning: bool,
    /// Wheel load at which the vertical actuators are at mid-stroke, N.
    pub nominal_wheel_load: f64,
    /// Sensor models and the noise seed.
    pub sensors: SensorModels,
    pub seed: u64,
}

impl Default for RigOptions {
    fn default() -> Self {
        RigOptions {
            core: CoreOptions::default(),
            decrowning: true,
            nominal_wheel_load: 110.0e3,
            sensors: SensorModels::exact(),
            seed: 0,
        }
    }
}

/// Things that went wrong inside `step` (the step itself never fails).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlantFaults {
    /// Contact-core evaluations that failed (the previous creep law was kept).
    pub contact: u64,
    /// Steps with a wheel load that came out negative (set to 0; lift-off is not modelled).
    pub wheel_lift: u64,
    /// Commands that were not finite (replaced by 0) or a step that was not positive and finite
    /// (nothing integrated).
    pub input: u64,
}

/// Loads, builds the geometry table and materials from a rig file.
pub(crate) fn body_params(rig: &LoadedRig) -> BodyParams {
    let c = &rig.config;
    let setup = crate::setup::profile_setup(rig);
    BodyParams {
        m_w: c.wheelset.mass_kg,
        ix_w: c.wheelset.roll_inertia_kg_m2,
        iy_w: c.wheelset.spin_inertia_kg_m2,
        iz_w: c.wheelset.yaw_inertia_kg_m2,
        m_b: c.half_bogie.mass_kg,
        ix_b: c.half_bogie.roll_inertia_kg_m2,
        iz_b: c.half_bogie.yaw_inertia_kg_m2,
        kx: c.primary_suspension.kx_n_per_m,
        ky: c.primary_suspension.ky_n_per_m,
        kz: c.primary_suspension.kz_n_per_m,
        cx: c.primary_suspension.cx_n_s_per_m,
        cy: c.primary_suspension.cy_n_s_per_m,
        cz: c.primary_suspension.cz_n_s_per_m,
        b: c.primary_suspension.half_gauge_b_m,
        r0: c.geometry.wheel_radius_m,
        b_tape: setup.tape_circle_half_distance(),
    }
}

pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<f64, RigPlantError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(RigPlantError::Parameter {
            name,
            value,
            expected: "finite and > 0",
        })
    }
}

pub(crate) fn check_body(p: &BodyParams) -> Result<(), RigPlantError> {
    for (name, v) in [
        ("wheelset.mass_kg", p.m_w),
        ("wheelset.roll_inertia_kg_m2", p.ix_w),
        ("wheelset.spin_inertia_kg_m2", p.iy_w),
        ("wheelset.yaw_inertia_kg_m2", p.iz_w),
        ("half_bogie.mass_kg", p.m_b),
        ("half_bogie.roll_inertia_kg_m2", p.ix_b),
        ("half_bogie.yaw_inertia_kg_m2", p.iz_b),
        ("primary_suspension.kx_n_per_m", p.kx),
        ("primary_suspension.ky_n_per_m", p.ky),
        ("primary_suspension.kz_n_per_m", p.kz),
        ("primary_suspension.half_gauge_b_m", p.b),
        ("geometry.wheel_radius_m", p.r0),
    ] {
        check_positive(name, v)?;
    }
    for (name, v) in [
        ("primary_suspension.cx_n_s_per_m", p.cx),
        ("primary_suspension.cy_n_s_per_m", p.cy),
        ("primary_suspension.cz_n_s_per_m", p.cz),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(RigPlantError::Parameter {
                name,
                value: v,
                expected: "finite and >= 0",
            });
        }
    }
    Ok(())
}

/// `ceil(dt rate / theta)` clamped to 1..=MAX_SUBSTEPS.
pub(crate) fn substeps_for(dt: f64, rate: f64, theta: f64) -> u32 {
    let n = (dt * rate / theta).ceil();
    if n.is_finite() && n >= 1.0 {
        (n as u32).min(MAX_SUBSTEPS)
    } else {
        1
    }
}

/// The roller rig plant (module doc).
#[derive(Clone)]
pub struct RigPlant {
    mech: Mechanics,
    core: ContactCore,
    vertical: [Hydraulic; 2],
    lateral: Hydraulic,
    yaw: Electromechanical,
    traction: Electromechanical,
    differential: Electromechanical,
    coupling: RollerCoupling,
    /// Spin inertia of one roller, kg m^2.
    j_roller: f64,
    s0: f64,
    z_mid: f64,
    osc_rate: f64,
    /// Substep criteria ([`THETA_OSC`], [`THETA_CREEP`]; other values only in tests).
    theta: (f64, f64),
    options: RigOptions,
    sensors: Sensors,
    state: [f64; NS],
    time: f64,
    tick: u64,
    last: Eval,
    /// `last` was evaluated at `state` with the current creep laws and `n_prev` (by `refresh`
    /// or at the end of `step`): the next step's start needs no new evaluation.
    last_fresh: bool,
    last_measurements: Measurements,
    faults: PlantFaults,
}

/// Inputs held over one step.
#[derive(Clone, Copy)]
struct Held {
    currents: [f64; 3],
    yaw: f64,
    main: f64,
    diff: f64,
}

impl RigPlant {
    /// The plant of the rig file with default options (geometry table on the default grid).
    pub fn new(rig: &LoadedRig) -> Result<RigPlant, RigPlantError> {
        Self::with_options(rig, RigOptions::default())
    }

    /// The plant with `options`; builds the geometry table (a few seconds).
    pub fn with_options(rig: &LoadedRig, options: RigOptions) -> Result<RigPlant, RigPlantError> {
        let geometry = crate::setup::contact_geometry(rig)?;
        let s0 = check_positive(
            "geometry.roller_radius_m",
            rig.config.geometry.roller_radius_m,
        )?;
        let table =
            GeometryTable::build(&geometry, Surface::Roller { radius: s0 }, options.core.grid)?;
        Self::with_table(rig, table, options)
    }

    /// The plant on an already built table (it must be for `Surface::Roller { s0 }`).
    pub fn with_table(
        rig: &LoadedRig,
        table: GeometryTable,
        options: RigOptions,
    ) -> Result<RigPlant, RigPlantError> {
        let c = &rig.config;
        let s0 = check_positive("geometry.roller_radius_m", c.geometry.roller_radius_m)?;
        if table.surface() != (Surface::Roller { radius: s0 }) {
            return Err(RigPlantError::Parameter {
                name: "geometry table roller radius",
                value: table.surface().nominal_radius(),
                expected: "the rig file's geometry.roller_radius_m",
            });
        }
        check_positive("nominal_wheel_load", options.nominal_wheel_load)?;
        let p = body_params(rig);
        check_body(&p)?;
        let j_roller = check_positive("rollers.spin_inertia_kg_m2", c.rollers.spin_inertia_kg_m2)?;
        let (core, mut mech) = options.core.build(rig, p, table)?;
        mech.decrowning = options.decrowning;
        let a = &c.actuators;
        let vertical = [
            Hydraulic::from_config(&a.vertical_left, 0.5 * p.m_b)?,
            Hydraulic::from_config(&a.vertical_right, 0.5 * p.m_b)?,
        ];
        let lateral = Hydraulic::from_config(&a.lateral, p.m_b)?;
        let osc_rate = vertical[0]
            .stiffest_rate(2.0 * p.kz)
            .max(vertical[1].stiffest_rate(2.0 * p.kz))
            .max(lateral.stiffest_rate(2.0 * p.ky));
        // Mid-stroke: the bogie's static position with the nominal load on each wheel.
        let z_mid = -(2.0 * options.nominal_wheel_load - p.m_w * G) / (2.0 * p.kz);
        let mut plant = RigPlant {
            mech,
            core,
            vertical,
            lateral,
            yaw: Electromechanical::from_config(&a.yaw)?,
            traction: Electromechanical::from_config(&a.traction)?,
            differential: Electromechanical::from_config(&a.differential)?,
            coupling: c.rollers.coupling,
            j_roller,
            s0,
            z_mid,
            osc_rate,
            theta: (THETA_OSC, THETA_CREEP),
            options,
            sensors: Sensors::new(&options.sensors, options.seed),
            state: [0.0; NS],
            time: 0.0,
            tick: 0,
            last: Eval::default(),
            last_fresh: false,
            last_measurements: Measurements::default(),
            faults: PlantFaults::default(),
        };
        plant.preload(0.0, 0.0);
        Ok(plant)
    }

    /// Puts the rig at rest in static equilibrium with the vertical actuators pushing down with
    /// `down_left`, `down_right` (N) and no lateral force, the wheelset where it is: bogie height
    /// and roll from the springs, the actuator pressures `F / A` and their spools where the
    /// valve flow makes up the leakage (`x = K_ce P / K_q`). Velocities and roller speeds are
    /// zeroed; time and faults are kept.
    pub fn preload(&mut self, down_left: f64, down_right: f64) {
        let p = self.mech.p;
        let s = &mut self.state;
        for v in s.iter_mut().skip(ZBD).take(4) {
            *v = 0.0;
        }
        let e = self.mech.lookup(s[YW], s[PSW]);
        let z_w = e.height - self.mech.h0;
        s[ZB] = z_w - (down_left + down_right + p.m_b * G) / (2.0 * p.kz);
        s[PHB] = e.roll - (down_left - down_right) / (2.0 * p.b * p.kz);
        s[YB] = s[YW];
        s[PSB] = s[PSW];
        s[XW] = 0.0;
        s[mechanics::XWD..=OMW].fill(0.0);
        s[ROL] = 0.0;
        s[ROR] = 0.0;
        for (j, f) in [down_left, down_right, 0.0].into_iter().enumerate() {
            let act = if j < 2 {
                &self.vertical[j]
            } else {
                &self.lateral
            };
            let hp = act.params();
            let pr = f / hp.area;
            let st = HydraulicState {
                x: hp.k_ce() * pr / hp.k_q,
                x_dot: 0.0,
                p: pr,
            };
            s[HYD + 3 * j] = st.x;
            s[HYD + 3 * j + 1] = st.x_dot;
            s[HYD + 3 * j + 2] = st.p;
        }
        let w = (p.m_w + p.m_b) * G + down_left + down_right;
        self.mech.n_prev = [0.5 * w; 2];
        self.refresh();
    }

    /// Sets the rolling speed: rollers at V / s0, the wheelset at V / r0 (free rolling).
    pub fn set_speed(&mut self, v: f64) {
        if v.is_finite() {
            self.state[ROL] = v / self.s0;
            self.state[ROR] = v / self.s0;
            self.state[OMW] = v / self.mech.p.r0;
            self.refresh();
        }
    }

    /// Sets the wheelset's lateral displacement (thesis frame, positive to the LEFT, m) and yaw
    /// (rad), keeping everything else.
    pub fn set_wheelset(&mut self, y: f64, psi: f64) {
        if y.is_finite() && psi.is_finite() {
            self.state[YW] = y;
            self.state[PSW] = psi;
            self.refresh();
        }
    }

    /// Holds the half-bogie where it is (its DOF are not integrated) or releases it.
    pub fn clamp_half_bogie(&mut self, clamp: bool) {
        self.mech.clamp_bogie = clamp;
        if clamp {
            for v in self.state.iter_mut().skip(ZBD).take(4) {
                *v = 0.0;
            }
        }
        self.refresh();
    }

    /// Switches the de-crowning moment (4.3) on or off.
    pub fn set_decrowning(&mut self, on: bool) {
        self.mech.decrowning = on;
        self.refresh();
    }

    pub fn state(&self) -> &[f64; NS] {
        &self.state
    }

    /// The last evaluation of the mechanics (contact forces, normal loads, creepages).
    pub fn last_eval(&self) -> &Eval {
        &self.last
    }

    pub fn faults(&self) -> PlantFaults {
        self.faults
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn mechanics(&self) -> &Mechanics {
        &self.mech
    }

    /// Mid-stroke bogie height z_mid, m.
    pub fn mid_stroke_height(&self) -> f64 {
        self.z_mid
    }

    fn refresh(&mut self) {
        let held = Held {
            currents: [0.0; 3],
            yaw: 0.0,
            main: 0.0,
            diff: 0.0,
        };
        let (_, e) = self.rhs(&self.state, &held);
        self.last = e;
        self.last_fresh = true;
        self.last_measurements = self.measure(&e);
    }

    /// Strokes and velocities of the three hydraulic actuators.
    #[inline]
    fn strokes(&self, s: &[f64; NS]) -> [(f64, f64); 3] {
        let b = self.mech.p.b;
        [
            (-(s[ZB] + b * s[PHB] - self.z_mid), -(s[ZBD] + b * s[PHBD])),
            (-(s[ZB] - b * s[PHB] - self.z_mid), -(s[ZBD] - b * s[PHBD])),
            (s[YB], s[YBD]),
        ]
    }

    #[inline]
    fn actuator(&self, j: usize) -> &Hydraulic {
        if j < 2 {
            &self.vertical[j]
        } else {
            &self.lateral
        }
    }

    #[inline]
    fn hyd_state(s: &[f64; NS], j: usize) -> HydraulicState {
        HydraulicState {
            x: s[HYD + 3 * j],
            x_dot: s[HYD + 3 * j + 1],
            p: s[HYD + 3 * j + 2],
        }
    }

    /// Right-hand side of the whole plant.
    fn rhs(&self, s: &[f64; NS], held: &Held) -> ([f64; NS], Eval) {
        self.rhs_inline(s, held)
    }

    /// The rates of [`RigPlant::rhs`] only (the integrator's stages; the same arithmetic).
    fn rates(&self, s: &[f64; NS], held: &Held) -> [f64; NS] {
        self.rhs_inline(s, held).0
    }

    #[inline(always)]
    fn rhs_inline(&self, s: &[f64; NS], held: &Held) -> ([f64; NS], Eval) {
        let strokes = self.strokes(s);
        let mut force = [0.0; 3];
        for (j, f) in force.iter_mut().enumerate() {
            let act = self.actuator(j);
            let (y, yd) = strokes[j];
            *f = act.force_of(&Self::hyd_state(s, j)) + act.end_stop_force(y, yd);
        }
        let loads = BogieLoads {
            down_left: force[0],
            down_right: force[1],
            lateral: force[2],
            yaw: held.yaw,
            roll: 0.0,
        };
        let env = Environment {
            v_left: s[ROL] * self.s0,
            v_right: s[ROR] * self.s0,
            frame_yaw_rate: 0.0,
            frame_yaw_acc: 0.0,
            acc_y: 0.0,
            acc_z: -G,
        };
        let mut ms = [0.0; NM];
        ms.copy_from_slice(&s[..NM]);
        let e = self.mech.eval_inline(&ms, &env, &loads);
        let mut out = [0.0; NS];
        out[..NM].copy_from_slice(&e.rate);
        // Each point's tangential force at the roller radius of that point.
        let torque = |i: usize| e.wheels[i].roller_moment;
        match self.coupling {
            RollerCoupling::Rigid => {
                let a = (held.main + torque(0) + torque(1)) / (2.0 * self.j_roller);
                out[ROL] = a;
                out[ROR] = a;
            }
            RollerCoupling::Differential => {
                out[ROL] = (0.5 * held.main - held.diff + torque(0)) / self.j_roller;
                out[ROR] = (0.5 * held.main + held.diff + torque(1)) / self.j_roller;
            }
        }
        for (j, &(_, yd)) in strokes.iter().enumerate() {
            let act = self.actuator(j);
            let r = act.rate(&Self::hyd_state(s, j), held.currents[j], yd);
            out[HYD + 3 * j] = r.x;
            out[HYD + 3 * j + 1] = r.x_dot;
            out[HYD + 3 * j + 2] = r.p;
        }
        (out, e)
    }

    /// Advances the plant by `dt` (s) with the commands held; returns what the sensors read at
    /// the end of the step. Allocation-free; never fails (see [`PlantFaults`]).
    pub fn step(&mut self, cmd: &Commands, dt: f64) -> Measurements {
        if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
            self.faults.input += 1;
            return self.last_measurements;
        }
        let mut clean = |v: f64| {
            if v.is_finite() {
                v
            } else {
                self.faults.input += 1;
                0.0
            }
        };
        let currents = [
            clean(cmd.vertical_left_current),
            clean(cmd.vertical_right_current),
            clean(cmd.lateral_current),
        ];
        let (yaw_c, main_c, diff_c) = (
            clean(cmd.yaw_torque),
            clean(cmd.traction_torque),
            clean(cmd.differential_torque),
        );
        let s = self.state;
        let iz_b = self.mech.p.iz_b;
        let yaw = self.yaw.torque(yaw_c, s[PSBD], iz_b, dt).unwrap_or(0.0);
        let (main, diff) = match self.coupling {
            RollerCoupling::Rigid => (
                self.traction
                    .torque(main_c, s[ROL], 2.0 * self.j_roller, dt)
                    .unwrap_or(0.0),
                0.0,
            ),
            RollerCoupling::Differential => (
                self.traction
                    .torque(main_c, 0.5 * (s[ROL] + s[ROR]), 2.0 * self.j_roller, dt)
                    .unwrap_or(0.0),
                self.differential
                    .torque(diff_c, 0.5 * (s[ROR] - s[ROL]), self.j_roller, dt)
                    .unwrap_or(0.0),
            ),
        };
        let held = Held {
            currents,
            yaw,
            main,
            diff,
        };
        // Contact core at the step's start. The wheels, loads and geometry of an evaluation do
        // not depend on the held inputs (they act on the bogie, rollers and oil only), so the
        // last evaluation serves when it was made at this state with these laws.
        let mut e0 = if self.last_fresh {
            self.last
        } else {
            self.rhs(&s, &held).1
        };
        if self.core.refresh(
            self.tick,
            self.options.core.contact_interval,
            &mut self.mech,
            s[YW],
            s[PSW],
            &e0,
            &mut self.faults.contact,
        ) {
            e0 = self.rhs(&s, &held).1;
        }
        self.mech.n_prev = [e0.wheels[0].n, e0.wheels[1].n];
        self.mech.prepare_step();
        let n = substeps_for(dt, self.osc_rate, self.theta.0).max(substeps_for(
            dt,
            self.mech.creep_rate(&e0, self.j_roller),
            self.theta.1,
        ));
        let x = self.mech.advance(&s, dt, n, |z| self.rates(z, &held));
        self.state = x;
        self.time += dt;
        self.tick += 1;
        let (_, e) = self.rhs(&self.state, &held);
        if e.lift {
            self.faults.wheel_lift += 1;
        }
        self.last = e;
        self.last_fresh = true;
        let truth = self.measure(&e);
        self.last_measurements = self.sensors.read(&truth);
        self.last_measurements
    }

    fn measure(&self, e: &Eval) -> Measurements {
        let s = &self.state;
        let strokes = self.strokes(s);
        let mut force = [0.0; 3];
        for (j, f) in force.iter_mut().enumerate() {
            let act = self.actuator(j);
            let (y, yd) = strokes[j];
            *f = act.force_of(&Self::hyd_state(s, j)) + act.end_stop_force(y, yd);
        }
        Measurements {
            time: self.time,
            vertical_left_force: force[0],
            vertical_right_force: force[1],
            lateral_force: force[2],
            vertical_left_stroke: strokes[0].0,
            vertical_right_stroke: strokes[1].0,
            lateral_stroke: strokes[2].0,
            yaw: s[PSB],
            roller_left_speed: s[ROL],
            roller_right_speed: s[ROR],
            speed: 0.5 * (s[ROL] + s[ROR]) * self.s0,
            speed_difference: (s[ROR] - s[ROL]) * self.s0,
            wheelset_speed: s[OMW],
            wheelset_lateral: -s[YW],
            wheelset_yaw: s[PSW],
            contact: e.contact_forces(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::NormalModel;
    use crate::geometry::TableGrid;

    /// RK4's amplification factor R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24.
    fn rk4_gain(re: f64, im: f64) -> f64 {
        let z = nalgebra::Complex::new(re, im);
        let r = nalgebra::Complex::new(1.0, 0.0)
            + z
            + z * z / 2.0
            + z * z * z / 6.0
            + z * z * z * z / 24.0;
        r.norm()
    }

    /// The EKP contact core of the two-point plant carries every candidate's share of the
    /// wheel load through the flange root and the flange, with yaw: no evaluation fails
    /// (`faults.contact`), and second points do carry load there. Each candidate solves its normal problem on its own ground
    /// (`geometry::keep_to_region`); on the full window the tread candidate near the flange
    /// also saw the lower flange region and no approach carried its share.
    #[test]
    fn ekp_two_point_core_carries_the_candidates_through_the_flange() {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("rig");
        let options = RigOptions {
            core: CoreOptions {
                contact_interval: 1,
                ..coarse_options(NormalModel::Ekp).core
            },
            ..coarse_options(NormalModel::Ekp)
        };
        let base = RigPlant::with_options(&rig, options).expect("plant");
        assert!(base.mech.two_point);
        let cmd = Commands::default();
        let (mut evaluations, mut shared) = (0, 0);
        for (down_left, down_right) in [(40.0e3, 120.0e3), (120.0e3, 40.0e3)] {
            for i in 0..=60 {
                // both flanges: 4.0..7.0 mm towards either rail, every 0.1 mm
                let y = if i <= 30 { 1.0 } else { -1.0 } * (4.0e-3 + 1.0e-4 * (i % 31) as f64);
                for psi in [-0.04, -0.015, 0.0, 0.02, 0.04] {
                    let mut p = base.clone();
                    p.preload(down_left, down_right);
                    p.set_speed(10.0);
                    p.set_wheelset(y, psi);
                    p.step(&cmd, 1e-3);
                    evaluations += 1;
                    for w in &p.last.wheels {
                        if w.point_n.iter().filter(|n| **n > 1.0e3).count() >= 2 {
                            shared += 1;
                        }
                    }
                    assert_eq!(
                        p.faults().contact,
                        0,
                        "y {:.1} mm, psi {:.0} mrad, loads {down_left} / {down_right} N",
                        y * 1e3,
                        psi * 1e3
                    );
                }
            }
        }
        assert_eq!(evaluations, 2 * 61 * 5);
        // wheels with two points over 1 kN each
        assert!(shared > 100, "{shared} of {evaluations}");
    }

    /// The substeps against the stiffest modes, measured: the Jacobian of the whole plant's
    /// right-hand side (26 states, the creep laws frozen as inside a step) by central
    /// differences on the shipped rig (80 / 90 kN, wheelset 2 mm / 2 mrad off, bogie free) at
    /// 30, 10, 3 and 1.2 m/s; its eigenvalues scaled by the substep h the plant chooses there
    /// must all lie inside RK4's stability region, with the step 1.3x longer still stable
    /// (margin for states away from these); and the creep-rate estimate must bound the fastest
    /// real decay rate it stands for.
    #[test]
    fn substeps_keep_every_mode_inside_rk4_stability() {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("rig");
        for model in [NormalModel::Hertz, NormalModel::Ekp] {
            let mut p = RigPlant::with_options(&rig, coarse_options(model)).expect("plant");
            for v in [30.0, 10.0, 3.0, 1.2] {
                p.preload(80.0e3, 90.0e3);
                p.set_speed(v);
                p.set_wheelset(2.0e-3, 2.0e-3);
                let cmd = Commands::default();
                for _ in 0..20 {
                    p.step(&cmd, 1e-3);
                }
                let held = Held {
                    currents: [0.0; 3],
                    yaw: 0.0,
                    main: 0.0,
                    diff: 0.0,
                };
                // The step's own preparation: laws at the start, n_prev from its evaluation.
                let s = p.state;
                let e0 = p.rhs(&s, &held).1;
                p.mech.n_prev = [e0.wheels[0].n, e0.wheels[1].n];
                let creep = p.mech.creep_rate(&e0, p.j_roller);
                let n = substeps_for(1e-3, p.osc_rate, p.theta.0)
                    .max(substeps_for(1e-3, creep, p.theta.1));
                let h = 1e-3 / f64::from(n);
                let mut jac = nalgebra::DMatrix::<f64>::zeros(NS, NS);
                for k in 0..NS {
                    let eps = 1e-7 * (s[k].abs() + 1e-3);
                    let (mut xp, mut xm) = (s, s);
                    xp[k] += eps;
                    xm[k] -= eps;
                    let (fp, fm) = (p.rhs(&xp, &held).0, p.rhs(&xm, &held).0);
                    for i in 0..NS {
                        jac[(i, k)] = (fp[i] - fm[i]) / (2.0 * eps);
                    }
                }
                let eig = jac.complex_eigenvalues();
                let (mut worst, mut worst_margin, mut fastest_real) = (0.0f64, 0.0f64, 0.0f64);
                let mut growing = 0;
                for l in eig.iter() {
                    if l.re > 0.0 {
                        // physically growing (the de-crowning yaw, hunting): not a stability
                        // question of the integrator
                        growing += 1;
                        continue;
                    }
                    worst = worst.max(rk4_gain(l.re * h, l.im * h));
                    worst_margin = worst_margin.max(rk4_gain(1.3 * l.re * h, 1.3 * l.im * h));
                    if l.im.abs() < 0.1 * l.re.abs() {
                        fastest_real = fastest_real.max(-l.re);
                    }
                }
                let rho = eig.iter().map(|l| l.norm()).fold(0.0, f64::max);
                eprintln!(
                    "{model:?} {v} m/s: {n} substeps (osc {:.0}, creep estimate {creep:.0} 1/s); \
                     spectral radius {rho:.0} 1/s, fastest real decay {fastest_real:.0} 1/s; \
                     decaying modes max |R(lambda h)| {worst:.4}, at 1.3 h {worst_margin:.4}; \
                     {growing} growing",
                    p.osc_rate
                );
                assert!(worst <= 1.0 + 1e-9, "{model:?} {v} m/s: |R| = {worst}");
                assert!(
                    worst_margin <= 1.0 + 1e-9,
                    "{model:?} {v} m/s: 1.3 h: {worst_margin}"
                );
                assert!(
                    fastest_real <= creep.max(p.osc_rate),
                    "{model:?} {v} m/s: decay {fastest_real} above the estimate {creep}"
                );
            }
        }
    }

    /// The benchmarks' coarse table grid (+-8 mm in 33, +-40 mrad in 9): a step's cost does not
    /// depend on the grid, and the table builds fast.
    /// The default options with normal model `model` on [`coarse_grid`].
    fn coarse_options(model: NormalModel) -> RigOptions {
        RigOptions {
            core: CoreOptions {
                normal_model: Some(model),
                grid: coarse_grid(),
                ..CoreOptions::default()
            },
            ..RigOptions::default()
        }
    }

    fn coarse_grid() -> TableGrid {
        TableGrid {
            y_min: -0.008,
            y_max: 0.008,
            ny: 33,
            psi_min: -0.04,
            psi_max: 0.04,
            npsi: 9,
        }
    }

    /// The offset start of the comparison tests: 80 / 90 kN, wheelset 2 mm / 2 mrad off, at
    /// `v` m/s; and its commands (lateral valve 1 mA, yaw torque 500 N m).
    fn offset_start(base: &RigPlant, v: f64) -> (RigPlant, Commands) {
        let mut p = base.clone();
        p.preload(80.0e3, 90.0e3);
        p.set_speed(v);
        p.set_wheelset(2.0e-3, 2.0e-3);
        let cmd = Commands {
            lateral_current: 1.0e-3,
            yaw_torque: 500.0,
            ..Commands::default()
        };
        (p, cmd)
    }

    /// Largest differences of two plants stepped `steps` times by `cmd` at 1 ms: the six
    /// contact forces (N), wheelset lateral displacement (m) and yaw (rad), the actuator forces
    /// (N).
    fn max_differences(
        a: &mut RigPlant,
        b: &mut RigPlant,
        cmd: &Commands,
        steps: usize,
    ) -> [f64; 4] {
        let mut err = [0.0f64; 4];
        for _ in 0..steps {
            let (ma, mb) = (a.step(cmd, 1e-3), b.step(cmd, 1e-3));
            let (ca, cb) = (ma.contact, mb.contact);
            for (x, y) in [
                (ca.vertical_left, cb.vertical_left),
                (ca.vertical_right, cb.vertical_right),
                (ca.lateral_left, cb.lateral_left),
                (ca.lateral_right, cb.lateral_right),
                (ca.longitudinal_left, cb.longitudinal_left),
                (ca.longitudinal_right, cb.longitudinal_right),
            ] {
                err[0] = err[0].max((x - y).abs());
            }
            err[1] = err[1].max((ma.wheelset_lateral - mb.wheelset_lateral).abs());
            err[2] = err[2].max((ma.wheelset_yaw - mb.wheelset_yaw).abs());
            for (x, y) in [
                (ma.vertical_left_force, mb.vertical_left_force),
                (ma.vertical_right_force, mb.vertical_right_force),
                (ma.lateral_force, mb.lateral_force),
            ] {
                err[3] = err[3].max((x - y).abs());
            }
        }
        err
    }

    /// The substep criteria against the earlier, finer ones (THETA_OSC 0.5, THETA_CREEP 1:
    /// 3 substeps per 1 ms at 30 m/s where these take 2; 9 against 5 at 10 m/s): the same
    /// 0.3 s from the offset start (80 / 90 kN, wheelset 2 mm / 2 mrad off, lateral and yaw
    /// commands, contact core every 10 steps), Hertz and EKP at 30 and 10 m/s. Compared every
    /// step: the six contact forces, wheelset lateral displacement and yaw, actuator forces.
    /// Measured: 20 N (EKP, 30 m/s), 33 nm, 46 nrad, 2.3 N. Bounds: 0.2 % of mu N (85 N),
    /// 0.15 um, 0.2 urad, 1e-4 of 85 kN (8.5 N).
    #[test]
    fn substeps_agree_with_the_finer_criteria() {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("rig");
        for model in [NormalModel::Hertz, NormalModel::Ekp] {
            let base = RigPlant::with_options(&rig, coarse_options(model)).expect("plant");
            for v in [30.0, 10.0] {
                let (mut a, cmd) = offset_start(&base, v);
                let mut b = a.clone();
                b.theta = (0.5, 1.0);
                let err = max_differences(&mut a, &mut b, &cmd, 300);
                eprintln!(
                    "{model:?} {v} m/s: contact forces {:.1} N, lateral {:.2e} m, yaw {:.2e} rad, \
                     actuator forces {:.1} N",
                    err[0], err[1], err[2], err[3]
                );
                let mu_n = 0.5 * 85.0e3;
                assert!(
                    err[0] < 2e-3 * mu_n,
                    "{model:?} {v}: contact forces {}",
                    err[0]
                );
                assert!(err[1] < 0.15e-6, "{model:?} {v}: lateral {}", err[1]);
                assert!(err[2] < 0.2e-6, "{model:?} {v}: yaw {}", err[2]);
                assert!(
                    err[3] < 1e-4 * 85.0e3,
                    "{model:?} {v}: actuators {}",
                    err[3]
                );
            }
        }
    }

    /// The warm start of the contact core's search for the approach (`warm_start`, default on)
    /// against the cold search, evaluation by evaluation along a plant run: the EKP plant with
    /// the warm start over 0.3 s from the offset start of
    /// `substeps_agree_with_the_finer_criteria` (same commands), at 30 and 10 m/s; after every
    /// step the contact core is evaluated once more on the step's end, warm (from the plant's
    /// laws) and cold, for every point that carries load.
    ///
    /// Every law has its approach (`delta_ref`). Where the two searches find the same root
    /// (approach within 2e-3) they agree to the force tolerance 1e-3: patch size c_ref within
    /// 2e-3, the FASTSIM correction of the creep forces within 2e-3 of mu N (measured 6.3e-4
    /// and 3.2e-4). Where they do not, the EKP's force has two roots there (its width case
    /// switches): the cold search takes the smallest at each state, and went back and forth
    /// between them from one millisecond to the next at 30 m/s near t = 0.17 s (approach
    /// 1.090e-4, 0.999e-4, ..., 1.083e-4 m on the right wheel, c_ref 5.48-5.59 mm), where the
    /// warm start stayed on one (1.064e-4 m). Measured: 15 of 1200 point evaluations on another
    /// root (bound: 15), up to 18 % apart in approach and 3.3 % in c_ref.
    ///
    /// (Two plants, one warm and one cold, part by more: over 0.3 s 15.6 um lateral and 390 N
    /// of contact force at 30 m/s, from those evaluations and from force differences of about
    /// 1e-4 of the creep forces per evaluation elsewhere.)
    #[test]
    fn warm_start_agrees_with_the_cold_search_and_keeps_its_root() {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("rig");
        let base = RigPlant::with_options(&rig, coarse_options(NormalModel::Ekp)).expect("plant");
        assert!(base.core.warm_start, "on by default");
        let mu_n = base.core.mu * 85.0e3;
        let mut worst = [0.0f64; 3];
        let (mut points, mut other_roots) = (0usize, 0usize);
        let rel = |x: f64, y: f64| (x / y - 1.0).abs();
        for v in [30.0, 10.0] {
            let (mut a, cmd) = offset_start(&base, v);
            for _ in 0..300 {
                a.step(&cmd, 1e-3);
                let (e, y, psi) = (a.last, a.state[YW], a.state[PSW]);
                let (mut warm, mut cold) = (a.clone(), a.clone());
                cold.core.warm_start = false;
                for p in [&mut warm, &mut cold] {
                    p.core.update(&mut p.mech, y, psi, &e).expect("core");
                }
                for i in 0..2 {
                    for k in 0..crate::geometry::NCAND {
                        let n = e.wheels[i].point_n[k];
                        if n.is_nan() || n <= 1.0 || (k > 0 && !a.mech.two_point) {
                            continue;
                        }
                        let (lw, lc) = (warm.mech.law(i, k), cold.mech.law(i, k));
                        assert!(lw.delta_ref > 0.0 && lc.delta_ref > 0.0, "{lw:?}");
                        points += 1;
                        if rel(lw.delta_ref, lc.delta_ref) > 2e-3 {
                            other_roots += 1;
                            continue;
                        }
                        let dc = (0..3)
                            .map(|j| (lw.correction[j] - lc.correction[j]).abs() * n)
                            .fold(0.0, f64::max);
                        for (w, d) in worst.iter_mut().zip([
                            rel(lw.delta_ref, lc.delta_ref),
                            rel(lw.c_ref, lc.c_ref),
                            dc / mu_n,
                        ]) {
                            *w = w.max(d);
                        }
                    }
                }
            }
        }
        eprintln!(
            "warm start: {points} point evaluations, {other_roots} on another root; same root: \
             approach {:.1e}, c_ref {:.1e}, correction {:.1e} of mu N",
            worst[0], worst[1], worst[2]
        );
        assert!(points > 600, "{points}");
        assert!(worst[1] < 2e-3 && worst[2] < 2e-3, "{worst:?}");
        assert!(other_roots <= 15, "{other_roots} on another root");
    }

    /// `exact_sections` (sections by `sections_at` at every evaluation) and the sections table
    /// agree where the table is exact, at its nodes: the same creep laws from the first contact
    /// evaluation, Hertz and EKP, wheelset on a node (2 mm, 0 and -10 mrad) at 30 m/s; and they
    /// differ off the nodes (the table blends).
    #[test]
    fn exact_sections_match_the_table_at_its_nodes() {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("rig");
        for model in [NormalModel::Hertz, NormalModel::Ekp] {
            let options = coarse_options(model);
            let table = RigPlant::with_options(&rig, options).expect("plant");
            let mut exact = table.clone();
            exact.core.exact_sections = true;
            for (psi, node) in [(0.0, true), (-0.01, true), (0.0123, false)] {
                let (mut a, mut b) = (table.clone(), exact.clone());
                for p in [&mut a, &mut b] {
                    p.preload(80.0e3, 90.0e3);
                    p.set_speed(30.0);
                    p.set_wheelset(2.0e-3, psi);
                    p.step(&Commands::default(), 1e-3);
                }
                let (la, lb) = (a.mech.laws, b.mech.laws);
                assert!(la[0].n_ref > 0.0 && la[1].n_ref > 0.0, "the core ran");
                if node {
                    assert_eq!(la, lb, "{model:?} at the node (2 mm, {psi})");
                } else {
                    assert_ne!(la, lb, "{model:?} off the nodes");
                }
            }
        }
    }
}
