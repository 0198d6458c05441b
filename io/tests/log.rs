//! The run log end to end: producer -> writer thread -> MCAP file -> reader / CSV.
//! Counts and bits are asserted, never times.

use rig_io::log::{
    Attachment, ControllerState, Event, EventKind, LogChannel, LogProducer, LogWriter, Record,
    RunInfo, WriterOptions, export_csv, read, recover,
};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Allocations made by this thread while running `f`.
fn allocations_in(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
}

// ---- test data ----

/// SplitMix64: deterministic bits for the records.
struct Bits(u64);

impl Bits {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A finite f64 from anywhere in the range (random bit patterns: huge, tiny, subnormal,
    /// negative zero, long mantissas).
    fn f64(&mut self) -> f64 {
        loop {
            let v = f64::from_bits(self.next());
            if v.is_finite() {
                return v;
            }
        }
    }
}

fn record(tick: u64, bits: &mut Bits) -> Record {
    let mut r = Record {
        time: tick as f64 * 1e-3,
        tick,
        state: ControllerState::ALL[(tick % 10) as usize],
        wake_latency_ns: bits.next(),
        compute_ns: bits.next() >> 20,
        ..Record::default()
    };
    for v in r.references.iter_mut() {
        *v = bits.f64();
    }
    let c = &mut r.commands;
    for v in [
        &mut c.vertical_left_current,
        &mut c.vertical_right_current,
        &mut c.lateral_current,
        &mut c.yaw_torque,
        &mut c.traction_torque,
        &mut c.differential_torque,
    ] {
        *v = bits.f64();
    }
    let m = &mut r.feedback;
    for v in [
        &mut m.time,
        &mut m.vertical_left_force,
        &mut m.vertical_right_force,
        &mut m.lateral_force,
        &mut m.vertical_left_stroke,
        &mut m.vertical_right_stroke,
        &mut m.lateral_stroke,
        &mut m.yaw,
        &mut m.roller_left_speed,
        &mut m.roller_right_speed,
        &mut m.speed,
        &mut m.speed_difference,
        &mut m.wheelset_speed,
        &mut m.wheelset_lateral,
        &mut m.wheelset_yaw,
        &mut m.contact.vertical_left,
        &mut m.contact.vertical_right,
        &mut m.contact.lateral_left,
        &mut m.contact.lateral_right,
        &mut m.contact.longitudinal_left,
        &mut m.contact.longitudinal_right,
    ] {
        *v = bits.f64();
    }
    // A few values that trip naive float printing.
    if tick == 0 {
        r.references[0] = -0.0;
        r.references[1] = f64::MIN_POSITIVE / 3.0; // subnormal
        r.references[2] = 0.1 + 0.2;
        r.references[3] = f64::MAX;
        r.references[4] = -f64::MIN_POSITIVE;
        r.references[5] = 2.0;
    }
    r
}

/// Bit-level equality: Debug prints every f64 in its shortest round-trip form and tells -0.0
/// from 0.0, so equal Debug texts mean equal bits (no NaN is written in these tests).
fn assert_bits_equal(a: &Record, b: &Record) {
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "tick {}", a.tick);
}

fn run_info(dir: &Path) -> RunInfo {
    let rig = dir.join("rig.toml");
    let test = dir.join("test.toml");
    std::fs::write(&rig, "name = \"BU300 test rig\"\n[loop]\nrate_hz = 1000\n").unwrap();
    std::fs::write(&test, "mode = \"sequence\"\n# ünïcode comment\n").unwrap();
    let mut info = RunInfo {
        rig_name: "BU300 test rig".into(),
        start_unix_ns: Some(1_700_000_000_000_000_000),
        ..RunInfo::default()
    };
    info.versions.insert("rig".into(), "0.1.0-test".into());
    info.extra.insert("backend".into(), "plant".into());
    info.attachments.push(Attachment::from_path(&rig).unwrap());
    info.attachments.push(Attachment::from_path(&test).unwrap());
    info
}

fn events() -> Vec<Event> {
    let mut out = Vec::new();
    for (i, kind) in EventKind::ALL.into_iter().enumerate() {
        out.push(Event::new(
            0.25 * i as f64,
            250 * i as u64,
            kind,
            i as u16 * 1000,
            -1.5e5 / (i as f64 + 1.0),
            1.0 / 3.0,
            &format!("{} \"quoted\" ✓ {}", kind.name(), "x".repeat(i * 12)),
        ));
    }
    out
}

// ---- tests ----

#[test]
fn records_events_and_attachments_read_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("runs/run.mcap");
    let info = run_info(dir.path());
    let n = 2_500u64;
    let producer = LogProducer::new(n as usize, 64);
    let writer = LogWriter::start(&path, &info, &producer, WriterOptions::default()).unwrap();
    let mut bits = Bits(42);
    let records: Vec<Record> = (0..n).map(|t| record(t, &mut bits)).collect();
    let evs = events();
    for (i, r) in records.iter().enumerate() {
        assert!(producer.push(*r));
        if i % 400 == 0 && i / 400 < evs.len() {
            assert!(producer.push_event(evs[i / 400]));
        }
    }
    let report = writer.stop().unwrap();
    assert_eq!(report.records_written, n);
    assert_eq!(report.events_written, evs.len() as u64);
    assert_eq!(report.records_dropped, 0);
    assert_eq!(report.messages, 6 * n + evs.len() as u64);

    let log = read(&path).unwrap();
    let s = log.summary();
    assert!(s.complete);
    assert_eq!(s.records, n);
    assert_eq!(s.messages, report.messages);
    assert_eq!(s.channels.len(), LogChannel::ALL.len());
    for ch in LogChannel::PER_TICK {
        assert_eq!(s.count(ch), n, "{}", ch.topic());
    }
    assert_eq!(s.count(LogChannel::Events), evs.len() as u64);
    for c in &s.channels {
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.schema_encoding, "jsonschema");
        assert!(c.channel.is_some(), "{}", c.topic);
    }
    assert_eq!(s.time_range, Some((0.0, (n - 1) as f64 * 1e-3)));
    assert_eq!(s.start_log_time, Some(1_700_000_000_000_000_000));
    assert_eq!(s.meta("run", "rig_name"), Some("BU300 test rig"));
    assert_eq!(s.meta("run", "backend"), Some("plant"));
    assert_eq!(
        s.meta("run", "start_time_utc"),
        Some("2023-11-14T22:13:20.000Z")
    );
    assert_eq!(s.meta("versions", "rig"), Some("0.1.0-test"));
    assert!(s.meta("versions", "mcap").is_some());
    assert!(s.chunks >= 1);

    // Attachments: the files, byte for byte.
    for name in ["rig.toml", "test.toml"] {
        let on_disk = std::fs::read(dir.path().join(name)).unwrap();
        assert_eq!(log.attachment(name), Some(on_disk.as_slice()), "{name}");
        assert_eq!(
            s.attachment(name).map(|a| a.media_type.as_str()),
            Some("application/toml")
        );
    }

    // Records: bit-identical.
    let back = log.records().unwrap();
    assert_eq!(back.len(), records.len());
    for (a, b) in records.iter().zip(&back) {
        assert_bits_equal(a, b);
        assert_eq!(a, b);
    }
    assert!(back[0].references[0].is_sign_negative() && back[0].references[0] == 0.0);
    assert!(back[0].references[1].is_subnormal());

    // Events: the same, texts cut to 63 bytes at a character boundary.
    assert_eq!(log.events(), evs.as_slice());
    assert!(log.events()[5].text.as_str().len() <= 63);
    assert!(
        log.events()[5]
            .text
            .as_str()
            .starts_with("operator_command \"quoted\" ✓")
    );

    // One channel iterated on its own.
    let speeds = log.series(LogChannel::Feedback, "speed").unwrap();
    assert_eq!(speeds.len(), n as usize);
    assert_eq!(speeds[7].1.to_bits(), records[7].feedback.speed.to_bits());

    // The chunks are lz4-compressed.
    let data = std::fs::read(&path).unwrap();
    let mut chunks = 0;
    for rec in mcap::read::LinearReader::new(&data).unwrap() {
        if let mcap::records::Record::Chunk { header, .. } = rec.unwrap() {
            assert_eq!(header.compression, "lz4");
            chunks += 1;
        }
    }
    assert_eq!(chunks, s.chunks);
}

#[test]
fn schemas_are_json_schemas_of_the_messages() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let producer = LogProducer::new(8, 8);
    let writer = LogWriter::start(
        &path,
        &RunInfo::default(),
        &producer,
        WriterOptions::default(),
    )
    .unwrap();
    producer.push(record(0, &mut Bits(1)));
    producer.push_event(events()[2]);
    writer.stop().unwrap();
    let data = std::fs::read(&path).unwrap();
    let mut seen = 0;
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        let msg: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let props = schema["properties"].as_object().unwrap();
        let obj = msg.as_object().unwrap();
        // Same keys, and each value of the type the schema says.
        assert_eq!(
            props.keys().collect::<Vec<_>>(),
            obj.keys().collect::<Vec<_>>(),
            "{}",
            m.channel.topic
        );
        for (k, p) in props {
            let ok = match p["type"].as_str().unwrap() {
                "number" => obj[k].is_number(),
                "integer" => obj[k].is_u64(),
                "string" => obj[k].is_string(),
                t => panic!("type {t}"),
            };
            assert!(ok, "{} {k}", m.channel.topic);
        }
        seen += 1;
    }
    assert_eq!(seen, 7);
}

#[test]
fn an_overfilled_queue_counts_exactly_the_drops() {
    let cap = 100;
    let producer = LogProducer::new(cap, 10);
    let mut bits = Bits(7);
    let mut accepted = 0;
    for t in 0..(cap as u64 + 37) {
        if producer.push(record(t, &mut bits)) {
            accepted += 1;
        }
    }
    assert_eq!(accepted, cap);
    assert_eq!(producer.dropped_records(), 37);
    assert_eq!(producer.pending_records(), cap);
    let ev = events()[0];
    for _ in 0..15 {
        producer.push_event(ev);
    }
    assert_eq!(producer.dropped_events(), 5);
    assert_eq!(producer.pending_events(), 10);
    // A clone shares the queues and the counts.
    let other = producer.clone();
    assert!(!other.push(record(999, &mut bits)));
    assert_eq!(producer.dropped_records(), 38);
}

#[test]
fn pushing_never_allocates() {
    let producer = LogProducer::new(64, 8);
    let mut bits = Bits(3);
    let recs: Vec<Record> = (0..100).map(|t| record(t, &mut bits)).collect();
    let ev = Event::new(1.0, 1000, EventKind::Alarm, 2, 1.0, 2.0, "lateral force");
    let n = allocations_in(|| {
        for r in &recs {
            // The first 64 fill the queue, the rest take the drop path.
            producer.push(*r);
        }
        for _ in 0..20 {
            producer.push_event(ev);
            producer.push_event(Event::new(
                2.0,
                2000,
                EventKind::OperatorCommand,
                0,
                0.0,
                0.0,
                "set vertical_left 60 kN",
            ));
        }
    });
    assert_eq!(n, 0, "the real-time push allocated");
    assert_eq!(producer.dropped_records(), 36);
    // Sanity check of the counter itself.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) > 0);
}

#[test]
fn finishing_from_another_thread_mid_run_leaves_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    let producer = LogProducer::new(1024, 64);
    let writer = Arc::new(
        LogWriter::start(
            &path,
            &run_info(dir.path()),
            &producer,
            WriterOptions::default(),
        )
        .unwrap(),
    );
    // The "loop" pushes as fast as it can until told to stop, after the finish.
    let done = Arc::new(AtomicBool::new(false));
    let rt = {
        let producer = producer.clone();
        let done = done.clone();
        std::thread::spawn(move || {
            let mut bits = Bits(11);
            let mut t = 0u64;
            while !done.load(Ordering::Acquire) {
                producer.push(record(t, &mut bits));
                if t.is_multiple_of(1000) {
                    producer.push_event(Event::new(
                        t as f64 * 1e-3,
                        t,
                        EventKind::Warning,
                        1,
                        0.0,
                        0.0,
                        "tick",
                    ));
                }
                t += 1;
            }
            t
        })
    };
    // The "signal handler" thread finishes the log while the loop still pushes.
    while producer.written_records() < 2_000 {
        std::thread::yield_now();
    }
    let handler = {
        let writer = writer.clone();
        std::thread::spawn(move || writer.finish())
    };
    let report = handler.join().unwrap().unwrap();
    done.store(true, Ordering::Release);
    let total = rt.join().unwrap();
    // A second finish (the normal end of the run) returns the same report.
    assert_eq!(writer.finish().unwrap(), report);

    assert!(report.records_written >= 2_000);
    // Every record pushed is either in the file, counted as dropped, or (pushed in the instant
    // of the finish) still queued.
    assert_eq!(
        report.records_written + producer.dropped_records() + producer.pending_records() as u64,
        total
    );
    assert!(producer.is_closed());

    let log = read(&path).unwrap();
    assert!(log.summary().complete);
    let recs = log.records().unwrap();
    assert_eq!(recs.len() as u64, report.records_written);
    assert_eq!(log.summary().records, report.records_written);
    assert_eq!(log.events().len() as u64, report.events_written);
    assert!(recs.windows(2).all(|w| w[0].tick < w[1].tick));
    assert!(log.attachment("rig.toml").is_some());
}

#[test]
fn sixty_seconds_at_one_kilohertz_lose_no_record() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("batch.mcap");
    // A queue much smaller than the run: the writer must drain while the producer pushes.
    let producer = LogProducer::new(4096, 64);
    let writer = LogWriter::start(
        &path,
        &run_info(dir.path()),
        &producer,
        WriterOptions::default(),
    )
    .unwrap();
    let n = 60_000u64;
    let mut bits = Bits(5);
    for t in 0..n {
        assert!(producer.push_wait(record(t, &mut bits)));
    }
    let report = writer.stop().unwrap();
    assert_eq!(report.records_dropped, 0);
    assert_eq!(report.records_written, n);

    let log = read(&path).unwrap();
    for ch in LogChannel::PER_TICK {
        assert_eq!(log.summary().count(ch), n, "{}", ch.topic());
    }
    let recs = log.records().unwrap();
    assert_eq!(recs.len() as u64, n);
    assert!(recs.iter().enumerate().all(|(i, r)| r.tick == i as u64));
    assert!(log.summary().chunks > 1);
}

#[test]
fn csv_export_has_a_header_with_units_and_one_row_per_record() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let producer = LogProducer::new(512, 16);
    let writer = LogWriter::start(
        &path,
        &run_info(dir.path()),
        &producer,
        WriterOptions::default(),
    )
    .unwrap();
    let n = 321u64;
    let mut bits = Bits(9);
    let records: Vec<Record> = (0..n).map(|t| record(t, &mut bits)).collect();
    for r in &records {
        producer.push(*r);
    }
    for e in events() {
        producer.push_event(e);
    }
    writer.stop().unwrap();

    let out = dir.path().join("csv");
    let files = export_csv(&path, &out).unwrap();
    assert_eq!(files.len(), LogChannel::ALL.len());
    for ch in LogChannel::ALL {
        let file = out.join(format!("{}.csv", ch.name()));
        let mut rdr = csv::Reader::from_path(&file).unwrap();
        let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header.len(), ch.fields().len());
        assert_eq!(header[0], "t [s]");
        assert_eq!(header[1], "tick");
        let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
        let expected = if ch == LogChannel::Events {
            events().len()
        } else {
            n as usize
        };
        assert_eq!(rows.len(), expected, "{}", ch.name());
    }
    let mut rdr = csv::Reader::from_path(out.join("references.csv")).unwrap();
    let header = rdr.headers().unwrap().clone();
    assert_eq!(&header[2], "vertical_left [N]");
    assert_eq!(&header[5], "yaw [rad]");
    // The CSV text reads back to the same bits.
    for (row, r) in rdr.records().zip(&records) {
        let row = row.unwrap();
        for k in 0..6 {
            let v: f64 = row[2 + k].parse().unwrap();
            assert_eq!(v.to_bits(), r.references[k].to_bits());
        }
    }
    let mut rdr = csv::Reader::from_path(out.join("events.csv")).unwrap();
    let first = rdr.records().next().unwrap().unwrap();
    assert_eq!(&first[2], "mode_change");
}

#[test]
fn a_damaged_file_is_an_error_and_an_unfinished_one_recovers_to_its_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let producer = LogProducer::new(4096, 16);
    let writer = LogWriter::start(
        &path,
        &run_info(dir.path()),
        &producer,
        WriterOptions::default(),
    )
    .unwrap();
    let mut bits = Bits(13);
    for t in 0..3000 {
        producer.push(record(t, &mut bits));
    }
    writer.stop().unwrap();
    let data = std::fs::read(&path).unwrap();

    // Garbage and truncations are errors, never panics.
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not an mcap file at all").unwrap();
    assert!(read(&bad).is_err());
    for cut in [8, 100, data.len() / 3, data.len() / 2, data.len() - 1] {
        std::fs::write(&bad, &data[..cut]).unwrap();
        assert!(read(&bad).is_err(), "cut at {cut}");
        // A cut file still recovers what its whole chunks hold, flagged incomplete.
        if let Ok(log) = recover(&bad) {
            assert!(!log.summary().complete);
            let n = log.summary().records;
            assert!(n <= 3000);
            assert_eq!(log.messages(LogChannel::Timing).unwrap().count() as u64, n);
        }
    }
    // A file with the summary and footer cut off (what a killed process leaves after a
    // flush) keeps every flushed record.
    let log = read(&path).unwrap();
    let data_end = data.len() - 1024.min(data.len() / 4);
    std::fs::write(&bad, &data[..data_end]).unwrap();
    let rec = recover(&bad).unwrap();
    assert!(!rec.summary().complete);
    assert!(rec.summary().records > 0);
    assert!(rec.summary().records <= log.summary().records);
    assert!(rec.summary().attachments.len() == 2);
}

#[test]
fn an_unfinished_file_holds_what_the_last_flush_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let producer = LogProducer::new(4096, 16);
    let options = WriterOptions {
        flush_interval: std::time::Duration::ZERO,
        ..WriterOptions::default()
    };
    let writer = LogWriter::start(&path, &run_info(dir.path()), &producer, options).unwrap();
    let mut bits = Bits(17);
    for t in 0..500 {
        producer.push(record(t, &mut bits));
    }
    // Wait (no time asserted) until the writer has taken all and flushed them: with a zero
    // flush interval every non-empty drain closes its chunk.
    loop {
        if producer.written_records() == 500
            && let Ok(log) = recover(&path)
            && log.summary().records == 500
        {
            assert!(!log.summary().complete);
            assert_eq!(log.records().unwrap().len(), 500);
            break;
        }
        std::thread::yield_now();
    }
    let report = writer.stop().unwrap();
    assert_eq!(
        read(&path).unwrap().summary().records,
        report.records_written
    );
}
