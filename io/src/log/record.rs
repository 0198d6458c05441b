//! What one tick leaves in the log ([`Record`]) and what happens between ticks ([`Event`]).
//!
//! Both are `Copy` and of fixed size (no heap), so the real-time thread hands them to the logger
//! through a lock-free queue without allocating. SI units throughout.

use rig_config::Channel;
use rig_plant::plant::{Commands, Measurements};

/// The controller's state in one tick, logged as a small integer code.
///
/// The controller maps its own state machine onto these; the codes are part of the log format
/// (a reader decodes them with [`ControllerState::from_code`]), so a code is never reused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum ControllerState {
    /// Not driving the rig (before the start, after a stop).
    #[default]
    Idle = 0,
    /// Set-up mode: one actuator jogged at a limited rate, the others hold (5.3).
    SetUp = 1,
    /// Manual mode: targets set live by an operator, rate-limited (5.3).
    Manual = 2,
    /// Sequence mode: synchronised segments per channel from the test file (5.3).
    Sequence = 3,
    /// Time-history mode: references interpolated from a CSV (5.3).
    TimeHistory = 4,
    /// References frozen at their last values (operator hold).
    Hold = 5,
    /// Controlled stop in progress (the loading sequence reversed).
    Stopping = 6,
    /// Controlled stop completed.
    Stopped = 7,
    /// Emergency stop.
    EStop = 8,
    /// Stopped by a fault (alarm action, lost feedback).
    Fault = 9,
}

impl ControllerState {
    pub const ALL: [ControllerState; 10] = [
        ControllerState::Idle,
        ControllerState::SetUp,
        ControllerState::Manual,
        ControllerState::Sequence,
        ControllerState::TimeHistory,
        ControllerState::Hold,
        ControllerState::Stopping,
        ControllerState::Stopped,
        ControllerState::EStop,
        ControllerState::Fault,
    ];

    pub fn code(self) -> u8 {
        self as u8
    }

    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            ControllerState::Idle => "idle",
            ControllerState::SetUp => "set_up",
            ControllerState::Manual => "manual",
            ControllerState::Sequence => "sequence",
            ControllerState::TimeHistory => "time_history",
            ControllerState::Hold => "hold",
            ControllerState::Stopping => "stopping",
            ControllerState::Stopped => "stopped",
            ControllerState::EStop => "e_stop",
            ControllerState::Fault => "fault",
        }
    }
}

/// Everything one tick logs: time, references, commands, feedback, state and timing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    /// Controller time since the start of the run, s.
    pub time: f64,
    /// Tick number from 0.
    pub tick: u64,
    /// References r_i(t) after the supervisor, in [`Channel::ALL`] order (N, N, N, rad, m/s, m/s).
    pub references: [f64; 6],
    /// Commands u_i sent to the backend this tick.
    pub commands: Commands,
    /// Feedback y_i received this tick, contact forces included.
    pub feedback: Measurements,
    /// Controller state during the tick.
    pub state: ControllerState,
    /// How late the loop woke after its absolute deadline, ns.
    pub wake_latency_ns: u64,
    /// Time from wake-up to the commands sent, ns.
    pub compute_ns: u64,
}

impl Record {
    /// The reference of one channel.
    pub fn reference(&self, channel: Channel) -> f64 {
        self.references[channel.index()]
    }
}

/// What an [`Event`] tells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum EventKind {
    /// A mode or state change; `code` is the new [`ControllerState`] code by convention.
    #[default]
    ModeChange = 1,
    /// A warning threshold crossed.
    Warning = 2,
    /// An alarm threshold crossed (its action follows).
    Alarm = 3,
    /// A controlled stop started or a stop step completed.
    Stop = 4,
    /// An emergency stop.
    EStop = 5,
    /// An operator command received.
    OperatorCommand = 6,
    /// Something the backend noticed: on CAN an EMCY, a heartbeat or feedback lost or back,
    /// an NMT command sent or a drive's NMT state, a bus error, frame counts (wrong length,
    /// unknown id, stale counter, ENOBUFS). `code` is the backend's number of it
    /// (`rig_io::can::Event::code`).
    Backend = 7,
}

impl EventKind {
    pub const ALL: [EventKind; 7] = [
        EventKind::ModeChange,
        EventKind::Warning,
        EventKind::Alarm,
        EventKind::Stop,
        EventKind::EStop,
        EventKind::OperatorCommand,
        EventKind::Backend,
    ];

    pub fn code(self) -> u8 {
        self as u8
    }

    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            EventKind::ModeChange => "mode_change",
            EventKind::Warning => "warning",
            EventKind::Alarm => "alarm",
            EventKind::Stop => "stop",
            EventKind::EStop => "e_stop",
            EventKind::OperatorCommand => "operator_command",
            EventKind::Backend => "backend",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// Capacity of an event's text, bytes of UTF-8.
pub const EVENT_TEXT_CAPACITY: usize = 63;

/// A short UTF-8 text stored inline (64 bytes in all): longer texts are cut at a character
/// boundary.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct EventText {
    len: u8,
    bytes: [u8; EVENT_TEXT_CAPACITY],
}

impl EventText {
    pub const EMPTY: EventText = EventText {
        len: 0,
        bytes: [0; EVENT_TEXT_CAPACITY],
    };

    /// Copies `text`, cut to at most [`EVENT_TEXT_CAPACITY`] bytes at a character boundary.
    /// Does not allocate.
    pub fn new(text: &str) -> Self {
        let mut n = text.len().min(EVENT_TEXT_CAPACITY);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        let mut bytes = [0; EVENT_TEXT_CAPACITY];
        bytes[..n].copy_from_slice(&text.as_bytes()[..n]);
        EventText {
            len: n as u8,
            bytes,
        }
    }

    pub fn as_str(&self) -> &str {
        // Only whole characters are ever copied in, so this cannot fail; stay total anyway.
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Appends, cutting at [`EVENT_TEXT_CAPACITY`] at a character boundary (never an error, never
/// an allocation): `write!(text, ...)` formats an event's text in place.
impl std::fmt::Write for EventText {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let at = usize::from(self.len);
        let mut n = s.len().min(EVENT_TEXT_CAPACITY - at);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.bytes[at..at + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n as u8;
        Ok(())
    }
}

impl Default for EventText {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl std::fmt::Debug for EventText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl std::fmt::Display for EventText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Something that happened: a mode change, a warning, an alarm, a stop, an E-stop, an operator
/// command. Fixed size: a kind, a code, two values and a short text.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Event {
    /// Controller time, s.
    pub time: f64,
    /// Tick during which it happened.
    pub tick: u64,
    pub kind: EventKind,
    /// Meaning set by the kind (a state code, a channel index, a threshold number...).
    pub code: u16,
    /// Two values, e.g. the measured value and the threshold, in SI units.
    pub a: f64,
    pub b: f64,
    pub text: EventText,
}

impl Event {
    /// An event; `text` is cut to [`EVENT_TEXT_CAPACITY`] bytes. Does not allocate.
    pub fn new(
        time: f64,
        tick: u64,
        kind: EventKind,
        code: u16,
        a: f64,
        b: f64,
        text: &str,
    ) -> Self {
        Event {
            time,
            tick,
            kind,
            code,
            a,
            b,
            text: EventText::new(text),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_cut_at_a_character_boundary() {
        let long = "é".repeat(40); // 80 bytes
        let t = EventText::new(&long);
        assert_eq!(t.as_str().len(), 62);
        assert!(long.starts_with(t.as_str()));
        assert_eq!(EventText::new("alarm").as_str(), "alarm");
        assert!(EventText::new("").is_empty());
        assert_eq!(std::mem::size_of::<EventText>(), 64);
    }

    #[test]
    fn formatting_appends_and_cuts_at_a_character_boundary() {
        use std::fmt::Write;
        let mut t = EventText::EMPTY;
        let drive = "lateral";
        write!(t, "{drive} drive: EMCY {:#06x}", 0xFF01).unwrap();
        assert_eq!(t.as_str(), "lateral drive: EMCY 0xff01");
        let mut t = EventText::new(&"a".repeat(61));
        write!(t, "é€").unwrap();
        assert_eq!(t.as_str(), format!("{}é", "a".repeat(61)));
    }

    #[test]
    fn codes_round_trip() {
        for s in ControllerState::ALL {
            assert_eq!(ControllerState::from_code(s.code()), Some(s));
        }
        for k in EventKind::ALL {
            assert_eq!(EventKind::from_code(k.code()), Some(k));
            assert_eq!(EventKind::from_name(k.name()), Some(k));
        }
        assert_eq!(ControllerState::from_code(200), None);
        assert_eq!(EventKind::from_code(0), None);
    }
}
