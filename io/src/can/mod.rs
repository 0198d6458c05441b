//! The rig's drives on CAN, in the CiA 301 manner (DESIGN.md, "CAN").
//!
//! - [`codec`]: the frame table and the wire encoding (the layout of `io/can/rig.dbc`, checked
//!   against it by a test), EMCY codes and their alarms, SocketCAN error frames.
//! - [`protocol`]: the controller's side as a state machine on frames: SYNC, command and
//!   feedback PDOs, counters, heartbeats, EMCY, NMT, feedback deadlines. No OS calls.
//! - [`budget`]: worst-case bus load of each interface; `rig check-config` refuses > 70 %.
//! - [`dbc`]: the DBC file itself and the comparison of a parsed DBC with the codec's table.
//! - [`transport`]: SocketCAN sockets and [`transport::CanBackend`], the
//!   [`crate::backend::Backend`] of a physical (or virtual, on vcan) rig. The only file here
//!   that touches the OS.
//!
//! Frames, identifiers and signals (node ids of the shipped rig; `cob_ids` in the rig file
//! move them):
//!
//! | COB-ID | frame | bytes | every | signals (raw bits, resolution) |
//! |---|---|---|---|---|
//! | 0x000 | NMT | 2 | acyclic | Command u8 (1 start, 2 stop), Node u8 (0 all) |
//! | 0x080 | SYNC | 1 | cycle | Counter u8 1 ..= 240 |
//! | 0x200+n | `<Drive>_Command` (RPDO1) | 3 | cycle | Command i16 (5 uA; yaw 2, traction 1, differential 0.2 N m), Counter u8 |
//! | 0x180+n | `VerticalLeft/VerticalRight/Lateral_Feedback` | 5 | cycle | Force i16 10 N, Stroke i16 5 um, Counter |
//! | 0x184 | `Yaw_Feedback` | 3 | cycle | Yaw i16 5 urad, Counter |
//! | 0x284 | `Yaw_WheelsetMotion` | 5 | 8th SYNC (c = 6 mod 8) | WheelsetLateral i16 5 um, WheelsetYaw i16 5 urad, Counter |
//! | 0x384 | `Yaw_ContactLeft` | 7 | 4th SYNC (c = 1 mod 4) | Longitudinal, Lateral, Vertical i16 10 N, Counter |
//! | 0x484 | `Yaw_ContactRight` | 7 | 4th SYNC (c = 3 mod 4) | same, right wheel |
//! | 0x185 | `Traction_Feedback` | 3 | cycle | Speed i16 5 mm/s, Counter |
//! | 0x285 | `Traction_Speeds` | 7 | 8th SYNC (c = 2 mod 8) | RollerLeftSpeed, RollerRightSpeed i16 5 mrad/s, WheelsetSpeed i16 10 mrad/s, Counter |
//! | 0x186 | `Differential_Feedback` | 3 | cycle | SpeedDifference i16 0.1 mm/s, Counter |
//! | 0x080+n | `<Drive>_EMCY` | 8 | acyclic | ErrorCode u16, ErrorRegister u8, ManufacturerData 40 bits |
//! | 0x700+n | `<Drive>_Heartbeat`, `Controller_Heartbeat` | 1 | heartbeat period | State u7 (0 boot-up, 4 stopped, 5 operational, 127 pre-operational) |
//!
//! Every PDO's Counter is the counter of the SYNC it belongs to: a command for SYNC c, feedback
//! answering SYNC c. The yaw node sends the wheelset's displacement sensors and the
//! dynamometric wheelset's contact forces (it sits on the half-bogie next to them).

pub mod budget;
pub mod codec;
pub mod dbc;
pub mod protocol;
pub mod transport;

pub use budget::{MAX_LOAD, bus_loads};
pub use codec::{Alarm, Frame, Severity};
pub use protocol::{COUNT_REPORT_NS, Count, Event, Protocol, Stats, TxBuf, TxFrame};
pub use transport::{CanBackend, CanPort, PortRx, TransportError, wait_readable};
