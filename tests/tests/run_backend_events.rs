//! What a backend notices reaches the run's MCAP events channel: at the tick that took it,
//! before the controller's reaction to it, and what happens at the test's end (the backend's
//! `end`, e.g. the drives' NMT stop) after the last tick. A scripted backend stands in for the
//! CAN drives (the vcan tests do it with the real ones).

use rig_controller::run::{RunOptions, run};
use rig_io::backend::{Backend, BackendError, BackendEvent};
use rig_io::log::{EventKind, EventText};
use rig_plant::plant::{Commands, Measurements};

/// A run of `duration_s` without operator input, in batch or real time.
fn options(batch: bool, duration_s: f64, log: Option<std::path::PathBuf>) -> RunOptions {
    RunOptions {
        batch,
        duration_s: Some(duration_s),
        log,
        stdin_commands: false,
        socket: None,
        scripted: Vec::new(),
    }
}

/// Answers every tick with fresh (zero) measurements; says something at tick `say_at`, fails
/// at tick `fault_at`, and says goodbye in `end`.
struct Scripted {
    k: u64,
    time: f64,
    say_at: u64,
    fault_at: u64,
    queued: Vec<BackendEvent>,
    ended: u32,
}

fn said(code: u16, a: f64, text: &str) -> BackendEvent {
    BackendEvent {
        code,
        a,
        b: -a,
        text: EventText::new(text),
    }
}

impl Backend for Scripted {
    fn exchange(&mut self, _: &Commands, dt: f64) -> Result<Measurements, BackendError> {
        let k = self.k;
        self.k += 1;
        self.time += dt;
        if k == self.say_at {
            self.queued.push(said(1, 3.0, "drive said one"));
            self.queued.push(said(2, 4.0, "drive said two"));
        }
        if k == self.fault_at {
            self.queued.push(said(4, 5.0, "drive heartbeat lost"));
            return Err(BackendError::Fault("scripted fault"));
        }
        Ok(Measurements {
            time: self.time,
            ..Measurements::default()
        })
    }

    fn pop_event(&mut self) -> Option<BackendEvent> {
        (!self.queued.is_empty()).then(|| self.queued.remove(0))
    }

    fn end(&mut self) {
        self.ended += 1;
        self.queued
            .push(said(13, 2.0, "NMT stop sent to all nodes"));
    }
}

#[test]
fn backend_events_are_logged_at_their_tick_before_the_stop_and_at_the_end() {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let test = rig_config::load_test(&rig_config::default_test_path()).expect("shipped test");
    let dir = tempfile::tempdir().expect("tmp");
    let log = dir.path().join("run.mcap");
    let mut backend = Scripted {
        k: 0,
        time: 0.0,
        say_at: 5,
        fault_at: 20,
        queued: Vec::new(),
        ended: 0,
    };
    let opts = options(true, 2.0, Some(log.clone()));
    let summary = run(&rig, &test, &mut backend, "scripted", &opts).expect("run");
    assert_eq!(backend.ended, 1, "end() once, after the loop");
    assert_eq!(summary.stop_cause.as_deref(), Some("scripted fault"));
    assert_eq!(summary.dropped_log_events, 0);
    let file = rig_io::log::read(&log).expect("log reads back");
    let ev = file.events();
    let backend_ev: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Backend).collect();
    let got: Vec<_> = backend_ev
        .iter()
        .map(|e| (e.tick, e.code, e.a, e.b, e.text.as_str()))
        .collect();
    assert_eq!(
        got,
        [
            (5, 1, 3.0, -3.0, "drive said one"),
            (5, 2, 4.0, -4.0, "drive said two"),
            (20, 4, 5.0, -5.0, "drive heartbeat lost"),
            (summary.ticks, 13, 2.0, -2.0, "NMT stop sent to all nodes"),
        ]
    );
    // The backend's word comes before the controller's stop in the log.
    let pos = |f: &dyn Fn(&rig_io::log::Event) -> bool| ev.iter().position(f).expect("logged");
    let lost = pos(&|e| e.text.as_str() == "drive heartbeat lost");
    let stop = pos(&|e| e.kind == EventKind::Stop && e.text.as_str().contains("scripted fault"));
    assert!(lost < stop, "{lost} < {stop}");
    assert_eq!(ev[stop].tick, 20);
    // The end's event is the last one, after every record.
    let last_record = file
        .records()
        .expect("records")
        .last()
        .expect("a record")
        .tick;
    assert_eq!(ev.last().map(|e| e.tick), Some(last_record + 1));
}

/// Fresh measurements until tick `stale_from`, then none (a drive that went quiet).
struct GoesQuiet {
    k: u64,
    time: f64,
    stale_from: u64,
}

impl Backend for GoesQuiet {
    fn exchange(&mut self, _: &Commands, dt: f64) -> Result<Measurements, BackendError> {
        let k = self.k;
        self.k += 1;
        if k >= self.stale_from {
            return Err(BackendError::Stale);
        }
        self.time += dt;
        Ok(Measurements {
            time: self.time,
            ..Measurements::default()
        })
    }
}

/// Feedback that stops coming trips the watchdog: the controlled stop, and the summary counts
/// it as an alarm like every other cause of an unplanned stop.
#[test]
fn a_watchdog_stop_is_an_alarm_in_the_summary() {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let test = rig_config::load_test(&rig_config::default_test_path()).expect("shipped test");
    let mut backend = GoesQuiet {
        k: 0,
        time: 0.0,
        stale_from: 200,
    };
    let dir = tempfile::tempdir().expect("tmp");
    let opts = options(true, 3.0, Some(dir.path().join("run.mcap")));
    let summary = run(&rig, &test, &mut backend, "quiet", &opts).expect("run");
    assert_eq!(
        summary.stop_cause.as_deref(),
        Some("watchdog: feedback not fresh")
    );
    assert_eq!(summary.alarms, 1, "{}", summary.to_text());
}

/// Fresh measurements every tick, but ticks `slow.0..slow.1` take 3 ms (three periods at the
/// shipped 1 kHz), so the loop overruns on each of them; `own_clock` says whether the other side
/// moves on its own clock (the rig's drives) or only when stepped (the in-process plant).
struct Slow {
    k: u64,
    time: f64,
    slow: (u64, u64),
    own_clock: bool,
}

impl Backend for Slow {
    fn exchange(&mut self, _: &Commands, dt: f64) -> Result<Measurements, BackendError> {
        if (self.slow.0..self.slow.1).contains(&self.k) {
            std::thread::sleep(std::time::Duration::from_millis(3));
        }
        self.k += 1;
        self.time += dt;
        Ok(Measurements {
            time: self.time,
            ..Measurements::default()
        })
    }

    fn runs_on_its_own_clock(&self) -> bool {
        self.own_clock
    }
}

fn run_slow(own_clock: bool) -> (rig_controller::run::Summary, Vec<rig_io::log::Event>) {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    let test = rig_config::load_test(&rig_config::default_test_path()).expect("shipped test");
    let n = u64::from(rig.config.control_loop.overrun_alarm_after);
    let dir = tempfile::tempdir().expect("tmp");
    let log = dir.path().join("run.mcap");
    let mut backend = Slow {
        k: 0,
        time: 0.0,
        slow: (50, 50 + 2 * n),
        own_clock,
    };
    let opts = options(false, 0.5, Some(log.clone()));
    let summary = run(&rig, &test, &mut backend, "slow", &opts).expect("run");
    let file = rig_io::log::read(&log).expect("log reads back");
    (summary, file.events().to_vec())
}

/// Real time: `overrun_alarm_after` overruns in a row stop the test on a backend that moves on
/// its own clock (the drives were commanded late), and are a warning, logged once, on one that
/// moves only when stepped (the in-process plant's motion is the same as on time).
#[test]
fn overruns_in_a_row_stop_a_rig_and_warn_on_the_plant() {
    let (rig_run, _) = run_slow(true);
    assert_eq!(
        rig_run.stop_cause.as_deref(),
        Some("overruns in a row"),
        "{}",
        rig_run.to_text()
    );
    assert_eq!(rig_run.alarms, 1, "{}", rig_run.to_text());

    let (plant_run, events) = run_slow(false);
    assert_eq!(plant_run.stop_cause, None, "{}", plant_run.to_text());
    assert_eq!(plant_run.alarms, 0, "{}", plant_run.to_text());
    assert_eq!(plant_run.warnings, 1, "{}", plant_run.to_text());
    assert_eq!(plant_run.ticks, 500, "{}", plant_run.to_text());
    assert!(plant_run.overruns_in_a_row_at_s.is_some(), "{plant_run:?}");
    assert!(
        plant_run.to_text().contains("overruns in a row from"),
        "{}",
        plant_run.to_text()
    );
    let warned: Vec<_> = events
        .iter()
        .filter(|e| e.kind == EventKind::Warning && e.text.as_str().starts_with("overruns"))
        .collect();
    assert_eq!(warned.len(), 1, "{events:?}");
}
