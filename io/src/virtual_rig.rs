//! The drives' side of the bus in plain code: a plant behind the CAN interface, as the rig's
//! six drives would answer the controller (`rig virtual-rig --iface vcan0`). No OS calls, no
//! clock (times come in as nanoseconds), no allocation after [`VirtualRig::new`]: frames come in
//! through [`VirtualRig::on_frame`], frames to send go out into a [`TxBuf`], and
//! [`VirtualRig::poll`] produces what is due by time (heartbeats, injected EMCYs). The CLI moves
//! the frames over SocketCAN; the tests move them to and from [`crate::can::Protocol`] in memory.
//!
//! Each drive, in the CiA 301 manner:
//!
//! - boots pre-operational (a boot-up heartbeat from [`VirtualRig::boot`]), goes operational on
//!   NMT start and stopped on NMT stop (its own node id or 0 for all), and sends its heartbeat
//!   with its state every `heartbeat_period_ms` and at once on every change of state;
//! - while operational, latches the command PDO carrying counter c and applies it at SYNC(c);
//!   a command with another counter (late, or for another SYNC) is counted and not applied;
//! - answers SYNC(c) with its feedback PDOs due at c ([`codec::encode_feedback`]), each carrying
//!   c. The plant is stepped once per SYNC counter, by the SYNC period (`1 / loop.rate_hz`),
//!   when SYNC(c) has arrived on every interface that carries drives, with the commands of
//!   SYNC c; the feedback is the state at the end of that step, as the in-process plant backend
//!   answers a tick.
//!
//! Fault injection ([`Fault`], `--fault` on the command line), times in seconds from the latest
//! NMT start as the clock given in says; a fault ending in `#N` acts in the Nth test only (the
//! Nth NMT start since the virtual rig began, from 1), else in every test:
//!
//! | fault | text | what the drive does | what the controller sees |
//! |---|---|---|---|
//! | silent | `silent:DRIVE@T` | from T sends nothing (no feedback, heartbeat, EMCY) | feedback lost (stale), then heartbeat lost: alarm, controlled stop |
//! | EMCY | `emcy:DRIVE:CODE@T` | at T sends one EMCY with CODE (hex `0x2310` or decimal) | the code's alarm; a stopping one stops the run |
//! | corrupt | `corrupt:DRIVE@T` | from T sends its first feedback PDO one byte short on every SYNC | each counted as wrong length and ignored; after `feedback_missing_cycles` the feedback is lost (stale): the watchdog's alarm, controlled stop |
//! | no heartbeat | `no-heartbeat:DRIVE@T` | from T stops heartbeating, PDOs go on | heartbeat lost: alarm, controlled stop |
//!
//! DRIVE is a key of `[backend.can.drives]` (`vertical_left`, ..., `-` for `_` is accepted).

use crate::backend::Backend;
use crate::can::Frame;
use crate::can::codec::{self, NmtState, Role};
use crate::can::protocol::TxBuf;
use rig_config::LoadedRig;
use rig_config::rig::{CanConfig, Drive};
use rig_plant::plant::{Commands, Measurements};
use rig_plant::rig::{RigPlant, RigPlantError};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Largest number of faults one virtual rig takes.
pub const MAX_FAULTS: usize = 8;

/// Why a virtual rig cannot be built.
#[derive(Debug, Error)]
pub enum VirtualRigError {
    #[error("the rig file has no [backend.can] section (the bus layout the drives sit on)")]
    NoCan,
    #[error("{0} interfaces (one or two)")]
    Interfaces(usize),
    #[error("the {0} drive's interface is not among backend.can.interfaces")]
    NoInterface(&'static str),
    #[error("loop.rate_hz = {0} is not a positive rate")]
    Rate(f64),
    #[error("more than {MAX_FAULTS} faults")]
    TooManyFaults,
    #[error(transparent)]
    Plant(#[from] RigPlantError),
}

/// A malformed `--fault`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error(
    "fault {text:?}: {what} (allowed: silent:DRIVE@T, emcy:DRIVE:CODE@T, corrupt:DRIVE@T, \
     no-heartbeat:DRIVE@T, each optionally ending in #N; DRIVE one of vertical_left, \
     vertical_right, lateral, yaw, traction, differential; T seconds >= 0 from the NMT start; \
     N the test it acts in, from 1)"
)]
pub struct FaultParseError {
    pub text: String,
    pub what: &'static str,
}

/// What an injected fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// The node sends nothing from the fault's time on.
    Silent,
    /// The node sends one EMCY with this error code at the fault's time.
    Emcy { code: u16 },
    /// The node sends its first feedback PDO one byte short on every SYNC from the fault's
    /// time on.
    Corrupt,
    /// The node stops heartbeating from the fault's time on (its PDOs go on).
    NoHeartbeat,
}

/// One injected fault of one drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub drive: Drive,
    pub kind: FaultKind,
    /// Seconds from the latest NMT start.
    pub at_s: f64,
    /// The test (NMT start since the virtual rig began, from 1) it acts in; every test if
    /// `None`.
    pub test: Option<u32>,
}

impl Fault {
    /// Does it act in test number `test` (from 1)?
    pub fn in_test(&self, test: u32) -> bool {
        self.test.is_none_or(|n| n == test)
    }
}

fn parse_drive(s: &str) -> Option<Drive> {
    let key = s.trim().replace('-', "_");
    Drive::ALL.into_iter().find(|d| d.name() == key)
}

impl FromStr for Fault {
    type Err = FaultParseError;
    fn from_str(text: &str) -> Result<Fault, FaultParseError> {
        let bad = |what| FaultParseError {
            text: text.to_string(),
            what,
        };
        let (spec, test) = match text.rsplit_once('#') {
            Some((spec, n)) => {
                let n: u32 = n
                    .trim()
                    .parse()
                    .map_err(|_| bad("#N is not a whole number"))?;
                if n == 0 {
                    return Err(bad("#N counts tests from 1"));
                }
                (spec, Some(n))
            }
            None => (text, None),
        };
        let (head, at) = spec.rsplit_once('@').ok_or_else(|| bad("no @T"))?;
        let at_s: f64 = at.trim().parse().map_err(|_| bad("T is not a number"))?;
        if !(at_s.is_finite() && at_s >= 0.0) {
            return Err(bad("T is not a time >= 0"));
        }
        let mut parts = head.split(':');
        let kind = parts.next().unwrap_or("").trim();
        let drive = parse_drive(parts.next().ok_or_else(|| bad("no drive"))?)
            .ok_or_else(|| bad("unknown drive"))?;
        let kind = match kind {
            "silent" => FaultKind::Silent,
            "corrupt" => FaultKind::Corrupt,
            "no-heartbeat" | "no_heartbeat" => FaultKind::NoHeartbeat,
            "emcy" => {
                let c = parts.next().ok_or_else(|| bad("no EMCY code"))?.trim();
                let code = match c.strip_prefix("0x").or_else(|| c.strip_prefix("0X")) {
                    Some(h) => u16::from_str_radix(h, 16),
                    None => c.parse(),
                }
                .map_err(|_| bad("the EMCY code is not a 16-bit number"))?;
                FaultKind::Emcy { code }
            }
            _ => return Err(bad("unknown fault kind")),
        };
        if parts.next().is_some() {
            return Err(bad("too many fields"));
        }
        Ok(Fault {
            drive,
            kind,
            at_s,
            test,
        })
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = self.drive.name();
        match self.kind {
            FaultKind::Silent => write!(f, "silent:{d}@{}", self.at_s),
            FaultKind::Emcy { code } => write!(f, "emcy:{d}:{code:#06x}@{}", self.at_s),
            FaultKind::Corrupt => write!(f, "corrupt:{d}@{}", self.at_s),
            FaultKind::NoHeartbeat => write!(f, "no-heartbeat:{d}@{}", self.at_s),
        }?;
        match self.test {
            Some(n) => write!(f, "#{n}"),
            None => Ok(()),
        }
    }
}

/// Counters of the drives' side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct VirtualStats {
    pub frames_rx: u64,
    pub frames_tx: u64,
    /// Frames that did not fit the output buffer.
    pub tx_overflow: u64,
    pub syncs: u64,
    /// Plant steps (one per SYNC counter).
    pub steps: u64,
    pub commands_applied: u64,
    /// Commands whose counter was not the SYNC's, or that came while not operational.
    pub commands_ignored: u64,
    pub rx_unknown_id: u64,
    pub rx_wrong_length: u64,
    pub nmt: u64,
    pub emergencies_sent: u64,
    pub corrupt_sent: u64,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    drive: Drive,
    iface: u8,
    node: u8,
    rpdo: u32,
    tpdo: [u16; 4],
    state: NmtState,
    /// Latched command and the counter it carried.
    pending: Option<(f64, u8)>,
    applied: f64,
}

#[derive(Debug, Clone, Copy)]
struct Armed {
    fault: Fault,
    done: bool,
}

/// The six drives and the plant behind them.
pub struct VirtualRig<P: Backend = RigPlant> {
    plant: P,
    nodes: [Node; 6],
    n_ifaces: u8,
    /// Interfaces that carry at least one drive.
    used: [bool; 2],
    period: f64,
    heartbeat_period_ns: u64,
    next_heartbeat_ns: u64,
    /// The latest NMT start, ns on the given clock.
    started_ns: Option<u64>,
    /// Tests begun (fresh NMT starts).
    tests: u32,
    /// The SYNC counter being collected and on which interfaces it arrived.
    collecting: Option<u8>,
    seen: [bool; 2],
    last_stepped: Option<u8>,
    y: Measurements,
    faults: [Option<Armed>; MAX_FAULTS],
    stats: VirtualStats,
}

impl VirtualRig<RigPlant> {
    /// The virtual rig of a rig file: its bus layout, its loop rate and its plant (building the
    /// plant's contact geometry table takes a few seconds).
    pub fn new(rig: &LoadedRig, faults: &[Fault]) -> Result<Self, VirtualRigError> {
        let can = rig
            .config
            .backend
            .can
            .as_ref()
            .ok_or(VirtualRigError::NoCan)?;
        let plant = RigPlant::new(rig)?;
        VirtualRig::with_plant(can, rig.config.control_loop.rate_hz, plant, faults)
    }
}

impl<P: Backend> VirtualRig<P> {
    /// Drives on the bus layout `can`, SYNC every `1 / rate_hz` s, in front of `plant`.
    pub fn with_plant(
        can: &CanConfig,
        rate_hz: f64,
        plant: P,
        faults: &[Fault],
    ) -> Result<Self, VirtualRigError> {
        let n = can.interfaces.len();
        if !(1..=2).contains(&n) {
            return Err(VirtualRigError::Interfaces(n));
        }
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(VirtualRigError::Rate(rate_hz));
        }
        if faults.len() > MAX_FAULTS {
            return Err(VirtualRigError::TooManyFaults);
        }
        let mut used = [false; 2];
        let mut nodes = [Node {
            drive: Drive::VerticalLeft,
            iface: 0,
            node: 0,
            rpdo: 0,
            tpdo: [0; 4],
            state: NmtState::BootUp,
            pending: None,
            applied: 0.0,
        }; 6];
        for d in Drive::ALL {
            let plan = can.plan(d);
            let iface = plan
                .interface
                .ok_or(VirtualRigError::NoInterface(d.name()))?;
            used[iface.min(1)] = true;
            nodes[d.index()] = Node {
                drive: d,
                iface: iface as u8,
                node: plan.node_id,
                rpdo: u32::from(plan.rpdo),
                tpdo: plan.tpdo,
                ..nodes[d.index()]
            };
        }
        let mut armed = [None; MAX_FAULTS];
        for (slot, f) in armed.iter_mut().zip(faults) {
            *slot = Some(Armed {
                fault: *f,
                done: false,
            });
        }
        Ok(VirtualRig {
            plant,
            nodes,
            n_ifaces: n as u8,
            used,
            period: 1.0 / rate_hz,
            heartbeat_period_ns: u64::from(can.heartbeat_period_ms.max(1)) * 1_000_000,
            next_heartbeat_ns: 0,
            started_ns: None,
            tests: 0,
            collecting: None,
            seen: [false; 2],
            last_stepped: None,
            y: Measurements::default(),
            faults: armed,
            stats: VirtualStats::default(),
        })
    }

    pub fn interfaces(&self) -> usize {
        usize::from(self.n_ifaces)
    }

    pub fn stats(&self) -> &VirtualStats {
        &self.stats
    }

    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The measurements of the latest step.
    pub fn measurements(&self) -> &Measurements {
        &self.y
    }

    /// Tests begun so far (fresh NMT starts: the controller's start on every interface is one).
    pub fn tests(&self) -> u32 {
        self.tests
    }

    /// The drive's NMT state.
    pub fn state(&self, d: Drive) -> NmtState {
        self.nodes[d.index()].state
    }

    /// The commands applied at the latest SYNC.
    pub fn applied(&self) -> Commands {
        let a = |d: Drive| self.nodes[d.index()].applied;
        Commands {
            vertical_left_current: a(Drive::VerticalLeft),
            vertical_right_current: a(Drive::VerticalRight),
            lateral_current: a(Drive::Lateral),
            yaw_torque: a(Drive::Yaw),
            traction_torque: a(Drive::Traction),
            differential_torque: a(Drive::Differential),
        }
    }

    fn send(&mut self, out: &mut TxBuf, iface: u8, frame: Frame) {
        if out.push(iface, frame) {
            self.stats.frames_tx += 1;
        } else {
            self.stats.tx_overflow += 1;
        }
    }

    /// Seconds since the latest NMT start (`None` before the first).
    fn since_start(&self, now_ns: u64) -> Option<f64> {
        self.started_ns
            .map(|s| now_ns.saturating_sub(s) as f64 * 1e-9)
    }

    /// Is a fault of `kind`'s sort active for `d` at `now_ns`?
    fn active(&self, d: Drive, now_ns: u64, pick: fn(FaultKind) -> bool) -> bool {
        let Some(t) = self.since_start(now_ns) else {
            return false;
        };
        self.faults.iter().flatten().any(|a| {
            a.fault.drive == d
                && pick(a.fault.kind)
                && a.fault.in_test(self.tests)
                && t >= a.fault.at_s
        })
    }

    fn silent(&self, d: Drive, now_ns: u64) -> bool {
        self.active(d, now_ns, |k| k == FaultKind::Silent)
    }

    /// Power-on: every drive sends its boot-up message and is pre-operational.
    pub fn boot(&mut self, now_ns: u64, out: &mut TxBuf) {
        for i in 0..self.nodes.len() {
            let n = self.nodes[i];
            self.send(
                out,
                n.iface,
                codec::heartbeat_frame(n.node, NmtState::BootUp),
            );
            self.nodes[i].state = NmtState::PreOperational;
            self.nodes[i].pending = None;
        }
        self.next_heartbeat_ns = now_ns.saturating_add(self.heartbeat_period_ns);
    }

    /// What is due by time: heartbeats, injected EMCYs. Call it often (every few ms at least).
    pub fn poll(&mut self, now_ns: u64, out: &mut TxBuf) {
        if let Some(t) = self.since_start(now_ns) {
            for k in 0..MAX_FAULTS {
                let Some(a) = self.faults[k] else { continue };
                if let FaultKind::Emcy { code } = a.fault.kind
                    && !a.done
                    && a.fault.in_test(self.tests)
                    && t >= a.fault.at_s
                {
                    self.faults[k] = Some(Armed { done: true, ..a });
                    let n = self.nodes[a.fault.drive.index()];
                    if !self.silent(n.drive, now_ns) {
                        self.stats.emergencies_sent += 1;
                        // Error register 0x01: generic error (CiA 301 object 1001h).
                        self.send(out, n.iface, codec::emcy_frame(n.node, code, 0x01));
                    }
                }
            }
        }
        if now_ns >= self.next_heartbeat_ns {
            for i in 0..self.nodes.len() {
                self.heartbeat(i, now_ns, out);
            }
            self.next_heartbeat_ns = self
                .next_heartbeat_ns
                .saturating_add(self.heartbeat_period_ns)
                .max(now_ns);
        }
    }

    fn heartbeat(&mut self, i: usize, now_ns: u64, out: &mut TxBuf) {
        let n = self.nodes[i];
        if self.silent(n.drive, now_ns)
            || self.active(n.drive, now_ns, |k| k == FaultKind::NoHeartbeat)
        {
            return;
        }
        self.send(out, n.iface, codec::heartbeat_frame(n.node, n.state));
    }

    fn set_state(&mut self, i: usize, state: NmtState, now_ns: u64, out: &mut TxBuf) {
        if self.nodes[i].state != state {
            self.nodes[i].state = state;
            self.nodes[i].pending = None;
            self.heartbeat(i, now_ns, out);
        }
    }

    /// A frame received on `iface` at `now_ns`; the answers go into `out`.
    pub fn on_frame(&mut self, iface: u8, f: &Frame, now_ns: u64, out: &mut TxBuf) {
        self.stats.frames_rx += 1;
        if f.extended || f.remote {
            self.stats.rx_unknown_id += 1;
            return;
        }
        if f.id == u32::from(rig_config::rig::cob::NMT) {
            self.on_nmt(iface, f, now_ns, out);
            return;
        }
        if f.id == u32::from(rig_config::rig::cob::SYNC) {
            if f.len != 1 {
                self.stats.rx_wrong_length += 1;
                return;
            }
            self.stats.syncs += 1;
            self.on_sync(iface, f.data[0], now_ns, out);
            return;
        }
        if let Some(i) = self
            .nodes
            .iter()
            .position(|n| n.iface == iface && n.rpdo == f.id)
        {
            let d = self.nodes[i].drive;
            let def = codec::rpdo(d);
            if f.len != def.len {
                self.stats.rx_wrong_length += 1;
                return;
            }
            if self.nodes[i].state != NmtState::Operational {
                self.stats.commands_ignored += 1;
                return;
            }
            let value = def
                .signal(Role::Command)
                .map_or(0.0, |s| s.decode(f.payload()));
            let counter = def
                .signal(Role::Counter)
                .map_or(0, |s| s.raw(f.payload()) as u8);
            self.nodes[i].pending = Some((value, counter));
            return;
        }
        // The controller's heartbeat (and anything else on the bus) needs no answer.
        if f.id & 0x780 != u32::from(rig_config::rig::cob::HEARTBEAT) {
            self.stats.rx_unknown_id += 1;
        }
    }

    fn on_nmt(&mut self, iface: u8, f: &Frame, now_ns: u64, out: &mut TxBuf) {
        if f.len != 2 {
            self.stats.rx_wrong_length += 1;
            return;
        }
        self.stats.nmt += 1;
        let (cmd, target) = (f.data[0], f.data[1]);
        let state = match cmd {
            codec::nmt::START => NmtState::Operational,
            codec::nmt::STOP => NmtState::Stopped,
            codec::nmt::PRE_OPERATIONAL => NmtState::PreOperational,
            codec::nmt::RESET_NODE | codec::nmt::RESET_COMMUNICATION => NmtState::BootUp,
            _ => return,
        };
        let mut any_started = false;
        for i in 0..self.nodes.len() {
            let n = self.nodes[i];
            if n.iface != iface || (target != 0 && target != n.node) {
                continue;
            }
            if state == NmtState::BootUp {
                // A reset: the boot-up message, then pre-operational.
                self.nodes[i].state = NmtState::BootUp;
                self.heartbeat(i, now_ns, out);
                self.set_state(i, NmtState::PreOperational, now_ns, out);
                continue;
            }
            if state == NmtState::Operational && n.state != NmtState::Operational {
                any_started = true;
            }
            if state != NmtState::Operational {
                self.nodes[i].applied = 0.0;
            }
            self.set_state(i, state, now_ns, out);
        }
        if any_started {
            // The test's start: fault times count from here, one-shot faults re-arm.
            let fresh = match self.started_ns {
                Some(s) => now_ns.saturating_sub(s) > self.heartbeat_period_ns,
                None => true,
            };
            if fresh {
                self.started_ns = Some(now_ns);
                self.tests = self.tests.saturating_add(1);
                for a in self.faults.iter_mut().flatten() {
                    a.done = false;
                }
                self.collecting = None;
                self.last_stepped = None;
            }
        }
    }

    fn on_sync(&mut self, iface: u8, c: u8, now_ns: u64, out: &mut TxBuf) {
        let i = usize::from(iface).min(1);
        if self.collecting != Some(c) {
            if let Some(p) = self.collecting {
                // SYNC(p) never came on the other interface: step for what did come.
                self.cycle(p, now_ns, out);
            }
            if self.last_stepped == Some(c) {
                // A repeated SYNC: already answered.
                return;
            }
            self.collecting = Some(c);
            self.seen = [false; 2];
        }
        self.seen[i] = true;
        let complete = (0..usize::from(self.n_ifaces)).all(|k| !self.used[k] || self.seen[k]);
        if complete {
            self.cycle(c, now_ns, out);
        }
    }

    /// Applies the commands of SYNC `c`, steps the plant one SYNC period and answers on the
    /// interfaces SYNC(c) came on.
    fn cycle(&mut self, c: u8, now_ns: u64, out: &mut TxBuf) {
        self.collecting = None;
        self.last_stepped = Some(c);
        let mut any = false;
        for n in self.nodes.iter_mut() {
            if n.state != NmtState::Operational {
                continue;
            }
            any = true;
            match n.pending.take() {
                Some((v, k)) if k == c => {
                    n.applied = v;
                    self.stats.commands_applied += 1;
                }
                Some(_) => self.stats.commands_ignored += 1,
                None => {}
            }
        }
        if !any {
            self.seen = [false; 2];
            return;
        }
        let u = self.applied();
        self.stats.steps += 1;
        if let Ok(y) = self.plant.exchange(&u, self.period) {
            self.y = y;
        }
        for i in 0..self.nodes.len() {
            let n = self.nodes[i];
            if n.state != NmtState::Operational
                || !self.seen[usize::from(n.iface).min(1)]
                || self.silent(n.drive, now_ns)
            {
                continue;
            }
            for (k, def) in codec::tpdos(n.drive).iter().enumerate() {
                if !def.due(c) {
                    continue;
                }
                let (mut f, _) = codec::encode_feedback(def, n.tpdo[k], &self.y, c);
                if k == 0 && self.active(n.drive, now_ns, |k| k == FaultKind::Corrupt) {
                    f.len = f.len.saturating_sub(1);
                    self.stats.corrupt_sent += 1;
                }
                self.send(out, n.iface, f);
            }
        }
        self.seen = [false; 2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::BackendError;
    use crate::can::codec::Alarm;
    use crate::can::{Count, Event, Protocol};

    /// A plant that shows what it was given: forces proportional to the currents, the yaw
    /// angle to the yaw torque, the speed to the traction torque.
    #[derive(Default)]
    struct Echo {
        time: f64,
        steps: u64,
        last: Commands,
    }

    impl Backend for Echo {
        fn exchange(&mut self, u: &Commands, dt: f64) -> Result<Measurements, BackendError> {
            self.time += dt;
            self.steps += 1;
            self.last = *u;
            Ok(Measurements {
                time: self.time,
                vertical_left_force: 1e6 * u.vertical_left_current,
                vertical_right_force: 1e6 * u.vertical_right_current,
                lateral_force: 1e6 * u.lateral_current,
                yaw: 1e-6 * u.yaw_torque,
                speed: 1e-3 * u.traction_torque,
                ..Measurements::default()
            })
        }
    }

    fn can() -> (CanConfig, f64) {
        let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
        let can = rig.config.backend.can.clone().expect("[backend.can]");
        (can, rig.config.control_loop.rate_hz)
    }

    /// The controller and the drives, frames passed between them in memory, on a clock that
    /// advances one period per cycle.
    struct Bench {
        proto: Protocol,
        vr: VirtualRig<Echo>,
        to_drives: TxBuf,
        to_ctrl: TxBuf,
        now_ns: u64,
        period_ns: u64,
        dt: f64,
    }

    impl Bench {
        fn new(faults: &[Fault]) -> Bench {
            let (can, rate) = can();
            let proto = Protocol::new(&can).expect("layout");
            let vr = VirtualRig::with_plant(&can, rate, Echo::default(), faults).expect("rig");
            let mut b = Bench {
                proto,
                vr,
                to_drives: TxBuf::default(),
                to_ctrl: TxBuf::default(),
                now_ns: 1_000_000,
                period_ns: (1e9 / rate) as u64,
                dt: 1.0 / rate,
            };
            b.vr.boot(b.now_ns, &mut b.to_ctrl);
            b.deliver_to_ctrl();
            b.proto.start(b.now_ns, &mut b.to_drives);
            b.deliver_to_drives();
            b.deliver_to_ctrl();
            b
        }

        fn deliver_to_drives(&mut self) {
            for t in self.to_drives.as_slice() {
                self.vr
                    .on_frame(t.iface, &t.frame, self.now_ns, &mut self.to_ctrl);
            }
            self.to_drives.clear();
        }

        fn deliver_to_ctrl(&mut self) {
            for t in self.to_ctrl.as_slice() {
                self.proto.on_frame(t.iface, &t.frame, self.now_ns);
            }
            self.to_ctrl.clear();
        }

        /// One cycle: commands and SYNC out, the drives' answers back, the deadline.
        fn cycle(&mut self, u: &Commands) -> (bool, Result<Measurements, BackendError>) {
            self.now_ns += self.period_ns;
            self.proto.begin_cycle(u, self.now_ns, &mut self.to_drives);
            self.deliver_to_drives();
            self.vr.poll(self.now_ns, &mut self.to_ctrl);
            self.deliver_to_ctrl();
            let complete = self.proto.complete();
            (complete, self.proto.end_cycle(self.now_ns, self.dt))
        }

        fn events(&mut self) -> Vec<Event> {
            std::iter::from_fn(|| self.proto.pop_event()).collect()
        }

        /// Cycles until the first fault; the cycle it came on and the stale cycles before it.
        fn run_to_fault(&mut self, cycles: usize) -> (Option<(usize, &'static str)>, usize) {
            let u = commands(0.0);
            let mut stale = 0;
            for k in 0..cycles {
                match self.cycle(&u).1 {
                    Ok(_) => {}
                    Err(BackendError::Stale) => stale += 1,
                    Err(BackendError::Fault(f)) => return (Some((k, f)), stale),
                }
            }
            (None, stale)
        }
    }

    fn commands(t: f64) -> Commands {
        Commands {
            vertical_left_current: 0.010 + 0.002 * t,
            vertical_right_current: -0.004,
            lateral_current: 0.001 * (10.0 * t).sin(),
            yaw_torque: 500.0,
            traction_torque: -1200.0,
            differential_torque: 40.0,
        }
    }

    #[test]
    fn the_controller_assembles_complete_feedback_every_cycle() {
        let mut b = Bench::new(&[]);
        for d in Drive::ALL {
            assert_eq!(b.vr.state(d), NmtState::Operational, "{}", d.name());
            assert_eq!(b.proto.drive_state(d), Some(NmtState::Operational));
        }
        // Two full rounds of the SYNC counter (every sub-rate PDO many times, the wrap twice).
        for k in 0..480 {
            let u = commands(k as f64 * b.dt);
            let (complete, y) = b.cycle(&u);
            assert!(complete, "cycle {k}: feedback incomplete");
            let y = y.unwrap_or_else(|e| panic!("cycle {k}: {e}"));
            // The command of this SYNC was applied before the step it answers.
            let applied = b.vr.applied();
            assert!((applied.vertical_left_current - u.vertical_left_current).abs() <= 2.5e-6);
            assert!((applied.traction_torque - u.traction_torque).abs() <= 0.5);
            assert!((y.vertical_left_force - 1e6 * applied.vertical_left_current).abs() <= 5.0);
            assert!((y.lateral_force - 1e6 * applied.lateral_current).abs() <= 5.0);
            assert!((y.yaw - 1e-6 * applied.yaw_torque).abs() <= 2.5e-6);
            assert!((y.time - (k + 1) as f64 * b.dt).abs() < 1e-9);
        }
        let s = *b.proto.stats();
        assert_eq!(s.feedback_missing, [0; 6]);
        assert_eq!(s.rx_stale_counter + s.rx_unknown_id + s.rx_wrong_length, 0);
        assert_eq!(b.vr.plant().steps, 480, "one plant step per SYNC counter");
        assert_eq!(b.vr.stats().commands_applied, 6 * 480);
        assert_eq!(b.vr.stats().commands_ignored, 0);
        assert!(b.proto.healthy());
        assert!(
            b.events().iter().all(|e| matches!(
                e,
                Event::DriveState { .. }
                    | Event::NmtSent {
                        command: codec::nmt::START
                    }
            )),
            "only the NMT start and the drives' state changes"
        );
    }

    #[test]
    fn a_silent_node_goes_stale_then_its_heartbeat_is_lost() {
        let mut b = Bench::new(&["silent:yaw@0.1".parse().expect("fault")]);
        let (fault, stale) = b.run_to_fault(2000);
        let (k, what) = fault.expect("a fault");
        assert_eq!(what, "drive heartbeat lost");
        // Stale from the third missing cycle until the consumer time ran out.
        assert!(stale > 0 && k > 100 + stale, "cycle {k}, {stale} stale");
        let ev = b.events();
        assert!(ev.contains(&Event::FeedbackLost {
            drive: Drive::Yaw,
            pdo: 0
        }));
        assert!(ev.contains(&Event::HeartbeatLost(Drive::Yaw)));
        assert!(
            !ev.iter()
                .any(|e| matches!(e, Event::HeartbeatLost(d) if *d != Drive::Yaw))
        );
    }

    #[test]
    fn an_emcy_gives_its_named_alarm_and_a_stop() {
        let mut b = Bench::new(&["emcy:lateral:0xFF01@0.05".parse().expect("fault")]);
        let (fault, stale) = b.run_to_fault(200);
        let (k, what) = fault.expect("a fault");
        assert_eq!(what, "drive emergency (EMCY)");
        assert_eq!(stale, 0);
        assert!((45..=55).contains(&k), "cycle {k}");
        let emcy = b
            .events()
            .into_iter()
            .find_map(|e| match e {
                Event::Emergency { drive, emcy } => Some((drive, emcy)),
                _ => None,
            })
            .expect("an EMCY event");
        assert_eq!(emcy.0, Drive::Lateral);
        assert_eq!(emcy.1.code, 0xFF01);
        assert_eq!(emcy.1.alarm, Alarm::OverPressure);
        assert_eq!(b.vr.stats().emergencies_sent, 1, "sent once");
    }

    #[test]
    fn a_warning_emcy_is_an_alarm_without_a_stop() {
        let mut b = Bench::new(&["emcy:traction:0x8110@0.01".parse().expect("fault")]);
        let (fault, _) = b.run_to_fault(100);
        assert_eq!(fault, None);
        assert!(b.events().iter().any(|e| matches!(
            e,
            Event::Emergency { drive: Drive::Traction, emcy } if emcy.alarm == Alarm::CanOverrun
        )));
    }

    #[test]
    fn corrupt_feedback_is_counted_every_cycle_and_goes_stale() {
        let mut b = Bench::new(&["corrupt:vertical_right@0.02".parse().expect("fault")]);
        let (fault, stale) = b.run_to_fault(100);
        assert_eq!(fault, None, "the heartbeats go on: no backend fault");
        let s = *b.proto.stats();
        let sent = b.vr.stats().corrupt_sent;
        // From 0.02 s on the clock of one period per cycle: every later cycle's frame.
        assert!((75..=82).contains(&sent), "{sent} corrupt frames");
        assert_eq!(s.rx_wrong_length, sent, "each one counted");
        assert_eq!(s.feedback_missing[Drive::VerticalRight.index()], sent);
        assert_eq!(
            s.feedback_missing.iter().sum::<u64>(),
            sent,
            "no other drive"
        );
        // Held for feedback_missing_cycles - 1 cycles, stale from then on.
        let (can, _) = can();
        assert_eq!(
            stale as u64,
            sent - u64::from(can.feedback_missing_cycles - 1)
        );
        assert!(!b.proto.healthy());
        let ev = b.events();
        assert!(ev.contains(&Event::FeedbackLost {
            drive: Drive::VerticalRight,
            pdo: 0
        }));
        // The count is reported at once and then at most every COUNT_REPORT_NS (0.5 s):
        // within 0.1 s, once.
        let counted: Vec<_> = ev
            .iter()
            .filter(|e| matches!(e, Event::Counted { .. }))
            .collect();
        assert_eq!(
            counted,
            [&Event::Counted {
                what: Count::WrongLength,
                total: 1
            }]
        );
    }

    #[test]
    fn a_fault_for_the_second_test_waits_for_it() {
        let mut b = Bench::new(&["emcy:lateral:0xFF01@0.01#2".parse().expect("fault")]);
        assert_eq!(b.vr.tests(), 1);
        assert_eq!(b.run_to_fault(50), (None, 0), "not in the first test");
        b.proto.stop(&mut b.to_drives);
        b.deliver_to_drives();
        b.deliver_to_ctrl();
        // The next test, one heartbeat period later at least (a fresh start).
        b.now_ns += 200_000_000;
        b.proto.start(b.now_ns, &mut b.to_drives);
        b.deliver_to_drives();
        b.deliver_to_ctrl();
        assert_eq!(b.vr.tests(), 2);
        let (fault, _) = b.run_to_fault(50);
        assert_eq!(fault.map(|f| f.1), Some("drive emergency (EMCY)"));
        assert_eq!(b.vr.stats().emergencies_sent, 1);
    }

    #[test]
    fn a_node_that_stops_heartbeating_is_lost_with_its_feedback_complete() {
        let mut b = Bench::new(&["no-heartbeat:differential@0.2".parse().expect("fault")]);
        let (fault, stale) = b.run_to_fault(1000);
        let (k, what) = fault.expect("a fault");
        assert_eq!(what, "drive heartbeat lost");
        assert_eq!(stale, 0);
        // Last heartbeat at or before 0.2 s, consumer time 0.25 s.
        assert!((300..=460).contains(&k), "cycle {k}");
        assert_eq!(b.proto.stats().feedback_missing, [0; 6]);
        assert!(
            b.events()
                .contains(&Event::HeartbeatLost(Drive::Differential))
        );
    }

    #[test]
    fn nmt_stop_ends_the_feedback_and_the_heartbeats_say_stopped() {
        let mut b = Bench::new(&[]);
        for _ in 0..10 {
            assert!(b.cycle(&commands(0.0)).1.is_ok());
        }
        b.proto.stop(&mut b.to_drives);
        b.deliver_to_drives();
        b.deliver_to_ctrl();
        for d in Drive::ALL {
            assert_eq!(b.vr.state(d), NmtState::Stopped);
            assert_eq!(b.proto.drive_state(d), Some(NmtState::Stopped));
        }
        let before = b.vr.stats().frames_tx;
        b.now_ns += 1;
        b.proto
            .begin_cycle(&commands(0.0), b.now_ns, &mut b.to_drives);
        b.deliver_to_drives();
        assert_eq!(b.vr.stats().frames_tx, before, "no PDO while stopped");
        assert_eq!(b.vr.applied(), Commands::default());
    }

    #[test]
    fn faults_parse_and_print() {
        let f: Fault = "emcy:vertical-left:0x2310@1.5".parse().expect("parses");
        assert_eq!(
            f,
            Fault {
                drive: Drive::VerticalLeft,
                kind: FaultKind::Emcy { code: 0x2310 },
                at_s: 1.5,
                test: None,
            }
        );
        assert_eq!(f.to_string().parse::<Fault>(), Ok(f));
        for s in [
            "silent:yaw@0",
            "corrupt:lateral@2",
            "no-heartbeat:traction@0.5",
            "silent:yaw@0.1#3",
        ] {
            let f: Fault = s.parse().expect(s);
            assert_eq!(f.to_string().parse::<Fault>(), Ok(f));
        }
        for bad in [
            "silent:yaw",
            "silent:wheel@1",
            "loud:yaw@1",
            "emcy:yaw@1",
            "emcy:yaw:0x1FFFF@1",
            "silent:yaw@-1",
            "silent:yaw:x@1",
            "silent:yaw@1#0",
            "silent:yaw@1#x",
            "silent:yaw#2",
        ] {
            assert!(bad.parse::<Fault>().is_err(), "{bad}");
        }
    }
}
