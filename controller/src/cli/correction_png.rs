//! `rig correct --png`: the six contact-force components (rows vertical, lateral, longitudinal;
//! columns left, right wheel), each the target and the rig's before and after correction, over
//! the target time from the first target sample to the end of the averaging window of (6.1)
//! (shaded).

use crate::correction::correct::Outcome;
use crate::correction::engine::Engine;
use crate::correction::targets::Component;
use crate::correction::virtual_test::{Response, window};
use plotters::prelude::*;
use std::path::Path;

const TARGET: RGBColor = RGBColor(0, 0, 0);
const BEFORE: RGBColor = RGBColor(214, 39, 40);
const AFTER: RGBColor = RGBColor(31, 119, 180);

/// kN points of component `c` of a response, on target time.
fn series(r: &Response, c: Component, offset: f64, t_end: f64) -> Vec<(f64, f64)> {
    r.time
        .iter()
        .zip(&r.forces[c.index()])
        .map(|(t, f)| (t - offset, 1e-3 * f))
        .filter(|(t, _)| *t <= t_end)
        .collect()
}

pub fn draw(path: &Path, label: &str, engine: &Engine, o: &Outcome) -> Result<(), String> {
    let labels = super::fonts::labels_available();
    let targets = engine.targets();
    let refs = engine.first_references();
    let w = window(targets);
    let (t0, t1) = (targets.time[0], targets.time[w.end - 1]);
    let (w0, w1) = (targets.time[w.start], targets.time[w.end - 1]);
    let root = BitMapBackend::new(path, (1400, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = if labels {
        root.titled(
            &format!(
                "{label}: target (black), no correction (red, J {:.2} %), {} correction (blue, \
                 J {:.2} %)",
                o.before.j_pct,
                o.method.name(),
                o.after.j_pct
            ),
            ("sans-serif", 20),
        )
        .map_err(|e| e.to_string())?
    } else {
        root
    };
    let panels = root.split_evenly((3, 2));
    for (c, area) in Component::ALL.iter().zip(panels.iter()) {
        // Row-major panels: vertical L, R; lateral L, R; longitudinal L, R.
        let target: Vec<(f64, f64)> = targets
            .time
            .iter()
            .zip(targets.force(*c))
            .filter(|(t, _)| **t <= t1)
            .map(|(t, f)| (*t, 1e-3 * f))
            .collect();
        let before = series(&o.before.response, *c, refs.offset, t1);
        let after = series(&o.after.response, *c, refs.offset, t1);
        let (lo, hi) = target
            .iter()
            .chain(&before)
            .chain(&after)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        } else {
            (-1.0, 1.0)
        };
        let mut builder = ChartBuilder::on(area);
        builder.margin(10);
        if labels {
            builder
                .caption(
                    format!(
                        "{}: Delta E {:+.2} % -> {:+.2} %",
                        c.name(),
                        o.before.pct(*c),
                        o.after.pct(*c)
                    ),
                    ("sans-serif", 16),
                )
                .x_label_area_size(30)
                .y_label_area_size(60);
        }
        let mut chart = builder
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(|e| e.to_string())?;
        if labels {
            chart
                .configure_mesh()
                .x_desc("target time, s")
                .y_desc("kN")
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(w0, lo), (w1, hi)],
                RGBColor(235, 235, 235).filled(),
            )))
            .map_err(|e| e.to_string())?;
        for (pts, colour) in [(target, TARGET), (before, BEFORE), (after, AFTER)] {
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}
