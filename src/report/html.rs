//! The report page, top to bottom:
//!
//! 1. A heading with what the run was: winds, seed, confidence, engine, config hash.
//! 2. **Design loads**: per quantity measured at stations, a chart of the highest
//!    percentile and its confidence bound against station (the classic load-versus-station
//!    picture, every station in one chart), then the table of every design-load row with every
//!    percentile and its bound, and with allowables the winds exceeding and the smallest
//!    margin of each output.
//! 3. **Exceedance** (with allowables): `exceedance.parquet` as a table.
//! 4. **Envelopes**: per envelope output drawn, the range over the winds, the highest and
//!    lowest percentile of the window maxima and minima against flight time. Every
//!    vehicle-level output is drawn; of a quantity measured at stations, only the `stations`
//!    most loaded (smallest margin first when the run had allowables, else the largest
//!    design load at the highest percentile), in that order. A large model (W2: 150 station
//!    outputs × 281 windows) would otherwise give a page of several megabytes that no one
//!    reads through; the design-load chart already shows every station, and
//!    `envelopes.parquet` holds the rest.
//! 5. **Provenance**: every `windload.*` key of the design loads, the config text in a
//!    `<pre>`. The short keys are also `<meta name="windload.KEY">` in the head, for tools.
//!
//! The page is XHTML-compatible (void elements self-closed, all text escaped by
//! [`escape`]), has no script, and refers to no other file or address.

use std::collections::HashMap;
use std::fmt::Write as _;

use super::{DesignRow, EnvelopeRow, ExceedanceRow, RunOutputs};
use crate::check::load::Output;
use crate::plot::{Chart, escape};
use crate::schema::{ANY_ALLOWABLE, Extreme, percentile_name};

/// The page and what it holds.
pub(super) struct Page {
    pub(super) html: String,
    pub(super) charts: usize,
    pub(super) envelopes_drawn: usize,
    pub(super) envelope_outputs: usize,
}

/// Provenance values longer than this are folded into a `<details>`, and left out of the
/// head's `<meta>` tags (the propagator's and the accuracy check's JSON, the config).
const LONG_VALUE_CHARS: usize = 160;

const STYLE: &str = "body{font-family:sans-serif;color:#222;margin:1.5em auto;max-width:1400px;padding:0 1em}\
h1{font-size:1.5em}h2{margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;font-size:13px;margin:.5em 0}\
th,td{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top}\
th{background:#eee}tbody tr:nth-child(even){background:#f6f6f6}\
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}\
td.exceeds{color:#b00000;font-weight:bold}\
.charts{display:flex;flex-wrap:wrap;gap:12px}figure{margin:0}svg{max-width:100%;height:auto}\
pre{background:#f6f6f6;padding:.6em;overflow:auto;font-size:12px}\
nav a{margin-right:1em}.note{color:#555;font-size:.92em}";

/// The report of `run`, drawing at most `stations` envelope outputs per station quantity.
pub(super) fn page(run: &RunOutputs, stations: usize) -> Page {
    let top = top_percentile(&run.percentiles);
    let margins: HashMap<&Output, &ExceedanceRow> =
        run.exceedance.iter().flatten().map(|row| (&row.output, row)).collect();
    let mut charts = 0;
    let mut body = String::new();
    heading(&mut body, run);

    let _ = write!(
        body,
        "<section id=\"design-loads\"><h2>Design loads</h2><p class=\"note\">Per output and extreme, the \
         percentiles of the winds' peaks over the flight (for <code>min</code> rows the mirrored lower tail: \
         P99 is the value 1 % of the minima go below), each with its one-sided {} confidence bound from order \
         statistics (upper for maxima, lower for minima); where the run had too few winds for a bound, the \
         winds it needs.{}</p>",
        percent(run.confidence),
        if run.exceedance.is_some() {
            " With allowables: the winds whose margin is negative and the smallest margin (allowable / |peak| \
             − 1) of each output, over both extremes."
        } else {
            ""
        }
    );
    body.push_str("<div class=\"charts\">");
    for chart in station_charts(run, top) {
        body.push_str(&figure(&chart));
        charts += 1;
    }
    body.push_str("</div>");
    design_table(&mut body, run, &margins);
    body.push_str("</section>");

    if let Some(rows) = &run.exceedance {
        exceedance_table(&mut body, run, rows);
    }

    let outputs = envelope_outputs(&run.envelopes);
    let chosen = choose_envelopes(run, &outputs, stations, top, &margins);
    let _ = write!(
        body,
        "<section id=\"envelopes\"><h2>Envelopes</h2><p class=\"note\">{} of the run's {} envelope outputs: every \
         vehicle-level output and, per quantity at stations, the {stations} most loaded ({}), most loaded first. \
         Per time window: the range over the winds (shaded), the {} and {} of the window maxima and of the \
         window minima (mirrored). The rest are in <code>envelopes.parquet</code>.</p>",
        chosen.len(),
        outputs.len(),
        if run.exceedance.is_some() { "smallest margin first" } else { "largest design load first" },
        label(run.percentiles[top]),
        label(run.percentiles[bottom_percentile(&run.percentiles)]),
    );
    // Vehicle-level outputs together, then each quantity at stations under its name.
    let mut group: Option<Option<&String>> = None;
    for output in &chosen {
        let this = output.station().map(|_| &output.quantity);
        if group != Some(this) {
            if group.is_some() {
                body.push_str("</div>");
            }
            let heading = this.map_or("vehicle-level outputs".to_string(), |q| escape(q));
            let _ = write!(body, "<h3>{heading}</h3><div class=\"charts\">");
            group = Some(this);
        }
        body.push_str(&figure(&envelope_chart(run, output)));
        charts += 1;
    }
    if group.is_some() {
        body.push_str("</div>");
    }
    body.push_str("</section>");
    provenance(&mut body, run);

    let mut html = String::from("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>");
    let _ = write!(html, "<title>windload report: {}</title>", escape(&run.dir.display().to_string()));
    let _ = write!(html, "<meta name=\"generator\" content=\"windload {}\"/>", env!("CARGO_PKG_VERSION"));
    for (key, value) in run.provenance.iter().filter(|(_, v)| v.chars().count() <= LONG_VALUE_CHARS) {
        let _ = write!(html, "<meta name=\"windload.{}\" content=\"{}\"/>", escape(key), escape(value));
    }
    let _ = writeln!(html, "<style>{STYLE}</style></head><body>{body}</body></html>");
    Page { html, charts, envelopes_drawn: chosen.len(), envelope_outputs: outputs.len() }
}

fn heading(body: &mut String, run: &RunOutputs) {
    let meta = |key: &str| escape(run.meta(key).unwrap_or("not recorded"));
    let _ = write!(
        body,
        "<h1>Wind loads of {}</h1><p>{} winds, seed {}, percentiles {}, confidence {}; windload {}, config \
         sha256 <code>{}</code>.</p><nav><a href=\"#design-loads\">Design loads</a>{}<a \
         href=\"#envelopes\">Envelopes</a><a href=\"#provenance\">Provenance</a></nav>",
        escape(&run.dir.display().to_string()),
        run.winds,
        meta("seed"),
        run.percentiles.iter().map(|&q| label(q)).collect::<Vec<_>>().join(", "),
        percent(run.confidence),
        meta("engine_version"),
        meta("config_sha256"),
        if run.exceedance.is_some() { "<a href=\"#exceedance\">Exceedance</a>" } else { "" },
    );
}

/// Per quantity at two or more stations: the highest percentile and its bound against
/// station, for the maxima and the minima.
fn station_charts(run: &RunOutputs, top: usize) -> Vec<Chart> {
    let mut charts = Vec::new();
    for quantity in quantities(run.design.iter().map(|d| &d.key.output)) {
        let rows: Vec<&DesignRow> =
            run.design.iter().filter(|d| d.key.output.quantity == *quantity && d.key.output.station().is_some()).collect();
        if rows.len() < 4 {
            continue;
        }
        let name = label(run.percentiles[top]);
        let mut chart = Chart::new(
            &format!("{quantity}: {name} by station"),
            "station (m)",
            &format!("{quantity} ({})", rows[0].key.unit),
        );
        for extreme in Extreme::BOTH {
            let mut of: Vec<&&DesignRow> = rows.iter().filter(|d| d.key.extreme == extreme).collect();
            of.sort_by(|a, b| a.key.output.station().unwrap_or(0.0).total_cmp(&b.key.output.station().unwrap_or(0.0)));
            let at = |d: &DesignRow| d.key.output.station().unwrap_or(f64::NAN);
            let values = of.iter().map(|d| (at(d), d.percentiles[top].value)).collect();
            chart = chart.line(&format!("{} {name}", extreme.name()), values);
            // A run too small for the bound has none to draw, nor to name in the legend.
            if of.iter().any(|d| d.percentiles[top].bound.is_some()) {
                let bounds = of.iter().map(|d| (at(d), d.percentiles[top].bound.unwrap_or(f64::NAN))).collect();
                chart = chart.line(&format!("{} bound ({})", extreme.name(), percent(run.confidence)), bounds);
            }
        }
        charts.push(chart);
    }
    charts
}

fn design_table(body: &mut String, run: &RunOutputs, margins: &HashMap<&Output, &ExceedanceRow>) {
    body.push_str(
        "<table id=\"design-table\"><thead><tr><th>quantity</th><th>station (m)</th><th>unit</th><th>extreme</th><th>winds</th>",
    );
    for &q in &run.percentiles {
        let _ = write!(body, "<th>{0}</th><th>{0} bound</th>", label(q));
    }
    if run.exceedance.is_some() {
        body.push_str("<th>winds exceeding</th><th>smallest margin</th>");
    }
    body.push_str("</tr></thead><tbody>");
    for d in &run.design {
        let _ = write!(
            body,
            "<tr><td>{}</td><td class=\"num\">{}</td><td>{}</td><td>{}</td><td class=\"num\">{}</td>",
            escape(&d.key.output.quantity),
            d.key.output.station().map_or("–".to_string(), |s| s.to_string()),
            escape(&d.key.unit),
            d.key.extreme.name(),
            d.n_winds
        );
        for p in &d.percentiles {
            let bound = p.bound.map_or(format!("needs {} winds", p.bound_min_n), num);
            let _ = write!(body, "<td class=\"num\">{}</td><td class=\"num\">{bound}</td>", num(p.value));
        }
        if run.exceedance.is_some() {
            match margins.get(&d.key.output) {
                Some(e) => {
                    let _ = write!(
                        body,
                        "<td class=\"num{0}\">{1} of {2}</td><td class=\"num{0}\">{3}</td>",
                        if e.exceeding > 0 { " exceeds" } else { "" },
                        e.exceeding,
                        e.n_winds,
                        num(e.min_margin)
                    );
                }
                None => body.push_str("<td>–</td><td>–</td>"),
            }
        }
        body.push_str("</tr>");
    }
    body.push_str("</tbody></table>");
}

fn exceedance_table(body: &mut String, run: &RunOutputs, rows: &[ExceedanceRow]) {
    let _ = write!(
        body,
        "<section id=\"exceedance\"><h2>Exceedance</h2><p class=\"note\">Per output with an allowable, and \
         overall (winds that exceed at least one allowable): the fraction of the winds whose margin is negative, \
         its two-sided Clopper–Pearson interval and one-sided upper bound at {}.</p><table \
         id=\"exceedance-table\"><thead><tr><th>quantity</th><th>station (m)</th><th>unit</th><th>winds</th><th>exceeding</th>\
         <th>fraction</th><th>interval</th><th>upper bound</th><th>smallest margin</th></tr></thead><tbody>",
        percent(run.confidence)
    );
    for e in rows {
        let name = if e.output.quantity == ANY_ALLOWABLE { "<b>any allowable</b>".to_string() } else { escape(&e.output.quantity) };
        let _ = write!(
            body,
            "<tr><td>{name}</td><td class=\"num\">{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num{}\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">[{}, {}]</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
            e.output.station().map_or("–".to_string(), |s| s.to_string()),
            escape(&e.unit),
            e.n_winds,
            if e.exceeding > 0 { " exceeds" } else { "" },
            e.exceeding,
            num(e.fraction),
            num(e.interval.0),
            num(e.interval.1),
            num(e.upper_bound),
            num(e.min_margin)
        );
    }
    body.push_str("</tbody></table></section>");
}

/// The envelope outputs of the run, in the order of its rows.
fn envelope_outputs(rows: &[EnvelopeRow]) -> Vec<Output> {
    let mut outputs: Vec<Output> = Vec::new();
    for row in rows {
        if outputs.last() != Some(&row.key.output) && !outputs.contains(&row.key.output) {
            outputs.push(row.key.output.clone());
        }
    }
    outputs
}

/// The envelope outputs drawn (see the module docs): the vehicle-level ones, then per
/// quantity at stations the most loaded, in the run's order of quantities.
fn choose_envelopes(
    run: &RunOutputs,
    outputs: &[Output],
    stations: usize,
    top: usize,
    margins: &HashMap<&Output, &ExceedanceRow>,
) -> Vec<Output> {
    let load = |o: &Output| {
        run.design.iter().filter(|d| &d.key.output == o).map(|d| d.percentiles[top].value.abs()).fold(0.0, f64::max)
    };
    let margin = |o: &Output| margins.get(o).map_or(f64::INFINITY, |e| e.min_margin);
    let mut chosen: Vec<Output> = outputs.iter().filter(|o| o.station().is_none()).cloned().collect();
    for quantity in quantities(outputs.iter().filter(|o| o.station().is_some())) {
        let mut of: Vec<&Output> = outputs.iter().filter(|o| o.quantity == *quantity && o.station().is_some()).collect();
        of.sort_by(|a, b| margin(a).total_cmp(&margin(b)).then(load(b).total_cmp(&load(a))));
        chosen.extend(of.into_iter().take(stations).cloned());
    }
    chosen
}

/// One envelope output against flight time (the middle of each window).
fn envelope_chart(run: &RunOutputs, output: &Output) -> Chart {
    let (top, bottom) = (top_percentile(&run.percentiles), bottom_percentile(&run.percentiles));
    let rows = |extreme: Extreme| {
        let mut rows: Vec<&EnvelopeRow> =
            run.envelopes.iter().filter(|r| &r.key.output == output && r.key.extreme == extreme).collect();
        rows.sort_by(|a, b| mid(a).total_cmp(&mid(b)));
        rows
    };
    let (maxima, minima) = (rows(Extreme::Max), rows(Extreme::Min));
    let unit = maxima.first().or(minima.first()).map_or("", |r| r.key.unit.as_str());
    let mut chart = Chart::new(&output.describe(), "flight time (s)", &format!("{} ({unit})", output.quantity));
    let range = maxima.iter().zip(&minima).map(|(hi, lo)| (mid(hi), lo.min, hi.max)).collect();
    chart = chart.band("range over the winds", range);
    let mut levels = vec![top];
    if bottom != top {
        levels.push(bottom);
    }
    for (extreme, rows) in [(Extreme::Max, &maxima), (Extreme::Min, &minima)] {
        for &k in &levels {
            let points = rows.iter().map(|r| (mid(r), r.percentiles[k])).collect();
            chart = chart.line(&format!("{} {}", extreme.name(), label(run.percentiles[k])), points);
        }
    }
    chart
}

fn provenance(body: &mut String, run: &RunOutputs) {
    body.push_str(
        "<section id=\"provenance\"><h2>Provenance</h2><p class=\"note\">The <code>windload.*</code> keys of \
         <code>design_loads.parquet</code>, which every output file of the run carries.</p><table \
         id=\"provenance-table\"><tbody>",
    );
    for (key, value) in run.provenance.iter().filter(|(k, _)| k != "config_toml") {
        let shown = if value.chars().count() > LONG_VALUE_CHARS {
            format!("<details><summary>{} characters</summary><pre>{}</pre></details>", value.chars().count(), escape(value))
        } else {
            format!("<code>{}</code>", escape(value))
        };
        let _ = write!(body, "<tr><th>{}</th><td>{shown}</td></tr>", escape(key));
    }
    body.push_str("</tbody></table><h3>Config</h3>");
    let _ = write!(body, "<pre id=\"config\">{}</pre></section>", escape(run.meta("config_toml").unwrap_or("not recorded")));
}

/// A chart as a `<figure>`.
fn figure(chart: &Chart) -> String {
    format!("<figure>{}</figure>", chart.to_svg())
}

/// The quantities of `outputs`, each once, in order of first appearance.
fn quantities<'a>(outputs: impl Iterator<Item = &'a Output>) -> Vec<&'a String> {
    let mut seen: Vec<&String> = Vec::new();
    for o in outputs {
        if !seen.contains(&&o.quantity) {
            seen.push(&o.quantity);
        }
    }
    seen
}

/// Index of the highest percentile (the design level).
fn top_percentile(percentiles: &[f64]) -> usize {
    (0..percentiles.len()).max_by(|&a, &b| percentiles[a].total_cmp(&percentiles[b])).unwrap_or(0)
}

/// Index of the lowest percentile.
fn bottom_percentile(percentiles: &[f64]) -> usize {
    (0..percentiles.len()).min_by(|&a, &b| percentiles[a].total_cmp(&percentiles[b])).unwrap_or(0)
}

/// The middle of an envelope row's window, s.
fn mid(row: &EnvelopeRow) -> f64 {
    row.key.window.map_or(f64::NAN, |(start_s, end_s)| 0.5 * (start_s + end_s))
}

/// A percentile as people write it: 0.99865 → `P99.865`.
fn label(q: f64) -> String {
    format!("P{}", percentile_name(q)[1..].replace('_', "."))
}

/// A fraction as a percentage: 0.9 → `90 %`.
fn percent(fraction: f64) -> String {
    let text = format!("{:.4}", fraction * 100.0);
    format!("{} %", text.trim_end_matches('0').trim_end_matches('.'))
}

/// A value with four significant digits, in exponent form when very large or small.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() { "n/a".to_string() } else if v > 0.0 { "∞".to_string() } else { "−∞".to_string() };
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let magnitude = v.abs().log10().floor() as i32;
    if (-3..5).contains(&magnitude) {
        format!("{:.*}", (3 - magnitude).max(0) as usize, v)
    } else {
        format!("{v:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::super::{Percentile, RunOutputs};
    use super::*;
    use crate::check::load::RowKey;
    use crate::plot::tests::well_formed;

    fn key(quantity: &str, station: Option<f64>, extreme: Extreme, window: Option<(f64, f64)>) -> RowKey {
        RowKey { output: Output::new(quantity, station), unit: "N*m".to_string(), extreme, window }
    }

    /// A run of two station outputs of `bending_moment` (60 m loaded most, 20 m with the
    /// smaller margin), one vehicle-level output with markup in its name, two windows.
    fn run(with_allowables: bool) -> RunOutputs {
        let outputs = [("q<&>\"alpha\"", None, 5.0), ("bending_moment", Some(20.0), 1e6), ("bending_moment", Some(60.0), 3e6)];
        let mut design = Vec::new();
        let mut envelopes = Vec::new();
        for &(quantity, station, load) in &outputs {
            for extreme in Extreme::BOTH {
                let sign = if extreme == Extreme::Max { 1.0 } else { -1.0 };
                let percentiles = vec![
                    Percentile { value: sign * 0.5 * load, bound: Some(sign * 0.6 * load), bound_min_n: 4 },
                    Percentile { value: sign * load, bound: None, bound_min_n: 1705 },
                ];
                design.push(DesignRow { key: key(quantity, station, extreme, None), n_winds: 1000, percentiles });
                for (w, scale) in [(0.0, 0.5), (1.0, 1.0)] {
                    envelopes.push(EnvelopeRow {
                        key: key(quantity, station, extreme, Some((w, w + 1.0))),
                        min: -1.2 * load * scale,
                        max: 1.2 * load * scale,
                        percentiles: vec![sign * 0.4 * load * scale, sign * load * scale],
                    });
                }
            }
        }
        let exceedance = with_allowables.then(|| {
            let row = |output: Output, exceeding: u64, min_margin: f64| ExceedanceRow {
                output,
                unit: "N*m".to_string(),
                n_winds: 1000,
                exceeding,
                fraction: exceeding as f64 / 1000.0,
                interval: (0.0, 0.003),
                upper_bound: 0.0023,
                min_margin,
            };
            vec![
                row(Output::new("bending_moment", Some(20.0)), 2, -0.05),
                row(Output::new("bending_moment", Some(60.0)), 0, 0.4),
                row(Output::new(ANY_ALLOWABLE, None), 2, -0.05),
            ]
        });
        RunOutputs {
            dir: PathBuf::from("out/a&b"),
            provenance: vec![
                ("config_sha256".to_string(), "abc123".to_string()),
                ("config_toml".to_string(), "[run]\nnote = \"<b> & </b>\"\n".to_string()),
                ("engine_version".to_string(), "9.9.9".to_string()),
                ("propagator".to_string(), "x".repeat(LONG_VALUE_CHARS + 1)),
                ("seed".to_string(), "42".to_string()),
            ],
            percentiles: vec![0.5, 0.99865],
            confidence: 0.9,
            winds: 1000,
            design,
            envelopes,
            exceedance,
        }
    }

    #[test]
    fn page_is_well_formed_escaped_and_self_contained() {
        for allowables in [false, true] {
            let page = page(&run(allowables), 8);
            let html = &page.html;
            well_formed(html).unwrap_or_else(|e| panic!("{e}"));
            assert!(html.starts_with("<!DOCTYPE html>"));
            // Markup in names, paths and the config is shown, not interpreted.
            assert!(html.contains("q&lt;&amp;&gt;&quot;alpha&quot;") && !html.contains("q<&>"));
            assert!(html.contains("out/a&amp;b"));
            assert!(html.contains("note = &quot;&lt;b&gt; &amp; &lt;/b&gt;&quot;"));
            // No script, no other file, no address but the SVG namespace's name.
            assert!(!html.contains("<script") && !html.contains("src=") && !html.contains("<link") && !html.contains("url("));
            assert_eq!(html.matches("http").count(), html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count());
            for section in ["design-loads", "envelopes", "provenance"] {
                assert!(html.contains(&format!("<section id=\"{section}\">")), "{section}");
            }
            assert_eq!(html.contains("<section id=\"exceedance\">"), allowables);
            // Six design rows, every station in the table; a bound the run could not give
            // says what it needs.
            let table = &html[html.find("id=\"design-table\"").unwrap()..];
            let table = &table[..table.find("</table>").unwrap()];
            assert_eq!(table.matches("<tr>").count(), 1 + 6);
            assert_eq!(table.matches("<td class=\"num\">20</td>").count(), 2);
            assert_eq!(table.matches("<td class=\"num\">60</td>").count(), 2);
            assert!(table.contains("needs 1705 winds"));
            // The station chart and three envelope charts.
            assert_eq!((page.charts, page.envelopes_drawn, page.envelope_outputs), (4, 3, 3));
            assert_eq!(html.matches("<svg ").count(), 4);
            // The fixture has no bound at the highest percentile: none drawn or named.
            assert!(html.contains(">max P99.865<") && !html.contains("bound (90 %)"));
            // Provenance in the head; the long value folded, not in the head.
            assert!(html.contains("<meta name=\"windload.seed\" content=\"42\"/>"));
            assert!(!html.contains("<meta name=\"windload.propagator\""));
            assert!(html.contains(&format!("<summary>{} characters</summary>", LONG_VALUE_CHARS + 1)));
        }
    }

    #[test]
    fn envelopes_drawn_are_the_most_loaded_or_least_margin() {
        let order = |page: &str| -> Vec<usize> {
            ["bending_moment at 20 m", "bending_moment at 60 m"].iter().map(|t| page.find(&format!("<title>{t}</title>")).unwrap()).collect()
        };
        // Without allowables the larger load (60 m) first; with them the smaller margin (20 m).
        let plain = order(&page(&run(false), 8).html);
        assert!(plain[1] < plain[0]);
        let with = order(&page(&run(true), 8).html);
        assert!(with[0] < with[1]);
        // One station per quantity: the vehicle-level output and 60 m.
        let one = page(&run(false), 1);
        assert_eq!((one.envelopes_drawn, one.envelope_outputs), (2, 3));
        assert!(!one.html.contains("<title>bending_moment at 20 m</title>"));
        // The winds exceeding are marked in the tables.
        let with = page(&run(true), 8).html;
        assert!(with.contains("<td class=\"num exceeds\">2 of 1000</td>"));
        assert!(with.contains("<b>any allowable</b>"));
    }

    #[test]
    fn numbers_and_labels() {
        assert_eq!(num(4.6673e6), "4.667e6");
        assert_eq!(num(-0.001892), "-0.001892");
        assert_eq!(num(221.4), "221.4");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::INFINITY), "∞");
        assert_eq!(label(0.99865), "P99.865");
        assert_eq!(label(0.5), "P50");
        assert_eq!(percent(0.9), "90 %");
        assert_eq!(percent(0.99865), "99.865 %");
    }
}
