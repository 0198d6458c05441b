//! The fixed-step loop, independent of what the tick does.
//!
//! - [`run_realtime`]: a dedicated thread with SCHED_FIFO at the rig file's priority, `mlockall`,
//!   optional CPU pinning, sleeping to absolute deadlines on `CLOCK_MONOTONIC`; missing privileges
//!   are recorded in the report (fatal only with `loop.require_realtime`). The sleeping and
//!   overrun policy lives in [`cycle`] (documented there): count, skip to the next period
//!   boundary, alarm after N consecutive overruns.
//! - [`run_batch`]: the same ticks as fast as possible on an injected clock, `t = k * period`,
//!   no sleeping. The `k`/`t` sequence is bit-for-bit that of the real-time loop.
//!
//! Wake latency and compute time go into histograms made before the loop; the loop body does not
//! allocate, lock, log or do I/O, and the tick is handed only a `&TickInfo` (plain numbers).
//! A stop flag ends the loop between ticks; [`signal_stop_flag`] is one that SIGINT and SIGTERM
//! set, so a run ends cleanly and the caller can finish its log.

pub mod clock;
pub mod cycle;
pub mod privileges;
pub mod stats;

pub use clock::{Clock, MonotonicClock, SleepOutcome};
pub use privileges::{Privilege, PrivilegeStatus, RtPrivileges};
pub use stats::{LatencyHistogram, Percentiles};

use cycle::{CycleParams, CycleStats, run_cycle};
use rig_config::rig::LoopConfig;
use serde::Serialize;
use std::ops::ControlFlow;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// What the loop tells the tick each period. Plain data: copying it never allocates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInfo {
    /// Tick number, 0, 1, 2, ... without gaps (skipped periods are not ticks).
    pub k: u64,
    /// Controller time, s since start: `k * period`, exactly as [`tick_time`] computes it.
    pub t: f64,
    /// This tick's wake-up minus its deadline, ns (0 in batch runs).
    pub wake_latency_ns: u64,
    /// The previous tick's compute time, ns (0 for the first tick and in batch runs).
    pub last_compute_ns: u64,
    /// Overruns in a row up to the previous tick.
    pub consecutive_overruns: u32,
    /// Latched once `overrun_alarm_after` consecutive overruns have happened.
    pub overrun_alarm: bool,
}

/// One step of whatever the loop drives. Return `ControlFlow::Break(())` to end the loop after
/// this tick. Must not allocate, lock, log or block.
pub trait Tick {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()>;
}

impl<F: FnMut(&TickInfo) -> ControlFlow<()>> Tick for F {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        self(info)
    }
}

/// The controller time of tick `k` at a period of `period_ns`: `k * (period_ns / 1e9)`. One
/// formula for both loops, so their `t` agree to the bit.
#[inline]
pub fn tick_time(k: u64, period_ns: u64) -> f64 {
    k as f64 * (period_ns as f64 / 1e9)
}

/// The loop period of a rig file's `[loop]`: `1 / rate_hz`, rounded to the ns.
pub fn period_of(cfg: &LoopConfig) -> Result<Duration, RtError> {
    if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0 && cfg.rate_hz <= 1e9) {
        return Err(RtError::BadRate(cfg.rate_hz));
    }
    Ok(Duration::from_nanos((1e9 / cfg.rate_hz).round() as u64))
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The tick returned `ControlFlow::Break`.
    TickBreak,
    /// `max_ticks` ticks were run.
    MaxTicks,
    /// The stop flag was set (SIGINT/SIGTERM or the caller).
    StopFlag,
}

/// How a real-time run goes besides the rig file's `[loop]`.
#[derive(Debug, Clone)]
pub struct RtOptions {
    /// End after this many ticks (none: until the tick breaks or the stop flag is set).
    pub max_ticks: Option<u64>,
    /// Checked before every sleep and after an interrupted one; set it to end the loop.
    pub stop: Arc<AtomicBool>,
}

impl Default for RtOptions {
    /// No tick limit and a stop flag of its own (nothing sets it but the caller).
    fn default() -> Self {
        RtOptions {
            max_ticks: None,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }
}

impl RtOptions {
    /// No tick limit; stopped by SIGINT or SIGTERM ([`signal_stop_flag`]).
    pub fn until_signal() -> Result<Self, RtError> {
        Ok(RtOptions {
            max_ticks: None,
            stop: signal_stop_flag()?,
        })
    }
}

/// Loop errors.
#[derive(Debug, thiserror::Error)]
pub enum RtError {
    #[error("loop.rate_hz {0} is not a usable rate (allowed: a finite rate > 0 Hz)")]
    BadRate(f64),
    #[error("{0}")]
    RealtimeRequired(String),
    #[error("cannot start the real-time thread: {0}")]
    Spawn(#[source] std::io::Error),
    #[error("cannot install the SIGINT/SIGTERM handlers: {0}")]
    Signals(String),
    #[error("the real-time thread panicked (in the tick)")]
    Panicked,
}

/// Wake latency percentiles, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct WakeLatencyUs {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

/// Compute-time percentiles, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ComputeUs {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// What a loop did: the run summary's timing part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopReport {
    /// Ticks run.
    pub ticks: u64,
    /// Loop period, s.
    pub period_s: f64,
    /// Ticks that ended after the next deadline.
    pub overruns: u64,
    /// Periods skipped after overruns (the controller time lags the wall clock by this many).
    pub skipped_periods: u64,
    pub max_consecutive_overruns: u32,
    /// Whether the overrun alarm was raised, and at which tick it first showed.
    pub overrun_alarm: bool,
    pub overrun_alarm_at_tick: Option<u64>,
    pub wake_latency_us: WakeLatencyUs,
    pub compute_us: ComputeUs,
    pub rt_privileges: RtPrivileges,
    pub stopped_by: StopReason,
}

impl LoopReport {
    fn from_stats(stats: &CycleStats, period: Duration, rt_privileges: RtPrivileges) -> Self {
        let w = stats.wake_latency.percentiles_us();
        let c = stats.compute.percentiles_us();
        LoopReport {
            ticks: stats.ticks,
            period_s: period.as_secs_f64(),
            overruns: stats.overruns,
            skipped_periods: stats.skipped_periods,
            max_consecutive_overruns: stats.max_consecutive_overruns,
            overrun_alarm: stats.overrun_alarm_at_tick.is_some(),
            overrun_alarm_at_tick: stats.overrun_alarm_at_tick,
            wake_latency_us: WakeLatencyUs {
                p50: w.p50,
                p99: w.p99,
                p999: w.p999,
                max: w.max,
            },
            compute_us: ComputeUs {
                p50: c.p50,
                p99: c.p99,
                max: c.max,
            },
            rt_privileges,
            stopped_by: stats.stopped_by,
        }
    }
}

/// The process-wide stop flag set by SIGINT and SIGTERM, installed on the first call. A second
/// signal while the flag is already set ends the process at once (exit code 130), for a stop that
/// hangs.
pub fn signal_stop_flag() -> Result<Arc<AtomicBool>, RtError> {
    static FLAG: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();
    FLAG.get_or_init(|| {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // The conditional shutdown goes first: it sees the flag as it was before this signal.
            signal_hook::flag::register_conditional_shutdown(sig, 130, flag.clone())
                .map_err(|e| e.to_string())?;
            signal_hook::flag::register(sig, flag.clone()).map_err(|e| e.to_string())?;
        }
        Ok(flag)
    })
    .clone()
    .map_err(RtError::Signals)
}

/// Runs `tick` every period of `cfg` on a dedicated real-time thread until it breaks, the tick
/// limit is reached or `opts.stop` is set.
///
/// Before the loop, on that thread: `mlockall(MCL_CURRENT | MCL_FUTURE)`, SCHED_FIFO at
/// `cfg.priority` (thread-priority), pinning to `cfg.cpu` if given. A refused privilege is
/// recorded in [`LoopReport::rt_privileges`] and the loop runs anyway, unless
/// `cfg.require_realtime`: then this returns [`RtError::RealtimeRequired`] naming what is missing,
/// before the first tick. Memory is unlocked again when the loop has ended.
pub fn run_realtime<T: Tick + Send + ?Sized>(
    tick: &mut T,
    cfg: &LoopConfig,
    opts: RtOptions,
) -> Result<LoopReport, RtError> {
    let period = period_of(cfg)?;
    let params = CycleParams {
        period_ns: period.as_nanos() as u64,
        overrun_alarm_after: cfg.overrun_alarm_after,
        max_ticks: opts.max_ticks,
    };
    // Everything the loop touches is made here, before the thread starts.
    let mut stats = CycleStats::new();
    let stop: &AtomicBool = &opts.stop;
    let stats_ref = &mut stats;
    let outcome = std::thread::scope(|s| {
        let handle = std::thread::Builder::new()
            .name("rig-rt".to_string())
            .spawn_scoped(s, move || {
                let privileges = privileges::acquire(cfg);
                if let Err(msg) = privileges::check_required(cfg, &privileges) {
                    if !privileges.mlockall.is_refused() {
                        privileges::unlock_memory();
                    }
                    return Err(RtError::RealtimeRequired(msg));
                }
                let mut clock = MonotonicClock;
                run_cycle(&mut clock, tick, params, stop, stats_ref);
                if privileges.mlockall.status == PrivilegeStatus::Granted {
                    privileges::unlock_memory();
                }
                Ok(privileges)
            })
            .map_err(RtError::Spawn)?;
        handle.join().map_err(|_| RtError::Panicked)?
    });
    let privileges = outcome?;
    Ok(LoopReport::from_stats(&stats, period, privileges))
}

/// Runs up to `max_ticks` ticks as fast as possible on the injected clock `t = k * period`: no
/// sleeping, no overruns, `wake_latency_ns` and `last_compute_ns` 0 in every [`TickInfo`] (so a
/// batch run is repeatable to the bit). The report's compute times are measured on the monotonic
/// clock, for the summary only; the tick never sees them.
pub fn run_batch<T: Tick + ?Sized>(tick: &mut T, period: Duration, max_ticks: u64) -> LoopReport {
    run_batch_range(tick, period, 0..max_ticks)
}

/// As [`run_batch`], ticks `ks` only (a batch run continued from tick `ks.start`, e.g. from a
/// clone of its state: the ticks see the same `TickInfo` as in one run from 0). The report
/// counts the ticks run.
pub fn run_batch_range<T: Tick + ?Sized>(
    tick: &mut T,
    period: Duration,
    ks: std::ops::Range<u64>,
) -> LoopReport {
    let period_ns = (period.as_nanos() as u64).max(1);
    let mut stats = CycleStats::new();
    let mut clock = MonotonicClock;
    stats.stopped_by = StopReason::MaxTicks;
    let first = ks.start;
    for k in ks {
        let info = batch_info(k, period_ns);
        let start = clock.now_ns();
        let flow = tick.tick(&info);
        stats.compute.record(clock.now_ns().saturating_sub(start));
        stats.wake_latency.record(0);
        stats.ticks = k + 1 - first;
        if flow.is_break() {
            stats.stopped_by = StopReason::TickBreak;
            break;
        }
    }
    LoopReport::from_stats(&stats, period, RtPrivileges::batch())
}

fn batch_info(k: u64, period_ns: u64) -> TickInfo {
    TickInfo {
        k,
        t: tick_time(k, period_ns),
        wake_latency_ns: 0,
        last_compute_ns: 0,
        consecutive_overruns: 0,
        overrun_alarm: false,
    }
}

#[cfg(test)]
mod tests;
