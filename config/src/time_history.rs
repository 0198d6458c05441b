//! Time-history CSV files (mode 4): a header `time [s], <channel> [<unit>], ...` and one row per
//! sample; time strictly increasing; values converted to SI on reading.

use crate::channel::{Channel, Quantity};
use crate::diag::{Diagnostic, Diagnostics};
use std::path::{Path, PathBuf};

/// A validated time history, values in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeHistory {
    pub file: PathBuf,
    pub channels: Vec<Channel>,
    /// Sample times, s, strictly increasing.
    pub time: Vec<f64>,
    /// `values[c][k]`: channel `channels[c]` at `time[k]`.
    pub values: Vec<Vec<f64>>,
}

impl TimeHistory {
    /// Duration covered, s.
    pub fn duration(&self) -> f64 {
        match (self.time.first(), self.time.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// The CSV dialect of every table a person writes for `rig` (time histories, contact cases,
/// targets): a header line, fields trimmed, `#` comment lines, rows of any length (a row of the
/// wrong length is reported by the reader's user, with its line).
pub fn csv_reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(text.as_bytes())
}

/// 1-based line of the header in a [`csv_reader`] table: the first line that is neither blank
/// nor a `#` comment (the csv reader's own positions do not count the comments before it).
pub fn header_line(text: &str) -> usize {
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            !t.is_empty() && !t.starts_with('#')
        })
        .map_or(1, |i| i + 1)
}

/// Splits a column header `name [unit]` into its parts.
pub fn split_header(h: &str) -> Option<(&str, &str)> {
    let h = h.trim();
    let open = h.find('[')?;
    let close = h.rfind(']')?;
    if close < open || close != h.len() - 1 {
        return None;
    }
    Some((h[..open].trim(), h[open + 1..close].trim()))
}

/// The data rows of a [`csv_reader`] table whose header has been read: for each row, the fields
/// of `cols` (column index, factor to SI) as finite numbers times their factor, handed to `each`
/// with the row's line. A row that cannot be read, has another number of fields than the header,
/// or has a field that is not a finite number is reported in `problems` (file, line, column and
/// header) and not handed on; the other rows still are.
pub fn numeric_rows(
    reader: &mut csv::Reader<&[u8]>,
    file: &Path,
    headers: &csv::StringRecord,
    cols: &[(usize, f64)],
    problems: &mut Diagnostics,
    mut each: impl FnMut(usize, &[f64], &mut Diagnostics),
) {
    let mut row = Vec::with_capacity(cols.len());
    for rec in reader.records() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                let line = e.position().map_or(0, |p| p.line() as usize);
                problems.push(diag(
                    file,
                    line,
                    1,
                    "",
                    format!("unreadable row: {e}"),
                    None,
                ));
                continue;
            }
        };
        let line = rec.position().map_or(0, |p| p.line() as usize);
        if rec.len() != headers.len() {
            problems.push(diag(
                file,
                line,
                1,
                "",
                format!("row has {} fields, the header {}", rec.len(), headers.len()),
                None,
            ));
            continue;
        }
        row.clear();
        for &(col, f) in cols {
            let s = rec.get(col).unwrap_or("");
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => row.push(v * f),
                _ => problems.push(diag(
                    file,
                    line,
                    col + 1,
                    headers.get(col).unwrap_or(""),
                    format!("`{s}` is not a finite number"),
                    None,
                )),
            }
        }
        if row.len() == cols.len() {
            each(line, &row, problems);
        }
    }
}

/// Whether the time `t` (s) of the row at `line`, column `col` increases on the previous row's
/// `prev`; if not, says so in `problems`.
pub fn time_increases(
    file: &Path,
    line: usize,
    col: usize,
    t: f64,
    prev: Option<f64>,
    problems: &mut Diagnostics,
) -> bool {
    match prev {
        Some(prev) if t <= prev => {
            problems.push(diag(
                file,
                line,
                col + 1,
                "time",
                format!("time {t} s does not increase (previous row: {prev} s)"),
                Some(format!("> {prev}")),
            ));
            false
        }
        _ => true,
    }
}

fn diag(
    file: &Path,
    line: usize,
    col: usize,
    field: &str,
    msg: String,
    allowed: Option<String>,
) -> Diagnostic {
    Diagnostic {
        file: file.to_path_buf(),
        line,
        col,
        field: field.to_string(),
        message: msg,
        allowed,
    }
}

/// Reads and validates a time-history CSV. `claimed` are the channels the test file says the
/// file provides; each must be in the header. Every problem found is reported, each with its line.
pub fn load(file: &Path, claimed: &[String]) -> Result<TimeHistory, Diagnostics> {
    let text = std::fs::read_to_string(file).map_err(|e| {
        Diagnostics::whole_file(file, format!("cannot read time-history file: {e}"))
    })?;
    parse(file, &text, claimed)
}

/// As [`load`], from text already read.
pub fn parse(file: &Path, text: &str, claimed: &[String]) -> Result<TimeHistory, Diagnostics> {
    let mut problems = Diagnostics::default();
    let mut reader = csv_reader(text);
    let headers = match reader.headers() {
        Ok(h) => h.clone(),
        Err(e) => {
            return Err(Diagnostics(vec![diag(
                file,
                1,
                1,
                "",
                format!("cannot read the header: {e}"),
                None,
            )]));
        }
    };
    let header_line = header_line(text);
    let mut channels = Vec::new();
    let mut factors = Vec::new();
    for (i, h) in headers.iter().enumerate() {
        let Some((name, unit)) = split_header(h) else {
            problems.push(diag(
                file,
                header_line,
                i + 1,
                h,
                format!("column {} header `{h}` is not `name [unit]`", i + 1),
                Some(if i == 0 {
                    "time [s]".into()
                } else {
                    format!(
                        "<channel> [<unit>], channel one of {}",
                        Channel::names_list()
                    )
                }),
            ));
            continue;
        };
        if i == 0 {
            if name != "time" || unit != "s" {
                problems.push(diag(
                    file,
                    header_line,
                    1,
                    h,
                    "the first column must be the time in seconds".into(),
                    Some("time [s]".into()),
                ));
            }
            continue;
        }
        let Some(ch) = Channel::from_name(name) else {
            problems.push(diag(
                file,
                header_line,
                i + 1,
                name,
                format!("unknown channel `{name}`"),
                Some(Channel::names_list()),
            ));
            continue;
        };
        if channels.contains(&ch) {
            problems.push(diag(
                file,
                header_line,
                i + 1,
                name,
                "channel given twice".into(),
                None,
            ));
            continue;
        }
        let q: Quantity = ch.quantity();
        match q.to_si(unit) {
            Some(f) => {
                channels.push(ch);
                factors.push((i, f));
            }
            None => problems.push(diag(
                file,
                header_line,
                i + 1,
                name,
                format!("unit `{unit}` is not a unit of {}", q.si_unit()),
                Some(q.units_list()),
            )),
        }
    }
    for c in claimed {
        let found = Channel::from_name(c).is_some_and(|ch| channels.contains(&ch));
        if !found {
            problems.push(diag(
                file,
                header_line,
                1,
                c,
                format!("the test file says this file has channel `{c}`, its header has not"),
                Some(
                    channels
                        .iter()
                        .map(|c| c.name())
                        .collect::<Vec<_>>()
                        .join(", "),
                ),
            ));
        }
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    let mut time: Vec<f64> = Vec::new();
    let mut values = vec![Vec::new(); channels.len()];
    let cols: Vec<(usize, f64)> = std::iter::once((0, 1.0)).chain(factors).collect();
    numeric_rows(
        &mut reader,
        file,
        &headers,
        &cols,
        &mut problems,
        |line, row, problems| {
            let t = row[0];
            if !time_increases(file, line, 0, t, time.last().copied(), problems) {
                return;
            }
            if time.is_empty() && t < 0.0 {
                problems.push(diag(
                    file,
                    line,
                    1,
                    "time",
                    format!("time {t} s is negative"),
                    Some(">= 0".into()),
                ));
            }
            time.push(t);
            for (c, v) in row[1..].iter().enumerate() {
                values[c].push(*v);
            }
        },
    );
    if problems.is_empty() && time.len() < 2 {
        problems.push(diag(
            file,
            header_line,
            1,
            "",
            format!("{} sample(s); a time history needs at least 2", time.len()),
            Some(">= 2 rows".into()),
        ));
    }
    if problems.is_empty() {
        Ok(TimeHistory {
            file: file.to_path_buf(),
            channels,
            time,
            values,
        })
    } else {
        Err(problems)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str, claimed: &[&str]) -> Result<TimeHistory, Diagnostics> {
        let claimed: Vec<String> = claimed.iter().map(|s| s.to_string()).collect();
        parse(Path::new("th.csv"), text, &claimed)
    }

    #[test]
    fn reads_and_converts_units() {
        let th = p(
            "time [s],vertical_left [kN],yaw [mrad]\n0,0,0\n1,100,2\n",
            &["vertical_left", "yaw"],
        )
        .unwrap();
        assert_eq!(th.channels, vec![Channel::VerticalLeft, Channel::Yaw]);
        assert_eq!(th.values[0], vec![0.0, 100e3]);
        assert!((th.values[1][1] - 2e-3).abs() < 1e-15);
        assert_eq!(th.duration(), 1.0);
    }

    #[test]
    fn non_monotonic_time_names_the_line() {
        let e = p("time [s],lateral [N]\n0,0\n1,1\n1,2\n", &["lateral"]).unwrap_err();
        let d = &e.0[0];
        assert_eq!((d.line, d.field.as_str()), (4, "time"), "{e}");
    }

    #[test]
    fn missing_claimed_channel_and_bad_unit() {
        let e = p("time [s],lateral [kg]\n0,0\n1,1\n", &["lateral", "yaw"]).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("unit `kg`"), "{s}");
        assert!(s.contains("`yaw`"), "{s}");
    }

    #[test]
    fn bad_number_names_line_and_column() {
        let e = p("time [s],lateral [N]\n0,0\n1,abc\n", &[]).unwrap_err();
        let d = &e.0[0];
        assert_eq!(
            (d.line, d.col, d.field.as_str()),
            (3, 2, "lateral [N]"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod header_line_tests {
    use super::*;

    /// A header after comment lines is reported at its own line.
    #[test]
    fn header_after_comments_names_its_line() {
        let e = parse(
            Path::new("th.csv"),
            "# units below\n# more\ntime [s],lateral [kg]\n0,0\n1,1\n",
            &[],
        )
        .unwrap_err();
        assert_eq!(e.0[0].line, 3, "{e}");
        let e = parse(
            Path::new("th.csv"),
            "# units below\ntime [s],lateral [N]\n0,0\n1,1\n1,2\n",
            &[],
        )
        .unwrap_err();
        assert_eq!(e.0[0].line, 5, "{e}");
    }
}
