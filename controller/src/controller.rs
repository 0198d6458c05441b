//! One tick of the controller (DESIGN.md, "One tick"): operator requests, the mode's reference
//! generator, correction factors, the supervisor (interlocks, rate limits, thresholds, watchdog),
//! the six PI regulators, and the run state (running, holding, controlled stop, e-stop).
//!
//! The same [`Controller::tick`] runs in the real-time loop and in batch virtual tests: it sees
//! only numbers (time, measurements, requests) and returns numbers (commands, references,
//! events). Allocation-free after [`Controller::new`].

use crate::reference::{References, SequencePlayer, TimeHistoryPlayer, apply_correction};
use crate::regulator::Pi;
use crate::supervisor::{Crossing, Monitor, Severity, Supervisor, feedback};
use rig_config::test_file::{CorrectionFactors, Mode};
use rig_config::{Channel, LoadedRig, LoadedTest};
use rig_plant::plant::{Commands, Measurements};
use thiserror::Error;

/// Requests reach the tick as the operator protocol's commands.
pub use crate::operator::OperatorCommand as Request;

/// Where the run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    Running,
    Holding,
    /// Controlled stop, in the order of Figure 5.3 reversed.
    Stopping(StopPhase),
    /// The test's references have ended.
    Finished,
    /// The controlled stop has completed.
    Stopped,
    EStopped,
}

impl RunState {
    pub fn name(self) -> &'static str {
        match self {
            RunState::Running => "running",
            RunState::Holding => "holding",
            RunState::Stopping(StopPhase::RemoveExcitation) => "stopping: removing excitation",
            RunState::Stopping(StopPhase::SlowDown) => "stopping: slowing down",
            RunState::Stopping(StopPhase::Unload) => "stopping: unloading",
            RunState::Finished => "finished",
            RunState::Stopped => "stopped",
            RunState::EStopped => "e-stopped",
        }
    }

    /// Numeric code for the log.
    pub fn code(self) -> u8 {
        match self {
            RunState::Running => 0,
            RunState::Holding => 1,
            RunState::Stopping(StopPhase::RemoveExcitation) => 2,
            RunState::Stopping(StopPhase::SlowDown) => 3,
            RunState::Stopping(StopPhase::Unload) => 4,
            RunState::Finished => 5,
            RunState::Stopped => 6,
            RunState::EStopped => 7,
        }
    }

    /// The run is over: nothing more will move.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            RunState::Finished | RunState::Stopped | RunState::EStopped
        )
    }
}

/// The phases of the controlled stop: Figure 5.3's loading sequence run backwards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopPhase {
    /// Lateral force, yaw and speed difference ramp to zero (Ts33).
    RemoveExcitation,
    /// The rollers slow to standstill (Td-T4).
    SlowDown,
    /// The vertical load is released.
    Unload,
}

/// Why a stop began.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    Operator,
    Threshold(Monitor),
    Watchdog,
    Overrun,
    /// The backend failed (a drive's heartbeat lost, a stopping EMCY, bus off): what it said.
    Backend(&'static str),
}

/// Something the log must show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    State {
        from: RunState,
        to: RunState,
    },
    Mode(Mode),
    Threshold(Crossing),
    StopBegun(StopCause),
    /// A request was refused (e.g. `set` outside manual/set-up mode).
    Refused(Request),
    Accepted(Request),
    /// An interlock began or ended holding a reference.
    Interlock {
        traction_held: bool,
        excitation_held: bool,
    },
}

/// At most this many events leave one tick (more are counted as dropped).
pub const MAX_EVENTS: usize = 8;

/// What one tick produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    pub commands: Commands,
    /// The references the regulators followed (after the supervisor).
    pub references: References,
    pub state: RunState,
    pub events: [Option<Event>; MAX_EVENTS],
    /// Events that did not fit this tick.
    pub events_dropped: u32,
}

impl TickOutput {
    fn push(&mut self, e: Event) {
        match self.events.iter_mut().find(|s| s.is_none()) {
            Some(slot) => *slot = Some(e),
            None => self.events_dropped += 1,
        }
    }
}

#[derive(Debug, Error)]
pub enum ControllerError {
    #[error("test file: {0}")]
    Reference(#[from] crate::reference::ReferenceError),
    #[error("test file: mode {0:?} needs its [{1}] table")]
    MissingTable(Mode, &'static str),
}

#[derive(Clone)]
enum Source {
    /// Set-up and manual: targets set by the operator (rate-limited by the supervisor).
    Targets(References),
    Sequence(SequencePlayer),
    TimeHistory(TimeHistoryPlayer),
}

/// A phase of the controlled stop ends when its references have reached zero and the feedback
/// is within these of it.
const STOP_FORCE_TOL: f64 = 1.0e3;
const STOP_YAW_TOL: f64 = 1.0e-4;
const STOP_SPEED_TOL: f64 = 0.05;

/// The controller of one run. A clone continues exactly as the original would.
#[derive(Clone)]
pub struct Controller {
    dt: f64,
    regs: [Pi; 6],
    supervisor: Supervisor,
    mode: Mode,
    source: Source,
    /// Time the automated mode started, and the time spent holding since.
    mode_t0: f64,
    held_for: f64,
    factors: CorrectionFactors,
    state: RunState,
    jog: Option<(Channel, f64)>,
    jog_max_fraction: f64,
    rate_limits: References,
    last_interlock: (bool, bool),
    sequence: Option<SequencePlayer>,
    time_history: Option<TimeHistoryPlayer>,
}

impl Controller {
    pub fn new(rig: &LoadedRig, test: &LoadedTest) -> Result<Self, ControllerError> {
        let c = &rig.config;
        let g = &c.regulators;
        let t = &test.config;
        let sequence = t.sequence.as_ref().map(SequencePlayer::new).transpose()?;
        let time_history = test.time_history.as_ref().map(TimeHistoryPlayer::new);
        let mut ctl = Controller {
            dt: 1.0 / c.control_loop.rate_hz,
            regs: [
                Pi::new(&g.vertical_left),
                Pi::new(&g.vertical_right),
                Pi::new(&g.lateral),
                Pi::new(&g.yaw),
                Pi::new(&g.traction),
                Pi::new(&g.differential),
            ],
            supervisor: Supervisor::new(&c.rate_limits, &c.interlocks, &c.limits),
            mode: t.test.mode,
            source: Source::Targets([0.0; 6]),
            mode_t0: 0.0,
            held_for: 0.0,
            factors: t.correction.clone(),
            state: RunState::Running,
            jog: None,
            jog_max_fraction: t.setup.as_ref().map_or(0.1, |s| s.jog_rate_fraction),
            rate_limits: crate::supervisor::rate_limits(&c.rate_limits),
            last_interlock: (false, false),
            sequence,
            time_history,
        };
        ctl.enter_mode(t.test.mode, 0.0)?;
        Ok(ctl)
    }

    /// Replaces the time history the test plays, as of the next tick (same mode, same clock):
    /// a batch run continued from a clone with references that differ only after the clone was
    /// taken (the correction engine's iterations). The new history's samples before now should
    /// equal the old ones, or the run continues as no single run of either file would.
    pub fn replace_time_history(&mut self, th: &rig_config::time_history::TimeHistory) {
        let player = TimeHistoryPlayer::new(th);
        if let Source::TimeHistory(p) = &mut self.source {
            *p = player.clone();
        }
        self.time_history = Some(player);
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn state(&self) -> RunState {
        self.state
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Length of the test's automated references (sequence or time history), s.
    pub fn test_duration(&self) -> Option<f64> {
        match &self.source {
            Source::Sequence(p) => Some(p.duration()),
            Source::TimeHistory(p) => Some(p.span().1),
            Source::Targets(_) => None,
        }
    }

    fn enter_mode(&mut self, mode: Mode, t: f64) -> Result<(), ControllerError> {
        let here = self.supervisor.limited();
        self.source = match mode {
            Mode::Setup | Mode::Manual => Source::Targets(here),
            Mode::Sequence => Source::Sequence(
                self.sequence
                    .clone()
                    .ok_or(ControllerError::MissingTable(mode, "sequence"))?,
            ),
            Mode::TimeHistory => Source::TimeHistory(
                self.time_history
                    .clone()
                    .ok_or(ControllerError::MissingTable(mode, "time_history"))?,
            ),
        };
        self.mode = mode;
        self.mode_t0 = t;
        self.held_for = 0.0;
        self.jog = None;
        Ok(())
    }

    fn set_state(&mut self, to: RunState, out: &mut TickOutput) {
        if self.state != to {
            out.push(Event::State {
                from: self.state,
                to,
            });
            self.state = to;
        }
    }

    /// The backend reported a fault after this tick's exchange: the controlled stop begins
    /// (its events go into the tick's `out`).
    pub fn backend_fault(&mut self, what: &'static str, out: &mut TickOutput) {
        self.begin_stop(StopCause::Backend(what), out);
    }

    fn begin_stop(&mut self, cause: StopCause, out: &mut TickOutput) {
        if matches!(
            self.state,
            RunState::Running | RunState::Holding | RunState::Finished
        ) {
            out.push(Event::StopBegun(cause));
            self.set_state(RunState::Stopping(StopPhase::RemoveExcitation), out);
        }
    }

    fn handle(&mut self, req: Request, t: f64, out: &mut TickOutput) {
        let live = matches!(self.state, RunState::Running | RunState::Holding);
        let accepted = match req {
            Request::EStop => {
                self.set_state(RunState::EStopped, out);
                true
            }
            Request::Stop => {
                self.begin_stop(StopCause::Operator, out);
                true
            }
            _ if !live => false,
            Request::Hold => {
                self.set_state(RunState::Holding, out);
                true
            }
            Request::Resume => {
                self.set_state(RunState::Running, out);
                true
            }
            Request::Set {
                channel: c,
                value: v,
            } => match &mut self.source {
                Source::Targets(targets) if v.is_finite() => {
                    targets[c.index()] = v;
                    true
                }
                _ => false,
            },
            // Answered outside the tick (the reader and the status line).
            Request::Status | Request::Help => true,
            Request::Jog {
                channel: c,
                rate_fraction: fraction,
            } => {
                if self.mode == Mode::Setup && fraction.is_finite() {
                    let f = fraction.clamp(-self.jog_max_fraction, self.jog_max_fraction);
                    self.jog = (f != 0.0).then_some((c, f));
                    true
                } else {
                    false
                }
            }
            Request::Mode(m) => {
                let ok = self.enter_mode(m, t).is_ok();
                if ok {
                    out.push(Event::Mode(m));
                }
                ok
            }
        };
        out.push(if accepted {
            Event::Accepted(req)
        } else {
            Event::Refused(req)
        });
    }

    /// What the mode wants now (before the supervisor).
    fn wanted(&mut self, t: f64) -> References {
        let here = self.supervisor.limited();
        match self.state {
            RunState::Holding => {
                self.held_for += self.dt;
                here
            }
            RunState::EStopped | RunState::Stopped => here,
            RunState::Stopping(_) | RunState::Finished => here,
            RunState::Running => {
                let tm = t - self.mode_t0 - self.held_for;
                match &mut self.source {
                    Source::Targets(targets) => {
                        if let Some((c, f)) = self.jog {
                            // Set-up: one actuator moves at a fraction of its rate, the others
                            // hold their targets.
                            targets[c.index()] =
                                here[c.index()] + f * self.rate_limits[c.index()] * self.dt;
                        }
                        *targets
                    }
                    Source::Sequence(p) => {
                        let (mut r, step) = p.sample(tm);
                        apply_correction(&mut r, &self.factors);
                        if step.is_none() {
                            self.state = RunState::Finished;
                        }
                        r
                    }
                    Source::TimeHistory(p) => {
                        let sample = p.sample(tm);
                        let mut r = here;
                        for (c, v) in sample.iter().enumerate() {
                            if let Some(v) = v {
                                r[c] = *v;
                            }
                        }
                        apply_correction(&mut r, &self.factors);
                        if tm > p.span().1 {
                            self.state = RunState::Finished;
                        }
                        r
                    }
                }
            }
        }
    }

    /// The controlled stop: drives the references of the current phase to zero and moves to
    /// the next phase when they (and the feedback) are there.
    fn stop_references(&mut self, y: &Measurements, out: &mut TickOutput) -> Option<References> {
        let RunState::Stopping(phase) = self.state else {
            return None;
        };
        let mut r = self.supervisor.limited();
        let fb = feedback(y);
        let (lat, yaw, spd, dif, vl, vr) = (
            Channel::Lateral.index(),
            Channel::Yaw.index(),
            Channel::Speed.index(),
            Channel::SpeedDifference.index(),
            Channel::VerticalLeft.index(),
            Channel::VerticalRight.index(),
        );
        r[lat] = 0.0;
        r[yaw] = 0.0;
        r[dif] = 0.0;
        let here = self.supervisor.limited();
        match phase {
            StopPhase::RemoveExcitation => {
                if here[lat] == 0.0
                    && here[yaw] == 0.0
                    && here[dif] == 0.0
                    && fb[lat].abs() < STOP_FORCE_TOL
                    && fb[yaw].abs() < STOP_YAW_TOL
                    && fb[dif].abs() < STOP_SPEED_TOL
                {
                    self.set_state(RunState::Stopping(StopPhase::SlowDown), out);
                }
            }
            StopPhase::SlowDown => {
                r[spd] = 0.0;
                if here[spd] == 0.0 && fb[spd].abs() < STOP_SPEED_TOL {
                    self.set_state(RunState::Stopping(StopPhase::Unload), out);
                }
            }
            StopPhase::Unload => {
                r[spd] = 0.0;
                r[vl] = 0.0;
                r[vr] = 0.0;
                if here[vl] == 0.0 && here[vr] == 0.0 {
                    self.set_state(RunState::Stopped, out);
                }
            }
        }
        Some(r)
    }

    /// One control period: `t` s since the start, feedback `y` (fresh or not), the requests
    /// that arrived since the last tick, and whether the loop has overrun too often.
    pub fn tick(
        &mut self,
        t: f64,
        y: &Measurements,
        requests: &mut dyn Iterator<Item = Request>,
        overrun_alarm: bool,
    ) -> TickOutput {
        let mut out = TickOutput {
            commands: Commands::default(),
            references: self.supervisor.limited(),
            state: self.state,
            events: [None; MAX_EVENTS],
            events_dropped: 0,
        };
        for req in requests {
            self.handle(req, t, &mut out);
        }
        if self.supervisor.feedback_stale(y) {
            self.begin_stop(StopCause::Watchdog, &mut out);
        }
        if overrun_alarm {
            self.begin_stop(StopCause::Overrun, &mut out);
        }
        if self.state == RunState::EStopped {
            out.state = self.state;
            return out;
        }
        let before = self.state;
        let mut wanted = self.wanted(t);
        if self.state != before {
            out.push(Event::State {
                from: before,
                to: self.state,
            });
        }
        if let Some(r) = self.stop_references(y, &mut out) {
            wanted = r;
        }
        let r = self.supervisor.shape(&wanted, y, self.dt);
        let il = self.supervisor.interlock;
        if (il.traction_held, il.excitation_held) != self.last_interlock {
            self.last_interlock = (il.traction_held, il.excitation_held);
            out.push(Event::Interlock {
                traction_held: il.traction_held,
                excitation_held: il.excitation_held,
            });
        }
        let fb = feedback(y);
        let u: [f64; 6] = std::array::from_fn(|c| self.regs[c].step(r[c] - fb[c], self.dt));
        out.commands = Commands {
            vertical_left_current: u[0],
            vertical_right_current: u[1],
            lateral_current: u[2],
            yaw_torque: u[3],
            traction_torque: u[4],
            differential_torque: u[5],
        };
        out.references = r;
        let mut crossings = [None; Monitor::COUNT];
        let mut n = 0;
        self.supervisor.monitor(&r, y, |x| {
            if n < crossings.len() {
                crossings[n] = Some(x);
                n += 1;
            }
        });
        for x in crossings.into_iter().flatten() {
            out.push(Event::Threshold(x));
            match x.severity {
                Severity::Warning => {}
                Severity::Alarm => self.begin_stop(StopCause::Threshold(x.monitor), &mut out),
                Severity::Hard => self.set_state(RunState::EStopped, &mut out),
            }
        }
        if self.state == RunState::EStopped {
            out.commands = Commands::default();
        }
        out.state = self.state;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn rig() -> LoadedRig {
        rig_config::load_rig(&rig_config::default_rig_path()).unwrap()
    }

    fn test_file(text: &str) -> LoadedTest {
        rig_config::parse_test(Path::new("t.toml"), text).unwrap()
    }

    const MANUAL: &str = "[test]\nname = \"m\"\nmode = \"manual\"\n";

    /// Feedback that follows the references perfectly (an ideal rig), for testing the logic.
    fn ideal(r: &References, t: f64) -> Measurements {
        Measurements {
            time: t,
            vertical_left_force: r[0],
            vertical_right_force: r[1],
            lateral_force: r[2],
            yaw: r[3],
            speed: r[4],
            speed_difference: r[5],
            ..Default::default()
        }
    }

    struct Run {
        ctl: Controller,
        t: f64,
        y: Measurements,
        states: Vec<RunState>,
        refs: Vec<References>,
        events: Vec<Event>,
    }

    impl Run {
        fn new(test: &str) -> Self {
            let ctl = Controller::new(&rig(), &test_file(test)).unwrap();
            Run {
                ctl,
                t: 0.0,
                y: ideal(&[0.0; 6], 0.0),
                states: vec![],
                refs: vec![],
                events: vec![],
            }
        }
        fn tick(&mut self, reqs: &[Request]) -> TickOutput {
            let out = self
                .ctl
                .tick(self.t, &self.y, &mut reqs.iter().copied(), false);
            self.t += self.ctl.dt();
            self.y = ideal(&out.references, self.t);
            self.states.push(out.state);
            self.refs.push(out.references);
            self.events.extend(out.events.iter().flatten());
            out
        }
        fn run(&mut self, seconds: f64) {
            for _ in 0..(seconds / self.ctl.dt()).round() as usize {
                self.tick(&[]);
            }
        }
    }

    #[test]
    fn manual_targets_are_rate_limited_and_reached() {
        let mut r = Run::new(MANUAL);
        r.tick(&[
            Request::Set {
                channel: Channel::VerticalLeft,
                value: 1e5,
            },
            Request::Set {
                channel: Channel::VerticalRight,
                value: 1e5,
            },
        ]);
        r.run(4.0);
        // 20 kN/s: half way after 2.5 s, there after 5 s.
        assert!(
            (r.refs[2500][0] - 5.0e4).abs() < 30.0,
            "{}",
            r.refs[2500][0]
        );
        r.run(2.0);
        assert_eq!(r.refs.last().unwrap()[0], 1e5);
    }

    #[test]
    fn set_is_refused_in_sequence_mode() {
        let t = std::fs::read_to_string(rig_config::default_test_path()).unwrap();
        let mut r = Run::new(&t);
        r.tick(&[Request::Set {
            channel: Channel::Lateral,
            value: 1e4,
        }]);
        assert!(r.events.contains(&Event::Refused(Request::Set {
            channel: Channel::Lateral,
            value: 1e4
        })));
    }

    /// The controlled stop runs Figure 5.3 backwards: the excitation goes first, then the speed,
    /// then the vertical load; no phase starts before the previous one has ended.
    #[test]
    fn controlled_stop_order() {
        let mut r = Run::new(MANUAL);
        r.tick(&[
            Request::Set {
                channel: Channel::VerticalLeft,
                value: 1e5,
            },
            Request::Set {
                channel: Channel::VerticalRight,
                value: 1e5,
            },
        ]);
        r.run(6.0);
        r.tick(&[Request::Set {
            channel: Channel::Speed,
            value: 5.0,
        }]);
        r.run(6.0);
        r.tick(&[
            Request::Set {
                channel: Channel::Lateral,
                value: 1e4,
            },
            Request::Set {
                channel: Channel::Yaw,
                value: 2e-3,
            },
        ]);
        r.run(2.0);
        let start = r.refs.len();
        r.tick(&[Request::Stop]);
        r.run(30.0);
        assert_eq!(r.ctl.state(), RunState::Stopped);
        let refs = &r.refs[start..];
        let first = |f: &dyn Fn(&References) -> bool| refs.iter().position(f).unwrap();
        let excitation_gone = first(&|x| x[2] == 0.0 && x[3] == 0.0);
        let speed_falls = first(&|x| x[4] < 5.0);
        let speed_gone = first(&|x| x[4] == 0.0);
        let load_falls = first(&|x| x[0] < 1e5);
        assert!(
            excitation_gone < speed_falls,
            "{excitation_gone} {speed_falls}"
        );
        assert!(speed_gone < load_falls, "{speed_gone} {load_falls}");
        assert!(refs.last().unwrap().iter().all(|v| *v == 0.0));
        let phases: Vec<RunState> = r
            .events
            .iter()
            .filter_map(|e| match e {
                Event::State { to, .. } => Some(*to),
                _ => None,
            })
            .collect();
        assert_eq!(
            phases,
            vec![
                RunState::Stopping(StopPhase::RemoveExcitation),
                RunState::Stopping(StopPhase::SlowDown),
                RunState::Stopping(StopPhase::Unload),
                RunState::Stopped
            ]
        );
    }

    #[test]
    fn estop_zeroes_commands_at_once() {
        let mut r = Run::new(MANUAL);
        r.tick(&[Request::Set {
            channel: Channel::VerticalLeft,
            value: 1e5,
        }]);
        r.run(1.0);
        let out = r.tick(&[Request::EStop]);
        assert_eq!(out.state, RunState::EStopped);
        assert_eq!(out.commands, Commands::default());
        let out = r.tick(&[Request::Resume]);
        assert_eq!(
            out.state,
            RunState::EStopped,
            "no way out of an e-stop but a new run"
        );
    }

    #[test]
    fn alarm_threshold_begins_the_controlled_stop() {
        let rig = rig();
        let alarm = rig.config.limits.lateral_force_n.alarm;
        // Tracking thresholds out of the way: only the force threshold is under test.
        let mut rig = rig;
        rig.config.limits.force_tracking_n = rig_config::rig::Threshold {
            warning: 1e7,
            alarm: 2e7,
            hard: 3e7,
        };
        let mut ctl = Controller::new(&rig, &test_file(MANUAL)).unwrap();
        let y = Measurements {
            time: 1.0,
            lateral_force: alarm * 1.01,
            ..Default::default()
        };
        let out = ctl.tick(1.0, &y, &mut std::iter::empty(), false);
        assert_eq!(out.state, RunState::Stopping(StopPhase::RemoveExcitation));
        assert!(out.events.iter().flatten().any(|e| matches!(
            e,
            Event::StopBegun(StopCause::Threshold(Monitor::LateralForce))
        )));
    }

    #[test]
    fn hold_freezes_the_sequence_clock() {
        let t = std::fs::read_to_string(rig_config::default_test_path()).unwrap();
        let mut r = Run::new(&t);
        r.run(1.0);
        let before = r.refs.last().unwrap()[0];
        r.tick(&[Request::Hold]);
        r.run(2.0);
        assert_eq!(r.refs.last().unwrap()[0], before);
        r.tick(&[Request::Resume]);
        r.run(1.0);
        // One more second of "lower to contact" (5 kN in 2 s).
        assert!(
            (r.refs.last().unwrap()[0] - 5e3).abs() < 10.0,
            "{}",
            r.refs.last().unwrap()[0]
        );
    }
}
