//! Charts as inline SVG, written by hand: the few kinds of figure the outputs need (lines
//! against flight time, percentile bands, a fraction with its confidence interval per
//! month) do not justify a plotting crate and its dependency tree, and a self-contained
//! page needs SVG text rather than an image file anyway.
//!
//! A [`Chart`] is built up and turned into one `<svg>` element by [`Chart::to_svg`]: it
//! is well-formed XML (all text escaped by [`escape`]), carries no XML declaration, no
//! `id` attributes and no external references, so any number of charts can be placed
//! inline in one HTML page or written to a `.svg` file as they are.
//!
//! Axes are linear with "nice" ticks (1, 2 or 5 times a power of ten, [`nice_ticks`]),
//! each axis widened to whole ticks around the data; or the x axis is categorical
//! ([`Chart::categories`]), category `i` sitting at `x = i`.

use std::fmt::Write as _;

/// Default width of a chart, pixels.
pub const DEFAULT_WIDTH_PX: f64 = 640.0;
/// Default height of a chart, pixels.
pub const DEFAULT_HEIGHT_PX: f64 = 360.0;

/// The colours given to the series in the order they are added (Okabe and Ito's
/// palette, told apart also by readers with a colour vision deficiency).
const PALETTE: [&str; 8] = ["#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000", "#f0e442"];

/// Font size of the title, tick labels and notes, pixels.
const TITLE_PX: f64 = 15.0;
const LABEL_PX: f64 = 12.0;
const NOTE_PX: f64 = 11.0;
/// Width of one character of the sans-serif font at [`LABEL_PX`], pixels: a generous
/// average, used only to reserve room for the legend and the y tick labels.
const CHAR_PX: f64 = 7.0;
/// Most ticks per linear axis: enough to read a value off, few enough not to crowd.
const MAX_TICKS: usize = 7;

/// Escapes text for XML and HTML (element content and quoted attribute values alike).
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The ticks of a linear axis: `values` from `lo` to `hi` in steps of `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// The axis's lower end, the first tick.
    pub lo: f64,
    /// The axis's upper end, the last tick.
    pub hi: f64,
    /// The distance between ticks: 1, 2 or 5 times a power of ten.
    pub step: f64,
    /// The tick values, ascending.
    pub values: Vec<f64>,
}

impl Ticks {
    /// The label of tick value `v`: as many decimals as the step needs, and for very large
    /// or very small values an exponent instead of a row of zeros, the same on every tick of
    /// the axis and a multiple of three (`50e6`, `100e6`: mega, as engineers read them).
    pub fn label(&self, v: f64) -> String {
        if v == 0.0 {
            return "0".to_string();
        }
        let magnitude = self.lo.abs().max(self.hi.abs());
        let exponent =
            if !(1e-3..1e5).contains(&magnitude) { 3 * (magnitude.log10() / 3.0).floor() as i32 } else { 0 };
        let scale = 10f64.powi(exponent);
        let decimals = (-(self.step / scale).log10().floor()).max(0.0) as usize;
        let mantissa = format!("{:.*}", decimals, v / scale);
        if exponent == 0 { mantissa } else { format!("{mantissa}e{exponent}") }
    }
}

/// Ticks covering `[lo, hi]` with at most `max_ticks` values (at least 2): the smallest
/// step of 1, 2 or 5 times a power of ten that needs no more, the ends widened to whole
/// steps. An empty or non-finite range becomes a unit range around its value.
pub fn nice_ticks(lo: f64, hi: f64, max_ticks: usize) -> Ticks {
    let (mut lo, mut hi) = if lo.is_finite() && hi.is_finite() { (lo.min(hi), lo.max(hi)) } else { (0.0, 1.0) };
    if hi - lo <= f64::EPSILON * lo.abs().max(hi.abs()) {
        let half = if lo == 0.0 { 0.5 } else { 0.1 * lo.abs() };
        (lo, hi) = (lo - half, hi + half);
    }
    let intervals = max_ticks.max(2) - 1;
    let mut power = 10f64.powf(((hi - lo) / intervals as f64).log10().floor());
    loop {
        for factor in [1.0, 2.0, 5.0] {
            let step = factor * power;
            let first = (lo / step).floor();
            let last = (hi / step).ceil();
            if last - first <= intervals as f64 {
                let values = (0..=(last - first) as i64).map(|k| (first + k as f64) * step).collect();
                return Ticks { lo: first * step, hi: last * step, step, values };
            }
        }
        power *= 10.0;
    }
}

/// A point with its vertical interval, e.g. a fraction and its confidence bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Position on the x axis (the category's index on a categorical axis).
    pub x: f64,
    /// The estimate, drawn as a marker.
    pub y: f64,
    /// The interval's lower end.
    pub lo: f64,
    /// The interval's upper end.
    pub hi: f64,
}

/// What a chart draws, in the order it was added (later series on top).
#[derive(Debug, Clone)]
enum Series {
    /// A polyline through `(x, y)` points; a non-finite point breaks it.
    Line { name: String, points: Vec<(f64, f64)> },
    /// A filled area between two curves `(x, lo, hi)`.
    Band { name: String, points: Vec<(f64, f64, f64)> },
    /// Markers with vertical interval bars.
    Intervals { name: String, points: Vec<Interval> },
}

impl Series {
    fn name(&self) -> &str {
        match self {
            Series::Line { name, .. } | Series::Band { name, .. } | Series::Intervals { name, .. } => name,
        }
    }

    /// Every finite `(x, y)` the series reaches, for the axes' ranges.
    fn extent(&self) -> Vec<(f64, f64)> {
        let all: Vec<(f64, f64)> = match self {
            Series::Line { points, .. } => points.clone(),
            Series::Band { points, .. } => points.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]).collect(),
            Series::Intervals { points, .. } => {
                points.iter().flat_map(|p| [(p.x, p.y), (p.x, p.lo), (p.x, p.hi)]).collect()
            }
        };
        all.into_iter().filter(|(x, y)| x.is_finite() && y.is_finite()).collect()
    }
}

/// A chart: title, axis labels (with their units), series and notes; see the module docs.
#[derive(Debug, Clone)]
pub struct Chart {
    title: String,
    x_label: String,
    y_label: String,
    width_px: f64,
    height_px: f64,
    categories: Option<Vec<String>>,
    series: Vec<Series>,
    notes: Vec<(f64, String)>,
    y_include: Vec<f64>,
}

/// Where the plot area lies in the chart and how data maps onto it.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Left edge of the plot area, pixels from the chart's left.
    pub left_px: f64,
    /// Top edge of the plot area, pixels from the chart's top.
    pub top_px: f64,
    /// Width of the plot area, pixels.
    pub width_px: f64,
    /// Height of the plot area, pixels.
    pub height_px: f64,
    /// The x range shown, left to right.
    pub x_range: (f64, f64),
    /// The y ticks; their ends are the y range shown, bottom to top.
    pub y_ticks: Ticks,
    /// The x ticks of a linear x axis (`None` on a categorical one).
    pub x_ticks: Option<Ticks>,
}

impl Frame {
    /// The horizontal pixel of `x`.
    pub fn x_px(&self, x: f64) -> f64 {
        let (lo, hi) = self.x_range;
        self.left_px + (x - lo) / (hi - lo) * self.width_px
    }

    /// The vertical pixel of `y` (SVG's y grows downwards).
    pub fn y_px(&self, y: f64) -> f64 {
        self.top_px + self.height_px - (y - self.y_ticks.lo) / (self.y_ticks.hi - self.y_ticks.lo) * self.height_px
    }
}

impl Chart {
    /// An empty chart; the labels should name the units, e.g. `"flight time (s)"`.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Chart {
        Chart {
            title: title.to_string(),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            width_px: DEFAULT_WIDTH_PX,
            height_px: DEFAULT_HEIGHT_PX,
            categories: None,
            series: Vec::new(),
            notes: Vec::new(),
            y_include: Vec::new(),
        }
    }

    /// The chart's size in pixels (default [`DEFAULT_WIDTH_PX`] × [`DEFAULT_HEIGHT_PX`]).
    pub fn size(mut self, width_px: f64, height_px: f64) -> Chart {
        self.width_px = width_px;
        self.height_px = height_px;
        self
    }

    /// A categorical x axis: category `i` is labelled `labels[i]` and sits at `x = i`.
    pub fn categories(mut self, labels: &[String]) -> Chart {
        self.categories = Some(labels.to_vec());
        self
    }

    /// A line through `points` `(x, y)`, in the legend as `name`.
    pub fn line(mut self, name: &str, points: Vec<(f64, f64)>) -> Chart {
        self.series.push(Series::Line { name: name.to_string(), points });
        self
    }

    /// A shaded band between `lo` and `hi` at each `(x, lo, hi)`, in the legend as `name`.
    pub fn band(mut self, name: &str, points: Vec<(f64, f64, f64)>) -> Chart {
        self.series.push(Series::Band { name: name.to_string(), points });
        self
    }

    /// Markers with vertical interval bars, in the legend as `name`.
    pub fn intervals(mut self, name: &str, points: Vec<Interval>) -> Chart {
        self.series.push(Series::Intervals { name: name.to_string(), points });
        self
    }

    /// A short text under the x axis at `x` (on a categorical axis, under category `x`),
    /// e.g. the sample size `n = 31`.
    pub fn note(mut self, x: f64, text: &str) -> Chart {
        self.notes.push((x, text.to_string()));
        self
    }

    /// The y axis spans at least `[lo, hi]` (e.g. 0 to 1 for a fraction), and always all
    /// the data.
    pub fn y_include(mut self, lo: f64, hi: f64) -> Chart {
        self.y_include.extend([lo, hi].into_iter().filter(|v| v.is_finite()));
        self
    }

    /// The plot area and the mapping of data onto it.
    pub fn frame(&self) -> Frame {
        let extent: Vec<(f64, f64)> = self.series.iter().flat_map(Series::extent).collect();
        let (y_lo, y_hi) = range(extent.iter().map(|p| p.1).chain(self.y_include.iter().copied()));
        let y_ticks = nice_ticks(y_lo, y_hi, MAX_TICKS);
        let (x_range, x_ticks) = match &self.categories {
            Some(labels) => ((-0.5, labels.len().max(1) as f64 - 0.5), None),
            None => {
                let (lo, hi) = range(extent.iter().map(|p| p.0).chain(self.notes.iter().map(|n| n.0)));
                let ticks = nice_ticks(lo, hi, MAX_TICKS);
                ((ticks.lo, ticks.hi), Some(ticks))
            }
        };
        let y_label_chars = y_ticks.values.iter().map(|&v| y_ticks.label(v).chars().count()).max().unwrap_or(1);
        let left_px = 28.0 + CHAR_PX * y_label_chars as f64;
        let legend_chars = self.series.iter().map(|s| s.name().chars().count()).max();
        let right_px = legend_chars.map_or(16.0, |chars| 48.0 + CHAR_PX * chars as f64);
        let top_px = 36.0;
        let bottom_px = 46.0 + if self.notes.is_empty() { 0.0 } else { 16.0 };
        Frame {
            left_px,
            top_px,
            width_px: (self.width_px - left_px - right_px).max(1.0),
            height_px: (self.height_px - top_px - bottom_px).max(1.0),
            x_range,
            y_ticks,
            x_ticks,
        }
    }

    /// The chart as one `<svg>` element.
    pub fn to_svg(&self) -> String {
        let f = self.frame();
        let (left, top, right, bottom) = (f.left_px, f.top_px, f.left_px + f.width_px, f.top_px + f.height_px);
        let mut s = String::new();
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" role="img" font-family="sans-serif" font-size="{LABEL_PX}">"#,
            w = px(self.width_px),
            h = px(self.height_px),
        );
        let _ = write!(s, "<title>{}</title>", escape(&self.title));
        let _ = write!(s, r##"<rect x="0" y="0" width="{}" height="{}" fill="#ffffff"/>"##, px(self.width_px), px(self.height_px));
        let _ = write!(
            s,
            r#"<text x="{}" y="22" font-size="{TITLE_PX}" font-weight="bold" text-anchor="middle">{}</text>"#,
            px(self.width_px / 2.0),
            escape(&self.title)
        );
        // Grid and y ticks.
        for &v in &f.y_ticks.values {
            let y = px(f.y_px(v));
            let _ = write!(s, r##"<line x1="{}" y1="{y}" x2="{}" y2="{y}" stroke="#dddddd"/>"##, px(left), px(right));
            let _ = write!(
                s,
                r#"<text x="{}" y="{y}" text-anchor="end" dominant-baseline="middle">{}</text>"#,
                px(left - 6.0),
                escape(&f.y_ticks.label(v))
            );
        }
        // X ticks: numbers or category labels.
        let tick_label_y = px(bottom + 16.0);
        let x_labels: Vec<(f64, String)> = match (&f.x_ticks, &self.categories) {
            (Some(ticks), _) => ticks.values.iter().map(|&v| (v, ticks.label(v))).collect(),
            (None, Some(labels)) => labels.iter().enumerate().map(|(i, l)| (i as f64, l.clone())).collect(),
            (None, None) => Vec::new(),
        };
        for (v, label) in &x_labels {
            let x = px(f.x_px(*v));
            let _ = write!(s, r##"<line x1="{x}" y1="{}" x2="{x}" y2="{}" stroke="#333333"/>"##, px(bottom), px(bottom + 4.0));
            let _ = write!(s, r#"<text x="{x}" y="{tick_label_y}" text-anchor="middle">{}</text>"#, escape(label));
        }
        for (v, text) in &self.notes {
            let _ = write!(
                s,
                r##"<text x="{}" y="{}" font-size="{NOTE_PX}" fill="#555555" text-anchor="middle">{}</text>"##,
                px(f.x_px(*v)),
                px(bottom + 31.0),
                escape(text)
            );
        }
        // Axis labels.
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            px((left + right) / 2.0),
            px(self.height_px - 6.0),
            escape(&self.x_label)
        );
        let mid_y = px((top + bottom) / 2.0);
        let _ = write!(
            s,
            r#"<text x="14" y="{mid_y}" text-anchor="middle" transform="rotate(-90 14 {mid_y})">{}</text>"#,
            escape(&self.y_label)
        );
        // Series.
        for (i, series) in self.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            match series {
                Series::Line { points, .. } => {
                    for run in points.split(|&(x, y)| !(x.is_finite() && y.is_finite())).filter(|r| !r.is_empty()) {
                        let path: Vec<String> = run.iter().map(|&(x, y)| format!("{},{}", px(f.x_px(x)), px(f.y_px(y)))).collect();
                        let _ = write!(
                            s,
                            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="1.5"/>"#,
                            path.join(" ")
                        );
                    }
                }
                Series::Band { points, .. } => {
                    let gap = |&(x, lo, hi): &(f64, f64, f64)| ![x, lo, hi].iter().all(|v| v.is_finite());
                    for run in points.split(gap).filter(|r| !r.is_empty()) {
                        let upper = run.iter().map(|&(x, _, hi)| (x, hi));
                        let lower = run.iter().rev().map(|&(x, lo, _)| (x, lo));
                        let path: Vec<String> =
                            upper.chain(lower).map(|(x, y)| format!("{},{}", px(f.x_px(x)), px(f.y_px(y)))).collect();
                        let _ = write!(s, r#"<polygon points="{}" fill="{colour}" fill-opacity="0.25" stroke="none"/>"#, path.join(" "));
                    }
                }
                Series::Intervals { points, .. } => {
                    for p in points.iter().filter(|p| [p.x, p.y, p.lo, p.hi].iter().all(|v| v.is_finite())) {
                        let (x, y0, y1) = (f.x_px(p.x), px(f.y_px(p.lo)), px(f.y_px(p.hi)));
                        let (xs, cl, cr) = (px(x), px(x - 4.0), px(x + 4.0));
                        let _ = write!(
                            s,
                            r#"<g stroke="{colour}" stroke-width="1.5"><line x1="{xs}" y1="{y0}" x2="{xs}" y2="{y1}"/><line x1="{cl}" y1="{y0}" x2="{cr}" y2="{y0}"/><line x1="{cl}" y1="{y1}" x2="{cr}" y2="{y1}"/></g>"#
                        );
                        let _ = write!(s, r#"<circle cx="{xs}" cy="{}" r="3.5" fill="{colour}"/>"#, px(f.y_px(p.y)));
                    }
                }
            }
        }
        // Frame on top of the data, then the legend right of the plot area.
        let _ = write!(
            s,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#333333"/>"##,
            px(left),
            px(top),
            px(f.width_px),
            px(f.height_px)
        );
        for (i, series) in self.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let (x, y) = (right + 12.0, top + 10.0 + 18.0 * i as f64);
            let swatch = match series {
                Series::Line { .. } => format!(
                    r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{colour}" stroke-width="2"/>"#,
                    px(x),
                    px(y),
                    px(x + 20.0),
                    px(y)
                ),
                Series::Band { .. } => format!(
                    r#"<rect x="{}" y="{}" width="20" height="10" fill="{colour}" fill-opacity="0.25"/>"#,
                    px(x),
                    px(y - 5.0)
                ),
                Series::Intervals { .. } => format!(r#"<circle cx="{}" cy="{}" r="3.5" fill="{colour}"/>"#, px(x + 10.0), px(y)),
            };
            s.push_str(&swatch);
            let _ = write!(
                s,
                r#"<text x="{}" y="{}" dominant-baseline="middle">{}</text>"#,
                px(x + 26.0),
                px(y),
                escape(series.name())
            );
        }
        s.push_str("</svg>");
        s
    }
}

/// Lowest and highest of the finite values; `(0, 1)` when there are none.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc: Option<(f64, f64)>, v| Some(acc.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v)))))
        .unwrap_or((0.0, 1.0))
}

/// A pixel coordinate as SVG text: two decimals are finer than any screen.
fn px(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Checks that `text` is well-formed XML as far as a page's inline SVG and HTML need:
    /// every start tag closed in order, attribute values quoted, and no raw `<` or stray
    /// `&` in text or attributes. `<!...>` declarations and comments are skipped; HTML's
    /// void elements must be written self-closing (`<meta .../>`).
    pub(crate) fn well_formed(text: &str) -> std::result::Result<(), String> {
        let mut stack: Vec<String> = Vec::new();
        let mut rest = text;
        while let Some(open) = rest.find('<') {
            check_text(&rest[..open])?;
            rest = &rest[open..];
            if let Some(after) = rest.strip_prefix("<!--") {
                let end = after.find("-->").ok_or("unclosed comment")?;
                rest = &after[end + 3..];
                continue;
            }
            let end = rest.find('>').ok_or("unclosed tag")?;
            let tag = &rest[1..end];
            rest = &rest[end + 1..];
            if tag.starts_with('!') {
                continue;
            }
            if let Some(name) = tag.strip_prefix('/') {
                match stack.pop() {
                    Some(open) if open == name.trim() => {}
                    other => return Err(format!("</{name}> closes {other:?}")),
                }
                continue;
            }
            let self_closing = tag.ends_with('/');
            let body = tag.trim_end_matches('/');
            let name_end = body.find(char::is_whitespace).unwrap_or(body.len());
            let name = &body[..name_end];
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':') {
                return Err(format!("bad tag name in <{tag}>"));
            }
            check_attributes(&body[name_end..])?;
            if !self_closing {
                stack.push(name.to_string());
                // Raw-text elements: their content is not markup.
                if name == "style" {
                    let close = rest.find("</style>").ok_or("unclosed <style>")?;
                    rest = &rest[close..];
                }
            }
        }
        check_text(rest)?;
        match stack.is_empty() {
            true => Ok(()),
            false => Err(format!("unclosed elements {stack:?}")),
        }
    }

    /// Attributes: `name="value"` pairs, values free of `<` and stray `&`.
    fn check_attributes(mut attrs: &str) -> std::result::Result<(), String> {
        loop {
            attrs = attrs.trim_start();
            if attrs.is_empty() {
                return Ok(());
            }
            let eq = attrs.find('=').ok_or(format!("attribute without value: {attrs}"))?;
            let name = &attrs[..eq];
            if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':') {
                return Err(format!("bad attribute name {name:?}"));
            }
            let value = attrs[eq + 1..].strip_prefix('"').ok_or(format!("unquoted attribute {name}"))?;
            let close = value.find('"').ok_or(format!("unclosed attribute {name}"))?;
            check_text(&value[..close])?;
            attrs = &value[close + 1..];
        }
    }

    /// Character data: no `<`, `>`, and every `&` starts an entity.
    fn check_text(text: &str) -> std::result::Result<(), String> {
        if text.contains('<') || text.contains('>') {
            return Err(format!("raw angle bracket in {text:?}"));
        }
        for (i, _) in text.match_indices('&') {
            let entity = &text[i + 1..];
            let end = entity.find(';').ok_or(format!("stray & in {text:?}"))?;
            let name = &entity[..end];
            let named = ["amp", "lt", "gt", "quot", "apos", "nbsp", "middot", "times"].contains(&name);
            let numeric = name.strip_prefix('#').is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()));
            if !(named || numeric) {
                return Err(format!("unknown entity &{name}; in {text:?}"));
            }
        }
        Ok(())
    }

    #[test]
    fn escapes_markup_characters() {
        assert_eq!(escape(r#"a<b & "c" > 'd'"#), "a&lt;b &amp; &quot;c&quot; &gt; &#39;d&#39;");
        assert_eq!(escape("M (N·m)"), "M (N·m)");
    }

    #[test]
    fn checker_rejects_broken_markup() {
        assert!(well_formed("<svg><g></svg>").is_err());
        assert!(well_formed("<svg>a < b</svg>").is_err());
        assert!(well_formed("<svg>a & b</svg>").is_err());
        assert!(well_formed(r#"<svg x="a"b"></svg>"#).is_err());
        assert!(well_formed(r#"<svg x="1"><g/>a &amp; b</svg>"#).is_ok());
    }

    #[test]
    fn ticks_are_one_two_or_five_times_a_power_of_ten() {
        let t = nice_ticks(0.0, 97.0, 7);
        assert_eq!((t.lo, t.hi, t.step), (0.0, 100.0, 20.0));
        assert_eq!(t.values, vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        let t = nice_ticks(-1.3e6, 2.2e6, 7);
        assert_eq!((t.lo, t.hi, t.step), (-2e6, 3e6, 1e6));
        assert_eq!(t.label(2e6), "2e6");
        assert_eq!(t.label(-1e6), "-1e6");
        let t = nice_ticks(-9.1e7, 9.3e7, 7);
        assert_eq!(t.step, 5e7);
        assert_eq!(t.label(5e7), "50e6");
        assert_eq!(t.label(-1e8), "-100e6");
        assert_eq!(nice_ticks(0.0, 4.2e-4, 7).label(1e-4), "100e-6");
        let t = nice_ticks(0.0, 1.0, 7);
        assert_eq!(t.step, 0.2);
        let labels: Vec<String> = t.values.iter().map(|&v| t.label(v)).collect();
        assert_eq!(labels, ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let t = nice_ticks(12.0, 13.0, 5);
        assert_eq!((t.lo, t.hi, t.step), (12.0, 13.0, 0.5));
        // A single value gets a range around it; nonsense gets the unit range.
        let t = nice_ticks(5.0, 5.0, 7);
        assert!(t.lo < 5.0 && t.hi > 5.0);
        assert_eq!(nice_ticks(f64::NAN, 1.0, 7).values.first(), Some(&0.0));
        for (lo, hi) in [(0.0, 1e-7), (3.0, 1e9), (-7.0, -6.9), (0.001, 0.0011)] {
            let t = nice_ticks(lo, hi, MAX_TICKS);
            assert!(t.values.len() <= MAX_TICKS && t.values.len() >= 2, "{lo}..{hi}: {t:?}");
            assert!(t.lo <= lo && t.hi >= hi);
        }
    }

    #[test]
    fn a_point_maps_to_its_pixel() {
        let chart = Chart::new("t", "x (s)", "y (N)").size(600.0, 400.0).line("a", vec![(0.0, 0.0), (10.0, 100.0)]);
        let f = chart.frame();
        assert_eq!(f.y_ticks.lo, 0.0);
        assert_eq!(f.y_ticks.hi, 100.0);
        assert_eq!(f.x_range, (0.0, 10.0));
        assert_eq!(f.y_px(0.0), f.top_px + f.height_px);
        assert_eq!(f.y_px(100.0), f.top_px);
        assert!((f.y_px(25.0) - (f.top_px + 0.75 * f.height_px)).abs() < 1e-9);
        assert!((f.x_px(5.0) - (f.left_px + 0.5 * f.width_px)).abs() < 1e-9);
        // The polyline passes through those pixels.
        let svg = chart.to_svg();
        let end = format!("{},{}", px(f.x_px(10.0)), px(f.y_px(100.0)));
        assert!(svg.contains(&format!("{},{} {end}", px(f.x_px(0.0)), px(f.y_px(0.0)))), "{svg}");
    }

    #[test]
    fn interval_chart_on_categories_is_well_formed_and_escaped() {
        let months: Vec<String> = ["Jan", "Feb", "Mar"].iter().map(|m| m.to_string()).collect();
        let points = vec![
            Interval { x: 0.0, y: 0.9, lo: 0.8, hi: 0.95 },
            Interval { x: 1.0, y: 0.5, lo: 0.3, hi: 0.7 },
            Interval { x: 2.0, y: f64::NAN, lo: 0.0, hi: 1.0 },
        ];
        let chart = Chart::new("P(launch) <by month> & \"site\"", "month", "fraction within allowables")
            .categories(&months)
            .intervals("estimate & 90 % interval", points)
            .note(0.0, "n = 31")
            .note(1.0, "n < 5")
            .y_include(0.0, 1.0);
        let svg = chart.to_svg();
        well_formed(&svg).unwrap();
        assert!(svg.starts_with("<svg ") && svg.ends_with("</svg>"));
        assert!(svg.contains("P(launch) &lt;by month&gt; &amp; &quot;site&quot;"));
        assert!(svg.contains(">n &lt; 5<") && svg.contains(">Feb<"));
        // Two finite points drawn, the NaN one left out.
        assert_eq!(svg.matches("<circle").count(), 2 + 1);
        let f = chart.frame();
        assert_eq!((f.y_ticks.lo, f.y_ticks.hi), (0.0, 1.0));
        assert_eq!(f.x_px(1.0), f.left_px + 0.5 * f.width_px);
        let marker = format!(r#"cx="{}" cy="{}""#, px(f.x_px(1.0)), px(f.y_px(0.5)));
        assert!(svg.contains(&marker), "{marker} not in {svg}");
    }

    #[test]
    fn lines_bands_and_gaps() {
        let chart = Chart::new("Envelope", "flight time (s)", "M (N·m)")
            .band("P1–P99", vec![(0.0, -1.0, 1.0), (1.0, -2.0, 2.0), (2.0, f64::NAN, 1.0), (3.0, -1.0, 1.0)])
            .line("P50", vec![(0.0, 0.0), (1.0, 0.1), (2.0, f64::INFINITY), (3.0, 0.0), (4.0, 0.2)]);
        let svg = chart.to_svg();
        well_formed(&svg).unwrap();
        // A gap splits the band and the line in two pieces each.
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains(">flight time (s)<") && svg.contains(">P1–P99<"));
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        // An empty chart still draws its axes.
        well_formed(&Chart::new("empty", "x", "y").to_svg()).unwrap();
    }
}
