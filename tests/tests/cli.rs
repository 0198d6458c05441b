//! The `rig` command line, run in-process as a person would run it.

use std::path::Path;

fn rig(args: &[&str]) -> (i32, String, String) {
    let mut out = Vec::new();
    let mut err = Vec::new();
    let argv = std::iter::once("rig").chain(args.iter().copied());
    let code = rig_controller::cli::run(argv, &mut out, &mut err);
    (
        code,
        String::from_utf8_lossy(&out).into_owned(),
        String::from_utf8_lossy(&err).into_owned(),
    )
}

fn shipped(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(rel)
        .display()
        .to_string()
}

#[test]
fn check_config_accepts_the_shipped_files_one_line_each() {
    let rig_file = shipped("config/rigs/bu300.toml");
    let test_file = shipped("config/tests/loading_sequence.toml");
    let (code, out, err) = rig(&["check-config", &rig_file, &test_file]);
    assert_eq!(code, 0, "stderr: {err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(lines[0].contains("rig file OK"), "{out}");
    assert!(lines[1].contains("test file OK"), "{out}");
}

#[test]
fn check_config_reports_each_problem_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(shipped("config/rigs/bu300.toml")).unwrap();
    let text = text
        .replacen("mass_kg = 1500.0", "mass_kg = 0.0", 1)
        .replacen("priority = 80", "priority = 100", 1)
        .replacen("../profiles/", "../nowhere/", 2);
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, &text).unwrap();
    let good = shipped("config/tests/loading_sequence.toml");
    let (code, out, err) = rig(&["check-config", bad.to_str().unwrap(), &good]);
    assert_eq!(code, 2);
    assert_eq!(
        out.lines().count(),
        1,
        "the good file still gets its line: {out}"
    );
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 4, "one line per problem: {err}");
    for l in &lines {
        // FILE:LINE:COL: field: message
        let mut parts = l.splitn(4, ':');
        let file = parts.next().unwrap();
        let line: usize = parts.next().unwrap().parse().unwrap();
        let col: usize = parts.next().unwrap().parse().unwrap();
        assert!(file.ends_with("bad.toml") && line > 0 && col > 0, "{l}");
    }
    for field in [
        "wheelset.mass_kg",
        "loop.priority",
        "geometry.wheel_profile",
        "geometry.rail_profile",
    ] {
        assert!(err.contains(field), "{field} missing in {err}");
    }
}

#[test]
fn check_config_kind_flag_and_unknown_kind() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("x.toml");
    std::fs::write(&f, "[something]\na = 1\n").unwrap();
    let (code, _, err) = rig(&["check-config", f.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("rig file or a test file"), "{err}");
    let (code, _, err) = rig(&["check-config", "--kind", "rig", f.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown field `something`"), "{err}");
}

#[test]
fn bad_flag_exits_2() {
    let (code, _, err) = rig(&["check-config", "--kind", "bogie", "x.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("bogie"), "{err}");
    let (code, _, _) = rig(&["no-such-command"]);
    assert_eq!(code, 2);
}

#[test]
fn missing_file_is_reported_not_panicked() {
    let (code, _, err) = rig(&["check-config", "/nonexistent/rig.toml"]);
    assert_eq!(code, 2);
    assert!(
        err.starts_with("/nonexistent/rig.toml:0:0: cannot read"),
        "{err}"
    );
}

/// A scratch copy of the shipped rig and profiles, with `edit` applied to the wheel profile.
fn rig_with_wheel_profile(edit: impl Fn(&str) -> String) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("rigs")).unwrap();
    std::fs::create_dir_all(dir.path().join("profiles")).unwrap();
    for f in ["MBench_S1002_v3.prw", "MBench_UIC60_v3.prr"] {
        let text = std::fs::read_to_string(shipped(&format!("config/profiles/{f}"))).unwrap();
        let text = if f.ends_with(".prw") {
            edit(&text)
        } else {
            text
        };
        std::fs::write(dir.path().join("profiles").join(f), text).unwrap();
    }
    let rig = dir.path().join("rigs/bu300.toml");
    std::fs::copy(shipped("config/rigs/bu300.toml"), &rig).unwrap();
    let rig = rig.display().to_string();
    (dir, rig)
}

#[test]
fn check_config_parses_the_profiles() {
    let (_d, rig_file) = rig_with_wheel_profile(|t| t.to_string());
    let (code, _, err) = rig(&["check-config", &rig_file]);
    assert_eq!(code, 0, "{err}");

    // A profile point that is not a number: named at the rig field and at the profile's line.
    let (_d, rig_file) = rig_with_wheel_profile(|t| {
        let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
        let i = lines
            .iter()
            .position(|l| l.trim() == "point.begin")
            .unwrap()
            + 10;
        lines[i] = "    1.0e+01  abc".to_string();
        lines.join("\n")
    });
    let (code, _, err) = rig(&["check-config", &rig_file]);
    assert_eq!(code, 2);
    assert!(err.contains("geometry.wheel_profile"), "{err}");
    assert!(
        err.contains("MBench_S1002_v3.prw:"),
        "profile file and line named: {err}"
    );
}

#[test]
fn virtual_rig_names_the_flag_and_the_allowed_values_of_a_bad_fault() {
    for (bad, what) in [
        ("loud:yaw@1", "unknown fault kind"),
        ("silent:wheel@1", "unknown drive"),
        ("corrupt:yaw", "no @T"),
        ("silent:yaw@1#0", "#N counts tests from 1"),
    ] {
        let (code, out, err) = rig(&["virtual-rig", "--iface", "vcan0", "--fault", bad]);
        assert_eq!(code, 2, "{bad}: {out}{err}");
        assert!(err.contains("--fault"), "{bad}: the flag named: {err}");
        assert!(err.contains(what), "{bad}: {what}? {err}");
        assert!(
            err.contains("allowed: silent:DRIVE@T, emcy:DRIVE:CODE@T, corrupt:DRIVE@T")
                && err.contains("vertical_left, vertical_right, lateral, yaw, traction"),
            "{bad}: the allowed values: {err}"
        );
    }
    let (code, _, err) = rig(&["virtual-rig", "--tests", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--tests") && err.contains("allowed: 1 or more"),
        "{err}"
    );
}
