//! Virtual commissioning over a real kernel's CAN: `rig virtual-rig` (the plant as the drives)
//! and `rig run --backend can` (the controller) as two processes on vcan0 and vcan1, the shipped
//! rig's two-interface layout. Needs AF_CAN and vcan0/vcan1 up, so this runs for real only under
//! `tests/vcan/run.sh` (which sets `RIG_VCAN=1`, puts candump on PATH and Python cantools on
//! PYTHONPATH); anywhere else it says so and returns.
//!
//! One virtual rig serves five tests in a row (building its plant's contact table is what costs
//! time under emulation), each fault given for its test only (`#N`):
//!
//! 1. the default test, captured by candump and decoded by cantools with `io/can/rig.dbc`;
//! 2. a stopping EMCY; 3. a silent drive; 4. a drive that stops heartbeating; 5. a drive whose
//!    feedback is corrupt from then on;
//!
//! each fault ending in its named alarm and the controlled stop, read back from the run's MCAP
//! log and JSON summary. The runs are batch runs (`--batch`: as fast as the bus answers), so
//! nothing depends on the machine's speed and no time is asserted; faults act at times of the
//! virtual rig's clock.

use rig_config::rig::Drive;
use rig_controller::controller::{RunState, StopPhase};
use rig_io::can::codec::{self, NmtState, SYNC_OVERFLOW};
use rig_io::can::{Alarm, Event};
use rig_io::log::{EventKind, EventText, LogFile};
use serde_json::Value;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

fn harness_ifaces(test: &str) -> Option<Vec<String>> {
    if std::env::var_os("RIG_VCAN").is_some_and(|v| v == "1") {
        let ifaces = std::env::var("RIG_VCAN_IFACES").unwrap_or_else(|_| "vcan0 vcan1".into());
        let v: Vec<String> = ifaces.split_whitespace().map(str::to_owned).collect();
        assert!(
            v.len() >= 2,
            "RIG_VCAN_IFACES={ifaces:?}: two interfaces needed"
        );
        Some(v[..2].to_vec())
    } else {
        eprintln!(
            "{test}: SKIPPED, not run: needs AF_CAN and vcan0/vcan1; it only runs under \
             tests/vcan/run.sh (which sets RIG_VCAN=1, natively or in a qemu VM)"
        );
        None
    }
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `rig` binary next to this test's executable (target/<profile>/rig).
fn rig_binary() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>/deps");
    let rig = dir.join("rig");
    assert!(
        rig.is_file(),
        "{} not found: build it with `cargo build -p rig-controller` (cargo test --workspace \
         builds it)",
        rig.display()
    );
    rig
}

fn iface_args(ifaces: &[String]) -> Vec<String> {
    ifaces
        .iter()
        .flat_map(|i| ["--iface".to_string(), i.clone()])
        .collect()
}

/// The virtual rig, its stdout collected (its counters at the end).
struct VirtualRig {
    child: Child,
    stdout: JoinHandle<String>,
}

/// Starts the virtual rig for `tests` tests and waits until it says it is ready; its stderr is
/// echoed.
fn start_virtual_rig(ifaces: &[String], faults: &[&str], tests: usize) -> VirtualRig {
    let mut cmd = Command::new(rig_binary());
    cmd.arg("virtual-rig")
        .args(iface_args(ifaces))
        .args(["--tests", &tests.to_string()]);
    for f in faults {
        cmd.args(["--fault", f]);
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn rig virtual-rig");
    let mut out = child.stdout.take().expect("stdout");
    let stdout = thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let stderr = child.stderr.take().expect("stderr");
    let mut lines = BufReader::new(stderr).lines();
    loop {
        match lines.next() {
            Some(Ok(l)) => {
                eprintln!("virtual-rig: {l}");
                if l.contains("virtual rig ready") {
                    break;
                }
            }
            _ => {
                let status = child.wait().expect("wait");
                panic!("rig virtual-rig ended before it was ready: {status}");
            }
        }
    }
    thread::spawn(move || {
        for l in lines.map_while(Result::ok) {
            eprintln!("virtual-rig: {l}");
        }
    });
    VirtualRig { child, stdout }
}

impl VirtualRig {
    /// Waits for its end (after its last test's NMT stop); its final counters line.
    fn finish(mut self) -> String {
        let status = self.child.wait().expect("wait for the virtual rig");
        let out = self.stdout.join().expect("virtual rig stdout");
        eprintln!("virtual-rig stdout: {out}");
        assert!(status.success(), "rig virtual-rig: {status}");
        out
    }
}

/// What one `rig run --backend can --batch` left.
struct Run {
    summary: Value,
    log: LogFile,
}

/// `rig run --backend can --batch --json` for at most `duration_s` (controller time), on
/// `rig` (default: the shipped rig file).
fn run_controller(ifaces: &[String], rig: Option<&Path>, duration_s: f64, log: &Path) -> Run {
    let mut cmd = Command::new(rig_binary());
    cmd.args(["run", "--backend", "can", "--batch", "--json"])
        .args(iface_args(ifaces))
        .args(["--duration-s", &duration_s.to_string()])
        .arg("--log")
        .arg(log);
    if let Some(r) = rig {
        cmd.arg("--rig").arg(r);
    }
    let out = cmd.output().expect("run rig run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("rig run stderr:\n{stderr}");
    assert_eq!(out.status.code(), Some(0), "rig run failed: {stderr}");
    let summary: Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    eprintln!("rig run summary: {summary}");
    assert_eq!(summary["backend"], "can", "{summary}");
    assert_eq!(summary["dropped_log_records"], 0, "{summary}");
    assert_eq!(summary["dropped_log_events"], 0, "{summary}");
    assert_eq!(summary["can"]["events_dropped"], 0, "{summary}");
    let cycles = format!("CAN: {} cycles", summary["ticks"]);
    assert!(stderr.contains(&cycles), "{cycles}?\n{stderr}");
    let log = rig_io::log::read(log).expect("the run's log reads back");
    Run { summary, log }
}

impl Run {
    /// The backend (CAN) events of the log equal to `e`, by code and values.
    fn can_events(&self, e: &Event) -> Vec<&rig_io::log::Event> {
        let (a, b) = e.values();
        self.log
            .events()
            .iter()
            .filter(|x| x.kind == EventKind::Backend && x.code == e.code() && x.a == a && x.b == b)
            .collect()
    }

    /// The first backend event equal to `e`; its text is `e`'s (as far as an event's text
    /// goes).
    fn first_can_event(&self, e: &Event) -> &rig_io::log::Event {
        let found = self.can_events(e);
        let first = found
            .first()
            .unwrap_or_else(|| panic!("no {e:?} in the log: {:#?}", self.log.events()));
        assert_eq!(first.text.as_str(), EventText::new(&e.to_string()).as_str());
        first
    }

    fn missing(&self, d: Drive) -> u64 {
        self.summary["can"]["feedback_missing"][d.name()]
            .as_u64()
            .expect("feedback_missing per drive")
    }

    /// The test ended in the controlled stop for `cause`, in the order of Figure 5.3 backwards,
    /// begun at or after the tick of `alarm` (the backend's event that caused it), logged
    /// between the NMT start and the NMT stop. Returns the tick the stop began.
    fn stopped_in_order(&self, cause: &str, alarm: &rig_io::log::Event) -> u64 {
        let s = &self.summary;
        assert_eq!(s["stop_cause"], cause, "{s}");
        assert_eq!(s["final_state"], RunState::Stopped.name(), "{s}");
        let ev = self.log.events();
        let begun = ev
            .iter()
            .position(|e| e.kind == EventKind::Stop && e.text.as_str() == format!("stop: {cause}"))
            .unwrap_or_else(|| panic!("no 'stop: {cause}' in the log: {ev:#?}"));
        assert!(
            ev[begun].tick >= alarm.tick,
            "the stop ({}) follows its alarm ({})",
            ev[begun].tick,
            alarm.tick
        );
        let phases: Vec<&str> = ev[begun..]
            .iter()
            .filter(|e| e.kind == EventKind::Stop)
            .filter_map(|e| e.text.as_str().split_once(" -> ").map(|(_, to)| to))
            .collect();
        assert_eq!(
            phases,
            [
                RunState::Stopping(StopPhase::RemoveExcitation).name(),
                RunState::Stopping(StopPhase::SlowDown).name(),
                RunState::Stopping(StopPhase::Unload).name(),
                RunState::Stopped.name(),
            ],
            "the controlled stop's order"
        );
        let rec = self.log.records().expect("records");
        let last = rec.last().expect("a record");
        assert!(
            last.references.iter().all(|r| *r == 0.0),
            "all references at zero at the end: {:?}",
            last.references
        );
        self.nmt_around();
        ev[begun].tick
    }

    /// The NMT start is the log's first CAN event, the NMT stop comes after the last record.
    fn nmt_around(&self) {
        let start = self.first_can_event(&Event::NmtSent {
            command: codec::nmt::START,
        });
        assert_eq!(start.tick, 0);
        let stop = self.first_can_event(&Event::NmtSent {
            command: codec::nmt::STOP,
        });
        let records = self.log.records().expect("records");
        assert_eq!(stop.tick, records.len() as u64, "after the last tick");
    }
}

/// A copy of the shipped rig file (and the profiles it names) with `from` replaced by `to`.
fn rig_variant(dir: &Path, from: &str, to: &str) -> PathBuf {
    let shipped = rig_config::default_rig_path();
    let text = std::fs::read_to_string(&shipped).expect("shipped rig");
    assert_eq!(
        text.matches(from).count(),
        1,
        "{from:?} once in the rig file"
    );
    let rigs = dir.join("rigs");
    let profiles = dir.join("profiles");
    std::fs::create_dir_all(&rigs).expect("mkdir");
    std::fs::create_dir_all(&profiles).expect("mkdir");
    let shipped_profiles = shipped.parent().expect("rigs/").join("../profiles");
    for f in std::fs::read_dir(&shipped_profiles).expect("profiles") {
        let f = f.expect("entry").path();
        std::fs::copy(&f, profiles.join(f.file_name().expect("name"))).expect("copy profile");
    }
    let p = rigs.join("bu300.toml");
    std::fs::write(&p, text.replace(from, to)).expect("write rig variant");
    p
}

/// candump on both interfaces into a file (`-L`: the log format; a large receive buffer so
/// nothing is dropped; `stdbuf -oL`: a line per frame as it is read), until [`Capture::stop`].
struct Capture {
    child: Child,
    file: PathBuf,
}

/// How long the capture may take to show what it waits for before the test fails: far beyond
/// any stall of the emulated guest, so it only ends a run that would never show it.
const CAPTURE_WAIT: Duration = Duration::from_secs(60);

fn start_capture(ifaces: &[String], file: &Path) -> Capture {
    let out = std::fs::File::create(file).expect("capture file");
    let child = Command::new("stdbuf")
        .args(["-oL", "candump", "-L", "-r", "4194304"])
        .args(ifaces)
        .stdout(out)
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn stdbuf candump (coreutils, can-utils): tests/vcan/run.sh puts it on PATH");
    let capture = Capture {
        child,
        file: file.to_path_buf(),
    };
    // candump listens once a frame of every interface is in the file: the drives of the
    // virtual rig heartbeat on both from their boot on.
    capture.wait_for("a frame of every interface", |lines| {
        ifaces
            .iter()
            .all(|i| lines.iter().any(|l| l.split_whitespace().nth(1) == Some(i)))
    });
    capture
}

impl Capture {
    /// Polls the capture until `done` holds for its lines.
    fn wait_for(&self, what: &str, done: impl Fn(&[&str]) -> bool) {
        let t0 = Instant::now();
        loop {
            let text = std::fs::read_to_string(&self.file).expect("read the capture");
            // Only whole lines: candump may be half-way through one.
            let whole = text.rfind('\n').map_or("", |end| &text[..end]);
            let lines: Vec<&str> = whole.lines().collect();
            if done(&lines) {
                return;
            }
            assert!(
                t0.elapsed() < CAPTURE_WAIT,
                "candump: no {what} in {} after {CAPTURE_WAIT:?}",
                self.file.display()
            );
            thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits until the run's last frames are in the capture, then ends candump with SIGINT
    /// and returns the capture. The last frames: the heartbeat "stopped" (state 0x04) of every
    /// drive, which each sends at once on the controller's NMT stop after the last tick. On
    /// each interface candump keeps the order of sending, so every SYNC, command and
    /// feedback of the run (all sent before that NMT stop, feedback answered before it was
    /// read) is then in the file.
    fn stop(self, can: &rig_config::rig::CanConfig) -> PathBuf {
        let stopped: Vec<String> = can
            .plans()
            .iter()
            .map(|p| format!("{:03X}#{:02X}", p.heartbeat, NmtState::Stopped.byte()))
            .collect();
        self.wait_for("stopped heartbeat of every drive", |lines| {
            stopped.iter().all(|hb| {
                lines
                    .iter()
                    .any(|l| l.split_whitespace().nth(2) == Some(hb.as_str()))
            })
        });
        let mut child = self.child;
        let pid = child.id().to_string();
        let ok = Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "kill -INT {pid} (candump)");
        let status = child.wait().expect("wait for candump");
        eprintln!("candump: {status}");
        self.file
    }
}

/// One decoded frame of the capture: interface, id, message name, signals.
struct Decoded {
    iface: String,
    name: String,
    signals: serde_json::Map<String, Value>,
}

impl Decoded {
    fn sig(&self, s: &str) -> f64 {
        self.signals[s]
            .as_f64()
            .unwrap_or_else(|| panic!("{}.{s} decoded", self.name))
    }
}

/// The capture decoded by Python cantools with the repo's DBC (tests/vcan/decode_capture.py):
/// every frame must decode and be in the DBC's ranges.
fn decode_with_cantools(capture: &Path) -> Vec<Decoded> {
    let repo = repo();
    let out = Command::new("python3")
        .arg(repo.join("tests/vcan/decode_capture.py"))
        .arg(repo.join("io/can/rig.dbc"))
        .arg(capture)
        .output()
        .expect("run python3 tests/vcan/decode_capture.py");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "decode_capture.py: {stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).expect("decoder's JSON");
    eprintln!(
        "cantools {}: {} frames decoded",
        v["cantools"],
        v["frames"].as_array().map_or(0, Vec::len)
    );
    assert_eq!(
        v["undecodable"],
        serde_json::json!([]),
        "every frame in the DBC"
    );
    assert_eq!(
        v["out_of_range"],
        serde_json::json!([]),
        "every value in range"
    );
    v["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .map(|f| Decoded {
            iface: f[1].as_str().expect("iface").to_string(),
            name: f[3].as_str().expect("name").to_string(),
            signals: f[4].as_object().expect("signals").clone(),
        })
        .collect()
}

/// The capture against the run's log: the SYNC counters of each interface consecutive from 1
/// (wrapping after SYNC_OVERFLOW), one per tick; the commands sent before the nth SYNC are the
/// log's commands of tick n-1; the feedback answering it is the log's feedback of tick n-1
/// (each within half its DBC resolution). The signals compared are those of the vertical drives,
/// on the first interface (candump keeps each interface's order, not the order between them).
fn check_capture_against_log(frames: &[Decoded], ifaces: &[String], run: &Run) {
    let records = run.log.records().expect("records");
    for itf in ifaces {
        let counters: Vec<u8> = frames
            .iter()
            .filter(|f| &f.iface == itf && f.name == "SYNC")
            .map(|f| f.sig("Counter") as u8)
            .collect();
        assert_eq!(counters.len(), records.len(), "{itf}: one SYNC per tick");
        for (k, c) in counters.iter().enumerate() {
            let want = (k % usize::from(SYNC_OVERFLOW)) as u8 + 1;
            assert_eq!(*c, want, "{itf}: SYNC {k} counter");
        }
    }
    // Per tick (by the nth SYNC on the first interface): the commands before it and the
    // feedback after it that carry its counter.
    let mut tick = None::<usize>;
    let mut checked = [0usize; 4];
    for f in frames {
        if f.iface == ifaces[0] && f.name == "SYNC" {
            tick = Some(tick.map_or(0, |k| k + 1));
            continue;
        }
        let counter = |f: &Decoded| f.sig("Counter") as u8;
        // Within half a resolution step (a value exactly half-way rounds either way; the
        // factor only absorbs the binary representation of the decimal resolution).
        let close = |what: &str, k: usize, got: f64, want: f64, half_lsb: f64| {
            assert!(
                (got - want).abs() <= half_lsb * (1.0 + 1e-9),
                "tick {k}: {what} decoded {got}, logged {want}"
            );
        };
        match f.name.as_str() {
            // Sent before SYNC k+1 (the next tick), carrying its counter.
            "VerticalLeft_Command" | "VerticalRight_Command" => {
                let k = tick.map_or(0, |k| k + 1);
                if k >= records.len() {
                    continue; // the zero commands of the stop, after the last tick
                }
                let want_c = (k % usize::from(SYNC_OVERFLOW)) as u8 + 1;
                assert_eq!(counter(f), want_c, "tick {k}: {} counter", f.name);
                let u = &records[k].commands;
                if f.name == "VerticalLeft_Command" {
                    close(
                        f.name.as_str(),
                        k,
                        f.sig("Command"),
                        u.vertical_left_current,
                        2.5e-6,
                    );
                    checked[0] += 1;
                } else {
                    close(
                        f.name.as_str(),
                        k,
                        f.sig("Command"),
                        u.vertical_right_current,
                        2.5e-6,
                    );
                    checked[1] += 1;
                }
            }
            // Answers to SYNC k.
            "VerticalLeft_Feedback" | "VerticalRight_Feedback" => {
                let k = tick.expect("feedback after a SYNC");
                let want_c = (k % usize::from(SYNC_OVERFLOW)) as u8 + 1;
                assert_eq!(counter(f), want_c, "tick {k}: {} counter", f.name);
                let y = &records[k].feedback;
                if f.name == "VerticalLeft_Feedback" {
                    close(&f.name, k, f.sig("Force"), y.vertical_left_force, 5.0);
                    close(&f.name, k, f.sig("Stroke"), y.vertical_left_stroke, 2.5e-6);
                    checked[2] += 1;
                } else {
                    close(&f.name, k, f.sig("Force"), y.vertical_right_force, 5.0);
                    checked[3] += 1;
                }
            }
            _ => {}
        }
    }
    let n = records.len();
    assert_eq!(
        checked,
        [n, n, n, n],
        "every tick's commands and feedback compared"
    );
    let loaded = records
        .iter()
        .map(|r| r.commands.vertical_left_current.abs())
        .fold(0.0, f64::max);
    assert!(
        loaded > 1e-5,
        "the comparison saw commands that move: {loaded}"
    );
}

#[test]
fn vcan_the_default_test_and_every_injected_fault_end_as_expected() {
    let Some(ifaces) =
        harness_ifaces("vcan_the_default_test_and_every_injected_fault_end_as_expected")
    else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let faults = [
        "emcy:lateral:0xFF01@0#2",
        "silent:vertical_left@1#3",
        "no-heartbeat:differential@0.1#4",
        "corrupt:vertical_right@1#5",
    ];
    let t0 = Instant::now();
    let vr = start_virtual_rig(&ifaces, &faults, 5);
    let can = rig_config::load_rig(&rig_config::default_rig_path())
        .expect("shipped rig")
        .config
        .backend
        .can
        .expect("[backend.can]");
    let limit = u64::from(can.feedback_missing_cycles);
    // The controller's rig file: the shipped one with a longer heartbeat consumer time. The
    // shipped 250 ms is 2.5 producer periods; under emulation on a busy 2-core machine the guest
    // stalls at times for a few hundred ms (one tick of 212 ms seen, and a lost heartbeat in
    // the fault-free test with it), so over vcan it is 2 s. (The 250 ms itself is tested in
    // memory, io/src/virtual_rig.rs and io/tests/can_protocol.rs.)
    assert!(can.heartbeat_timeout_ms < 2000, "the variant is longer");
    let hb_2s = rig_variant(
        &dir.path().join("hb-2s"),
        &format!("heartbeat_timeout_ms = {} ", can.heartbeat_timeout_ms),
        "heartbeat_timeout_ms = 2000 ",
    );
    let hb_2s = Some(hb_2s.as_path());

    // 1. The default test, captured and decoded independently.
    eprintln!(
        "== {:.1} s: 1: the default test, captured by candump",
        t0.elapsed().as_secs_f64()
    );
    let capture = start_capture(&ifaces, &dir.path().join("default.log"));
    let run = run_controller(&ifaces, hb_2s, 0.5, &dir.path().join("default.mcap"));
    let capture = capture.stop(&can);
    let s = &run.summary;
    assert!(s["ticks"].as_u64().is_some_and(|t| t >= 499), "{s}");
    assert_eq!(s["alarms"], 0, "{s}");
    assert!(s["stop_cause"].is_null(), "{s}");
    assert_eq!(s["can"]["rx_wrong_length"], 0, "{s}");
    assert_eq!(s["can"]["tx_dropped"], 0, "{s}");
    for d in Drive::ALL {
        assert_eq!(run.missing(d), 0, "{}: {s}", d.name());
        let op = run.first_can_event(&Event::DriveState {
            drive: d,
            state: NmtState::Operational,
        });
        assert!(
            op.tick <= 1,
            "{} operational at once: tick {}",
            d.name(),
            op.tick
        );
    }
    run.nmt_around();
    let frames = decode_with_cantools(&capture);
    check_capture_against_log(&frames, &ifaces, &run);

    // 2. A stopping EMCY at once.
    eprintln!(
        "== {:.1} s: 2: EMCY 0xFF01 from the lateral drive",
        t0.elapsed().as_secs_f64()
    );
    let run = run_controller(&ifaces, hb_2s, 5.0, &dir.path().join("emcy.mcap"));
    let sent = codec::emcy_frame(0, 0xFF01, 0x01);
    let emcy = codec::decode_emcy(sent.payload());
    assert_eq!(emcy.alarm, Alarm::OverPressure);
    let logged = *run.first_can_event(&Event::Emergency {
        drive: Drive::Lateral,
        emcy,
    });
    assert!(
        logged
            .text
            .as_str()
            .starts_with("lateral drive: EMCY 0xff01 hydraulic over-pressure"),
        "{logged:?}"
    );
    assert_eq!(run.summary["can"]["emergencies"], 1, "{}", run.summary);
    assert_eq!(
        run.summary["alarms"], 1,
        "the backend fault: {}",
        run.summary
    );
    run.stopped_in_order("drive emergency (EMCY)", &logged);

    // 3. A silent drive: its feedback is missing `feedback_missing_cycles` cycles, then lost;
    // the watchdog stops the run. In batch each missing cycle waits out the 1 s receive window
    // (wall time) until the feedback is lost, so the heartbeat consumer time is made much longer
    // than those cycles here; in real time (1 ms cycles) the feedback is lost long before the
    // heartbeat timeout anyway.
    eprintln!(
        "== {:.1} s: 3: the vertical_left drive goes silent",
        t0.elapsed().as_secs_f64()
    );
    let slow_hb = rig_variant(
        &dir.path().join("hb-20s"),
        &format!("heartbeat_timeout_ms = {} ", can.heartbeat_timeout_ms),
        "heartbeat_timeout_ms = 20000 ",
    );
    let run = run_controller(
        &ifaces,
        Some(&slow_hb),
        5.0,
        &dir.path().join("silent.mcap"),
    );
    let lost = run.first_can_event(&Event::FeedbackLost {
        drive: Drive::VerticalLeft,
        pdo: 0,
    });
    let lost = *lost;
    let begun = run.stopped_in_order("watchdog: feedback not fresh", &lost);
    assert_eq!(run.summary["alarms"], 1, "the watchdog's stop is an alarm");
    let ticks = run.summary["ticks"].as_u64().expect("ticks");
    assert!(
        (limit..ticks).contains(&run.missing(Drive::VerticalLeft)),
        "missing for the limit at least, answering before 1 s: {}",
        run.summary
    );
    for d in Drive::ALL.into_iter().filter(|&d| d != Drive::VerticalLeft) {
        assert_eq!(run.missing(d), 0, "{}: {}", d.name(), run.summary);
    }
    assert!(
        run.can_events(&Event::HeartbeatLost(Drive::VerticalLeft))
            .iter()
            .all(|e| e.tick > begun),
        "the feedback watchdog came first"
    );

    // 4. A drive stops heartbeating (its feedback goes on).
    eprintln!(
        "== {:.1} s: 4: the differential drive stops heartbeating",
        t0.elapsed().as_secs_f64()
    );
    let run = run_controller(&ifaces, hb_2s, 5.0, &dir.path().join("heartbeat.mcap"));
    let lost = *run.first_can_event(&Event::HeartbeatLost(Drive::Differential));
    run.stopped_in_order("drive heartbeat lost", &lost);
    assert_eq!(
        run.summary["alarms"], 1,
        "the backend fault: {}",
        run.summary
    );
    for d in Drive::ALL {
        assert_eq!(run.missing(d), 0, "{}: {}", d.name(), run.summary);
    }
    assert!(
        run.can_events(&Event::HeartbeatLost(Drive::Yaw)).is_empty(),
        "only that drive"
    );

    // 5. Corrupt feedback from then on: every frame counted as wrong length and ignored, the
    // feedback lost after `feedback_missing_cycles`, the watchdog's stop.
    eprintln!(
        "== {:.1} s: 5: the vertical_right drive's feedback is one byte short from 1 s",
        t0.elapsed().as_secs_f64()
    );
    let run = run_controller(&ifaces, hb_2s, 5.0, &dir.path().join("corrupt.mcap"));
    let lost = *run.first_can_event(&Event::FeedbackLost {
        drive: Drive::VerticalRight,
        pdo: 0,
    });
    run.stopped_in_order("watchdog: feedback not fresh", &lost);
    assert_eq!(run.summary["alarms"], 1, "the watchdog's stop is an alarm");
    let wrong = run.summary["can"]["rx_wrong_length"]
        .as_u64()
        .expect("count");
    let ticks = run.summary["ticks"].as_u64().expect("ticks");
    assert!(
        (limit..ticks).contains(&wrong),
        "corrupt for the limit at least, fine before 1 s: {}",
        run.summary
    );
    assert_eq!(
        run.missing(Drive::VerticalRight),
        wrong,
        "each one a missing PDO"
    );
    for d in Drive::ALL
        .into_iter()
        .filter(|&d| d != Drive::VerticalRight)
    {
        assert_eq!(run.missing(d), 0, "{}: {}", d.name(), run.summary);
    }
    // The log's counts: the first at once, the final total at the end.
    let counts: Vec<u64> = run
        .log
        .events()
        .iter()
        .filter(|e| {
            e.kind == EventKind::Backend
                && e.code
                    == (Event::Counted {
                        what: rig_io::can::Count::WrongLength,
                        total: 0,
                    })
                    .code()
        })
        .map(|e| e.a as u64)
        .collect();
    assert_eq!(counts.first(), Some(&1), "{counts:?}");
    assert_eq!(counts.last(), Some(&wrong), "{counts:?}");
    assert!(counts.windows(2).all(|w| w[0] < w[1]), "{counts:?}");
    assert!(
        run.first_can_event(&Event::Counted {
            what: rig_io::can::Count::WrongLength,
            total: 1
        })
        .tick
            < lost.tick
    );

    // The drives' side counted what it injected: every corrupt frame reached the controller.
    let vr_out = vr.finish();
    eprintln!("== {:.1} s: done", t0.elapsed().as_secs_f64());
    let injected = format!(" EMCY and {wrong} corrupt frames injected");
    assert!(
        vr_out.contains(&format!("1{injected}")),
        "virtual rig: 1 EMCY and {wrong} corrupt frames? {vr_out}"
    );
}
