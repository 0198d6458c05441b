//! `rig contact` end to end, run in-process as a person would run it: many cases from a CSV
//! (one JSON object per good line, bad lines reported with their line number), one case as
//! JSON, and the patch PNG.

use serde_json::Value;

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

/// The keys every case object carries (issue: `rig contact` JSON).
const KEYS: [&str; 20] = [
    "side",
    "dy_mm",
    "yaw_mrad",
    "fn_kn",
    "surface",
    "model",
    "n_patches",
    "area_mm2",
    "p_max_mpa",
    "contact_angle_rad",
    "rolling_radius_m",
    "xi_x",
    "xi_y",
    "phi_per_m",
    "fx_n",
    "fy_n",
    "mz_nm",
    "slip_fraction",
    "friction_power_w",
    "patches",
];
const PATCH_KEYS: [&str; 5] = [
    "area_mm2",
    "p_max_mpa",
    "centre_mm",
    "length_mm",
    "width_mm",
];

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// Every documented key present and finite, the patches consistent with the totals.
fn check_case_object(v: &Value) {
    for k in KEYS {
        assert!(v.get(k).is_some(), "missing `{k}` in {v}");
    }
    for k in &KEYS[1..4] {
        assert!(num(v, k).is_finite());
    }
    for k in &KEYS[7..19] {
        assert!(num(v, k).is_finite(), "{k} in {v}");
    }
    let patches = v["patches"].as_array().expect("patches array");
    assert_eq!(
        patches.len() as u64,
        v["n_patches"].as_u64().expect("n_patches")
    );
    assert!(!patches.is_empty());
    let mut area = 0.0;
    let mut p_max: f64 = 0.0;
    for p in patches {
        for k in PATCH_KEYS {
            assert!(p.get(k).is_some(), "missing patch `{k}` in {p}");
        }
        let centre = p["centre_mm"].as_array().expect("centre_mm array");
        assert_eq!(centre.len(), 2);
        assert!(
            centre
                .iter()
                .all(|c| c.as_f64().is_some_and(f64::is_finite))
        );
        let (a, pm, l, w) = (
            num(p, "area_mm2"),
            num(p, "p_max_mpa"),
            num(p, "length_mm"),
            num(p, "width_mm"),
        );
        // A wheel-rail patch at 40-120 kN: some tens of mm^2, about a GPa, a few mm across.
        assert!(a > 5.0 && a < 500.0, "area {a}");
        assert!(pm > 200.0 && pm < 5000.0, "p_max {pm}");
        assert!(l > 1.0 && l < 40.0 && w > 1.0 && w < 40.0, "{l} x {w} mm");
        // The patch fits in its bounding box and fills most of it (an ellipse fills pi/4).
        assert!(
            a <= l * w * (1.0 + 1e-9) && a > 0.5 * l * w,
            "{a} in {l} x {w}"
        );
        area += a;
        p_max = p_max.max(pm);
    }
    assert!((area - num(v, "area_mm2")).abs() < 1e-6 * area, "{v}");
    assert!((p_max - num(v, "p_max_mpa")).abs() < 1e-9 * p_max, "{v}");
    let slip = num(v, "slip_fraction");
    assert!((0.0..=1.0).contains(&slip));
    assert!(num(v, "friction_power_w") >= 0.0);
}

#[test]
fn contact_cases_csv_prints_a_json_line_per_good_case_and_reports_the_bad_line() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("cases.csv");
    std::fs::write(
        &csv,
        "side,dy_mm,yaw_mrad,fn_kn,surface,roller_radius_m,model\n\
         right,3,0,80,rail,,ekp\n\
         right,abc,0,80,rail,,hertz\n\
         left,-2,10,60,roller,1.0,hertz\n\
         right,0,0,80,roller,0.5,hertz\n",
    )
    .unwrap();
    let file = csv.to_str().unwrap();
    // Flags are the defaults of the columns the file lacks.
    let (code, out, err) = rig(&[
        "contact",
        "--cases",
        file,
        "--mu",
        "0.35",
        "--speed-kmh",
        "72",
    ]);
    assert_eq!(code, 2, "a bad line makes the run fail; stderr: {err}");
    // The bad line is named by its line number and column, the good ones still run.
    let bad: Vec<&str> = err.lines().filter(|l| l.contains(":3:")).collect();
    assert_eq!(bad.len(), 1, "stderr: {err}");
    assert!(
        bad[0].starts_with(&format!("{file}:3:2: dy_mm:")),
        "stderr: {err}"
    );
    assert!(bad[0].contains("abc"), "stderr: {err}");
    assert!(err.contains("1 of 4 case(s) failed"), "stderr: {err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "one JSON object per good line: {out}");
    let objs: Vec<Value> = lines
        .iter()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    for v in &objs {
        check_case_object(v);
        assert_eq!(num(v, "mu"), 0.35);
        assert_eq!(num(v, "speed_kmh"), 72.0);
    }
    let expect = [
        ("right", 3.0, 0.0, 80.0, "rail", "ekp"),
        ("left", -2.0, 10.0, 60.0, "roller", "hertz"),
        ("right", 0.0, 0.0, 80.0, "roller", "hertz"),
    ];
    for (v, (side, dy, yaw, fnk, surface, model)) in objs.iter().zip(expect) {
        assert_eq!(v["side"], side);
        assert_eq!(num(v, "dy_mm"), dy);
        assert_eq!(num(v, "yaw_mrad"), yaw);
        assert_eq!(num(v, "fn_kn"), fnk);
        assert_eq!(v["surface"], surface);
        assert_eq!(v["model"], model);
    }
    assert_eq!(num(&objs[1], "roller_radius_m"), 1.0);
    assert_eq!(num(&objs[2], "roller_radius_m"), 0.5);
    // Physics the JSON must carry: the yawed case has lateral creepage, the others none; the
    // centred wheel is the near two-point S1002/UIC60 tread contact; a tread contact at 3 mm
    // towards the right rail has a positive contact angle and a radius above r0 = 0.46 m.
    assert!(num(&objs[1], "xi_y").abs() > 1e-4);
    assert_eq!(num(&objs[0], "xi_y"), 0.0);
    assert_eq!(objs[2]["n_points"], 2);
    assert!(num(&objs[0], "contact_angle_rad") > 0.05);
    assert!(num(&objs[0], "rolling_radius_m") > 0.46);

    // The same case given as flags prints the same object.
    let (code, one, err) = rig(&[
        "contact",
        "--side",
        "right",
        "--dy-mm",
        "3",
        "--yaw-mrad",
        "0",
        "--fn-kn",
        "80",
        "--surface",
        "rail",
        "--model",
        "ekp",
        "--mu",
        "0.35",
        "--speed-kmh",
        "72",
        "--json",
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    assert_eq!(one.trim_end(), lines[0]);
}

#[test]
fn contact_cases_csv_all_good_exits_0() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("good.csv");
    std::fs::write(
        &csv,
        "dy_mm,yaw_mrad,fn_kn,surface,xi_x,xi_y,phi_per_m\n\
         1,0,40,rail,0,0,0\n\
         3,5,120,roller,0.001,0,0.1\n",
    )
    .unwrap();
    let (code, out, err) = rig(&["contact", "--cases", csv.to_str().unwrap()]);
    assert_eq!(code, 0, "stderr: {err}");
    assert!(err.is_empty(), "stderr: {err}");
    let objs: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    assert_eq!(objs.len(), 2);
    for v in &objs {
        check_case_object(v);
        // no model column and no --model: the EKP, whatever the rig file's plants use
        assert_eq!(v["model"], "ekp", "{v}");
    }
    // Explicit zero creepage: no creep force; explicit creepage is what is reported.
    assert_eq!(num(&objs[0], "fx_n"), 0.0);
    assert_eq!(num(&objs[0], "fy_n"), 0.0);
    assert_eq!(num(&objs[1], "xi_x"), 0.001);
    assert_eq!(num(&objs[1], "phi_per_m"), 0.1);
    // Kalker: a positive xi_x gives a force on the wheel against it.
    assert!(num(&objs[1], "fx_n") < 0.0);
}

#[test]
fn contact_one_case_json() {
    let (code, out, err) = rig(&[
        "contact",
        "--dy-mm",
        "3",
        "--yaw-mrad",
        "0",
        "--fn-kn",
        "80",
        "--surface",
        "roller",
        "--roller-radius-m",
        "0.5",
        "--json",
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: Value = serde_json::from_str(out.trim()).expect("one JSON object");
    check_case_object(&v);
    assert_eq!(v["side"], "right");
    assert_eq!(v["surface"], "roller");
    assert_eq!(num(&v, "roller_radius_m"), 0.5);
    assert_eq!(v["n_patches"], 1);
    // Table 3.3, dy 3 mm, roller 0.5 m: spin 0.377 1/m (within 5 %).
    let phi = num(&v, "phi_per_m");
    assert!((phi / 0.377 - 1.0).abs() < 0.05, "spin {phi}");
    // A bad flag value is refused with the flag's name.
    let (code, out, err) = rig(&[
        "contact",
        "--dy-mm",
        "3",
        "--yaw-mrad",
        "0",
        "--fn-kn",
        "1e9",
        "--json",
    ]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("--fn-kn"), "stderr: {err}");
}

#[test]
fn contact_png_writes_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("patch.png");
    let (code, out, err) = rig(&[
        "contact",
        "--dy-mm",
        "0",
        "--yaw-mrad",
        "20",
        "--fn-kn",
        "80",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    assert!(!out.is_empty(), "the text report is still printed");
    let bytes = std::fs::read(&png).expect("PNG written");
    assert_eq!(
        &bytes[..8],
        &[0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A],
        "PNG signature"
    );
    // IHDR first, with a non-empty image.
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(w >= 100 && h >= 100, "{w} x {h}");
    assert!(bytes.len() > 1000);
}
