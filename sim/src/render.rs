//! Pictures and tables of a scripted run: `frames.svg` (a grid of frames: obstacles, the
//! object's mesh and contour, feedback points as tracked and true, end-effectors) and
//! `truth.csv` (one row per recorded frame).

use crate::script::{RunFrame, ScriptRun};
use std::fmt::Write as _;
use std::path::Path;

/// Most frames drawn by [`frames_svg`].
pub const MAX_PANELS: usize = 12;
/// Panels per row.
pub const PANEL_COLUMNS: usize = 4;
/// Width of one panel in the SVG, px.
pub const PANEL_WIDTH: f64 = 320.0;

/// The frames picked for the picture: up to [`MAX_PANELS`], evenly spaced, first and last
/// included.
pub fn picked_frames(run: &ScriptRun) -> Vec<&RunFrame> {
    let n = run.frames.len();
    if n <= MAX_PANELS {
        return run.frames.iter().collect();
    }
    (0..MAX_PANELS)
        .map(|k| &run.frames[(k * (n - 1) + (MAX_PANELS - 1) / 2) / (MAX_PANELS - 1)])
        .collect()
}

fn pts(ps: impl IntoIterator<Item = dom_proto::Point>) -> String {
    let mut s = String::new();
    for p in ps {
        let _ = write!(s, "{:.2},{:.2} ", p.x, p.y);
    }
    s
}

/// An SVG picture of the run (see the module doc).
pub fn frames_svg(run: &ScriptRun) -> String {
    let frames = picked_frames(run);
    let scale = PANEL_WIDTH / run.width;
    let ph = run.height * scale;
    let label_h = 18.0;
    let cols = PANEL_COLUMNS.min(frames.len().max(1));
    let rows = frames.len().div_ceil(cols).max(1);
    let (w, h) = (
        cols as f64 * (PANEL_WIDTH + 10.0) + 10.0,
        rows as f64 * (ph + label_h + 10.0) + 10.0,
    );
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (k, f) in frames.iter().enumerate() {
        let (c, r) = (k % cols, k / cols);
        let (ox, oy) = (
            10.0 + c as f64 * (PANEL_WIDTH + 10.0),
            10.0 + r as f64 * (ph + label_h + 10.0),
        );
        let faults: Vec<String> = f
            .arms
            .iter()
            .filter_map(|a| match a.mode {
                crate::ArmMode::Fault(code) => Some(format!("{} {:?}", a.arm.as_str(), code)),
                _ => None,
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<text x="{ox:.1}" y="{:.1}">t = {:.2} s  strain {:.1} %  d(O,E) {:.1} px{}</text>"#,
            oy + 13.0,
            f.t_s,
            f.truth.max_strain * 100.0,
            f.truth.do_obstacle_px,
            if faults.is_empty() {
                String::new()
            } else {
                format!("  FAULT {}", faults.join(", "))
            }
        );
        let _ = writeln!(
            s,
            r#"<g transform="translate({ox:.1},{:.1}) scale({scale:.5})">"#,
            oy + label_h
        );
        let _ = writeln!(
            s,
            r##"<rect width="{}" height="{}" fill="#fafafa" stroke="#333" stroke-width="{:.2}"/>"##,
            run.width,
            run.height,
            1.0 / scale
        );
        for o in &run.obstacles {
            let _ = writeln!(
                s,
                r##"<polygon points="{}" fill="#9e9e9e" stroke="#555"/>"##,
                pts(o.polygon.vertices().iter().copied())
            );
        }
        let x = &f.truth.particles;
        let mut mesh = String::new();
        for t in &run.triangles {
            let _ = write!(
                mesh,
                "M{:.2},{:.2}L{:.2},{:.2}L{:.2},{:.2}Z",
                x[t[0]].x, x[t[0]].y, x[t[1]].x, x[t[1]].y, x[t[2]].x, x[t[2]].y
            );
        }
        if run.triangles.is_empty() {
            let _ = write!(mesh, "M{}", pts(x.iter().copied()).trim().replace(' ', "L"));
        }
        let _ = writeln!(
            s,
            r##"<path d="{mesh}" fill="none" stroke="#90caf9" stroke-width="0.6"/>"##
        );
        let _ = writeln!(
            s,
            r##"<polygon points="{}" fill="#1e88e5" fill-opacity="0.15" stroke="#0d47a1" stroke-width="1.5"/>"##,
            pts(f.obs.contour.iter().copied())
        );
        for p in &f.truth.feedback {
            let _ = writeln!(
                s,
                r##"<circle cx="{:.2}" cy="{:.2}" r="3" fill="#e53935"/>"##,
                p.px.x, p.px.y
            );
        }
        for p in f.obs.feedback.iter().filter_map(|p| p.px) {
            let _ = writeln!(
                s,
                r##"<path d="M{:.2},{:.2}l6,6m0,-6l-6,6" stroke="black" stroke-width="1"/>"##,
                p.x - 3.0,
                p.y - 3.0
            );
        }
        for a in &f.arms {
            let color = match a.mode {
                crate::ArmMode::Fault(_) => "#ff6f00",
                _ => "#2e7d32",
            };
            let _ = writeln!(
                s,
                r#"<rect x="{:.2}" y="{:.2}" width="8" height="8" fill="{color}"/>"#,
                a.ee_px.x - 4.0,
                a.ee_px.y - 4.0
            );
        }
        let _ = writeln!(s, "</g>");
    }
    s.push_str("</svg>\n");
    s
}

/// The truth of every recorded frame as CSV: time, feedback points, end-effectors, strain,
/// contact, distances, bend angles and arm modes.
pub fn truth_csv(run: &ScriptRun) -> String {
    let mut s = String::new();
    let Some(first) = run.frames.first() else {
        return "t_s\n".to_string();
    };
    let mut head = vec!["t_s".to_string()];
    for p in &first.truth.feedback {
        head.push(format!("{}_x", p.id));
        head.push(format!("{}_y", p.id));
    }
    for a in &first.truth.ee {
        head.push(format!("ee_{}_x", a.arm.as_str()));
        head.push(format!("ee_{}_y", a.arm.as_str()));
    }
    head.extend(
        [
            "max_strain",
            "in_contact",
            "do_obstacle_px",
            "do_nearest_obstacle",
            "max_penetration_px",
            "max_edge_penetration_px",
        ]
        .map(String::from),
    );
    for e in &first.truth.ee_obstacle {
        head.push(format!("ee_{}_obstacle_px", e.arm.as_str()));
    }
    for b in &first.truth.bend_deg {
        head.push(format!("angle_{}_{}_{}_deg", b.a, b.vertex, b.b));
    }
    for a in &first.arms {
        head.push(format!("mode_{}", a.arm.as_str()));
    }
    s.push_str(&head.join(","));
    s.push('\n');
    for f in &run.frames {
        let t = &f.truth;
        let mut row = vec![format!("{:.4}", f.t_s)];
        for p in t
            .feedback
            .iter()
            .map(|p| p.px)
            .chain(t.ee.iter().map(|a| a.px))
        {
            row.push(format!("{:.4}", p.x));
            row.push(format!("{:.4}", p.y));
        }
        row.push(format!("{:.6}", t.max_strain));
        row.push(t.in_contact.to_string());
        row.push(format!("{:.4}", t.do_obstacle_px));
        row.push(t.do_nearest_obstacle.clone());
        row.push(format!("{:.4}", t.max_penetration_px));
        row.push(format!("{:.4}", t.max_edge_penetration_px));
        for e in &t.ee_obstacle {
            row.push(format!("{:.4}", e.px));
        }
        for b in &t.bend_deg {
            row.push(format!("{:.4}", b.deg));
        }
        for a in &f.arms {
            row.push(match a.mode {
                crate::ArmMode::Idle => "idle".to_string(),
                crate::ArmMode::Operational => "operational".to_string(),
                crate::ArmMode::Fault(c) => format!("fault_{c:?}"),
            });
        }
        s.push_str(&row.join(","));
        s.push('\n');
    }
    s
}

/// Writes `frames.svg` and `truth.csv` of the run into `dir` (created if missing).
pub fn write_run(run: &ScriptRun, dir: impl AsRef<Path>) -> std::io::Result<()> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("frames.svg"), frames_svg(run))?;
    std::fs::write(dir.join("truth.csv"), truth_csv(run))?;
    Ok(())
}
