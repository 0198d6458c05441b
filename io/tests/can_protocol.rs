//! The protocol state machine fed with synthetic and recorded frame sequences: what it sends
//! each cycle, how it assembles feedback, counters, deadlines, and every fault (silent node,
//! EMCY, corrupt frames, stopped heartbeat, bus off, full transmit queue). No sockets, no clock:
//! times are numbers.

use rig_config::rig::{CanConfig, Drive, cob};
use rig_io::backend::BackendError;
use rig_io::can::codec::{self, Alarm, BusError, Frame, NmtState, err};
use rig_io::can::protocol::{COUNT_REPORT_NS, Count, Event, Protocol, TxBuf};
use rig_io::can::transport::backend_event;
use rig_plant::plant::{Commands, Measurements};

// ---- a synthetic rig: the drives' side ----

const MS: u64 = 1_000_000;
const DT: f64 = 1e-3;

fn shipped_can() -> CanConfig {
    let rig = rig_config::load_rig(&rig_config::default_rig_path()).expect("shipped rig");
    rig.config.backend.can.expect("shipped [backend.can]")
}

fn truth() -> Measurements {
    let mut y = Measurements {
        vertical_left_force: 110_000.0,
        vertical_right_force: 109_000.0,
        lateral_force: -20_000.0,
        vertical_left_stroke: 0.01,
        vertical_right_stroke: 0.011,
        lateral_stroke: -0.002,
        yaw: 0.003,
        roller_left_speed: 40.0,
        roller_right_speed: 40.1,
        speed: 40.05,
        speed_difference: 0.1,
        wheelset_speed: 86.9,
        wheelset_lateral: 0.001,
        wheelset_yaw: -0.0005,
        ..Measurements::default()
    };
    y.contact.vertical_left = 111_000.0;
    y.contact.vertical_right = 108_000.0;
    y.contact.lateral_left = 5_000.0;
    y.contact.lateral_right = -4_000.0;
    y.contact.longitudinal_left = 1_000.0;
    y.contact.longitudinal_right = -900.0;
    y
}

/// The drives: answer every SYNC with the PDOs due, echoing its counter.
struct Rig {
    can: CanConfig,
    y: Measurements,
    silent: Option<Drive>,
}

impl Rig {
    fn new() -> Rig {
        Rig {
            can: shipped_can(),
            y: truth(),
            silent: None,
        }
    }
    /// Feedback frames answering what the controller sent.
    fn answer(&self, sent: &TxBuf) -> Vec<(u8, Frame)> {
        let mut out = Vec::new();
        for t in sent.as_slice() {
            if t.frame.id != u32::from(cob::SYNC) {
                continue;
            }
            let c = t.frame.data[0];
            for d in Drive::ALL {
                let plan = self.can.plan(d);
                if plan.interface != Some(usize::from(t.iface)) || self.silent == Some(d) {
                    continue;
                }
                for (k, m) in codec::tpdos(d).iter().enumerate() {
                    if m.due(c) {
                        out.push((
                            t.iface,
                            codec::encode_feedback(m, plan.tpdo[k], &self.y, c).0,
                        ));
                    }
                }
            }
        }
        out
    }
    fn heartbeats(&self, except: Option<Drive>) -> Vec<(u8, Frame)> {
        Drive::ALL
            .iter()
            .filter(|&&d| Some(d) != except)
            .map(|&d| {
                let p = self.can.plan(d);
                (
                    p.interface.unwrap() as u8,
                    codec::heartbeat_frame(p.node_id, NmtState::Operational),
                )
            })
            .collect()
    }
}

struct Run {
    p: Protocol,
    rig: Rig,
    tx: TxBuf,
    now: u64,
}

impl Run {
    fn new() -> Run {
        let rig = Rig::new();
        let mut p = Protocol::new(&rig.can).unwrap();
        let mut tx = TxBuf::default();
        p.start(0, &mut tx);
        Run { p, rig, tx, now: 0 }
    }
    /// One cycle: send, let the drives answer (plus `extra` frames first), end at the deadline.
    fn cycle_with(
        &mut self,
        u: &Commands,
        extra: &[(u8, Frame)],
    ) -> Result<Measurements, BackendError> {
        self.now += MS;
        self.tx.clear();
        self.p.begin_cycle(u, self.now, &mut self.tx);
        for (i, f) in extra {
            self.p.on_frame(*i, f, self.now);
        }
        for (i, f) in self.rig.answer(&self.tx) {
            self.p.on_frame(i, &f, self.now);
        }
        if self.now.is_multiple_of(100 * MS) {
            for (i, f) in self.rig.heartbeats(None) {
                self.p.on_frame(i, &f, self.now);
            }
        }
        self.p.end_cycle(self.now + MS / 2, DT)
    }
    fn cycle(&mut self) -> Result<Measurements, BackendError> {
        self.cycle_with(&Commands::default(), &[])
    }
    fn events(&mut self) -> Vec<Event> {
        std::iter::from_fn(|| self.p.pop_event()).collect()
    }
}

fn close(a: &Measurements, b: &Measurements) -> bool {
    let f = |x: f64, y: f64, r: f64| (x - y).abs() <= r;
    f(a.vertical_left_force, b.vertical_left_force, 5.0)
        && f(a.lateral_stroke, b.lateral_stroke, 3e-6)
        && f(a.yaw, b.yaw, 3e-6)
        && f(a.speed, b.speed, 3e-3)
        && f(a.speed_difference, b.speed_difference, 1e-4)
        && f(a.roller_right_speed, b.roller_right_speed, 3e-3)
        && f(a.wheelset_speed, b.wheelset_speed, 5e-3)
        && f(a.wheelset_yaw, b.wheelset_yaw, 3e-6)
        && f(a.contact.vertical_right, b.contact.vertical_right, 5.0)
        && f(
            a.contact.longitudinal_left,
            b.contact.longitudinal_left,
            5.0,
        )
}

// ---- the nominal cycle ----

#[test]
fn start_sends_nmt_start_and_a_heartbeat_on_both_interfaces() {
    let can = shipped_can();
    let mut p = Protocol::new(&can).unwrap();
    let mut tx = TxBuf::default();
    p.start(0, &mut tx);
    let f: Vec<_> = tx
        .as_slice()
        .iter()
        .map(|t| (t.iface, t.frame.id, t.frame.payload().to_vec()))
        .collect();
    assert_eq!(
        f,
        vec![
            (0, 0x000, vec![0x01, 0x00]),
            (0, 0x77F, vec![0x05]),
            (1, 0x000, vec![0x01, 0x00]),
            (1, 0x77F, vec![0x05]),
        ]
    );
    tx.clear();
    p.stop(&mut tx);
    let stops: Vec<_> = tx
        .as_slice()
        .iter()
        .filter(|t| t.frame.id == 0)
        .map(|t| (t.iface, t.frame.payload().to_vec()))
        .collect();
    assert_eq!(stops, vec![(0, vec![0x02, 0x00]), (1, vec![0x02, 0x00])]);
    // Zero commands go out before the stop.
    assert_eq!(
        tx.as_slice()
            .iter()
            .filter(|t| t.frame.id & 0x780 == 0x200)
            .count(),
        6
    );
}

#[test]
fn each_cycle_sends_commands_then_sync_with_one_counter() {
    let mut r = Run::new();
    let u = Commands {
        vertical_left_current: 0.01,
        vertical_right_current: -0.02,
        lateral_current: 0.001,
        yaw_torque: 1000.0,
        traction_torque: -5000.0,
        differential_torque: 12.3,
    };
    r.cycle_with(&u, &[]).unwrap();
    let sent: Vec<_> = r.tx.as_slice().to_vec();
    let ids: Vec<(u8, u32)> = sent.iter().map(|t| (t.iface, t.frame.id)).collect();
    assert_eq!(
        ids,
        vec![
            (0, 0x201),
            (0, 0x202),
            (0, 0x203),
            (1, 0x204),
            (1, 0x205),
            (1, 0x206),
            (0, 0x080),
            (1, 0x080)
        ]
    );
    for t in &sent {
        assert_eq!(
            *t.frame.payload().last().unwrap(),
            1,
            "counter of {:#x}",
            t.frame.id
        );
    }
    let cmd = |d: Drive, i: usize| codec::rpdo(d).signals[0].decode(sent[i].frame.payload());
    assert!((cmd(Drive::VerticalLeft, 0) - 0.01).abs() < 3e-6);
    assert!((cmd(Drive::VerticalRight, 1) + 0.02).abs() < 3e-6);
    assert!((cmd(Drive::Yaw, 3) - 1000.0).abs() <= 1.0);
    assert!((cmd(Drive::Traction, 4) + 5000.0).abs() <= 0.5);
    assert!((cmd(Drive::Differential, 5) - 12.3).abs() <= 0.1);
    r.cycle().unwrap();
    assert!(
        r.tx.as_slice()
            .iter()
            .all(|t| *t.frame.payload().last().unwrap() == 2)
    );
}

#[test]
fn feedback_is_assembled_from_the_pdos_and_time_advances() {
    let mut r = Run::new();
    let mut last = 0.0;
    for k in 1..=16 {
        let y = r.cycle().unwrap();
        assert!(y.time > last, "time did not advance at cycle {k}");
        last = y.time;
        if k >= 8 {
            // Every sub-rate PDO has come once.
            assert!(close(&y, &r.rig.y), "cycle {k}: {y:?}");
        }
    }
    let s = *r.p.stats();
    assert_eq!(
        (
            s.rx_unknown_id,
            s.rx_wrong_length,
            s.rx_stale_counter,
            s.feedback_missing
        ),
        (0, 0, 0, [0; 6])
    );
    assert!(r.p.healthy());
}

#[test]
fn sync_counter_wraps_and_sub_rate_pdos_keep_their_slots() {
    let mut r = Run::new();
    let mut contact_left = 0;
    let mut counters = Vec::new();
    for _ in 0..480 {
        r.cycle().unwrap();
        let c = r.p.sync_counter();
        counters.push(c);
        if codec::tpdos(Drive::Yaw)[2].due(c) {
            contact_left += 1;
        }
    }
    assert_eq!(counters[239], 240);
    assert_eq!(counters[240], 1);
    assert_eq!(contact_left, 120);
    assert_eq!(r.p.stats().feedback_missing, [0; 6]);
}

#[test]
fn heartbeat_is_sent_at_its_period() {
    let mut r = Run::new();
    let mut n = 0;
    for _ in 0..1000 {
        r.cycle().unwrap();
        n +=
            r.tx.as_slice()
                .iter()
                .filter(|t| t.frame.id == 0x77F)
                .count();
    }
    // 10 per second on each of two interfaces.
    assert_eq!(n, 20);
}

// ---- faults ----

#[test]
fn silent_node_goes_stale_after_n_cycles_and_comes_back() {
    let mut r = Run::new();
    for _ in 0..8 {
        r.cycle().unwrap();
    }
    r.events();
    r.rig.silent = Some(Drive::Differential);
    let t_before = r.p.measurements().time;
    // feedback_missing_cycles = 3: two cycles of held values, then stale.
    for k in 1..=2 {
        let y = r.cycle().unwrap();
        assert_eq!(
            y.time, t_before,
            "time must stand still while feedback is missing ({k})"
        );
    }
    assert_eq!(r.cycle(), Err(BackendError::Stale));
    assert_eq!(r.cycle(), Err(BackendError::Stale));
    let ev = r.events();
    assert!(
        ev.contains(&Event::FeedbackLost {
            drive: Drive::Differential,
            pdo: 0
        }),
        "{ev:?}"
    );
    assert_eq!(r.p.stats().feedback_missing[Drive::Differential.index()], 4);
    assert_eq!(r.p.stats().feedback_missing[Drive::Yaw.index()], 0);
    r.rig.silent = None;
    let y = r.cycle().unwrap();
    assert!(y.time > t_before);
    assert!(r.events().contains(&Event::FeedbackBack {
        drive: Drive::Differential,
        pdo: 0
    }));
}

#[test]
fn silent_node_on_a_sub_rate_pdo_is_also_caught() {
    let mut r = Run::new();
    let mut stale_at = None;
    // Only the yaw node's contact PDOs fall silent: corrupt them by wrong length.
    for k in 1..=40 {
        r.now += MS;
        r.tx.clear();
        r.p.begin_cycle(&Commands::default(), r.now, &mut r.tx);
        for (i, f) in r.rig.answer(&r.tx) {
            let contact = f.id == 0x384;
            let f = if contact {
                Frame::new(f.id as u16, &f.payload()[..6])
            } else {
                f
            };
            r.p.on_frame(i, &f, r.now);
        }
        if r.p.end_cycle(r.now, DT) == Err(BackendError::Stale) && stale_at.is_none() {
            stale_at = Some(k);
        }
    }
    // Contact-left is due on counters 1, 5, 9: the third miss is at cycle 9.
    assert_eq!(stale_at, Some(9));
    assert_eq!(r.p.stats().rx_wrong_length, 10);
}

#[test]
fn emcy_is_an_alarm_and_a_fault_once() {
    let mut r = Run::new();
    r.cycle().unwrap();
    r.events();
    let emcy = codec::emcy_frame(3, 0xFF01, 0x81);
    assert_eq!(
        r.cycle_with(&Commands::default(), &[(0, emcy)]),
        Err(BackendError::Fault("drive emergency (EMCY)"))
    );
    let ev = r.events();
    match ev.as_slice() {
        [
            Event::Emergency {
                drive: Drive::Lateral,
                emcy,
            },
        ] => {
            assert_eq!(
                (emcy.code, emcy.register, emcy.alarm),
                (0xFF01, 0x81, Alarm::OverPressure)
            );
            assert_eq!(emcy.alarm.name(), "hydraulic over-pressure");
        }
        other => panic!("{other:?}"),
    }
    // Feedback still flows: the controller can stop in a controlled way.
    assert!(r.cycle().is_ok());
    // A warning-class EMCY (CAN overrun) and the error reset are only events.
    let warn = codec::emcy_frame(5, 0x8110, 0x11);
    let reset = codec::emcy_frame(5, 0x0000, 0x00);
    assert!(
        r.cycle_with(&Commands::default(), &[(1, warn), (1, reset)])
            .is_ok()
    );
    let alarms: Vec<_> = r
        .events()
        .iter()
        .filter_map(|e| match e {
            Event::Emergency { emcy, .. } => Some(emcy.alarm),
            _ => None,
        })
        .collect();
    assert_eq!(alarms, vec![Alarm::CanOverrun, Alarm::ErrorReset]);
    // An unknown code stops.
    let odd = codec::emcy_frame(4, 0x6543, 0x01);
    assert!(matches!(
        r.cycle_with(&Commands::default(), &[(1, odd)]),
        Err(BackendError::Fault(_))
    ));
    // EMCY on the wrong interface is an unknown identifier.
    let before = r.p.stats().rx_unknown_id;
    r.cycle_with(
        &Commands::default(),
        &[(1, codec::emcy_frame(3, 0xFF01, 0))],
    )
    .unwrap();
    assert_eq!(r.p.stats().rx_unknown_id, before + 1);
    assert_eq!(r.p.stats().emergencies, 4);
}

#[test]
fn corrupt_frames_are_counted_and_ignored() {
    let mut r = Run::new();
    for _ in 0..8 {
        r.cycle().unwrap();
    }
    let good = *r.p.measurements();
    let c_next = r.p.sync_counter() + 1;
    // A vertical-left feedback with an absurd force but of wrong length, an unknown id, an
    // extended id, a remote frame, and a late answer (counter of the previous SYNC).
    let mut long = codec::encode_feedback(
        &codec::tpdos(Drive::VerticalLeft)[0],
        0x181,
        &Measurements {
            vertical_left_force: -300_000.0,
            ..good
        },
        c_next,
    )
    .0;
    long.len = 8;
    let short = Frame::new(0x182, &[1, 2]);
    let unknown = Frame::new(0x555, &[0; 8]);
    let ext = Frame {
        extended: true,
        ..Frame::new(0x181, &[0; 5])
    };
    let rtr = Frame {
        remote: true,
        ..Frame::new(0x183, &[])
    };
    let late = codec::encode_feedback(
        &codec::tpdos(Drive::Lateral)[0],
        0x183,
        &Measurements {
            lateral_force: 99_990.0,
            ..good
        },
        c_next - 1,
    )
    .0;
    let y = r
        .cycle_with(
            &Commands::default(),
            &[
                (0, long),
                (0, short),
                (0, unknown),
                (0, ext),
                (0, rtr),
                (0, late),
            ],
        )
        .unwrap();
    let s = *r.p.stats();
    assert_eq!(
        (s.rx_wrong_length, s.rx_unknown_id, s.rx_stale_counter),
        (2, 3, 1)
    );
    assert!(
        close(&y, &good),
        "a corrupt frame reached the measurements: {y:?}"
    );
    // A duplicate of a good answer is stale too.
    r.now += MS;
    r.tx.clear();
    r.p.begin_cycle(&Commands::default(), r.now, &mut r.tx);
    let answers = r.rig.answer(&r.tx);
    for (i, f) in answers.iter().chain(answers.iter().take(1)) {
        r.p.on_frame(*i, f, r.now);
    }
    assert!(r.p.end_cycle(r.now, DT).is_ok());
    assert_eq!(r.p.stats().rx_stale_counter, 2);
}

#[test]
fn stopped_heartbeat_is_a_fault_once_and_recovers() {
    let mut r = Run::new();
    let mut fault_at = None;
    for k in 1..=600u64 {
        r.now += MS;
        r.tx.clear();
        r.p.begin_cycle(&Commands::default(), r.now, &mut r.tx);
        for (i, f) in r.rig.answer(&r.tx) {
            r.p.on_frame(i, &f, r.now);
        }
        if r.now.is_multiple_of(100 * MS) {
            // The yaw drive stops heartbeating after 200 ms (its PDOs still come).
            let except = (k > 200).then_some(Drive::Yaw);
            for (i, f) in r.rig.heartbeats(except) {
                r.p.on_frame(i, &f, r.now);
            }
        }
        match r.p.end_cycle(r.now, DT) {
            Err(BackendError::Fault(m)) => {
                assert_eq!(m, "drive heartbeat lost");
                assert!(fault_at.is_none(), "fault reported twice");
                fault_at = Some(k);
            }
            other => assert!(other.is_ok(), "{other:?} at {k}"),
        }
    }
    // Last heard at 200 ms, consumer time 250 ms: lost just after 450 ms.
    assert_eq!(fault_at, Some(451));
    let ev = r.events();
    assert!(ev.contains(&Event::HeartbeatLost(Drive::Yaw)), "{ev:?}");
    assert!(!r.p.healthy());
    let hb = codec::heartbeat_frame(4, NmtState::Operational);
    r.cycle_with(&Commands::default(), &[(1, hb)]).unwrap();
    assert!(r.events().contains(&Event::HeartbeatBack(Drive::Yaw)));
    assert!(r.p.healthy());
}

#[test]
fn a_drive_that_reboots_stops_the_run() {
    let mut r = Run::new();
    r.cycle().unwrap();
    let boot = codec::heartbeat_frame(2, NmtState::BootUp);
    assert!(matches!(
        r.cycle_with(&Commands::default(), &[(0, boot)]),
        Err(BackendError::Fault(_))
    ));
    assert!(r.events().contains(&Event::DriveState {
        drive: Drive::VerticalRight,
        state: NmtState::BootUp
    }));
}

#[test]
fn a_stopped_heartbeat_from_before_the_start_is_no_fault_a_stop_after_it_is() {
    let mut r = Run::new();
    let stopped = codec::heartbeat_frame(2, NmtState::Stopped);
    let operational = codec::heartbeat_frame(2, NmtState::Operational);
    // Sent before the drive took the NMT start, received after it.
    assert!(r.cycle_with(&Commands::default(), &[(0, stopped)]).is_ok());
    assert!(
        r.cycle_with(&Commands::default(), &[(0, operational)])
            .is_ok()
    );
    assert_eq!(
        r.cycle_with(&Commands::default(), &[(0, stopped)]),
        Err(BackendError::Fault("drive left the operational state"))
    );
    let states: Vec<_> = r
        .events()
        .into_iter()
        .filter(|e| matches!(e, Event::DriveState { .. }))
        .collect();
    let vr = |state| Event::DriveState {
        drive: Drive::VerticalRight,
        state,
    };
    assert_eq!(
        states,
        [
            vr(NmtState::Stopped),
            vr(NmtState::Operational),
            vr(NmtState::Stopped)
        ]
    );
}

#[test]
fn bus_off_is_a_fault_and_error_passive_an_alarm() {
    let mut r = Run::new();
    r.cycle().unwrap();
    r.events();
    let mut data = [0u8; 8];
    data[1] = err::CRTL_TX_PASSIVE;
    data[6] = 130;
    let passive = codec::decode_error_frame(err::CRTL | err::CNT, &data);
    assert!(passive.error_passive && !passive.bus_off);
    assert_eq!(passive.counters, Some((130, 0)));
    r.p.on_bus_error(1, &passive);
    assert!(r.cycle().is_ok());
    assert_eq!(r.events(), vec![Event::ErrorPassive { iface: 1 }]);
    let off = codec::decode_error_frame(err::BUSOFF, &[0; 8]);
    r.p.on_bus_error(0, &off);
    assert_eq!(r.cycle(), Err(BackendError::Fault("CAN bus off")));
    assert_eq!(r.events(), vec![Event::BusOff { iface: 0 }]);
    assert_eq!(r.p.stats().error_frames, 2);
    assert_eq!(BusError::default(), codec::decode_error_frame(0, &[0; 8]));
}

#[test]
fn full_transmit_queue_is_counted_not_retried() {
    let mut r = Run::new();
    r.cycle().unwrap();
    r.events();
    let sent = r.p.stats().frames_tx;
    for _ in 0..3 {
        r.p.tx_dropped();
    }
    assert_eq!(r.p.stats().tx_dropped, 3);
    assert_eq!(r.p.stats().frames_tx, sent - 3);
    r.cycle().unwrap();
    let dropped = |total| Event::Counted {
        what: Count::TxDropped,
        total,
    };
    assert_eq!(r.events(), vec![dropped(3)], "the first drops at once");
    // More drops every cycle: reported again only once COUNT_REPORT_NS has passed.
    let cycles = COUNT_REPORT_NS / MS;
    let mut seen = Vec::new();
    for _ in 0..cycles {
        r.p.tx_dropped();
        r.cycle().unwrap();
        seen.extend(
            r.events()
                .into_iter()
                .filter(|e| matches!(e, Event::Counted { .. })),
        );
    }
    assert_eq!(seen, vec![dropped(3 + cycles)], "{seen:?}");
    // At the end of a test every grown counter is reported.
    r.p.tx_dropped();
    r.p.report_counts(r.now);
    assert_eq!(r.events(), vec![dropped(4 + cycles)]);
    r.p.report_counts(r.now);
    assert_eq!(r.events(), vec![], "nothing grew");
}

#[test]
fn nmt_commands_sent_are_events() {
    let mut r = Run::new();
    assert_eq!(
        r.events(),
        vec![Event::NmtSent {
            command: codec::nmt::START
        }]
    );
    r.cycle().unwrap();
    r.events();
    r.tx.clear();
    r.p.stop(&mut r.tx);
    assert_eq!(
        r.events(),
        vec![Event::NmtSent {
            command: codec::nmt::STOP
        }]
    );
}

#[test]
fn a_lost_pdo_is_not_awaited_and_is_taken_again_when_it_comes() {
    let mut r = Run::new();
    r.cycle().unwrap();
    r.rig.silent = Some(Drive::Traction);
    let limit = shipped_can().feedback_missing_cycles;
    for k in 1..=limit + 1 {
        r.now += MS;
        r.tx.clear();
        r.p.begin_cycle(&Commands::default(), r.now, &mut r.tx);
        for (i, f) in r.rig.answer(&r.tx) {
            r.p.on_frame(i, &f, r.now);
        }
        // Awaited until it is lost (after `limit` missing cycles), then not.
        assert_eq!(r.p.complete(), k > limit, "cycle {k}");
        let _ = r.p.end_cycle(r.now + MS / 2, DT);
    }
    r.rig.silent = None;
    assert!(r.cycle().is_ok(), "back with the current counter");
    assert!(r.events().contains(&Event::FeedbackBack {
        drive: Drive::Traction,
        pdo: 0
    }));
}

#[test]
fn saturated_commands_are_flagged_once_per_episode() {
    let mut r = Run::new();
    let big = Commands {
        traction_torque: 1e6,
        ..Commands::default()
    };
    r.events();
    for _ in 0..3 {
        r.cycle_with(&big, &[]).unwrap();
    }
    assert_eq!(r.p.stats().saturated_commands, 3);
    assert_eq!(r.events(), vec![Event::CommandSaturated(Drive::Traction)]);
    let f =
        r.tx.as_slice()
            .iter()
            .find(|t| t.frame.id == 0x205)
            .unwrap();
    assert_eq!(
        codec::rpdo(Drive::Traction).signals[0].decode(f.frame.payload()),
        32767.0
    );
}

// ---- a recorded capture (candump -L), replayed ----

/// `(seconds) iface ID#DATA` lines as `candump -L` writes them.
fn parse_candump(line: &str) -> Option<(f64, &str, Frame)> {
    let mut it = line.split_whitespace();
    let t: f64 = it
        .next()?
        .trim_matches(|c| c == '(' || c == ')')
        .parse()
        .ok()?;
    let iface = it.next()?;
    let (id, data) = it.next()?.split_once('#')?;
    let id = u16::from_str_radix(id, 16).ok()?;
    let bytes: Option<Vec<u8>> = (0..data.len() / 2)
        .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).ok())
        .collect();
    Some((t, iface, Frame::new(id, &bytes?)))
}

/// Two cycles of can0 as captured: commands and SYNC from the controller, then the drives'
/// answers; in the second the lateral answer is late (previous counter) and one frame is
/// truncated.
const CAPTURE: &str = "\
(0.001000) can0 201#D00701
(0.001010) can0 202#D00701
(0.001020) can0 203#000001
(0.001030) can0 080#01
(0.001150) can0 181#F42AD00701
(0.001260) can0 182#9A2A4C0801
(0.001370) can0 183#0CFE60FF01
(0.002000) can0 201#D00702
(0.002010) can0 202#D00702
(0.002020) can0 203#000002
(0.002030) can0 080#02
(0.002150) can0 181#F52AD00702
(0.002260) can0 182#9A2A
(0.002370) can0 183#0CFE60FF01
";

#[test]
fn recorded_capture_replays() {
    let can = shipped_can();
    let mut p = Protocol::new(&can).unwrap();
    let mut tx = TxBuf::default();
    p.start(0, &mut tx);
    let mut results = Vec::new();
    let mut cycle_open = false;
    for line in CAPTURE.lines() {
        let (t, iface, f) = parse_candump(line).expect("capture line");
        assert_eq!(iface, "can0");
        let now = (t * 1e9) as u64;
        if f.id == u32::from(cob::SYNC) {
            if cycle_open {
                results.push(p.end_cycle(now, DT));
            }
            tx.clear();
            p.begin_cycle(&Commands::default(), now, &mut tx);
            assert_eq!(p.sync_counter(), f.data[0], "replayed SYNC counter");
            cycle_open = true;
        } else if f.id & 0x780 != 0x200 {
            p.on_frame(0, &f, now);
        }
    }
    results.push(p.end_cycle(2_500_000, DT));
    let y0 = results[0].expect("first cycle");
    // 0x2AF4 = 10996 x 10 N; 0x07D0 = 2000 x 5 um.
    assert_eq!(y0.vertical_left_force, 109_960.0);
    assert!((y0.vertical_left_stroke - 0.01).abs() < 1e-12);
    assert_eq!(y0.vertical_right_force, 109_060.0);
    assert_eq!(y0.lateral_force, -5_000.0);
    let y1 = results[1].expect("second cycle: held values, not yet stale");
    assert_eq!(y1.vertical_left_force, 109_970.0);
    assert_eq!(y1.lateral_force, -5_000.0, "late answer ignored");
    assert_eq!(y1.time, y0.time, "incomplete cycle: time stands");
    let s = p.stats();
    assert_eq!((s.rx_wrong_length, s.rx_stale_counter), (1, 1));
    // Drives on can1 never answered in this capture: the yaw node owed its TPDO1 twice and
    // the left contact forces once (due on counter 1).
    assert_eq!(s.feedback_missing[Drive::Yaw.index()], 3);
}

// ---- no allocation per cycle ----

#[test]
fn the_cycle_does_not_allocate() {
    let mut r = Run::new();
    // Prepare the drives' answers for 16 cycles beforehand (the simulator allocates).
    let mut answers = Vec::new();
    let mut probe = Run::new();
    for _ in 0..16 {
        probe.cycle().unwrap();
        answers.push(probe.rig.answer(&probe.tx));
    }
    let info = allocation_counter::measure(|| {
        for a in &answers {
            r.now += MS;
            r.tx.clear();
            r.p.begin_cycle(
                &Commands {
                    yaw_torque: 1e9,
                    ..Commands::default()
                },
                r.now,
                &mut r.tx,
            );
            for (i, f) in a {
                r.p.on_frame(*i, f, r.now);
            }
            r.p.on_frame(0, &Frame::new(0x123, &[1]), r.now);
            r.p.on_bus_error(
                0,
                &BusError {
                    error_passive: true,
                    ..BusError::default()
                },
            );
            let _ = r.p.end_cycle(r.now, DT);
            // The events as the run logs them: formatted in place.
            while let Some(e) = r.p.pop_event() {
                std::hint::black_box(backend_event(&e));
            }
        }
        r.p.report_counts(r.now);
        r.tx.clear();
        r.p.stop(&mut r.tx);
        while let Some(e) = r.p.pop_event() {
            std::hint::black_box(backend_event(&e));
        }
    });
    assert_eq!(info.count_total, 0);
}
