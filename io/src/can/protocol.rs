//! The controller's side of the protocol as a state machine that takes and returns frames: what
//! to send each cycle, how to assemble feedback from what arrives, counters, timeouts and
//! alarms. No OS calls, no clock (times come in as nanoseconds), no allocation after
//! [`Protocol::new`]; the transport (or a test) moves the frames.
//!
//! One cycle, in the CiA 301 manner:
//!
//! 1. [`Protocol::begin_cycle`]: one command PDO per drive, each carrying the counter c of the
//!    SYNC that follows, then SYNC(c) on every interface (c runs 1 ..= 240), and the
//!    controller's heartbeat when it is due. A drive applies the command at the SYNC.
//! 2. Each drive answers SYNC(c) with its feedback PDOs due at c (every PDO on every SYNC,
//!    the wheelset PDOs of the yaw node and the speeds PDO of the traction node on every 4th or
//!    8th, staggered), each carrying c back. [`Protocol::on_frame`] takes them as they come.
//! 3. [`Protocol::end_cycle`] at the deadline: measurements, or stale when a drive's feedback
//!    has been missing for `feedback_missing_cycles` cycles, or a fault the first cycle one is
//!    seen (bus off, a drive's heartbeat lost, a stopping EMCY).
//!
//! A frame of wrong length, unknown identifier or a counter other than the current SYNC's
//! (a late answer to an earlier SYNC) is counted in [`Stats`] and ignored. A feedback PDO once
//! lost (missing `feedback_missing_cycles` cycles in a row) is no longer awaited: the cycle is
//! complete without it (a silent drive does not hold every cycle to its deadline), and it is
//! taken again, and reported back, as soon as it arrives with the current counter.
//!
//! Everything noticed becomes an [`Event`] in a fixed ring ([`Protocol::pop_event`]): EMCYs,
//! feedback and heartbeats lost and back, the drives' NMT states, the NMT commands sent, bus
//! errors, and the frame counters ([`Count`]: wrong length, unknown id, stale counter, ENOBUFS,
//! transmit errors) whenever they grew, the first growth at once and then at most every
//! [`COUNT_REPORT_NS`] (a drive sending corrupt frames every cycle does not flood the log).

use super::codec::{
    self, Alarm, BusError, Emergency, Frame, Kind, MessageDef, NmtState, SYNC_OVERFLOW, Severity,
};
use crate::backend::BackendError;
use rig_config::rig::{CanConfig, Drive};
use rig_plant::plant::{Commands, Measurements};
use std::fmt;
use thiserror::Error;

/// Why a bus layout cannot be run.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ProtocolError {
    #[error("{0} interfaces (one or two)")]
    Interfaces(usize),
    #[error("the {0} drive's interface is not among backend.can.interfaces")]
    NoInterface(&'static str),
    #[error("the {0} drive's COB-IDs do not fit its {1} feedback PDOs")]
    TpdoCount(&'static str, usize),
}

/// Largest number of frames one call puts out.
pub const MAX_TX: usize = 32;

/// A frame to send on interface `iface` (index into `backend.can.interfaces`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxFrame {
    pub iface: u8,
    pub frame: Frame,
}

/// Frames to send, in order; fixed capacity.
#[derive(Debug, Clone)]
pub struct TxBuf {
    frames: [TxFrame; MAX_TX],
    len: usize,
}

impl Default for TxBuf {
    fn default() -> Self {
        TxBuf {
            frames: [TxFrame::default(); MAX_TX],
            len: 0,
        }
    }
}

impl TxBuf {
    pub fn clear(&mut self) {
        self.len = 0;
    }
    pub(crate) fn push(&mut self, iface: u8, frame: Frame) -> bool {
        match self.frames.get_mut(self.len) {
            Some(slot) => {
                *slot = TxFrame { iface, frame };
                self.len += 1;
                true
            }
            None => false,
        }
    }
    pub fn as_slice(&self) -> &[TxFrame] {
        &self.frames[..self.len]
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Something the protocol noticed, for the run's log and the operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// A drive sent an emergency message.
    Emergency {
        drive: Drive,
        emcy: Emergency,
    },
    /// A feedback PDO (0-based index) has been missing for the configured number of cycles.
    FeedbackLost {
        drive: Drive,
        pdo: u8,
    },
    FeedbackBack {
        drive: Drive,
        pdo: u8,
    },
    /// No heartbeat from the drive within the consumer time.
    HeartbeatLost(Drive),
    HeartbeatBack(Drive),
    /// The drive's heartbeat reports a new NMT state.
    DriveState {
        drive: Drive,
        state: NmtState,
    },
    BusOff {
        iface: u8,
    },
    ErrorPassive {
        iface: u8,
    },
    ErrorWarning {
        iface: u8,
    },
    /// The controller is error active again.
    BackToErrorActive {
        iface: u8,
    },
    BusRestarted {
        iface: u8,
    },
    /// A frame counter grew: its total so far.
    Counted {
        what: Count,
        total: u64,
    },
    /// A command was beyond its PDO's range and went out saturated.
    CommandSaturated(Drive),
    /// The controller sent an NMT command to all nodes ([`codec::nmt`]).
    NmtSent {
        command: u8,
    },
}

/// The frame counters of [`Stats`] that are reported as [`Event::Counted`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    WrongLength,
    UnknownId,
    StaleCounter,
    /// Frames not sent because the transmit queue was full (ENOBUFS).
    TxDropped,
    TxErrors,
}

impl Count {
    pub const ALL: [Count; 5] = [
        Count::WrongLength,
        Count::UnknownId,
        Count::StaleCounter,
        Count::TxDropped,
        Count::TxErrors,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Count::WrongLength => "frames of wrong length",
            Count::UnknownId => "frames of unknown id",
            Count::StaleCounter => "frames with a stale counter",
            Count::TxDropped => "frames dropped on a full transmit queue (ENOBUFS)",
            Count::TxErrors => "transmit errors",
        }
    }

    /// The counter's value in `s`.
    pub fn of(self, s: &Stats) -> u64 {
        match self {
            Count::WrongLength => s.rx_wrong_length,
            Count::UnknownId => s.rx_unknown_id,
            Count::StaleCounter => s.rx_stale_counter,
            Count::TxDropped => s.tx_dropped,
            Count::TxErrors => s.tx_errors,
        }
    }
}

/// A frame counter that keeps growing is reported at most this often, ns.
pub const COUNT_REPORT_NS: u64 = 500_000_000;

impl Event {
    pub fn severity(&self) -> Severity {
        match self {
            Event::Emergency { emcy, .. } => emcy.alarm.severity(),
            Event::HeartbeatLost(_) | Event::BusOff { .. } => Severity::Stop,
            Event::DriveState {
                state: NmtState::BootUp | NmtState::Stopped,
                ..
            } => Severity::Stop,
            Event::FeedbackLost { .. }
            | Event::ErrorPassive { .. }
            | Event::ErrorWarning { .. }
            | Event::Counted { .. }
            | Event::CommandSaturated(_) => Severity::Warning,
            _ => Severity::Info,
        }
    }

    /// The event's number in the run log's `code` field (stable: part of the log format).
    pub fn code(&self) -> u16 {
        match self {
            Event::Emergency { .. } => 1,
            Event::FeedbackLost { .. } => 2,
            Event::FeedbackBack { .. } => 3,
            Event::HeartbeatLost(_) => 4,
            Event::HeartbeatBack(_) => 5,
            Event::DriveState { .. } => 6,
            Event::BusOff { .. } => 7,
            Event::ErrorPassive { .. } => 8,
            Event::ErrorWarning { .. } => 9,
            Event::BackToErrorActive { .. } => 10,
            Event::BusRestarted { .. } => 11,
            Event::CommandSaturated(_) => 12,
            Event::NmtSent { .. } => 13,
            Event::Counted { what, .. } => 20 + what.index() as u16,
        }
    }

    /// The event's two values in the run log (`a`, `b`): the drive's index (or the
    /// interface's) and what it reported (EMCY code, PDO index, NMT state byte; a count's
    /// total is `a`).
    pub fn values(&self) -> (f64, f64) {
        let d = |d: &Drive| d.index() as f64;
        match self {
            Event::Emergency { drive, emcy } => (d(drive), f64::from(emcy.code)),
            Event::FeedbackLost { drive, pdo } | Event::FeedbackBack { drive, pdo } => {
                (d(drive), f64::from(*pdo))
            }
            Event::HeartbeatLost(drive)
            | Event::HeartbeatBack(drive)
            | Event::CommandSaturated(drive) => (d(drive), 0.0),
            Event::DriveState { drive, state } => (d(drive), f64::from(state.byte())),
            Event::BusOff { iface }
            | Event::ErrorPassive { iface }
            | Event::ErrorWarning { iface }
            | Event::BackToErrorActive { iface }
            | Event::BusRestarted { iface } => (f64::from(*iface), 0.0),
            Event::NmtSent { command } => (f64::from(*command), 0.0),
            Event::Counted { total, .. } => (*total as f64, 0.0),
        }
    }
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Event::Emergency { drive, emcy } => write!(
                f,
                "{} drive: EMCY {:#06x} {} (error register {:#04x})",
                drive.name(),
                emcy.code,
                emcy.alarm.name(),
                emcy.register
            ),
            Event::FeedbackLost { drive, pdo } => {
                write!(
                    f,
                    "{} drive: feedback PDO {} missing",
                    drive.name(),
                    pdo + 1
                )
            }
            Event::FeedbackBack { drive, pdo } => {
                write!(f, "{} drive: feedback PDO {} back", drive.name(), pdo + 1)
            }
            Event::HeartbeatLost(d) => write!(f, "{} drive: heartbeat lost", d.name()),
            Event::HeartbeatBack(d) => write!(f, "{} drive: heartbeat back", d.name()),
            Event::DriveState { drive, state } => {
                write!(f, "{} drive: NMT state {state:?}", drive.name())
            }
            Event::BusOff { iface } => write!(f, "interface {iface}: bus off"),
            Event::ErrorPassive { iface } => write!(f, "interface {iface}: error passive"),
            Event::ErrorWarning { iface } => write!(f, "interface {iface}: error warning"),
            Event::BackToErrorActive { iface } => write!(f, "interface {iface}: error active"),
            Event::BusRestarted { iface } => write!(f, "interface {iface}: restarted"),
            Event::Counted { what, total } => write!(f, "{total} {} so far", what.name()),
            Event::CommandSaturated(d) => write!(f, "{} drive: command saturated", d.name()),
            Event::NmtSent { command } => {
                let what = match *command {
                    codec::nmt::START => "start",
                    codec::nmt::STOP => "stop",
                    codec::nmt::PRE_OPERATIONAL => "enter pre-operational",
                    codec::nmt::RESET_NODE => "reset node",
                    codec::nmt::RESET_COMMUNICATION => "reset communication",
                    _ => "unknown command",
                };
                write!(f, "NMT {what} sent to all nodes")
            }
        }
    }
}

/// Counters of everything that went past.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    pub cycles: u64,
    pub frames_tx: u64,
    pub frames_rx: u64,
    /// Frames not sent because the transmit queue was full (ENOBUFS), not retried.
    pub tx_dropped: u64,
    /// Other transmit errors.
    pub tx_errors: u64,
    pub rx_unknown_id: u64,
    pub rx_wrong_length: u64,
    /// Feedback whose counter is not the current SYNC's (late, or a repeat).
    pub rx_stale_counter: u64,
    /// Expected feedback PDOs that did not arrive before the deadline, per drive.
    pub feedback_missing: [u64; 6],
    pub error_frames: u64,
    pub emergencies: u64,
    pub saturated_commands: u64,
    /// Events that fell off the full event queue.
    pub events_dropped: u64,
}

const EVENTS: usize = 64;
const MAX_SLOTS: usize = 16;
const MAX_RX: usize = 48;

#[derive(Debug, Clone, Copy)]
struct Slot {
    drive: Drive,
    pdo: u8,
    def: &'static MessageDef,
    /// Sent every cycle (closes a loop): its absence keeps the measurements' time still.
    every_cycle: bool,
    expected: bool,
    received: bool,
    missed: u32,
    lost: bool,
}

#[derive(Debug, Clone, Copy)]
enum Rx {
    Tpdo(usize),
    Emcy(Drive),
    Heartbeat(Drive),
}

#[derive(Debug, Clone, Copy)]
struct RxEntry {
    iface: u8,
    id: u32,
    rx: Rx,
}

#[derive(Debug, Clone, Copy)]
struct DriveState {
    iface: u8,
    node: u8,
    rpdo: u16,
    heard_ns: u64,
    heartbeat_lost: bool,
    state: Option<NmtState>,
    /// Its heartbeat said operational since the latest start.
    operational_since_start: bool,
    saturating: bool,
}

/// The controller's side of the bus, for one or two interfaces.
#[derive(Debug, Clone)]
pub struct Protocol {
    n_ifaces: u8,
    controller_node: u8,
    drives: [DriveState; 6],
    slots: [Option<Slot>; MAX_SLOTS],
    rx: [Option<RxEntry>; MAX_RX],
    missing_limit: u32,
    heartbeat_period_ns: u64,
    heartbeat_timeout_ns: u64,
    next_heartbeat_ns: u64,
    running: bool,
    counter: u8,
    time: f64,
    y: Measurements,
    pending_fault: Option<&'static str>,
    /// Per [`Count`]: the total last reported and when.
    reported: [u64; 5],
    reported_ns: [u64; 5],
    events: [Option<Event>; EVENTS],
    ev_head: usize,
    ev_len: usize,
    stats: Stats,
}

impl Protocol {
    pub fn new(can: &CanConfig) -> Result<Protocol, ProtocolError> {
        let n = can.interfaces.len();
        if !(1..=2).contains(&n) {
            return Err(ProtocolError::Interfaces(n));
        }
        let blank = DriveState {
            iface: 0,
            node: 0,
            rpdo: 0,
            heard_ns: 0,
            heartbeat_lost: false,
            state: None,
            operational_since_start: false,
            saturating: false,
        };
        let mut drives = [blank; 6];
        let mut slots = [None; MAX_SLOTS];
        let mut rx = [None; MAX_RX];
        let (mut ns, mut nr) = (0usize, 0usize);
        for d in Drive::ALL {
            let plan = can.plan(d);
            let iface = plan.interface.ok_or(ProtocolError::NoInterface(d.name()))? as u8;
            let defs = codec::tpdos(d);
            if defs.len() != plan.tpdo_count {
                return Err(ProtocolError::TpdoCount(d.name(), defs.len()));
            }
            drives[d.index()] = DriveState {
                iface,
                node: plan.node_id,
                rpdo: plan.rpdo,
                ..blank
            };
            for (k, def) in defs.iter().enumerate() {
                slots[ns] = Some(Slot {
                    drive: d,
                    pdo: k as u8,
                    def,
                    every_cycle: def.every == 1,
                    expected: false,
                    received: false,
                    missed: 0,
                    lost: false,
                });
                rx[nr] = Some(RxEntry {
                    iface,
                    id: u32::from(plan.tpdo[k]),
                    rx: Rx::Tpdo(ns),
                });
                ns += 1;
                nr += 1;
            }
            rx[nr] = Some(RxEntry {
                iface,
                id: u32::from(plan.emcy),
                rx: Rx::Emcy(d),
            });
            rx[nr + 1] = Some(RxEntry {
                iface,
                id: u32::from(plan.heartbeat),
                rx: Rx::Heartbeat(d),
            });
            nr += 2;
        }
        Ok(Protocol {
            n_ifaces: n as u8,
            controller_node: can.controller_node_id,
            drives,
            slots,
            rx,
            missing_limit: can.feedback_missing_cycles.max(1),
            heartbeat_period_ns: u64::from(can.heartbeat_period_ms) * 1_000_000,
            heartbeat_timeout_ns: u64::from(can.heartbeat_timeout_ms) * 1_000_000,
            next_heartbeat_ns: 0,
            running: false,
            counter: 0,
            time: 0.0,
            y: Measurements::default(),
            pending_fault: None,
            reported: [0; 5],
            reported_ns: [0; 5],
            events: [None; EVENTS],
            ev_head: 0,
            ev_len: 0,
            stats: Stats::default(),
        })
    }

    pub fn interfaces(&self) -> usize {
        usize::from(self.n_ifaces)
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The latest measurements (held values where feedback is missing).
    pub fn measurements(&self) -> &Measurements {
        &self.y
    }

    /// The SYNC counter of the current cycle (0 before the first).
    pub fn sync_counter(&self) -> u8 {
        self.counter
    }

    /// The next event, oldest first.
    pub fn pop_event(&mut self) -> Option<Event> {
        if self.ev_len == 0 {
            return None;
        }
        let e = self.events[self.ev_head].take();
        self.ev_head = (self.ev_head + 1) % EVENTS;
        self.ev_len -= 1;
        e
    }

    fn event(&mut self, e: Event) {
        if self.ev_len == EVENTS {
            self.ev_head = (self.ev_head + 1) % EVENTS;
            self.ev_len -= 1;
            self.stats.events_dropped += 1;
        }
        self.events[(self.ev_head + self.ev_len) % EVENTS] = Some(e);
        self.ev_len += 1;
    }

    fn fault(&mut self, what: &'static str) {
        if self.pending_fault.is_none() {
            self.pending_fault = Some(what);
        }
    }

    fn send(&mut self, out: &mut TxBuf, iface: u8, f: Frame) {
        if out.push(iface, f) {
            self.stats.frames_tx += 1;
        } else {
            self.stats.tx_errors += 1;
        }
    }

    /// Test start: NMT start (all nodes) on every interface and the controller's first
    /// heartbeat; the drives' heartbeat consumer times start now.
    pub fn start(&mut self, now_ns: u64, out: &mut TxBuf) {
        for i in 0..self.n_ifaces {
            self.send(out, i, codec::nmt_frame(codec::nmt::START, 0));
            self.send(
                out,
                i,
                codec::heartbeat_frame(self.controller_node, NmtState::Operational),
            );
        }
        self.event(Event::NmtSent {
            command: codec::nmt::START,
        });
        for d in self.drives.iter_mut() {
            d.heard_ns = now_ns;
            d.heartbeat_lost = false;
            d.operational_since_start = false;
        }
        self.next_heartbeat_ns = now_ns.saturating_add(self.heartbeat_period_ns);
        self.running = true;
    }

    /// Test end: zero commands, then NMT stop (all nodes) on every interface.
    pub fn stop(&mut self, out: &mut TxBuf) {
        for d in Drive::ALL {
            let s = self.drives[d.index()];
            let (f, _) = codec::encode_command(d, s.rpdo, 0.0, self.counter);
            self.send(out, s.iface, f);
        }
        for i in 0..self.n_ifaces {
            self.send(out, i, codec::nmt_frame(codec::nmt::STOP, 0));
        }
        self.event(Event::NmtSent {
            command: codec::nmt::STOP,
        });
        self.running = false;
    }

    /// Reports every frame counter that grew since its last report, now (the end of a test:
    /// the log gets the final totals).
    pub fn report_counts(&mut self, now_ns: u64) {
        self.counts(now_ns, true);
    }

    /// [`Event::Counted`] for the counters that grew: at once the first time, then when
    /// [`COUNT_REPORT_NS`] has passed since the last report; every one that grew when `all`.
    fn counts(&mut self, now_ns: u64, all: bool) {
        for what in Count::ALL {
            let i = what.index();
            let total = what.of(&self.stats);
            if total > self.reported[i]
                && (all
                    || self.reported[i] == 0
                    || now_ns.saturating_sub(self.reported_ns[i]) >= COUNT_REPORT_NS)
            {
                self.reported[i] = total;
                self.reported_ns[i] = now_ns;
                self.event(Event::Counted { what, total });
            }
        }
    }

    /// Frames of one cycle: the commands, SYNC, and the heartbeat when due.
    pub fn begin_cycle(&mut self, u: &Commands, now_ns: u64, out: &mut TxBuf) {
        self.counter = if self.counter >= SYNC_OVERFLOW {
            1
        } else {
            self.counter + 1
        };
        let c = self.counter;
        let values = [
            u.vertical_left_current,
            u.vertical_right_current,
            u.lateral_current,
            u.yaw_torque,
            u.traction_torque,
            u.differential_torque,
        ];
        for d in Drive::ALL {
            let s = self.drives[d.index()];
            let (f, sat) = codec::encode_command(d, s.rpdo, values[d.index()], c);
            if sat {
                self.stats.saturated_commands += 1;
                if !s.saturating {
                    self.event(Event::CommandSaturated(d));
                }
            }
            self.drives[d.index()].saturating = sat;
            self.send(out, s.iface, f);
        }
        for i in 0..self.n_ifaces {
            self.send(out, i, codec::sync_frame(c));
        }
        if self.running && now_ns >= self.next_heartbeat_ns {
            for i in 0..self.n_ifaces {
                self.send(
                    out,
                    i,
                    codec::heartbeat_frame(self.controller_node, NmtState::Operational),
                );
            }
            self.next_heartbeat_ns = self
                .next_heartbeat_ns
                .saturating_add(self.heartbeat_period_ns)
                .max(now_ns);
        }
        for s in self.slots.iter_mut().flatten() {
            s.expected = s.def.due(c);
            s.received = false;
        }
    }

    /// The transport could not queue a frame (ENOBUFS): counted (and reported as
    /// [`Count::TxDropped`]), not retried.
    pub fn tx_dropped(&mut self) {
        self.stats.tx_dropped += 1;
        self.stats.frames_tx = self.stats.frames_tx.saturating_sub(1);
    }

    /// Another transmit error on `iface`.
    pub fn tx_error(&mut self) {
        self.stats.tx_errors += 1;
        self.stats.frames_tx = self.stats.frames_tx.saturating_sub(1);
    }

    /// A data frame received on `iface` at `now_ns`.
    pub fn on_frame(&mut self, iface: u8, f: &Frame, now_ns: u64) {
        self.stats.frames_rx += 1;
        if f.extended || f.remote {
            self.stats.rx_unknown_id += 1;
            return;
        }
        let entry = self
            .rx
            .iter()
            .flatten()
            .find(|e| e.iface == iface && e.id == f.id)
            .copied();
        let Some(entry) = entry else {
            self.stats.rx_unknown_id += 1;
            return;
        };
        match entry.rx {
            Rx::Tpdo(i) => {
                let Some(mut slot) = self.slots[i] else {
                    return;
                };
                if f.len != slot.def.len {
                    self.stats.rx_wrong_length += 1;
                    return;
                }
                let counter = slot
                    .def
                    .signal(codec::Role::Counter)
                    .map_or(0, |s| s.raw(f.payload()) as u8);
                if counter != self.counter || !slot.expected || slot.received {
                    self.stats.rx_stale_counter += 1;
                    return;
                }
                codec::decode_feedback(slot.def, f.payload(), &mut self.y);
                slot.received = true;
                self.slots[i] = Some(slot);
            }
            Rx::Emcy(d) => {
                if f.len != codec::emcy(d).len {
                    self.stats.rx_wrong_length += 1;
                    return;
                }
                let emcy = codec::decode_emcy(f.payload());
                self.stats.emergencies += 1;
                self.event(Event::Emergency { drive: d, emcy });
                if emcy.alarm.severity() == Severity::Stop {
                    self.fault("drive emergency (EMCY)");
                }
            }
            Rx::Heartbeat(d) => {
                if f.len != codec::heartbeat(d).len {
                    self.stats.rx_wrong_length += 1;
                    return;
                }
                let state = NmtState::from_byte(f.data[0]);
                let s = &mut self.drives[d.index()];
                s.heard_ns = now_ns;
                let back = s.heartbeat_lost;
                s.heartbeat_lost = false;
                let changed = s.state != Some(state);
                s.state = Some(state);
                // A drive stopped before the start may still say so once after it (its
                // heartbeat crossed the NMT start): only a stop after it was operational, or a
                // reboot, is a fault. A drive that stays stopped sends no feedback: the
                // watchdog's.
                let left = match state {
                    NmtState::BootUp => true,
                    NmtState::Stopped => s.operational_since_start,
                    _ => false,
                };
                s.operational_since_start |= state == NmtState::Operational;
                if back {
                    self.event(Event::HeartbeatBack(d));
                }
                if changed {
                    self.event(Event::DriveState { drive: d, state });
                    if self.running && left {
                        self.fault("drive left the operational state");
                    }
                }
            }
        }
    }

    /// A read that was no CAN frame (wrong size from the socket): counted as wrong length.
    pub fn on_malformed(&mut self) {
        self.stats.frames_rx += 1;
        self.stats.rx_wrong_length += 1;
    }

    /// An error frame received on `iface`.
    pub fn on_bus_error(&mut self, iface: u8, e: &BusError) {
        self.stats.error_frames += 1;
        if e.bus_off {
            self.event(Event::BusOff { iface });
            self.fault("CAN bus off");
        }
        if e.error_passive {
            self.event(Event::ErrorPassive { iface });
        } else if e.error_warning {
            self.event(Event::ErrorWarning { iface });
        }
        if e.back_to_active {
            self.event(Event::BackToErrorActive { iface });
        }
        if e.restarted {
            self.event(Event::BusRestarted { iface });
        }
    }

    /// Has every feedback PDO due this cycle arrived, lost ones aside? (The transport may stop
    /// waiting.)
    pub fn complete(&self) -> bool {
        self.slots
            .iter()
            .flatten()
            .all(|s| !s.expected || s.received || s.lost)
    }

    /// The cycle's result at its deadline `now_ns`; `dt` is the cycle's length, s.
    pub fn end_cycle(&mut self, now_ns: u64, dt: f64) -> Result<Measurements, BackendError> {
        self.stats.cycles += 1;
        self.time += dt;
        let mut control_fresh = true;
        let mut any_lost = false;
        for i in 0..MAX_SLOTS {
            let Some(mut s) = self.slots[i] else {
                continue;
            };
            if s.expected {
                if s.received {
                    s.missed = 0;
                    if s.lost {
                        s.lost = false;
                        self.event(Event::FeedbackBack {
                            drive: s.drive,
                            pdo: s.pdo,
                        });
                    }
                } else {
                    s.missed = s.missed.saturating_add(1);
                    self.stats.feedback_missing[s.drive.index()] += 1;
                    if s.every_cycle {
                        control_fresh = false;
                    }
                    if s.missed >= self.missing_limit && !s.lost {
                        s.lost = true;
                        self.event(Event::FeedbackLost {
                            drive: s.drive,
                            pdo: s.pdo,
                        });
                    }
                }
            }
            any_lost |= s.lost;
            self.slots[i] = Some(s);
        }
        if self.running {
            for d in Drive::ALL {
                let s = self.drives[d.index()];
                if !s.heartbeat_lost
                    && now_ns.saturating_sub(s.heard_ns) > self.heartbeat_timeout_ns
                {
                    self.drives[d.index()].heartbeat_lost = true;
                    self.event(Event::HeartbeatLost(d));
                    self.fault("drive heartbeat lost");
                }
            }
        }
        self.counts(now_ns, false);
        if control_fresh {
            self.y.time = self.time;
        }
        if let Some(f) = self.pending_fault.take() {
            return Err(BackendError::Fault(f));
        }
        if any_lost {
            return Err(BackendError::Stale);
        }
        Ok(self.y)
    }

    /// Latched alarms: is any drive's heartbeat lost, or any feedback PDO lost?
    pub fn healthy(&self) -> bool {
        self.drives.iter().all(|d| !d.heartbeat_lost)
            && self.slots.iter().flatten().all(|s| !s.lost)
    }

    /// Node id and interface of a drive.
    pub fn node(&self, d: Drive) -> (u8, u8) {
        let s = self.drives[d.index()];
        (s.node, s.iface)
    }

    /// The heartbeat producer period, ns.
    pub fn heartbeat_period_ns(&self) -> u64 {
        self.heartbeat_period_ns
    }

    /// The last NMT state a drive's heartbeat reported.
    pub fn drive_state(&self, d: Drive) -> Option<NmtState> {
        self.drives[d.index()].state
    }

    /// Which feedback PDO definition a (interface, id) belongs to, for decoders of captures.
    pub fn classify(&self, iface: u8, id: u32) -> Option<Kind> {
        let e = self
            .rx
            .iter()
            .flatten()
            .find(|e| e.iface == iface && e.id == id)?;
        Some(match e.rx {
            Rx::Tpdo(i) => {
                let s = self.slots[i]?;
                Kind::Tpdo(s.drive, usize::from(s.pdo))
            }
            Rx::Emcy(d) => Kind::Emcy(d),
            Rx::Heartbeat(d) => Kind::Heartbeat(d),
        })
    }
}

/// Alarm of an emergency, for callers that only want the name.
pub fn alarm_name(a: Alarm) -> &'static str {
    a.name()
}
