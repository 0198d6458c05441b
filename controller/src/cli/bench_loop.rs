//! `rig bench-loop`: cyclictest, then the rig loop with an empty tick, at the same period and
//! priority one after the other, and the ratio of their wake-latency p99. On a noisy machine the
//! absolute figures mean little; the ratio says what the rig loop costs over the best a thread
//! can do there.

use super::{EXIT_BAD_INPUT, EXIT_FAILURE};
use crate::rt::{self, LoopReport, PrivilegeStatus, RtOptions, TickInfo};
use rig_config::rig::LoopConfig;
use serde::Serialize;
use std::io::Write;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;

/// cyclictest's histogram range, µs (`-h`): latencies beyond count as overflows.
const HISTOGRAM_US: u64 = 100_000;
/// Longest benchmark accepted, s.
const MAX_DURATION_S: f64 = 3600.0;

#[derive(Debug, clap::Args)]
pub struct BenchLoopArgs {
    /// Rig file whose [loop] gives the period, priority and CPU (default: the shipped rig).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Length of each of the two runs, s.
    #[arg(long, default_value_t = 10.0)]
    pub duration_s: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// What cyclictest reported, from its `-q -h` output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cyclictest {
    pub cycles: u64,
    pub min_us: Option<u64>,
    pub avg_us: Option<f64>,
    pub max_us: Option<u64>,
    pub overflows: u64,
    /// Percentiles at the middle of cyclictest's 1 µs buckets; `None` when more than the rest
    /// lies beyond the histogram's range.
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub p999_us: Option<f64>,
}

/// Parses the output of `cyclictest -q -h US` for one thread: the bucket lines `USEC COUNT` and
/// the `# Total:`, `# Min Latencies:`, `# Avg Latencies:`, `# Max Latencies:`,
/// `# Histogram Overflows:` lines (their first column). Other lines are skipped.
pub fn parse_cyclictest(text: &str) -> Result<Cyclictest, String> {
    let mut buckets: Vec<(u64, u64)> = Vec::new();
    let mut total = None;
    let (mut min_us, mut avg_us, mut max_us, mut overflows) = (None, None, None, 0u64);
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix('#') {
            let Some((key, value)) = rest.split_once(':') else {
                continue;
            };
            let first = value.split_whitespace().next();
            match key.trim() {
                "Total" => total = first.and_then(|v| v.parse::<u64>().ok()),
                "Min Latencies" => min_us = first.and_then(|v| v.parse::<u64>().ok()),
                "Avg Latencies" => avg_us = first.and_then(|v| v.parse::<f64>().ok()),
                "Max Latencies" => max_us = first.and_then(|v| v.parse::<u64>().ok()),
                "Histogram Overflows" => {
                    overflows = first.and_then(|v| v.parse::<u64>().ok()).unwrap_or(0)
                }
                _ => {}
            }
            continue;
        }
        let mut words = line.split_whitespace();
        if let (Some(b), Some(c)) = (words.next(), words.next())
            && let (Ok(b), Ok(c)) = (b.parse::<u64>(), c.parse::<u64>())
        {
            buckets.push((b, c));
        }
    }
    if buckets.is_empty() {
        return Err(
            "no latency histogram in cyclictest's output (was it run with -q -h?)".to_string(),
        );
    }
    let in_range: u64 = buckets.iter().map(|&(_, c)| c).sum();
    let cycles = total.unwrap_or(in_range + overflows);
    if cycles == 0 {
        return Err("cyclictest ran no cycles".to_string());
    }
    let quantile = |q: f64| -> Option<f64> {
        // The sample rank ceil(q * n), as HdrHistogram counts it (a hair below for q * n exact).
        let need = (q * cycles as f64 - 1e-9).ceil().max(1.0) as u64;
        let mut seen = 0;
        for &(b, c) in &buckets {
            seen += c;
            if seen >= need {
                return Some(b as f64 + 0.5);
            }
        }
        None
    };
    Ok(Cyclictest {
        cycles,
        min_us,
        avg_us,
        max_us,
        overflows,
        p50_us: quantile(0.5),
        p99_us: quantile(0.99),
        p999_us: quantile(0.999),
    })
}

/// `name` on PATH, if there.
fn find_on_path(name: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| {
            std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        })
}

fn cyclictest_args(cfg: &LoopConfig, period_us: u64, loops: u64) -> Vec<String> {
    let mut a = vec![
        "-q".to_string(),
        "-m".to_string(),
        // Same untuned system as the rig loop: no /dev/cpu_dma_latency hold.
        "--default-system".to_string(),
        "-t1".to_string(),
        format!("-p{}", cfg.priority),
        format!("-i{period_us}"),
        format!("-l{loops}"),
        format!("-h{HISTOGRAM_US}"),
    ];
    if let Some(cpu) = cfg.cpu {
        a.push(format!("-a{cpu}"));
    }
    a
}

fn run_cyclictest(exe: &Path, args: &[String]) -> Result<Cyclictest, String> {
    let out = Command::new(exe)
        .args(args)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", exe.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        return Err(format!(
            "cyclictest {} failed ({}): {}",
            args.join(" "),
            out.status,
            stderr.trim()
        ));
    }
    parse_cyclictest(&stdout)
}

#[derive(Serialize)]
struct JsonOut<'a> {
    period_us: u64,
    priority: u8,
    cpu: Option<usize>,
    cycles: u64,
    cyclictest: Option<&'a Cyclictest>,
    cyclictest_error: Option<&'a str>,
    rig_loop: &'a LoopReport,
    p99_ratio: Option<f64>,
}

fn status_word(s: PrivilegeStatus) -> &'static str {
    match s {
        PrivilegeStatus::Granted => "granted",
        PrivilegeStatus::Refused => "refused",
        PrivilegeStatus::NotRequested => "not requested",
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    match v {
        Some(v) => format!("{v:.1}"),
        None => format!("> {HISTOGRAM_US}"),
    }
}

pub fn run(args: &BenchLoopArgs, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let rig = match super::load_rig(args.rig.as_deref(), err) {
        Ok(r) => r,
        Err(code) => return code,
    };
    if !(args.duration_s.is_finite() && args.duration_s > 0.0 && args.duration_s <= MAX_DURATION_S)
    {
        let _ = writeln!(
            err,
            "--duration-s {}: out of range (allowed: > 0 ..= {MAX_DURATION_S} s)",
            args.duration_s
        );
        return EXIT_BAD_INPUT;
    }
    let file_cfg = &rig.config.control_loop;
    let period = match rt::period_of(file_cfg) {
        Ok(p) => p,
        Err(e) => {
            let _ = writeln!(err, "{}: {e}", rig.path.display());
            return EXIT_BAD_INPUT;
        }
    };
    // cyclictest takes whole µs: both runs use that period.
    let period_us = ((period.as_nanos() as f64 / 1e3).round() as u64).max(1);
    let cfg = LoopConfig {
        rate_hz: 1e6 / period_us as f64,
        require_realtime: false,
        ..file_cfg.clone()
    };
    let loops = ((args.duration_s * 1e6 / period_us as f64).ceil() as u64).max(1);
    if !args.json {
        let _ = writeln!(
            out,
            "bench-loop: period {period_us} us, SCHED_FIFO priority {}, CPU {}, {loops} cycles each ({} s), one after the other",
            cfg.priority,
            cfg.cpu.map_or("any".to_string(), |c| c.to_string()),
            args.duration_s
        );
    }

    // 1. cyclictest.
    let cyclictest: Result<Cyclictest, String> = match find_on_path("cyclictest") {
        None => Err("cyclictest is not on PATH: install Debian's rt-tests (`apt-get install rt-tests`) and run again".to_string()),
        Some(exe) => {
            let a = cyclictest_args(&cfg, period_us, loops);
            if !args.json {
                let _ = writeln!(out, "running: cyclictest {}", a.join(" "));
                let _ = out.flush();
            }
            run_cyclictest(&exe, &a)
        }
    };
    match &cyclictest {
        Ok(c) if !args.json => {
            let _ = writeln!(
                out,
                "cyclictest: wake latency p50 {} us, p99 {} us, p99.9 {} us, max {} us ({} cycles, {} beyond {HISTOGRAM_US} us)",
                fmt_opt(c.p50_us),
                fmt_opt(c.p99_us),
                fmt_opt(c.p999_us),
                c.max_us.map_or("?".to_string(), |m| m.to_string()),
                c.cycles,
                c.overflows
            );
        }
        Ok(_) => {}
        Err(e) => {
            let _ = writeln!(err, "{e}");
        }
    }

    // 2. The rig loop, an empty tick.
    let stop = match rt::signal_stop_flag() {
        Ok(s) => s,
        Err(e) => {
            let _ = writeln!(err, "{e}");
            return EXIT_FAILURE;
        }
    };
    let opts = RtOptions {
        max_ticks: Some(loops),
        stop,
    };
    if !args.json {
        let _ = writeln!(out, "running: rig loop, empty tick");
        let _ = out.flush();
    }
    let mut empty = |_: &TickInfo| ControlFlow::Continue(());
    let report = match rt::run_realtime(&mut empty, &cfg, opts) {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(err, "rig loop: {e}");
            return EXIT_FAILURE;
        }
    };
    let ratio = match &cyclictest {
        Ok(Cyclictest {
            p99_us: Some(c), ..
        }) if *c > 0.0 => Some(report.wake_latency_us.p99 / c),
        _ => None,
    };

    if args.json {
        let j = JsonOut {
            period_us,
            priority: cfg.priority,
            cpu: cfg.cpu,
            cycles: loops,
            cyclictest: cyclictest.as_ref().ok(),
            cyclictest_error: cyclictest.as_ref().err().map(String::as_str),
            rig_loop: &report,
            p99_ratio: ratio,
        };
        match serde_json::to_string_pretty(&j) {
            Ok(s) => {
                let _ = writeln!(out, "{s}");
            }
            Err(e) => {
                let _ = writeln!(err, "cannot write JSON: {e}");
                return EXIT_FAILURE;
            }
        }
    } else {
        let w = &report.wake_latency_us;
        let p = &report.rt_privileges;
        let _ = writeln!(
            out,
            "rig loop:   wake latency p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us ({} ticks, {} overruns); SCHED_FIFO {}, mlockall {}, CPU pinning {}",
            w.p50,
            w.p99,
            w.p999,
            w.max,
            report.ticks,
            report.overruns,
            status_word(p.sched_fifo.status),
            status_word(p.mlockall.status),
            status_word(p.cpu_pinned.status),
        );
        for m in p.missing() {
            let _ = writeln!(out, "  refused: {m}");
        }
        match ratio {
            Some(r) => {
                let _ = writeln!(out, "p99 ratio (rig loop / cyclictest): {r:.2}");
            }
            None => {
                let _ = writeln!(out, "p99 ratio: not available (no cyclictest p99)");
            }
        }
    }
    if cyclictest.is_err() || ratio.is_none() {
        EXIT_FAILURE
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "# /dev/cpu_dma_latency set to 0us\n\
        000000 000000\n000012 000001\n000013 000026\n000014 000213\n000015 000576\n\
        000016 000593\n000017 000317\n000018 000125\n000019 000059\n000020 000029\n\
        000021 000013\n000022 000011\n000023 000005\n000025 000004\n000026 000003\n\
        000027 000002\n000029 000001\n000030 000001\n000031 000001\n000032 000001\n\
        001075 000019\n\
        # Total: 000002000\n# Min Latencies: 00012\n# Avg Latencies: 00017\n\
        # Max Latencies: 01075\n# Histogram Overflows: 00000\n\
        # Histogram Overflow at cycle number:\n# Thread 0:\n";

    #[test]
    fn parses_the_histogram_and_summary_lines() {
        let c = parse_cyclictest(SAMPLE).unwrap();
        assert_eq!(c.cycles, 2000);
        assert_eq!(c.min_us, Some(12));
        assert_eq!(c.avg_us, Some(17.0));
        assert_eq!(c.max_us, Some(1075));
        assert_eq!(c.overflows, 0);
        // Cumulative: ..15 -> 816, 16 -> 1409 (>= 1000): p50 in bucket 16.
        assert_eq!(c.p50_us, Some(16.5));
        // Rank 1980 = 0.99 * 2000 is reached at bucket 31 (1979 + 1).
        assert_eq!(c.p99_us, Some(31.5));
        // 1998 needs the 19 samples at 1075 us.
        assert_eq!(c.p999_us, Some(1075.5));
    }

    #[test]
    fn overflows_beyond_the_histogram_leave_the_percentile_unknown() {
        let text = "000010 000090\n000011 000005\n# Total: 000100\n# Histogram Overflows: 00005\n";
        let c = parse_cyclictest(text).unwrap();
        assert_eq!(c.p50_us, Some(10.5));
        assert_eq!(c.p99_us, None);
        assert_eq!(c.overflows, 5);
    }

    #[test]
    fn output_without_a_histogram_is_refused_with_a_reason() {
        let text =
            "T: 0 ( 1234) P:80 I:1000 C:   1000 Min:      5 Act:   10 Avg:   12 Max:      50\n";
        let e = parse_cyclictest(text).unwrap_err();
        assert!(e.contains("-h"), "{e}");
        assert!(parse_cyclictest("000010 000000\n# Total: 0\n").is_err());
    }

    #[test]
    fn cyclictest_is_asked_for_the_rig_files_period_priority_and_cpu() {
        let cfg = LoopConfig {
            rate_hz: 1000.0,
            priority: 80,
            cpu: Some(1),
            overrun_alarm_after: 10,
            require_realtime: false,
        };
        let a = cyclictest_args(&cfg, 1000, 5000);
        for want in ["-q", "-m", "-t1", "-p80", "-i1000", "-l5000", "-a1"] {
            assert!(a.iter().any(|x| x == want), "{want} missing in {a:?}");
        }
        assert!(a.iter().any(|x| x.starts_with("-h")));
    }
}
