//! A small SVG writer in image space, shared by every tool that draws a scene (`plan.svg`,
//! `report.svg`, the plant's `frames.svg`), so a scene looks the same everywhere.
//!
//! Coordinates are image pixels (origin top-left, y down), which is SVG's own convention, so
//! geometry is written as it is. Text is escaped.
//!
//! ```
//! use dom_proto::svg::{Style, Svg};
//! use dom_proto::Point;
//! let mut s = Svg::new(100.0, 50.0);
//! s.circle(Point::new(10.0, 10.0), 3.0, &Style::fill("#c00"));
//! let text = s.finish();
//! assert!(text.starts_with("<svg") && text.contains("<circle"));
//! ```

use crate::geom::{Point, Polygon};
use std::fmt::Write;

/// Stroke and fill of a shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    pub stroke: Option<String>,
    pub stroke_width: f64,
    pub fill: Option<String>,
    pub opacity: f64,
    pub dash: Option<String>,
}

impl Style {
    /// A stroked outline of `width` px, no fill.
    pub fn stroke(color: &str, width: f64) -> Style {
        Style {
            stroke: Some(color.to_string()),
            stroke_width: width,
            fill: None,
            opacity: 1.0,
            dash: None,
        }
    }
    /// A filled shape with no outline.
    pub fn fill(color: &str) -> Style {
        Style {
            stroke: None,
            stroke_width: 0.0,
            fill: Some(color.to_string()),
            opacity: 1.0,
            dash: None,
        }
    }
    /// The same style with a fill added.
    pub fn with_fill(mut self, color: &str) -> Style {
        self.fill = Some(color.to_string());
        self
    }
    /// The same style, dashed (`"6 4"`: 6 px on, 4 px off).
    pub fn dashed(mut self, pattern: &str) -> Style {
        self.dash = Some(pattern.to_string());
        self
    }
    /// The same style with an opacity in [0, 1].
    pub fn alpha(mut self, opacity: f64) -> Style {
        self.opacity = opacity;
        self
    }
    fn attrs(&self) -> String {
        let mut a = String::new();
        match &self.stroke {
            Some(c) => {
                let _ = write!(
                    a,
                    r#" stroke="{}" stroke-width="{}""#,
                    esc(c),
                    num(self.stroke_width)
                );
            }
            None => a.push_str(r#" stroke="none""#),
        }
        match &self.fill {
            Some(c) => {
                let _ = write!(a, r#" fill="{}""#, esc(c));
            }
            None => a.push_str(r#" fill="none""#),
        }
        if self.opacity < 1.0 {
            let _ = write!(a, r#" opacity="{}""#, num(self.opacity));
        }
        if let Some(d) = &self.dash {
            let _ = write!(a, r#" stroke-dasharray="{}""#, esc(d));
        }
        a
    }
}

/// An SVG document being written.
#[derive(Clone, Debug)]
pub struct Svg {
    width: f64,
    height: f64,
    body: String,
}

impl Svg {
    /// A document of `width` × `height` px with a white background.
    pub fn new(width: f64, height: f64) -> Svg {
        let mut s = Svg {
            width,
            height,
            body: String::new(),
        };
        let _ = writeln!(
            s.body,
            r#"<rect x="0" y="0" width="{}" height="{}" fill="white"/>"#,
            num(width),
            num(height)
        );
        s
    }
    pub fn width(&self) -> f64 {
        self.width
    }
    pub fn height(&self) -> f64 {
        self.height
    }
    /// Starts a group translated by `offset` (for strips of frames); close with [`Svg::end_group`].
    pub fn begin_group(&mut self, offset: Point) {
        let _ = writeln!(
            self.body,
            r#"<g transform="translate({} {})">"#,
            num(offset.x),
            num(offset.y)
        );
    }
    pub fn end_group(&mut self) {
        self.body.push_str("</g>\n");
    }
    pub fn polygon(&mut self, poly: &Polygon, style: &Style) {
        self.polygon_points(poly.vertices(), style);
    }
    pub fn polygon_points(&mut self, pts: &[Point], style: &Style) {
        if pts.is_empty() {
            return;
        }
        let _ = writeln!(
            self.body,
            r#"<polygon points="{}"{}/>"#,
            points(pts),
            style.attrs()
        );
    }
    pub fn polyline(&mut self, pts: &[Point], style: &Style) {
        if pts.len() < 2 {
            return;
        }
        let _ = writeln!(
            self.body,
            r#"<polyline points="{}"{} stroke-linejoin="round"/>"#,
            points(pts),
            style.attrs()
        );
    }
    pub fn line(&mut self, a: Point, b: Point, style: &Style) {
        let _ = writeln!(
            self.body,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}"{}/>"#,
            num(a.x),
            num(a.y),
            num(b.x),
            num(b.y),
            style.attrs()
        );
    }
    pub fn circle(&mut self, c: Point, r: f64, style: &Style) {
        let _ = writeln!(
            self.body,
            r#"<circle cx="{}" cy="{}" r="{}"{}/>"#,
            num(c.x),
            num(c.y),
            num(r),
            style.attrs()
        );
    }
    pub fn rect(&mut self, min: Point, size: Point, style: &Style) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{}" y="{}" width="{}" height="{}"{}/>"#,
            num(min.x),
            num(min.y),
            num(size.x),
            num(size.y),
            style.attrs()
        );
    }
    /// Text with its baseline starting at `at`, `size` px high.
    pub fn text(&mut self, at: Point, size: f64, color: &str, text: &str) {
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}" font-family="sans-serif" font-size="{}" fill="{}">{}</text>"#,
            num(at.x),
            num(at.y),
            num(size),
            esc(color),
            esc(text)
        );
    }
    /// Raw SVG (trusted, produced by this crate's callers).
    pub fn raw(&mut self, svg: &str) {
        self.body.push_str(svg);
        self.body.push('\n');
    }
    /// The finished document.
    pub fn finish(self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n{}</svg>\n",
            self.body,
            w = num(self.width),
            h = num(self.height)
        )
    }
}

fn points(pts: &[Point]) -> String {
    let mut s = String::with_capacity(pts.len() * 12);
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{},{}", num(p.x), num(p.y));
    }
    s
}

/// A number with at most two decimals (sub-pixel precision is invisible and bloats files).
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return "0".into();
    }
    let r = (v * 100.0).round() / 100.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r}")
    }
}

/// XML-escapes text.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_valid_looking_svg() {
        let mut s = Svg::new(640.0, 480.0);
        let poly = Polygon::rect(Point::new(1.0, 2.0), Point::new(3.0, 4.0));
        s.polygon(&poly, &Style::stroke("black", 1.0).with_fill("#ccc"));
        s.polyline(
            &[Point::new(0.0, 0.0), Point::new(1.234, 5.0)],
            &Style::stroke("red", 2.0).dashed("4 2"),
        );
        s.text(Point::new(5.0, 5.0), 12.0, "black", "a < b & \"c\"");
        let out = s.finish();
        assert!(out.contains(r#"points="1,2 4,2 4,6 1,6""#), "{out}");
        assert!(out.contains("1.23,5"));
        assert!(out.contains("a &lt; b &amp; &quot;c&quot;"));
        assert!(out.contains(r#"stroke-dasharray="4 2""#));
        assert_eq!(out.matches("<svg").count(), 1);
        assert!(out.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn numbers_are_compact_and_finite() {
        assert_eq!(num(3.0), "3");
        assert_eq!(num(1.23456), "1.23");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(num(-0.5), "-0.5");
    }
}
