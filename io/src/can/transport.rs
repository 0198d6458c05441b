//! SocketCAN transport and [`CanBackend`], the [`Backend`] of the rig's drives.
//!
//! The only file of `can` that touches the OS. Per tick, [`Backend::exchange`]:
//!
//! 1. hands the commands to [`Protocol::begin_cycle`] and writes its frames (commands, SYNC,
//!    heartbeat) to the non-blocking sockets. A full transmit queue (ENOBUFS, or EAGAIN) drops
//!    the frame: counted, never retried or spun on (`write_frame_insist` would spin).
//! 2. receives until the cycle's deadline (`receive window` after the call) or until every
//!    feedback PDO due this cycle is in, with `ppoll(2)` (nanosecond timeout) on the sockets
//!    and non-blocking reads, at most [`DRAIN_BATCH`] frames per socket between two looks at
//!    the clock (a flooded bus cannot hold the loop): never past the deadline. Error frames (enabled on the socket) are
//!    decoded into bus-off / error-passive alarms.
//! 3. returns [`Protocol::end_cycle`]: measurements, `Stale` when feedback has been missing for
//!    `feedback_missing_cycles` cycles (the controller's watchdog then stops the rig), or
//!    `Fault` on the cycle a bus-off, lost heartbeat or stopping EMCY is first seen.
//!
//! Sizing, so that a burst is not lost:
//!
//! - receive buffer: the sockets ask for `SO_RCVBUF` = 4 MiB ([`RCVBUF_BYTES`]; the kernel caps
//!   it at `net.core.rmem_max`, so raise that first: `sysctl -w net.core.rmem_max=4194304`;
//!   `SO_RCVBUFFORCE`, tried first, needs CAP_NET_ADMIN). On vcan, which has no flow control,
//!   the default buffer lost up to 60 % of a 10,000-frame burst, 4 MiB none.
//!   [`CanBackend::receive_buffer`] reports what was granted.
//! - transmit queue: a cycle queues up to 5 frames on an interface at once (commands, SYNC,
//!   heartbeat); the default `txqueuelen` of a CAN interface is 10, which a slow bus or a
//!   late cycle overflows. Create interfaces with `ip link set can0 txqueuelen 1000` (vcan:
//!   `ip link add dev vcan0 type vcan && ip link set vcan0 txqueuelen 1000 up`).
//! - bit rate: the interface's bit rate is set by the system (`ip link set can0 type can
//!   bitrate 1000000 [dbitrate 5000000 fd on]`), not here; the rig file's bit rates are for the
//!   bus budget and must match.

use super::codec::{self, Frame, NmtState};
use super::protocol::{Event, Protocol, ProtocolError, TxBuf};
use crate::backend::{Backend, BackendError, BackendEvent};
use crate::log::EventText;
use rig_config::rig::{CanConfig, CanInterface};
use rig_plant::plant::{Commands, Measurements};
use socketcan::{
    CanAnyFrame, CanFdFrame, CanFdSocket, CanFrame, CanSocket, EmbeddedFrame, Frame as _, Id,
    Socket, SocketOptions, StandardId, id::FdFlags,
};
use std::fmt::Write as _;
use std::io;
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Frames read from one socket before the clock is looked at again.
pub const DRAIN_BATCH: usize = 64;

/// Receive buffer asked for on every socket, bytes.
pub const RCVBUF_BYTES: i32 = 4 * 1024 * 1024;

/// Why the CAN backend cannot start.
#[derive(Debug, Error)]
pub enum TransportError {
    #[error(transparent)]
    Layout(#[from] ProtocolError),
    #[error("cannot open CAN interface {iface}: {source} (does it exist and is it up?)")]
    Open { iface: String, source: io::Error },
    #[error("cannot configure CAN interface {iface} ({what}): {source}")]
    Configure {
        iface: String,
        what: &'static str,
        source: io::Error,
    },
    #[error("cannot send on CAN interface {iface}: {source}")]
    Send { iface: String, source: io::Error },
}

enum Sock {
    Classic(CanSocket),
    Fd { sock: CanFdSocket, brs: bool },
}

impl Sock {
    fn fd(&self) -> i32 {
        match self {
            Sock::Classic(s) => s.as_raw_fd(),
            Sock::Fd { sock, .. } => sock.as_raw_fd(),
        }
    }

    fn write(&self, f: &Frame) -> io::Result<()> {
        let id = StandardId::new((f.id & 0x7FF) as u16)
            .map(Id::Standard)
            .ok_or_else(|| io::Error::from(io::ErrorKind::InvalidInput))?;
        match self {
            Sock::Classic(s) => {
                let frame = CanFrame::new(id, f.payload())
                    .ok_or_else(|| io::Error::from(io::ErrorKind::InvalidInput))?;
                s.write_frame(&frame)
            }
            Sock::Fd { sock, brs } => {
                let flags = if *brs { FdFlags::BRS } else { FdFlags::empty() };
                let frame = CanFdFrame::with_flags(id, f.payload(), flags)
                    .ok_or_else(|| io::Error::from(io::ErrorKind::InvalidInput))?;
                sock.write_frame(&frame)
            }
        }
    }

    /// One frame if there is one (non-blocking).
    fn read(&self) -> io::Result<Received> {
        match self {
            Sock::Classic(s) => s.read_frame().map(Received::from_classic),
            Sock::Fd { sock, .. } => sock.read_frame().map(|f| match f {
                CanAnyFrame::Normal(d) => Received::from_classic(CanFrame::Data(d)),
                CanAnyFrame::Remote(r) => Received::from_classic(CanFrame::Remote(r)),
                CanAnyFrame::Error(e) => Received::from_classic(CanFrame::Error(e)),
                CanAnyFrame::Fd(fd) => {
                    Received::Data(to_frame(fd.raw_id(), fd.is_extended(), false, fd.data()))
                }
            }),
        }
    }
}

enum Received {
    Data(Frame),
    Error { class: u32, data: [u8; 8] },
}

impl Received {
    fn from_classic(f: CanFrame) -> Received {
        match f {
            CanFrame::Error(e) => {
                let mut data = [0u8; 8];
                let d = e.data();
                let n = d.len().min(8);
                data[..n].copy_from_slice(&d[..n]);
                Received::Error {
                    class: e.error_bits(),
                    data,
                }
            }
            other => Received::Data(to_frame(
                other.raw_id(),
                other.is_extended(),
                other.is_remote_frame(),
                other.data(),
            )),
        }
    }
}

fn to_frame(id: u32, extended: bool, remote: bool, data: &[u8]) -> Frame {
    let mut d = [0u8; 8];
    let n = data.len().min(8);
    d[..n].copy_from_slice(&data[..n]);
    Frame {
        id,
        extended,
        remote,
        len: data.len().min(255) as u8,
        data: d,
    }
}

fn configure(sock: &impl SocketOptions, iface: &str) -> Result<i32, TransportError> {
    let cfg = |what: &'static str| {
        move |source| TransportError::Configure {
            iface: iface.to_string(),
            what,
            source,
        }
    };
    sock.set_error_filter(codec::err::SUBSCRIBED)
        .map_err(cfg("error frames"))?;
    if sock
        .set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, RCVBUF_BYTES)
        .is_err()
    {
        sock.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUF, RCVBUF_BYTES)
            .map_err(cfg("SO_RCVBUF"))?;
    }
    let mut granted: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: getsockopt writes at most `len` bytes into `granted`, a c_int.
    let rc = unsafe {
        libc::getsockopt(
            sock.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&mut granted as *mut libc::c_int).cast(),
            &mut len,
        )
    };
    Ok(if rc == 0 { granted } else { 0 })
}

/// Opens one interface's socket: non-blocking, error frames on, the large receive buffer;
/// returns it with the receive buffer granted.
fn open_sock(itf: &CanInterface) -> Result<(Sock, i32), TransportError> {
    let open_err = |source| TransportError::Open {
        iface: itf.name.clone(),
        source,
    };
    let nb = |source| TransportError::Configure {
        iface: itf.name.clone(),
        what: "non-blocking",
        source,
    };
    if itf.fd {
        let s = CanFdSocket::open(&itf.name).map_err(open_err)?;
        s.set_nonblocking(true).map_err(nb)?;
        let granted = configure(&s, &itf.name)?;
        Ok((
            Sock::Fd {
                sock: s,
                brs: itf.data_bitrate.is_some(),
            },
            granted,
        ))
    } else {
        let s = CanSocket::open(&itf.name).map_err(open_err)?;
        s.set_nonblocking(true).map_err(nb)?;
        let granted = configure(&s, &itf.name)?;
        Ok((Sock::Classic(s), granted))
    }
}

/// One interface's socket for the drives' side (the virtual rig): frames in and out, no
/// protocol. Non-blocking; [`wait_readable`] waits on several.
pub struct CanPort {
    sock: Sock,
    name: String,
}

/// What [`CanPort::recv`] got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortRx {
    /// Nothing waiting.
    Empty,
    Data(Frame),
    /// An error frame (class bits, data).
    Error(u32, [u8; 8]),
    /// A read of a length that is no CAN frame.
    Malformed,
}

impl CanPort {
    pub fn open(itf: &CanInterface) -> Result<CanPort, TransportError> {
        let (sock, _) = open_sock(itf)?;
        Ok(CanPort {
            sock,
            name: itf.name.clone(),
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Queues a frame; a full transmit queue is an error of kind `WouldBlock` or ENOBUFS.
    pub fn send(&self, f: &Frame) -> io::Result<()> {
        self.sock.write(f)
    }

    /// The next frame, without blocking.
    pub fn recv(&self) -> io::Result<PortRx> {
        match self.sock.read() {
            Ok(Received::Data(f)) => Ok(PortRx::Data(f)),
            Ok(Received::Error { class, data }) => Ok(PortRx::Error(class, data)),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(PortRx::Empty),
            Err(e) if e.kind() == io::ErrorKind::InvalidData => Ok(PortRx::Malformed),
            Err(e) => Err(e),
        }
    }
}

/// Waits until one of `ports` (at most two) has a frame or `timeout` passed; false on timeout.
pub fn wait_readable(ports: &[CanPort], timeout: Duration) -> bool {
    let mut fds = [libc::pollfd {
        fd: -1,
        events: libc::POLLIN,
        revents: 0,
    }; 2];
    for (p, s) in fds.iter_mut().zip(ports) {
        p.fd = s.sock.fd();
    }
    let nfds = ports.len().min(2) as libc::nfds_t;
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
    };
    // SAFETY: `fds` holds `nfds` initialised pollfd structures; `ts` outlives the call; a null
    // signal mask leaves the mask as it is.
    let rc = unsafe { libc::ppoll(fds.as_mut_ptr(), nfds, &ts, std::ptr::null()) };
    rc > 0
}

/// The rig's drives over SocketCAN: one socket per interface of `[backend.can]`.
pub struct CanBackend {
    socks: Vec<Sock>,
    names: Vec<String>,
    rcvbuf: Vec<i32>,
    proto: Protocol,
    tx: TxBuf,
    window: Duration,
    epoch: Instant,
    started: bool,
}

impl CanBackend {
    /// Opens and configures the sockets (non-blocking, error frames on, 4 MiB receive
    /// buffer). `receive_window` is how long after its call `exchange` waits for feedback at
    /// most (a fraction of the cycle: the rest is the controller's).
    pub fn open(can: &CanConfig, receive_window: Duration) -> Result<CanBackend, TransportError> {
        let proto = Protocol::new(can)?;
        let mut socks = Vec::new();
        let mut rcvbuf = Vec::new();
        for itf in &can.interfaces {
            let (sock, granted) = open_sock(itf)?;
            rcvbuf.push(granted);
            socks.push(sock);
        }
        Ok(CanBackend {
            socks,
            names: can.interfaces.iter().map(|i| i.name.clone()).collect(),
            rcvbuf,
            proto,
            tx: TxBuf::default(),
            window: receive_window,
            epoch: Instant::now(),
            started: false,
        })
    }

    /// Receive buffer the kernel granted per interface, bytes (it reports twice the
    /// usable size).
    pub fn receive_buffer(&self) -> &[i32] {
        &self.rcvbuf
    }

    pub fn protocol(&self) -> &Protocol {
        &self.proto
    }

    /// The next protocol event (EMCY alarms, lost heartbeats, bus off, counts, ...), oldest
    /// first (the run takes them through [`Backend::pop_event`]).
    pub fn pop_protocol_event(&mut self) -> Option<Event> {
        self.proto.pop_event()
    }

    fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    fn flush_tx(&mut self) {
        for i in 0..self.tx.len() {
            let t = self.tx.as_slice()[i];
            let Some(sock) = self.socks.get(usize::from(t.iface)) else {
                self.proto.tx_error();
                continue;
            };
            match sock.write(&t.frame) {
                Ok(()) => {}
                Err(e)
                    if e.raw_os_error() == Some(libc::ENOBUFS)
                        || e.kind() == io::ErrorKind::WouldBlock =>
                {
                    self.proto.tx_dropped()
                }
                Err(_) => self.proto.tx_error(),
            }
        }
        self.tx.clear();
    }

    /// Test start: NMT start to every node, the first heartbeat.
    pub fn start(&mut self) -> Result<(), TransportError> {
        let now = self.now_ns();
        self.proto.start(now, &mut self.tx);
        // Sent directly so that a missing interface is an error here, not a count.
        for i in 0..self.tx.len() {
            let t = self.tx.as_slice()[i];
            if let Some(sock) = self.socks.get(usize::from(t.iface)) {
                sock.write(&t.frame)
                    .map_err(|source| TransportError::Send {
                        iface: self.names[usize::from(t.iface)].clone(),
                        source,
                    })?;
            }
        }
        self.tx.clear();
        self.started = true;
        Ok(())
    }

    /// Test end: zero commands and NMT stop to every node, then the drives' answers until
    /// every drive's heartbeat says stopped or [`STOP_CONFIRM_HEARTBEATS`] heartbeat periods
    /// passed (late feedback is counted too); the counters' final totals become events. Once
    /// per start; later calls do nothing.
    pub fn stop(&mut self) {
        if !self.started {
            return;
        }
        self.started = false;
        self.proto.stop(&mut self.tx);
        self.flush_tx();
        let wait = self
            .proto
            .heartbeat_period_ns()
            .saturating_mul(STOP_CONFIRM_HEARTBEATS);
        let deadline = self.now_ns().saturating_add(wait);
        self.receive_until(deadline, |p| {
            rig_config::rig::Drive::ALL
                .iter()
                .all(|&d| p.drive_state(d) == Some(NmtState::Stopped))
        });
        let now = self.now_ns();
        self.proto.report_counts(now);
    }

    /// Takes frames until `done` says so or the clock reaches `deadline` (ns), never past it.
    fn receive_until(&mut self, deadline: u64, done: fn(&Protocol) -> bool) {
        let mut fds = [libc::pollfd {
            fd: -1,
            events: libc::POLLIN,
            revents: 0,
        }; 2];
        for (p, s) in fds.iter_mut().zip(&self.socks) {
            p.fd = s.fd();
        }
        let nfds = self.socks.len().min(2) as libc::nfds_t;
        loop {
            let now = self.now_ns();
            self.drain(now);
            if done(&self.proto) || now >= deadline {
                break;
            }
            let left = deadline - now;
            let ts = libc::timespec {
                tv_sec: (left / 1_000_000_000) as libc::time_t,
                tv_nsec: (left % 1_000_000_000) as libc::c_long,
            };
            // SAFETY: `fds` holds `nfds` initialised pollfd structures; `ts` outlives the call;
            // a null signal mask leaves the mask as it is.
            let rc = unsafe { libc::ppoll(fds.as_mut_ptr(), nfds, &ts, std::ptr::null()) };
            if rc < 0 && io::Error::last_os_error().kind() != io::ErrorKind::Interrupted {
                break;
            }
        }
    }

    fn drain(&mut self, now_ns: u64) -> bool {
        let mut got = false;
        for (i, sock) in self.socks.iter().enumerate() {
            for _ in 0..DRAIN_BATCH {
                match sock.read() {
                    Ok(Received::Data(f)) => {
                        got = true;
                        self.proto.on_frame(i as u8, &f, now_ns);
                    }
                    Ok(Received::Error { class, data }) => {
                        got = true;
                        let e = codec::decode_error_frame(class, &data);
                        self.proto.on_bus_error(i as u8, &e);
                    }
                    // A read of a length that is no CAN frame.
                    Err(e) if e.kind() == io::ErrorKind::InvalidData => {
                        self.proto.on_malformed();
                    }
                    Err(_) => break,
                }
            }
        }
        got
    }
}

impl Backend for CanBackend {
    fn exchange(&mut self, commands: &Commands, dt: f64) -> Result<Measurements, BackendError> {
        if !self.started && self.start().is_err() {
            return Err(BackendError::Fault("cannot start the CAN drives"));
        }
        let t0 = self.now_ns();
        let deadline = t0.saturating_add(self.window.as_nanos() as u64);
        self.proto.begin_cycle(commands, t0, &mut self.tx);
        self.flush_tx();
        self.receive_until(deadline, Protocol::complete);
        let now = self.now_ns();
        self.proto.end_cycle(now, dt)
    }

    fn pop_event(&mut self) -> Option<BackendEvent> {
        self.proto.pop_event().map(|e| backend_event(&e))
    }

    fn end(&mut self) {
        self.stop();
    }
}

/// A protocol event as the run logs it (formatted in place: no allocation).
pub fn backend_event(e: &Event) -> BackendEvent {
    let mut text = EventText::EMPTY;
    let _ = write!(text, "{e}");
    let (a, b) = e.values();
    BackendEvent {
        code: e.code(),
        a,
        b,
        text,
    }
}

/// How many heartbeat periods [`CanBackend::stop`] waits at most for the drives to confirm.
pub const STOP_CONFIRM_HEARTBEATS: u64 = 2;
