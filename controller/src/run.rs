//! One run: a rig, a test, a backend, the controller's tick in the real-time (or batch) loop,
//! the operator's commands coming in and the log going out. The CLI's `rig run` calls
//! [`run`]; tests call it too.

use crate::controller::{Controller, Event, Request, RunState, StopCause};
use crate::operator::{self, CommandQueue, mode_name};
use crate::rt::{self, LoopReport, RtOptions, Tick, TickInfo};
use crate::supervisor::{Severity, feedback};
use rig_config::test_file::Mode;
use rig_config::{Channel, LoadedRig, LoadedTest};
use rig_io::backend::{Backend, BackendError, BackendEvent};
use rig_io::log::{
    Attachment, ControllerState, Event as LogEvent, EventKind, EventText, LogProducer, LogReport,
    LogWriter, Record, RunInfo, WriterOptions,
};
use rig_plant::plant::Measurements;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// Log queue capacity in ticks: the logger may fall this far behind (8 s at 1 kHz).
pub const LOG_QUEUE_TICKS: usize = 8192;

/// How a run goes besides its rig and test files.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// As fast as possible, on the injected clock, instead of in real time.
    pub batch: bool,
    /// End after this long (controller time), s; default: the test's own length plus the stop.
    pub duration_s: Option<f64>,
    /// Log file; default: the test file's `log`, else a new file under `runs/`.
    pub log: Option<PathBuf>,
    /// Listen for operator commands on stdin (real-time runs).
    pub stdin_commands: bool,
    /// Listen for operator commands on this Unix socket (real-time runs).
    pub socket: Option<PathBuf>,
    /// Operator commands given in advance, each at a controller time (s), for virtual tests.
    pub scripted: Vec<(f64, Request)>,
}

/// Tracking error of one channel over the run.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Tracking {
    pub rms: f64,
    pub max: f64,
}

/// The run summary (`rig run --json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub rig: String,
    pub test: String,
    pub backend: &'static str,
    pub batch: bool,
    pub ticks: u64,
    pub duration_s: f64,
    pub rate_hz: f64,
    pub overruns: u64,
    /// When `loop.overrun_alarm_after` overruns in a row were only a warning (the in-process
    /// plant: it moves on the tick's clock), s of the run; a stop says so in `stop_cause`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overruns_in_a_row_at_s: Option<f64>,
    pub wake_latency_us: rt::WakeLatencyUs,
    pub compute_us: rt::ComputeUs,
    pub log_file: PathBuf,
    pub log_records: u64,
    pub dropped_log_records: u64,
    pub log_events: u64,
    pub dropped_log_events: u64,
    pub warnings: u64,
    pub alarms: u64,
    pub final_state: &'static str,
    pub stop_cause: Option<String>,
    pub rt_privileges: rt::RtPrivileges,
    pub stopped_by: rt::StopReason,
    pub tracking: BTreeMap<&'static str, Tracking>,
    pub wall_s: f64,
    /// The CAN drives' counters at the end (runs on `--backend can`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub can: Option<CanSummary>,
}

/// The CAN protocol's counters of a run, for the summary.
#[derive(Debug, Clone, Serialize)]
pub struct CanSummary {
    pub cycles: u64,
    pub frames_tx: u64,
    pub frames_rx: u64,
    /// Frames not sent: the transmit queue was full (ENOBUFS).
    pub tx_dropped: u64,
    pub tx_errors: u64,
    pub rx_wrong_length: u64,
    pub rx_unknown_id: u64,
    pub rx_stale_counter: u64,
    /// Feedback PDOs missing at their cycle's deadline, per drive.
    pub feedback_missing: BTreeMap<&'static str, u64>,
    pub error_frames: u64,
    pub emergencies: u64,
    pub saturated_commands: u64,
    /// Protocol events that fell off its full ring before the run took them.
    pub events_dropped: u64,
}

impl From<&rig_io::can::Stats> for CanSummary {
    fn from(s: &rig_io::can::Stats) -> Self {
        CanSummary {
            cycles: s.cycles,
            frames_tx: s.frames_tx,
            frames_rx: s.frames_rx,
            tx_dropped: s.tx_dropped,
            tx_errors: s.tx_errors,
            rx_wrong_length: s.rx_wrong_length,
            rx_unknown_id: s.rx_unknown_id,
            rx_stale_counter: s.rx_stale_counter,
            feedback_missing: rig_config::rig::Drive::ALL
                .iter()
                .map(|d| (d.name(), s.feedback_missing[d.index()]))
                .collect(),
            error_frames: s.error_frames,
            emergencies: s.emergencies,
            saturated_commands: s.saturated_commands,
            events_dropped: s.events_dropped,
        }
    }
}

impl Summary {
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} on {} ({}), {} ticks = {:.3} s at {} Hz, final state: {}",
            self.rig,
            self.test,
            self.backend,
            if self.batch { "batch" } else { "real time" },
            self.ticks,
            self.duration_s,
            self.rate_hz,
            self.final_state
        );
        if let Some(c) = &self.stop_cause {
            let _ = writeln!(s, "  stopped because: {c}");
        }
        let _ = writeln!(
            s,
            "  wake latency us p50/p99/p99.9/max {:.1}/{:.1}/{:.1}/{:.1}; compute us p50/p99/max {:.1}/{:.1}/{:.1}; overruns {}",
            self.wake_latency_us.p50,
            self.wake_latency_us.p99,
            self.wake_latency_us.p999,
            self.wake_latency_us.max,
            self.compute_us.p50,
            self.compute_us.p99,
            self.compute_us.max,
            self.overruns
        );
        if let Some(t) = self.overruns_in_a_row_at_s {
            let _ = writeln!(
                s,
                "  overruns in a row from {t:.3} s: a warning, not a stop ({} moves on the tick's clock)",
                self.backend
            );
        }
        let missing = self.rt_privileges.missing();
        if !missing.is_empty() {
            let _ = writeln!(s, "  real-time privileges missing: {}", missing.join("; "));
        }
        let _ = writeln!(
            s,
            "  log {}: {} records ({} dropped), {} events ({} dropped); {} warnings, {} alarms",
            self.log_file.display(),
            self.log_records,
            self.dropped_log_records,
            self.log_events,
            self.dropped_log_events,
            self.warnings,
            self.alarms
        );
        for (name, t) in &self.tracking {
            let _ = writeln!(
                s,
                "  tracking {name:<17} rms {:.4e}  max {:.4e}",
                t.rms, t.max
            );
        }
        let _ = writeln!(s, "  wall time {:.2} s", self.wall_s);
        s
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    Controller(#[from] crate::controller::ControllerError),
    #[error("log: {0}")]
    Log(#[from] rig_io::log::LogError),
    #[error("loop: {0}")]
    Rt(#[from] rt::RtError),
    #[error("cannot create {path}: {source}")]
    Dir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The default log path: `runs/<test file stem>-<UTC time>.mcap`.
pub fn default_log_path(test: &LoadedTest) -> PathBuf {
    let stem = test
        .path
        .file_stem()
        .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned());
    let now = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(':', "");
    PathBuf::from("runs").join(format!("{stem}-{now}.mcap"))
}

/// The log's state code for the controller's run state and mode.
pub fn log_state(state: RunState, mode: Mode) -> ControllerState {
    match state {
        RunState::Running => match mode {
            Mode::Setup => ControllerState::SetUp,
            Mode::Manual => ControllerState::Manual,
            Mode::Sequence => ControllerState::Sequence,
            Mode::TimeHistory => ControllerState::TimeHistory,
        },
        RunState::Holding => ControllerState::Hold,
        RunState::Stopping(_) => ControllerState::Stopping,
        RunState::Stopped => ControllerState::Stopped,
        RunState::Finished => ControllerState::Idle,
        RunState::EStopped => ControllerState::EStop,
    }
}

fn cause_name(c: StopCause) -> &'static str {
    match c {
        StopCause::Operator => "operator",
        StopCause::Threshold(m) => m.name(),
        StopCause::Watchdog => "watchdog: feedback not fresh",
        StopCause::Overrun => "overruns in a row",
        StopCause::Backend(what) => what,
    }
}

/// The log event for a controller event (no allocation).
fn log_event(e: &Event, t: f64, k: u64, mode: Mode) -> LogEvent {
    // Formatted in place: never allocates.
    let mut text = EventText::EMPTY;
    let (kind, code, a, b) = match *e {
        Event::State { from, to } => {
            let _ = write!(text, "{} -> {}", from.name(), to.name());
            let kind = match to {
                RunState::EStopped => EventKind::EStop,
                RunState::Stopping(_) | RunState::Stopped => EventKind::Stop,
                _ => EventKind::ModeChange,
            };
            (kind, log_state(to, mode).code() as u16, 0.0, 0.0)
        }
        Event::Mode(m) => {
            let _ = write!(text, "mode {}", mode_name(m));
            (EventKind::ModeChange, 0, 0.0, 0.0)
        }
        Event::Threshold(x) => {
            let _ = write!(text, "{}", x.monitor.name());
            let kind = match x.severity {
                Severity::Warning => EventKind::Warning,
                Severity::Alarm => EventKind::Alarm,
                Severity::Hard => EventKind::EStop,
            };
            (kind, x.monitor.index() as u16, x.value, x.limit)
        }
        Event::StopBegun(c) => {
            let _ = write!(text, "stop: {}", cause_name(c));
            (EventKind::Stop, 0, 0.0, 0.0)
        }
        Event::Accepted(r) | Event::Refused(r) => {
            let verdict = if matches!(e, Event::Accepted(_)) {
                "accepted"
            } else {
                "refused"
            };
            let _ = write!(text, "{verdict}: {r:?}");
            (
                EventKind::OperatorCommand,
                matches!(e, Event::Accepted(_)) as u16,
                0.0,
                0.0,
            )
        }
        Event::Interlock {
            traction_held,
            excitation_held,
        } => {
            let _ = write!(
                text,
                "interlock: traction {}, excitation {}",
                if traction_held { "held" } else { "free" },
                if excitation_held { "held" } else { "free" }
            );
            (
                EventKind::Warning,
                100,
                traction_held as u8 as f64,
                excitation_held as u8 as f64,
            )
        }
    };
    LogEvent {
        time: t,
        tick: k,
        kind,
        code,
        a,
        b,
        text,
    }
}

/// The log event for a backend event (no allocation).
fn backend_log_event(e: &BackendEvent, t: f64, k: u64) -> LogEvent {
    LogEvent {
        time: t,
        tick: k,
        kind: EventKind::Backend,
        code: e.code,
        a: e.a,
        b: e.b,
        text: e.text,
    }
}

/// The warning logged once when the loop has overrun `overrun_alarm_after` times in a row with a
/// backend that moves only when stepped (no allocation).
fn overrun_warning(t: f64, k: u64) -> LogEvent {
    let mut text = EventText::EMPTY;
    let _ = write!(
        text,
        "overruns in a row (plant on the tick's clock: the test goes on)"
    );
    LogEvent {
        time: t,
        tick: k,
        kind: EventKind::Warning,
        code: 101,
        a: 0.0,
        b: 0.0,
        text,
    }
}

/// Moves the backend's events into the log's event queue (bounded, lock-free: a full queue
/// counts a drop).
fn log_backend_events<B: Backend, S: RecordSink>(backend: &mut B, sink: &mut S, t: f64, k: u64) {
    while let Some(e) = backend.pop_event() {
        sink.event(backend_log_event(&e, t, k));
    }
}

/// Where the tick's records and events go: the run's MCAP log, or memory in a batch virtual
/// test (the correction engine's [`BatchRun`]). The tick is the same either way.
pub trait RecordSink {
    fn record(&mut self, record: Record);
    fn event(&mut self, event: LogEvent);
}

/// The log's queues; batch runs wait for the writer instead of dropping (no deadline).
struct LogSink<'a> {
    producer: &'a LogProducer,
    batch: bool,
}

impl RecordSink for LogSink<'_> {
    fn record(&mut self, record: Record) {
        if self.batch {
            self.producer.push_wait(record);
        } else {
            self.producer.push(record);
        }
    }

    fn event(&mut self, event: LogEvent) {
        self.producer.push_event(event);
    }
}

/// What a sink that wants nothing gets: nothing (a batch run's preparation).
impl RecordSink for () {
    fn record(&mut self, _: Record) {}
    fn event(&mut self, _: LogEvent) {}
}

/// What the tick carries from one tick to the next besides the controller and the backend.
#[derive(Debug, Clone)]
struct Tally {
    y: Measurements,
    sq: [f64; 6],
    max: [f64; 6],
    n: u64,
    warnings: u64,
    alarms: u64,
    stop_cause: Option<StopCause>,
    /// The backend has reported a fault (counted once as an alarm).
    backend_faulted: bool,
    /// When the overrun alarm was reported as a warning (a backend on the tick's clock), s.
    overrun_warned_at: Option<f64>,
    /// Ticks to log after the run reached a final state (so the end is in the log).
    tail: u32,
    /// The next scripted command to give.
    next_scripted: usize,
}

impl Tally {
    fn new() -> Tally {
        Tally {
            y: Measurements::default(),
            sq: [0.0; 6],
            max: [0.0; 6],
            n: 0,
            warnings: 0,
            alarms: 0,
            stop_cause: None,
            backend_faulted: false,
            overrun_warned_at: None,
            tail: 10,
            next_scripted: 0,
        }
    }
}

/// What the tick needs, all made before the loop starts.
struct RunTick<'a, B: Backend, S: RecordSink> {
    ctl: &'a mut Controller,
    backend: &'a mut B,
    sink: &'a mut S,
    queue: &'a CommandQueue,
    end_k: u64,
    tally: &'a mut Tally,
    /// Scripted commands sorted by time.
    scripted: &'a [(f64, Request)],
}

impl<B: Backend, S: RecordSink> Tick for RunTick<'_, B, S> {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        let queue = self.queue;
        let tally = &mut *self.tally;
        let (scripted, mut next) = (self.scripted, tally.next_scripted);
        let t = info.t;
        let mut requests = std::iter::from_fn(|| {
            if let Some((at, r)) = scripted.get(next)
                && *at <= t
            {
                next += 1;
                return Some(*r);
            }
            queue.pop()
        });
        // Overruns in a row stop a test only where the other side is late with the tick.
        let overrun_stops = info.overrun_alarm && self.backend.runs_on_its_own_clock();
        let mut out = self
            .ctl
            .tick(info.t, &tally.y, &mut requests, overrun_stops);
        tally.next_scripted = next;

        let dt = self.ctl.dt();
        match self.backend.exchange(&out.commands, dt) {
            Ok(y) => tally.y = y,
            // Stale feedback is the watchdog's (the measurements' time stands still).
            Err(BackendError::Stale) => {}
            Err(BackendError::Fault(what)) => {
                if !tally.backend_faulted {
                    tally.backend_faulted = true;
                    tally.alarms += 1;
                }
                self.ctl.backend_fault(what, &mut out);
            }
        }
        // What the backend noticed first: it comes before the controller's reaction.
        log_backend_events(self.backend, self.sink, info.t, info.k);
        if info.overrun_alarm && !overrun_stops && tally.overrun_warned_at.is_none() {
            tally.overrun_warned_at = Some(info.t);
            tally.warnings += 1;
            self.sink.event(overrun_warning(info.t, info.k));
        }
        let fb = feedback(&tally.y);
        for (c, (r, y)) in out.references.iter().zip(fb).enumerate() {
            let e = (r - y).abs();
            tally.sq[c] += e * e;
            tally.max[c] = tally.max[c].max(e);
        }
        tally.n += 1;
        self.sink.record(Record {
            time: info.t,
            tick: info.k,
            references: out.references,
            commands: out.commands,
            feedback: tally.y,
            state: log_state(out.state, self.ctl.mode()),
            wake_latency_ns: info.wake_latency_ns,
            compute_ns: info.last_compute_ns,
        });
        for e in out.events.iter().flatten() {
            match e {
                Event::Threshold(x) if x.severity == Severity::Warning => tally.warnings += 1,
                Event::Threshold(_) => tally.alarms += 1,
                Event::StopBegun(c) => {
                    // Thresholds and backend faults count at their own event; the watchdog and
                    // the overruns have only this one.
                    if matches!(c, StopCause::Watchdog | StopCause::Overrun) {
                        tally.alarms += 1;
                    }
                    if tally.stop_cause.is_none() {
                        tally.stop_cause = Some(*c);
                    }
                }
                _ => {}
            }
            self.sink
                .event(log_event(e, info.t, info.k, self.ctl.mode()));
        }
        if out.state.is_final() {
            if tally.tail == 0 {
                return ControlFlow::Break(());
            }
            tally.tail -= 1;
        }
        if info.k + 1 >= self.end_k {
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}

/// A batch run held in memory (thesis 5.5: the virtual test in batch mode): the controller, the
/// backend and what the tick carries, run tick by tick on the injected clock with the records
/// going to a [`RecordSink`] instead of the log. It is the tick of [`run`]; a clone taken between
/// two ticks continues exactly as the original would (the correction engine runs a test's
/// preparation once and each iteration's curve from a clone).
#[derive(Clone)]
pub struct BatchRun<B> {
    ctl: Controller,
    backend: B,
    tally: Tally,
    /// The next tick's index.
    next_k: u64,
    end_k: u64,
    period: Duration,
    ended: bool,
}

impl<B: Backend> BatchRun<B> {
    /// A batch run of `test` on `backend` for `duration_s` (default as [`run`]'s), before its
    /// first tick.
    pub fn new(
        rig: &LoadedRig,
        test: &LoadedTest,
        backend: B,
        duration_s: Option<f64>,
    ) -> Result<BatchRun<B>, RunError> {
        let ctl = Controller::new(rig, test)?;
        let end_k = end_tick(&ctl, test, duration_s);
        Ok(BatchRun {
            period: Duration::from_secs_f64(ctl.dt()),
            ctl,
            backend,
            tally: Tally::new(),
            next_k: 0,
            end_k,
            ended: false,
        })
    }

    /// Runs the ticks before tick `k` (at most to the run's end), each record to `sink`;
    /// returns whether the run has ended.
    pub fn run_to_tick(&mut self, k: u64, sink: &mut impl RecordSink) -> bool {
        let to = k.min(self.end_k);
        if self.ended || to <= self.next_k {
            return self.ended || self.next_k >= self.end_k;
        }
        let queue = operator::command_queue();
        let mut tick = RunTick {
            ctl: &mut self.ctl,
            backend: &mut self.backend,
            sink,
            queue: &queue,
            end_k: self.end_k,
            tally: &mut self.tally,
            scripted: &[],
        };
        let report = rt::run_batch_range(&mut tick, self.period, self.next_k..to);
        self.next_k += report.ticks;
        self.ended = report.stopped_by == rt::StopReason::TickBreak;
        self.ended || self.next_k >= self.end_k
    }

    /// Runs to the end (the test's references plus the stop, or `duration_s`).
    pub fn run_to_end(&mut self, sink: &mut impl RecordSink) {
        self.run_to_tick(self.end_k, sink);
    }

    /// Index of the next tick (its time is `k dt`).
    pub fn next_tick(&self) -> u64 {
        self.next_k
    }

    /// The tick index at controller time `t` (the first tick at or after it).
    pub fn tick_at(&self, t: f64) -> u64 {
        (t / self.ctl.dt() - 1e-9).ceil().max(0.0) as u64
    }

    pub fn controller(&self) -> &Controller {
        &self.ctl
    }

    /// The controller, e.g. to give it the rest of a time history
    /// ([`Controller::replace_time_history`]).
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.ctl
    }

    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// Why the controlled stop began, if it did.
    pub fn stop_cause(&self) -> Option<String> {
        self.tally.stop_cause.map(|c| cause_name(c).to_string())
    }
}

/// The index one past the last tick of a run of `duration_s` (default: the test file's
/// duration, else the references plus time for a controlled stop).
fn end_tick(ctl: &Controller, test: &LoadedTest, duration_s: Option<f64>) -> u64 {
    let duration = duration_s
        .or(test.config.test.duration_s)
        .unwrap_or_else(|| ctl.test_duration().map_or(3600.0, |d| d + 60.0));
    (duration / ctl.dt()).round().max(1.0) as u64
}

/// Runs the test on `backend` and returns the summary. The log is finished whatever happens
/// after it was opened (normal end, loop error, SIGINT/SIGTERM).
pub fn run<B: Backend + Send>(
    rig: &LoadedRig,
    test: &LoadedTest,
    backend: &mut B,
    backend_name: &'static str,
    opts: &RunOptions,
) -> Result<Summary, RunError> {
    let wall = std::time::Instant::now();
    // SIGINT/SIGTERM handlers first: from the moment the log exists a signal must end the run
    // and finish the log, not kill the process.
    let signal_opts = if opts.batch {
        None
    } else {
        Some(RtOptions::until_signal()?)
    };
    let mut ctl = Controller::new(rig, test)?;
    let dt = ctl.dt();
    let end_k = end_tick(&ctl, test, opts.duration_s);

    let log_path = opts
        .log
        .clone()
        .or_else(|| test.config.test.log.clone())
        .unwrap_or_else(|| default_log_path(test));
    if let Some(dir) = log_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| RunError::Dir {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let mut extra = BTreeMap::new();
    extra.insert("test".to_string(), test.config.test.name.clone());
    extra.insert("backend".to_string(), backend_name.to_string());
    extra.insert(
        "clock".to_string(),
        if opts.batch { "batch" } else { "real time" }.to_string(),
    );
    let mut versions = BTreeMap::new();
    versions.insert("rig".to_string(), env!("CARGO_PKG_VERSION").to_string());
    let mut attachments = vec![
        Attachment::from_path(&rig.path)?,
        Attachment::from_path(&test.path)?,
    ];
    if let Some(th) = &test.time_history {
        attachments.push(Attachment::from_path(&th.file)?);
    }
    let info = RunInfo {
        rig_name: rig.config.rig.name.clone(),
        start_unix_ns: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .ok()
            .map(|d| d.as_nanos() as u64),
        versions,
        extra,
        attachments,
    };
    let producer = LogProducer::new(LOG_QUEUE_TICKS, 1024);
    let mut scripted = opts.scripted.clone();
    scripted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let writer = LogWriter::start(&log_path, &info, &producer, WriterOptions::default())?;

    let queue = operator::command_queue();
    let mut socket = None;
    if !opts.batch {
        if opts.stdin_commands {
            let _ = operator::spawn_stdin_reader(Arc::clone(&queue), None);
        }
        if let Some(p) = &opts.socket {
            match operator::OperatorSocket::bind(p, Arc::clone(&queue), None) {
                Ok(s) => socket = Some(s),
                Err(e) => eprintln!("operator socket not available: {e}"),
            }
        }
    }

    let mut tally = Tally::new();
    let mut sink = LogSink {
        producer: &producer,
        batch: opts.batch,
    };
    let mut tick = RunTick {
        ctl: &mut ctl,
        backend,
        sink: &mut sink,
        queue: &queue,
        end_k,
        tally: &mut tally,
        scripted: &scripted,
    };
    let period = Duration::from_secs_f64(dt);
    let report: Result<LoopReport, rt::RtError> = match signal_opts {
        None => Ok(rt::run_batch(&mut tick, period, end_k)),
        Some(o) => rt::run_realtime(
            &mut tick,
            &rig.config.control_loop,
            RtOptions {
                max_ticks: Some(end_k),
                ..o
            },
        ),
    };
    let Tally {
        sq,
        max,
        n,
        warnings,
        alarms,
        stop_cause,
        overrun_warned_at,
        ..
    } = tally;
    // The test's end at the backend (the drives stopped), logged at the tick after the last.
    backend.end();
    log_backend_events(backend, &mut sink, n as f64 * dt, n);
    if let Some(s) = socket {
        s.shutdown();
    }
    let log: LogReport = writer.stop()?;
    let report = report?;
    let tracking = Channel::ALL
        .iter()
        .map(|c| {
            let i = c.index();
            (
                c.name(),
                Tracking {
                    rms: if n > 0 {
                        (sq[i] / n as f64).sqrt()
                    } else {
                        0.0
                    },
                    max: max[i],
                },
            )
        })
        .collect();
    Ok(Summary {
        rig: rig.config.rig.name.clone(),
        test: test.config.test.name.clone(),
        backend: backend_name,
        batch: opts.batch,
        ticks: report.ticks,
        duration_s: report.ticks as f64 * dt,
        rate_hz: 1.0 / dt,
        overruns: report.overruns,
        overruns_in_a_row_at_s: overrun_warned_at,
        wake_latency_us: report.wake_latency_us,
        compute_us: report.compute_us,
        log_file: log.path.clone(),
        log_records: log.records_written,
        dropped_log_records: log.records_dropped,
        log_events: log.events_written,
        dropped_log_events: log.events_dropped,
        warnings,
        alarms,
        final_state: ctl.state().name(),
        stop_cause: stop_cause.map(|c| cause_name(c).to_string()),
        rt_privileges: report.rt_privileges,
        stopped_by: report.stopped_by,
        tracking,
        wall_s: wall.elapsed().as_secs_f64(),
        can: None,
    })
}

/// The socket path for a log path: the same name with `.sock`.
pub fn socket_path_for(log: &Path) -> PathBuf {
    log.with_extension("sock")
}
