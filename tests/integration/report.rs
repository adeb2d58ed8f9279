//! `windload report`: the page of a real run with allowables holds every station, the
//! exceedance and the provenance, refers to nothing outside itself, and renders in a
//! headless Chromium (its DOM has the charts and the rows; its screenshot is not blank);
//! bad run directories are refused.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{edited_default_config, expect_refused, f64_column, read_parquet, run_ok, s, str_column};
use windload::plot::escape;

const WINDS: &str = "600";

/// The default config with moment allowables that the most loaded stations exceed in some
/// winds, and a limit on q_alpha.
fn config_with_allowables(dir: &Path) -> PathBuf {
    let allowables = "flight_azimuth_deg = 72.0\n\n[vehicle.allowables]\nmoment_rows = [{ station_m = 5.0, M_allow_Nm = 5.0e7 }, \
                      { station_m = 106.0, M_allow_Nm = 5.0e7 }]\nlimits = [{ quantity = \"q_alpha\", unit = \"Pa*rad\", max_abs = 7000.0 }]\n";
    edited_default_config(dir, "with.toml", &[("flight_azimuth_deg = 72.0", allowables)])
}

/// A run of `config` into `dir/name`.
fn run(config: &Path, dir: &Path, name: &str, seed: &str) -> PathBuf {
    let out = dir.join(name);
    run_ok(&["run", s(config), "--out", s(&out), "--winds", WINDS, "--seed", seed]);
    out
}

/// A headless Chromium, if one is installed (`scripts/browser.sh` installs it; the
/// project's test command runs that first, so there it is never missing).
fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("chromium")).find(|p| p.is_file())
}

/// Run Chromium headless on `page` with `mode` (`--dump-dom` or `--screenshot=FILE`), in a
/// profile of its own, with nothing that would reach the network, and killed after 120 s
/// (`timeout`) rather than hang the tests.
fn headless(browser: &Path, page: &Path, mode: &str) -> String {
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new("timeout")
        .arg("120")
        .arg(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1400,2000",
            &format!("--user-data-dir={}", profile.path().display()),
            mode,
            &format!("file://{}", page.display()),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "chromium {mode}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The pixels of an 8-bit RGB or RGBA PNG (what Chromium writes), as rows of RGBA.
fn png_pixels(bytes: &[u8]) -> (usize, usize, Vec<[u8; 4]>) {
    use std::io::Read as _;
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let (mut at, mut idat) = (8, Vec::new());
    let (mut width, mut height, mut channels) = (0, 0, 0);
    while at + 8 <= bytes.len() {
        let len = u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        let (kind, data) = (&bytes[at + 4..at + 8], &bytes[at + 8..at + 8 + len]);
        match kind {
            b"IHDR" => {
                width = u32::from_be_bytes(data[0..4].try_into().unwrap()) as usize;
                height = u32::from_be_bytes(data[4..8].try_into().unwrap()) as usize;
                assert_eq!(data[8], 8, "bit depth");
                assert_eq!(data[12], 0, "interlaced");
                channels = match data[9] {
                    2 => 3,
                    6 => 4,
                    other => panic!("PNG colour type {other}"),
                };
            }
            b"IDAT" => idat.extend_from_slice(data),
            _ => {}
        }
        at += 12 + len;
    }
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(&idat[..]).read_to_end(&mut raw).unwrap();
    let stride = width * channels;
    let mut image = vec![0u8; height * stride];
    for y in 0..height {
        let (filter, line) = (raw[y * (stride + 1)], &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)]);
        for x in 0..stride {
            let a = if x >= channels { image[y * stride + x - channels] as i32 } else { 0 };
            let b = if y > 0 { image[(y - 1) * stride + x] as i32 } else { 0 };
            let c = if x >= channels && y > 0 { image[(y - 1) * stride + x - channels] as i32 } else { 0 };
            let predictor = match filter {
                0 => 0,
                1 => a,
                2 => b,
                3 => (a + b) / 2,
                4 => {
                    let p = a + b - c;
                    let (pa, pb, pc) = ((p - a).abs(), (p - b).abs(), (p - c).abs());
                    if pa <= pb && pa <= pc { a } else if pb <= pc { b } else { c }
                }
                other => panic!("PNG filter {other}"),
            };
            image[y * stride + x] = (line[x] as i32 + predictor) as u8;
        }
    }
    let pixels = image.chunks_exact(channels).map(|p| [p[0], p[1], p[2], if channels == 4 { p[3] } else { 255 }]).collect();
    (width, height, pixels)
}

#[test]
fn report_of_a_run_with_allowables_shows_every_station_and_renders() {
    let dir = tempfile::tempdir().unwrap();
    let out = run(&config_with_allowables(dir.path()), dir.path(), "run", "7");
    let page = dir.path().join("report.html");
    let stdout = run_ok(&["report", s(&out), "--out", s(&page)]);
    assert!(stdout.contains("38 design-load rows") && stdout.contains("envelopes of 11 of 15 outputs"), "{stdout}");
    let html = std::fs::read_to_string(&page).unwrap();

    // Self-contained: no script, no other file, no address but the SVG namespace's name.
    for banned in ["<script", "src=", "<link", "url(", "@import", "<img", "<iframe"] {
        assert!(!html.contains(banned), "{banned} in the page");
    }
    assert_eq!(html.matches("http").count(), html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count());
    for section in ["design-loads", "exceedance", "envelopes", "provenance"] {
        assert!(html.contains(&format!("<section id=\"{section}\">")), "{section}");
    }

    // Every design-load row, every station of the run, in the table.
    let (schema, design) = read_parquet(&out.join("design_loads.parquet"));
    let table = &html[html.find("id=\"design-table\"").unwrap()..];
    let table = &table[..table.find("</table>").unwrap()];
    assert_eq!(table.matches("<tr>").count(), 1 + design.num_rows());
    let stations: std::collections::BTreeSet<u64> =
        f64_column(&design, "station_m").into_iter().flatten().map(f64::to_bits).collect();
    assert_eq!(stations.len(), 12);
    for station in stations.iter().map(|&b| f64::from_bits(b)) {
        assert_eq!(table.matches(&format!("<td class=\"num\">{station}</td>")).count(), 2, "station {station}");
    }
    for quantity in str_column(&design, "quantity") {
        assert!(table.contains(&format!("<td>{quantity}</td>")));
    }
    // Some winds exceed the moment allowable: marked, and in the exceedance table.
    assert!(table.contains("<td class=\"num exceeds\">"));
    let (_, exceedance) = read_parquet(&out.join("exceedance.parquet"));
    let ex_table = &html[html.find("id=\"exceedance-table\"").unwrap()..];
    let ex_table = &ex_table[..ex_table.find("</table>").unwrap()];
    assert_eq!(ex_table.matches("<tr>").count(), 1 + exceedance.num_rows());

    // Provenance: the run's, in the head and the page; the config text verbatim (escaped).
    let meta = schema.metadata();
    for key in ["config_sha256", "seed", "winds", "engine_version"] {
        let tag = format!("<meta name=\"windload.{key}\" content=\"{}\"/>", meta[&format!("windload.{key}")]);
        assert!(html.contains(&tag), "{tag}");
    }
    assert!(html.contains(&format!("<pre id=\"config\">{}</pre>", escape(&meta["windload.config_toml"]))));

    let Some(browser) = chromium() else {
        println!("report: chromium is not installed (scripts/browser.sh installs it): the page was not rendered");
        return;
    };
    // The browser's DOM after parsing: the charts are SVG elements, the tables their rows.
    let dom = headless(&browser, &page, "--dump-dom");
    assert_eq!(dom.matches("<svg").count(), 12);
    assert_eq!(dom.matches("<polyline").count(), html.matches("<polyline").count());
    let dom_table = &dom[dom.find("id=\"design-table\"").unwrap()..];
    assert_eq!(dom_table[..dom_table.find("</table>").unwrap()].matches("<tr>").count(), 1 + design.num_rows());
    assert!(dom.contains("bending_moment at 60 m"));
    // The screenshot: the page drawn, not a blank window.
    let shot = dir.path().join("report.png");
    headless(&browser, &page, &format!("--screenshot={}", shot.display()));
    let (width, height, pixels) = png_pixels(&std::fs::read(&shot).unwrap());
    assert_eq!((width, height), (1400, 2000));
    let white = pixels.iter().filter(|p| p[..3] == [255, 255, 255]).count();
    let colours: std::collections::HashSet<[u8; 4]> = pixels.iter().copied().collect();
    let inked = 1.0 - white as f64 / pixels.len() as f64;
    assert!(inked > 0.05 && colours.len() > 50, "a blank page? {inked:.3} of it inked, {} colours", colours.len());
}

#[test]
fn bad_run_directories_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("report.html");
    let missing = dir.path().join("missing");
    expect_refused(&["report", s(&missing), "--out", s(&page)], &[&page], &["missing", "no such run directory"]);
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    expect_refused(&["report", s(&empty), "--out", s(&page)], &[&page], &["design_loads.parquet"]);
    expect_refused(&["report", s(dir.path()), "--out", s(&empty)], &[], &["is a directory"]);

    // Files of two runs mixed in one directory.
    let config = edited_default_config(dir.path(), "plain.toml", &[]);
    let (a, b) = (run(&config, dir.path(), "a", "1"), run(&config, dir.path(), "b", "2"));
    std::fs::copy(b.join("envelopes.parquet"), a.join("envelopes.parquet")).unwrap();
    expect_refused(&["report", s(&a), "--out", s(&page)], &[&page], &["not from one run", "windload.seed", "envelopes.parquet"]);
    // Not a Parquet file.
    std::fs::write(b.join("design_loads.parquet"), "quantity,station_m\n").unwrap();
    expect_refused(&["report", s(&b), "--out", s(&page)], &[&page], &["design_loads.parquet", "not a readable Parquet file"]);
}
