//! `cablearm analyze FILE.mcap --plots DIR` on the recording of a real lockstep run: every
//! figure is written as a PNG that decodes to its size with its lines and its text drawn, and as
//! a well-formed SVG holding its title, axis labels and the names of its lines; the extremes the
//! figures name are those of the analysis; no line has more points than the decimation allows;
//! `--json` keeps stdout one object; a cut recording still gives every figure; a DIR that cannot
//! be made is refused on one line.

mod common;

use common::cablearm;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

/// The figures, with their size in px.
const FIGURES: [(&str, (u32, u32)); 5] = [
    ("joint_angles", (1600, 1250)),
    ("cable_changes", (1600, 1250)),
    ("tip_path", (1800, 620)),
    ("tracking_error", (1400, 1000)),
    ("latency", (1400, 1100)),
];

/// A line has at most two points per bucket (the analysis keeps 1024 buckets a series); the
/// tip paths at most one per bucket of 4096 and the last point.
const MAX_LINE_POINTS: usize = 2 * 1024;
const MAX_PATH_POINTS: usize = 4096 + 1;

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-plots-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Records the short mission into `dir/run.mcap`; its path.
fn record(dir: &Path, tag: &str) -> PathBuf {
    common::record_short(dir, &format!("plots-{tag}"))
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A decoded PNG: its size and its RGB pixels, row by row.
struct Image {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Image {
    fn read(path: &Path) -> Image {
        let file = std::fs::File::open(path).unwrap();
        let mut reader = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
        let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut rgb).unwrap();
        assert_eq!(
            (info.color_type, info.bit_depth),
            (png::ColorType::Rgb, png::BitDepth::Eight),
            "{}",
            path.display()
        );
        rgb.truncate(info.buffer_size());
        Image {
            width: info.width,
            height: info.height,
            rgb,
        }
    }

    /// Pixels in rows `rows` for which `f(r, g, b)` holds.
    fn count(&self, rows: std::ops::Range<u32>, f: impl Fn(u8, u8, u8) -> bool) -> usize {
        let stride = self.width as usize * 3;
        self.rgb[rows.start as usize * stride..rows.end as usize * stride]
            .chunks(3)
            .filter(|p| f(p[0], p[1], p[2]))
            .count()
    }
}

/// A parsed SVG: its size and every text it shows.
struct Svg {
    width: u32,
    height: u32,
    texts: Vec<String>,
    /// Points of each `<polyline>`.
    polylines: Vec<usize>,
}

impl Svg {
    fn read(path: &Path) -> Svg {
        let text = std::fs::read_to_string(path).unwrap();
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg", "{}", path.display());
        let size = |a: &str| root.attribute(a).unwrap().parse::<u32>().unwrap();
        let texts = root
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").trim().to_string())
            .collect();
        let polylines = root
            .descendants()
            .filter(|n| n.has_tag_name("polyline"))
            .map(|n| {
                n.attribute("points")
                    .unwrap_or("")
                    .split_whitespace()
                    .count()
            })
            .collect();
        Svg {
            width: size("width"),
            height: size("height"),
            texts,
            polylines,
        }
    }

    /// Whether one of its texts contains `needle`.
    fn shows(&self, needle: &str) -> bool {
        self.texts.iter().any(|t| t.contains(needle))
    }

    fn assert_shows(&self, name: &str, needles: &[&str]) {
        for needle in needles {
            assert!(
                self.shows(needle),
                "{name}.svg does not show {needle:?}; its texts: {:?}",
                self.texts
            );
        }
    }
}

/// Runs `analyze --json FILE --plots DIR`: the report and the files listed on stderr.
fn analyze_with_plots(file: &Path, dir: &Path) -> (Value, Vec<PathBuf>, String) {
    let out = cablearm(&[
        "analyze",
        "--json",
        file.to_str().unwrap(),
        "--plots",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "analyze failed: {}", stderr(&out));
    let report: Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let err = stderr(&out);
    let listed = err
        .lines()
        .filter_map(|l| l.strip_prefix("plot: "))
        .map(PathBuf::from)
        .collect();
    (report, listed, err)
}

/// Every figure as both files, listed in order, the PNG decoding to the figure's size and
/// showing its title's text, the SVG well-formed and of the same size.
fn check_files(dir: &Path, listed: &[PathBuf]) -> Vec<(Image, Svg)> {
    let want: Vec<PathBuf> = FIGURES
        .iter()
        .flat_map(|(n, _)| [dir.join(format!("{n}.png")), dir.join(format!("{n}.svg"))])
        .collect();
    assert_eq!(listed, want.as_slice());
    FIGURES
        .iter()
        .map(|&(name, (w, h))| {
            let png = dir.join(format!("{name}.png"));
            let bytes = std::fs::read(&png).unwrap();
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{name}.png");
            let image = Image::read(&png);
            assert_eq!((image.width, image.height), (w, h), "{name}.png");
            // The title is drawn: dark pixels of text in the headline, on a white ground.
            let dark = image.count(0..40, |r, g, b| r < 90 && g < 90 && b < 90);
            assert!(dark > 300, "{name}.png: {dark} dark pixels in its title");
            let white = image.count(0..h, |r, g, b| (r, g, b) == (255, 255, 255));
            assert!(white > (w * h / 2) as usize, "{name}.png is mostly white");
            let svg = Svg::read(&dir.join(format!("{name}.svg")));
            assert_eq!((svg.width, svg.height), (w, h), "{name}.svg");
            (image, svg)
        })
        .collect()
}

#[test]
fn every_figure_is_written_as_png_and_svg_and_shows_the_run() {
    let top = temp_dir("figures");
    let run = record(&top, "figures");
    let dir = top.join("new").join("plots");
    let (report, listed, err) = analyze_with_plots(&run, &dir);
    assert_eq!(err.lines().count(), 10, "stderr: {err}");
    let figures = check_files(&dir, &listed);
    let [joints, cables, tip, tracking, latency] = &figures[..] else {
        unreachable!()
    };

    // Joint angles: every angle named, the axes labelled, the extremes those of the analysis.
    let j = &joints.1;
    j.assert_shows(
        "joint_angles",
        &[
            "Joint angles Theta1 … Theta20 over mission time",
            "/arm/joint_target",
            "mission time [s]",
            "angle [°]",
            "joint 1",
            "joint 10",
        ],
    );
    for i in 0..20 {
        let greek = if i % 2 == 0 { "α" } else { "ψ" };
        j.assert_shows(
            "joint_angles",
            &[&format!("Theta{} ({greek}{})", i + 1, i / 2 + 1)],
        );
    }
    let r = &report["joint_range_deg"];
    for end in ["min", "max"] {
        let e = &r[end];
        let words = format!(
            "{:.3}° ({}, {:.3} s)",
            e["value"].as_f64().unwrap(),
            e["joint"].as_str().unwrap(),
            e["t_s"].as_f64().unwrap()
        );
        j.assert_shows("joint_angles", &[&words]);
    }

    // Cable changes: every cable named, the extremes those of the analysis.
    let c = &cables.1;
    c.assert_shows(
        "cable_changes",
        &[
            "Cable length changes DeltaL1 … DeltaL30",
            "/arm/cable_command",
            "cable change [mm]",
            "mission time [s]",
        ],
    );
    for i in 1..=30 {
        assert!(
            c.texts.iter().any(|t| t == &format!("DeltaL{i}")),
            "DeltaL{i} is not named"
        );
    }
    let r = &report["cable_range_mm"];
    for end in ["min", "max"] {
        let e = &r[end];
        let words = format!(
            "{:.3} mm ({}, {:.3} s)",
            e["value"].as_f64().unwrap(),
            e["cable"].as_str().unwrap(),
            e["t_s"].as_f64().unwrap()
        );
        c.assert_shows("cable_changes", &[&words]);
    }

    // The tip path: three projections in mm, the tank, planned against reconstructed.
    tip.1.assert_shows(
        "tip_path",
        &[
            "Tip path: planned against reconstructed",
            "top view (x–y)",
            "side view (x–z)",
            "end view (y–z)",
            "x [mm]",
            "y [mm]",
            "z [mm]",
            "planned (joint target)",
            "reconstructed (joint estimate)",
            "near wall",
            "far wall (P)",
            "opening P r 30",
        ],
    );

    // Tracking error and clearance: the figures of the analysis.
    let t = &tracking.1;
    let e = &report["tracking_error_mm"]["max"];
    let cl = &report["min_clearance_mm"];
    t.assert_shows(
        "tracking_error",
        &[
            "Tip tracking error and body clearance over mission time",
            "tip error [mm]",
            "clearance [mm]",
            "mission time [s]",
            "least clearance allowed 5 mm",
            &format!(
                "max {:.3} mm at {:.3} s",
                e["value"].as_f64().unwrap(),
                e["t_s"].as_f64().unwrap()
            ),
            &format!(
                "least {:.3} mm at {:.3} s",
                cl["value"].as_f64().unwrap(),
                cl["t_s"].as_f64().unwrap()
            ),
        ],
    );

    // Latency: one panel per stream, with its count and percentiles as the analysis has them
    // (the same histograms), on labelled log axes.
    let l = &latency.1;
    l.assert_shows("latency", &["samples per bin", "latency (logarithmic"]);
    for s in report["streams"].as_array().unwrap() {
        let topic = s["topic"].as_str().unwrap();
        let lat = &s["latency_us"];
        l.assert_shows(
            "latency",
            &[&format!(
                "{topic}: {} samples · p50 {:.1} µs · p99 {:.1} µs · max {:.1} µs",
                lat["samples"].as_u64().unwrap(),
                lat["p50"].as_f64().unwrap(),
                lat["p99"].as_f64().unwrap(),
                lat["max"].as_f64().unwrap()
            )],
        );
    }

    // Lines are drawn in the PNGs in their colours (blue and orange: the first two of a joint).
    for (name, (image, _)) in ["joint_angles", "cable_changes"]
        .iter()
        .zip([joints, cables])
    {
        let h = image.height;
        let blue = image.count(0..h, |r, g, b| (r, g, b) == (31, 119, 180));
        let orange = image.count(0..h, |r, g, b| (r, g, b) == (230, 115, 0));
        assert!(
            blue > 2000 && orange > 2000,
            "{name}.png: {blue} blue, {orange} orange"
        );
    }

    // Bounded: no line has more points than the decimation keeps, though the run has 2001
    // samples a stream.
    for (name, (_, svg)) in FIGURES.iter().zip(&figures) {
        let most = svg.polylines.iter().copied().max().unwrap_or(0);
        let bound = if name.0 == "tip_path" {
            MAX_PATH_POINTS
        } else {
            MAX_LINE_POINTS
        };
        assert!(most <= bound, "{}.svg: a line of {most} points", name.0);
    }
    // The time plots do draw their lines (a line per angle, per cable).
    let long = |s: &Svg| s.polylines.iter().filter(|&&n| n > 100).count();
    assert!(long(j) >= 20, "{} long lines in joint_angles.svg", long(j));
    assert!(long(c) >= 30, "{} long lines in cable_changes.svg", long(c));
    std::fs::remove_dir_all(&top).unwrap();
}

#[test]
fn the_text_report_lists_the_files_after_it() {
    let top = temp_dir("text");
    let run = record(&top, "text");
    let dir = top.join("plots");
    let out = cablearm(&[
        "analyze",
        run.to_str().unwrap(),
        "--plots",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("in the paper's terms"), "{text}");
    let listed: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("plot: "))
        .collect();
    assert_eq!(listed.len(), 10, "{text}");
    for (line, (name, ext)) in listed
        .iter()
        .zip(FIGURES.iter().flat_map(|(n, _)| [(n, "png"), (n, "svg")]))
    {
        let path = dir.join(format!("{name}.{ext}"));
        assert_eq!(*line, format!("plot: {}", path.display()));
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
    }
    std::fs::remove_dir_all(&top).unwrap();
}

#[test]
fn a_cut_recording_still_gives_every_figure() {
    let dir = temp_dir("cut");
    let bytes = std::fs::read(record(&dir, "cut")).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let plots = dir.join("plots");
    let (report, listed, err) = analyze_with_plots(&cut, &plots);
    assert_eq!(report["complete"], false);
    assert!(
        err.contains("warning: ") && err.contains("incomplete"),
        "{err}"
    );
    let figures = check_files(&plots, &listed);
    // What was read is drawn: the range of the angles read so far.
    let e = &report["joint_range_deg"]["max"];
    figures[0].1.assert_shows(
        "joint_angles",
        &[&format!(
            "{:.3}° ({}, {:.3} s)",
            e["value"].as_f64().unwrap(),
            e["joint"].as_str().unwrap(),
            e["t_s"].as_f64().unwrap()
        )],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_plots_dir_that_cannot_be_made_is_refused_on_one_line() {
    let dir = temp_dir("refused");
    let run = record(&dir, "refused");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let target = file.join("plots");
    let out = cablearm(&[
        "analyze",
        run.to_str().unwrap(),
        "--plots",
        target.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(out.stdout.is_empty(), "{}", stdout(&out));
    let err = stderr(&out);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.starts_with("error: cannot create --plots ")
            && err.contains(&*target.to_string_lossy()),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
