//! The full-screen terminal view: [`render`] draws a [`ViewModel`] into a ratatui [`Frame`] and
//! does nothing else (no I/O, no clock), so a `TestBackend` shows exactly what a user would see.
//!
//! The view model holds bus units (m, rad); the view shows millimetres and degrees.

use std::path::PathBuf;

use bus::{ANGLES, CABLES};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Cell, Padding, Paragraph, Row, Table};
use ratatui::Frame;
use scenario::Scenario;

use crate::stats::{Faults, Latency, ProtectiveStop, Tracking};

/// A bar is highlighted once its value is at least this fraction of its limit.
const NEAR_LIMIT: f64 = 0.9;
/// Rows of the joint and cable panels: one per universal joint.
const BAR_ROWS: usize = 10;
/// Columns of the joint panel (a joint's α and ψ) and of the cable panel (a joint's 3 cables).
const JOINT_COLUMNS: usize = ANGLES / BAR_ROWS;
const CABLE_COLUMNS: usize = CABLES / BAR_ROWS;
/// Width of a bar's value, e.g. `+45.0°` or `-100.0`.
const VALUE_WIDTH: usize = 6;
/// Lines the fault panel grows to before it says how many more there are.
const FAULT_LINES: usize = 8;

const NEAR_STYLE: Style = Style::new().fg(Color::Red).add_modifier(Modifier::BOLD);
const FILL_STYLE: Style = Style::new().fg(Color::Cyan);
const TRACK_STYLE: Style = Style::new().fg(Color::DarkGray);
const HEADER_STYLE: Style = Style::new().add_modifier(Modifier::BOLD);
const WARN_STYLE: Style = Style::new().fg(Color::Yellow);
const OK_STYLE: Style = Style::new().fg(Color::Green);

/// The limits the bars are drawn against, in bus units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Every joint angle within ±this (rad).
    pub joint_rad: f64,
    /// Every cable change within ±this (m).
    pub cable_m: f64,
}

impl Default for Limits {
    /// Those of the default scenario: ±45° and ±60 mm.
    fn default() -> Self {
        Limits::from_scenario(&Scenario::default())
    }
}

impl Limits {
    /// A scenario's limits: its `limits.max_angle_deg` (never beyond the robot's joint limit),
    /// and the tighter of `limits.cable_stroke_mm` and the drives' `stroke_mm`.
    pub fn from_scenario(sc: &Scenario) -> Limits {
        let c = &sc.config;
        Limits {
            joint_rad: c.limits.max_angle_deg.to_radians(),
            cable_m: c.limits.cable_stroke_mm.min(c.drives.stroke_mm) * 1e-3,
        }
    }
}

/// One row of the stream table.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamView {
    /// The topic, e.g. `/arm/joint_estimate`.
    pub topic: String,
    /// Samples received since the monitor attached.
    pub received: u64,
    /// Samples lost (sequence gaps) since the monitor attached.
    pub gaps: u64,
    /// Samples per second over the last window (Hz); `None` before the first window closes.
    pub rate_hz: Option<f64>,
    /// Latency over the last window (µs); `None` if nothing arrived in it.
    pub latency_us: Option<Latency>,
}

/// Everything the view shows, in bus units.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewModel {
    /// The run attached to.
    pub run: String,
    /// Seconds since the monitor attached.
    pub elapsed_s: f64,
    /// The MCAP file being written, if recording.
    pub recording: Option<PathBuf>,
    /// The streams, in pipeline order.
    pub streams: Vec<StreamView>,
    /// Tip error and clearance, latest and worst (m).
    pub tracking: Tracking,
    /// Fault counts by name.
    pub faults: Faults,
    /// The protective stop, once the supervisor reported one.
    pub stop: Option<ProtectiveStop>,
    /// The latest estimated joint angles α1, ψ1, …, α10, ψ10 (rad), if any arrived.
    pub joints: Option<[f64; ANGLES]>,
    /// The latest measured cable changes ΔL1…ΔL30 (m), if any arrived.
    pub cables: Option<[f64; CABLES]>,
    /// What the bars are drawn against.
    pub limits: Limits,
}

/// Draws `vm` over the whole of `frame`: a header (run, elapsed time, recording), the stream
/// table, tracking and faults side by side, the joint and cable bars (a row per universal joint:
/// its α and ψ, its three cables), and the footer.
pub fn render(frame: &mut Frame, vm: &ViewModel) {
    let faults_shown = (vm.faults.status.len() + vm.faults.cable.len())
        .clamp(2 + usize::from(vm.stop.is_some()), FAULT_LINES);
    let [header, streams, middle, bars, _, footer] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(vm.streams.len() as u16 + 3),
        Constraint::Length(faults_shown as u16 + 2),
        Constraint::Length(BAR_ROWS as u16 + 2),
        Constraint::Fill(1),
        Constraint::Length(1),
    ])
    .areas(frame.area());

    frame.render_widget(Paragraph::new(header_line(vm)), header);
    frame.render_widget(stream_table(&vm.streams), streams);

    let [tracking, faults] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(middle);
    frame.render_widget(tracking_panel(&vm.tracking, vm.stop.as_ref()), tracking);
    frame.render_widget(faults_panel(&vm.faults, faults.height), faults);

    let [joints, cables] = Layout::horizontal([
        Constraint::Ratio(JOINT_COLUMNS as u32, (JOINT_COLUMNS + CABLE_COLUMNS) as u32),
        Constraint::Ratio(CABLE_COLUMNS as u32, (JOINT_COLUMNS + CABLE_COLUMNS) as u32),
    ])
    .areas(bars);
    let joint_limit_deg = vm.limits.joint_rad.to_degrees();
    bar_panel(
        frame,
        joints,
        &format!(" Joint angles (°, limit ±{joint_limit_deg:.1}°) "),
        BarSet {
            name: "Theta",
            values: vm.joints.as_ref().map(|q| q.map(f64::to_degrees).to_vec()),
            count: ANGLES,
            limit: joint_limit_deg,
            unit: "°",
            columns: JOINT_COLUMNS,
        },
    );
    let stroke_mm = vm.limits.cable_m * 1e3;
    bar_panel(
        frame,
        cables,
        &format!(" Cable changes (mm, stroke ±{stroke_mm:.1} mm) "),
        BarSet {
            name: "DeltaL",
            values: vm.cables.as_ref().map(|dl| dl.map(|v| v * 1e3).to_vec()),
            count: CABLES,
            limit: stroke_mm,
            unit: "",
            columns: CABLE_COLUMNS,
        },
    );

    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(" q", HEADER_STYLE),
            Span::raw(": quit"),
        ])),
        footer,
    );
}

fn header_line(vm: &ViewModel) -> Line<'static> {
    let recording = vm
        .recording
        .as_ref()
        .map_or("not recording".to_string(), |p| {
            format!("recording {}", p.display())
        });
    Line::from(vec![
        Span::styled(" cablearm monitor", HEADER_STYLE),
        Span::raw(format!(
            "   run {}   elapsed {}   {recording}",
            vm.run,
            elapsed(vm.elapsed_s)
        )),
    ])
}

/// `h:mm:ss.s`, or `m:ss.s` under an hour.
fn elapsed(s: f64) -> String {
    let s = s.max(0.0);
    let tenths = (s * 10.0).floor() as u64;
    let (h, m, t) = (tenths / 36_000, tenths / 600 % 60, tenths % 600);
    let sec = format!("{:02}.{}", t / 10, t % 10);
    match h {
        0 => format!("{m}:{sec}"),
        _ => format!("{h}:{m:02}:{sec}"),
    }
}

fn right(text: String) -> Cell<'static> {
    Cell::from(Line::from(text).right_aligned())
}

fn stream_table(streams: &[StreamView]) -> Table<'static> {
    let header = Row::new(
        [
            "stream", "received", "rate Hz", "gaps", "p50 µs", "p99 µs", "max µs",
        ]
        .into_iter()
        .enumerate()
        .map(|(i, h)| match i {
            0 => Cell::from(h),
            _ => Cell::from(Line::from(h).right_aligned()),
        }),
    )
    .style(HEADER_STYLE);
    let dash = || "–".to_string();
    let rows = streams.iter().map(|s| {
        let latency = |f: fn(&Latency) -> f64| {
            s.latency_us
                .as_ref()
                .map_or_else(dash, |l| format!("{:.1}", f(l)))
        };
        let gaps = right(s.gaps.to_string());
        Row::new([
            Cell::from(s.topic.clone()),
            right(s.received.to_string()),
            right(s.rate_hz.map_or_else(dash, |r| format!("{r:.1}"))),
            if s.gaps > 0 {
                gaps.style(WARN_STYLE)
            } else {
                gaps
            },
            right(latency(|l| l.p50)),
            right(latency(|l| l.p99)),
            right(latency(|l| l.max)),
        ])
    });
    let widths = std::iter::once(Constraint::Length(20)).chain([Constraint::Length(11); 6]);
    Table::new(rows, widths).header(header).block(
        Block::bordered()
            .title(" Streams (latency over the last window) ")
            .padding(Padding::horizontal(1)),
    )
}

fn tracking_panel(t: &Tracking, stop: Option<&ProtectiveStop>) -> Paragraph<'static> {
    let mm = |v: Option<f64>, decimals: usize| {
        v.map_or("–".to_string(), |v| {
            format!("{:.*} mm", decimals, v * 1e3)
        })
    };
    let row = |name: &str, latest: String, worst_name: &str, worst: String| {
        Line::from(vec![
            Span::styled(format!(" {name:<11}"), HEADER_STYLE),
            Span::raw(format!("latest {latest:>12}   {worst_name} {worst:>12}")),
        ])
    };
    let mut lines = vec![
        row(
            "tip error",
            mm(t.tip_error_last_m, 3),
            "max",
            mm(t.tip_error_max_m, 3),
        ),
        row(
            "clearance",
            mm(t.clearance_last_m, 1),
            "min",
            mm(t.clearance_min_m, 1),
        ),
    ];
    if let Some(s) = stop {
        lines.push(Line::from(Span::styled(
            format!(" STOPPED at {:.3} s: {}", s.t_s, s.reason),
            Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
        )));
    }
    Paragraph::new(lines).block(Block::bordered().title(" Tracking "))
}

/// The faults, most frequent first, as many as fit in a panel `height` rows high.
fn faults_panel(f: &Faults, height: u16) -> Paragraph<'static> {
    let mut all: Vec<(String, u64)> = f
        .status
        .iter()
        .map(|(name, n)| (name.clone(), *n))
        .chain(
            f.cable
                .iter()
                .map(|(name, n)| (format!("drives: {name}"), *n)),
        )
        .collect();
    all.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    let room = usize::from(height.saturating_sub(2)).max(1);
    let lines: Vec<Line> = if all.is_empty() {
        vec![Line::styled(" none", OK_STYLE)]
    } else {
        let shown = if all.len() > room {
            room - 1
        } else {
            all.len()
        };
        let mut lines: Vec<Line> = all[..shown]
            .iter()
            .map(|(name, n)| Line::styled(format!(" {name:<30} {n:>9}"), WARN_STYLE))
            .collect();
        if shown < all.len() {
            lines.push(Line::raw(format!(" … and {} more", all.len() - shown)));
        }
        lines
    };
    Paragraph::new(lines).block(Block::bordered().title(format!(" Faults ({}) ", f.total())))
}

/// A panel of bars, in display units.
struct BarSet {
    /// Prefix of each bar's name, numbered from 1.
    name: &'static str,
    /// The values, `None` before any arrived.
    values: Option<Vec<f64>>,
    count: usize,
    /// Each bar spans ±this.
    limit: f64,
    /// Appended to each value.
    unit: &'static str,
    columns: usize,
}

fn bar_panel(frame: &mut Frame, area: Rect, title: &str, set: BarSet) {
    let block = Block::bordered().title(title.to_string());
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let columns = Layout::horizontal(vec![Constraint::Fill(1); set.columns]).split(inner);
    let name_width = format!("{}{}", set.name, set.count).len();
    for (c, column) in columns.iter().enumerate() {
        let lines: Vec<Line> = (0..BAR_ROWS)
            .map(|r| r * set.columns + c)
            .filter(|&i| i < set.count)
            .map(|i| {
                let value = set.values.as_ref().map(|v| v[i]);
                bar_line(
                    &format!("{}{}", set.name, i + 1),
                    name_width,
                    value,
                    set.limit,
                    set.unit,
                    column.width,
                )
            })
            .collect();
        frame.render_widget(Paragraph::new(lines), *column);
    }
}

/// ` name ····│██▌· value ` in `width` columns: the bar grows from its centre mark toward the
/// sign of `value` and is full at ±`limit`. At or beyond [`NEAR_LIMIT`] of the limit (or not a
/// finite number) the whole line is highlighted. `None`: an empty bar and a dash.
fn bar_line(
    name: &str,
    name_width: usize,
    value: Option<f64>,
    limit: f64,
    unit: &str,
    width: u16,
) -> Line<'static> {
    let near = value.is_some_and(|v| !v.is_finite() || v.abs() >= NEAR_LIMIT * limit);
    let (fill_style, text_style) = match near {
        true => (NEAR_STYLE, NEAR_STYLE),
        false => (FILL_STYLE, Style::new()),
    };
    // Room for the bar: the line less the name, the value, and a space on either side of each.
    let bar_width = usize::from(width).saturating_sub(name_width + VALUE_WIDTH + 4);
    // An odd width keeps the centre mark in the middle.
    let half = bar_width.saturating_sub(1) / 2;
    let frac = match value {
        Some(v) if v.is_finite() && limit > 0.0 => (v / limit).clamp(-1.0, 1.0),
        _ => 0.0,
    };
    // In half cells: a bar ends in a half block when it ends half way through a cell.
    let halves = (frac.abs() * (2 * half) as f64).round() as usize;
    let (full, part) = (halves / 2, halves % 2);
    let empty = half - full - part;
    let text = value.map_or("–".to_string(), |v| format!("{v:+.1}{unit}"));

    let mut spans = vec![Span::styled(format!(" {name:<name_width$} "), text_style)];
    if half > 0 {
        let fill = |s: &str, n| Span::styled(s.repeat(n), fill_style);
        let (left, right) = match frac < 0.0 {
            true => (
                vec![
                    Span::styled("·".repeat(empty), TRACK_STYLE),
                    fill("▐", part),
                    fill("█", full),
                ],
                vec![Span::styled("·".repeat(half), TRACK_STYLE)],
            ),
            false => (
                vec![Span::styled("·".repeat(half), TRACK_STYLE)],
                vec![
                    fill("█", full),
                    fill("▌", part),
                    Span::styled("·".repeat(empty), TRACK_STYLE),
                ],
            ),
        };
        spans.extend(left);
        spans.push(Span::styled("│", TRACK_STYLE));
        spans.extend(right);
    }
    spans.push(Span::styled(format!(" {text:>VALUE_WIDTH$}"), text_style));
    Line::from(spans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::backend::TestBackend;
    use ratatui::buffer::Buffer;
    use ratatui::Terminal;
    use std::collections::BTreeMap;

    /// A run two minutes in: every stream with its own counts, nothing near a limit.
    fn model() -> ViewModel {
        let stream = |topic: &str, received, gaps, rate, latency| StreamView {
            topic: topic.into(),
            received,
            gaps,
            rate_hz: rate,
            latency_us: latency,
        };
        let l = |p50, p99, max| Some(Latency { p50, p99, max });
        ViewModel {
            run: "r1797140344-3439".into(),
            elapsed_s: 125.37,
            recording: Some(PathBuf::from("runs/r1797140344-3439.mcap")),
            streams: vec![
                stream(
                    "/arm/joint_target",
                    120_001,
                    0,
                    Some(1000.0),
                    l(35.1, 191.5, 5269.0),
                ),
                stream(
                    "/arm/cable_command",
                    120_000,
                    3,
                    Some(999.5),
                    l(12.4, 244.7, 248.9),
                ),
                stream(
                    "/arm/cable_state",
                    119_990,
                    0,
                    Some(998.0),
                    l(20.6, 126.5, 443.5),
                ),
                stream(
                    "/arm/joint_estimate",
                    119_950,
                    42,
                    Some(977.0),
                    l(33.5, 436.2, 598.8),
                ),
                stream("/arm/status", 250, 0, None, None),
            ],
            tracking: Tracking {
                tip_error_last_m: Some(0.0012),
                tip_error_max_m: Some(0.0031),
                clearance_last_m: Some(0.052),
                clearance_min_m: Some(0.031),
            },
            faults: Faults::default(),
            stop: None,
            joints: Some([0.0; ANGLES]),
            cables: Some([0.0; CABLES]),
            limits: Limits::default(),
        }
    }

    fn draw(vm: &ViewModel, width: u16, height: u16) -> Buffer {
        let mut t = Terminal::new(TestBackend::new(width, height)).unwrap();
        t.draw(|f| render(f, vm)).unwrap();
        t.backend().buffer().clone()
    }

    /// Row `y` of the screen as text.
    fn row(buf: &Buffer, y: u16) -> String {
        (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect()
    }

    /// Where `text` starts on the screen (cells, not bytes), the first time it appears.
    fn find(buf: &Buffer, text: &str) -> Option<(u16, u16)> {
        (0..buf.area.height).find_map(|y| {
            let cells: Vec<&str> = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
            let want: Vec<String> = text.chars().map(String::from).collect();
            (0..cells.len().saturating_sub(want.len() - 1))
                .find(|&x| want.iter().enumerate().all(|(i, c)| cells[x + i] == c))
                .map(|x| (x as u16, y))
        })
    }

    fn at(buf: &Buffer, text: &str) -> (u16, u16) {
        find(buf, text).unwrap_or_else(|| panic!("{text:?} is not on the screen:\n{}", screen(buf)))
    }

    fn screen(buf: &Buffer) -> String {
        (0..buf.area.height)
            .map(|y| row(buf, y))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// A bar as drawn.
    struct Drawn {
        /// Between the name and the value: `··│██▌`.
        track: String,
        /// The value, e.g. `+45.0°`.
        value: String,
        /// The cell of the track's first character.
        track_at: (u16, u16),
        /// The cell of the value's last character.
        value_end: (u16, u16),
    }

    impl Drawn {
        /// The cell of the track's `i`-th character.
        fn track_cell(&self, i: usize) -> (u16, u16) {
            (self.track_at.0 + i as u16, self.track_at.1)
        }

        /// The cells left and right of the centre mark.
        fn sides(&self) -> (&str, &str) {
            self.track.split_once('│').unwrap()
        }
    }

    /// The bar named `name`.
    fn bar(buf: &Buffer, name: &str) -> Drawn {
        let (x, y) = at(buf, &format!(" {name} "));
        let cells: Vec<&str> = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
        let mut i = usize::from(x) + 1 + name.len();
        let skip_spaces = |i: &mut usize| {
            while cells[*i] == " " {
                *i += 1;
            }
        };
        skip_spaces(&mut i);
        let track_start = i;
        while ["·", "█", "▌", "▐", "│"].contains(&cells[i]) {
            i += 1;
        }
        let track = cells[track_start..i].concat();
        skip_spaces(&mut i);
        let value_start = i;
        while i < cells.len() && cells[i] != " " && cells[i] != "│" {
            i += 1;
        }
        Drawn {
            track,
            value: cells[value_start..i].concat(),
            track_at: (track_start as u16, y),
            value_end: (i as u16 - 1, y),
        }
    }

    fn fg(buf: &Buffer, (x, y): (u16, u16)) -> Color {
        buf[(x, y)].fg
    }

    #[test]
    fn every_stream_has_its_row_with_received_rate_gaps_and_latency() {
        let buf = draw(&model(), 120, 32);
        let expect = [
            ("/arm/joint_target", "120001 1000.0 0 35.1 191.5 5269.0"),
            ("/arm/cable_command", "120000 999.5 3 12.4 244.7 248.9"),
            ("/arm/cable_state", "119990 998.0 0 20.6 126.5 443.5"),
            ("/arm/joint_estimate", "119950 977.0 42 33.5 436.2 598.8"),
            ("/arm/status", "250 – 0 – – –"),
        ];
        let header = at(&buf, "stream");
        let mut last_y = header.1;
        for (topic, values) in expect {
            let (x, y) = at(&buf, topic);
            assert_eq!(x, header.0, "{topic} is not in the stream column");
            assert!(y > last_y, "{topic} is out of pipeline order");
            last_y = y;
            let text = row(&buf, y);
            let cells: Vec<&str> = text.trim_matches(['│', ' ']).split_whitespace().collect();
            assert_eq!(cells[0], topic);
            assert_eq!(cells[1..].join(" "), values, "the row of {topic}: {text}");
        }
        // Lost samples stand out.
        let (_, y) = at(&buf, "/arm/joint_estimate");
        let gaps_x = find(&buf, " 42 ").map(|(x, _)| x + 1).unwrap();
        assert_eq!(fg(&buf, (gaps_x, y)), Color::Yellow);
        let (_, y) = at(&buf, "/arm/joint_target");
        let zero = row(&buf, y)
            .chars()
            .take(usize::from(gaps_x) + 2)
            .collect::<String>();
        assert!(zero.ends_with("0"), "{zero}");
        assert_ne!(fg(&buf, (gaps_x + 1, y)), Color::Yellow);
        for h in ["received", "rate Hz", "gaps", "p50 µs", "p99 µs", "max µs"] {
            assert_eq!(at(&buf, h).1, header.1, "{h} is not a column header");
        }
    }

    #[test]
    fn a_joint_at_its_limit_is_shown_and_highlighted() {
        let mut vm = model();
        let mut q = [0.0; ANGLES];
        q[6] = 45f64.to_radians(); // Theta7: at the limit
        q[11] = (-41f64).to_radians(); // Theta12: within 10 % of it, the other way
        q[3] = 40f64.to_radians(); // Theta4: just short of 90 %
        q[15] = 60f64.to_radians(); // Theta16: beyond it
        q[8] = 22.5f64.to_radians(); // Theta9: half way
        vm.joints = Some(q);
        let buf = draw(&vm, 120, 32);

        let theta7 = bar(&buf, "Theta7");
        assert_eq!(theta7.value, "+45.0°");
        assert_eq!(fg(&buf, theta7.value_end), Color::Red);
        assert!(buf[theta7.value_end].modifier.contains(Modifier::BOLD));
        // Full to the right of the centre, nothing to the left; the fill is red too.
        let (left, right) = theta7.sides();
        assert!(!right.is_empty(), "no room for a bar: {}", theta7.track);
        assert!(left.chars().all(|c| c == '·'), "{}", theta7.track);
        assert!(right.chars().all(|c| c == '█'), "{}", theta7.track);
        let first_fill = theta7.track_cell(left.chars().count() + 1);
        assert_eq!(buf[first_fill].symbol(), "█");
        assert_eq!(fg(&buf, first_fill), Color::Red);

        let theta12 = bar(&buf, "Theta12");
        assert_eq!(theta12.value, "-41.0°");
        let (left, right) = theta12.sides();
        assert!(
            left.contains('█') && right.chars().all(|c| c == '·'),
            "{}",
            theta12.track
        );
        assert_eq!(fg(&buf, theta12.value_end), Color::Red);

        let theta16 = bar(&buf, "Theta16");
        assert_eq!(theta16.value, "+60.0°");
        assert_eq!(
            theta16.track, theta7.track,
            "beyond the limit, the bar stays full"
        );
        assert_eq!(fg(&buf, theta16.value_end), Color::Red);

        for (quiet, value) in [
            ("Theta4", "+40.0°"),
            ("Theta9", "+22.5°"),
            ("Theta1", "+0.0°"),
            ("Theta20", "+0.0°"),
        ] {
            let b = bar(&buf, quiet);
            assert_eq!(b.value, value);
            assert_ne!(fg(&buf, b.value_end), Color::Red, "{quiet}: {}", b.track);
            for (i, c) in b.track.chars().enumerate() {
                assert_ne!(fg(&buf, b.track_cell(i)), Color::Red, "{quiet}: {c}");
            }
        }
        // Half way fills half of its side, in half cells.
        let theta9 = bar(&buf, "Theta9");
        let (_, right) = theta9.sides();
        let half_cells: usize = right
            .chars()
            .map(|c| match c {
                '█' => 2,
                '▌' => 1,
                _ => 0,
            })
            .sum();
        let side = right.chars().count();
        assert!(half_cells.abs_diff(side) <= 1, "{}", theta9.track);
        assert_eq!(fg(&buf, theta9.track_cell(side + 1)), Color::Cyan);
        assert!(!bar(&buf, "Theta1").track.contains(['█', '▌', '▐']));
    }

    #[test]
    fn cables_are_shown_in_mm_against_the_stroke() {
        let mut vm = model();
        let mut dl = [0.0; CABLES];
        dl[29] = -0.060; // DeltaL30 at the stroke
        dl[13] = -0.0553; // DeltaL14 within 10 %
        dl[0] = 0.030; // DeltaL1 half way
        vm.cables = Some(dl);
        let buf = draw(&vm, 120, 32);
        at(&buf, "stroke ±60.0 mm");
        for (name, value, red) in [
            ("DeltaL30", "-60.0", true),
            ("DeltaL14", "-55.3", true),
            ("DeltaL1", "+30.0", false),
            ("DeltaL2", "+0.0", false),
        ] {
            let b = bar(&buf, name);
            assert_eq!(b.value, value, "{name}");
            assert_eq!(
                fg(&buf, b.value_end) == Color::Red,
                red,
                "{name}: {}",
                b.track
            );
        }
        let delta_l30 = bar(&buf, "DeltaL30");
        let (left, right) = delta_l30.sides();
        assert!(left.chars().all(|c| c == '█') && !right.contains('█'));
    }

    #[test]
    fn the_scenario_limit_is_what_the_bars_are_drawn_against() {
        let sc = Scenario::from_toml_str(
            "[robot]\njoint_limit_deg = 40\n[limits]\nmax_angle_deg = 30\ncable_stroke_mm = 50\n",
        )
        .unwrap();
        let limits = Limits::from_scenario(&sc);
        assert!((limits.joint_rad - 30f64.to_radians()).abs() < 1e-15);
        assert!((limits.cable_m - 0.050).abs() < 1e-15);
        // The drives' stroke, when tighter, bounds the cables.
        let sc = Scenario::from_toml_str("[drives]\nstroke_mm = 40\n").unwrap();
        assert!((Limits::from_scenario(&sc).cable_m - 0.040).abs() < 1e-15);
        let d = Limits::default();
        assert!((d.joint_rad - 45f64.to_radians()).abs() < 1e-15);
        assert!((d.cable_m - 0.060).abs() < 1e-15);

        let mut vm = model();
        vm.limits = limits;
        let mut q = [0.0; ANGLES];
        q[0] = 29f64.to_radians(); // not near 45°, but near 30°
        vm.joints = Some(q);
        let buf = draw(&vm, 120, 32);
        at(&buf, "limit ±30.0°");
        at(&buf, "stroke ±50.0 mm");
        let theta1 = bar(&buf, "Theta1");
        assert_eq!(fg(&buf, theta1.value_end), Color::Red);
        let (_, right) = theta1.sides();
        assert!(
            right.chars().all(|c| c == '█'),
            "29° of 30°: {}",
            theta1.track
        );
    }

    #[test]
    fn tracking_is_shown_in_mm() {
        let words = |buf: &Buffer, label: &str| {
            let (x, y) = at(buf, label);
            let line: String = row(buf, y).chars().skip(usize::from(x)).collect();
            let end = line.find('│').unwrap();
            line[..end].split_whitespace().collect::<Vec<_>>().join(" ")
        };
        let buf = draw(&model(), 120, 32);
        assert_eq!(
            words(&buf, "tip error"),
            "tip error latest 1.200 mm max 3.100 mm"
        );
        assert_eq!(
            words(&buf, "clearance"),
            "clearance latest 52.0 mm min 31.0 mm"
        );

        let mut vm = model();
        vm.tracking = Tracking::default();
        let buf = draw(&vm, 120, 32);
        assert_eq!(words(&buf, "tip error"), "tip error latest – max –");
    }

    #[test]
    fn a_protective_stop_is_shown_with_its_reason() {
        let mut vm = model();
        vm.stop = Some(ProtectiveStop {
            t_s: 25.035,
            fault: "cable stuck".into(),
            reason: "DeltaL14 stuck, 0.051 mm off its plan".into(),
            to_rest_s: None,
        });
        let buf = draw(&vm, 160, 32);
        let (_, y) = at(&buf, "STOPPED");
        assert!(
            row(&buf, y).contains("STOPPED at 25.035 s: DeltaL14 stuck, 0.051 mm off its plan"),
            "{}",
            row(&buf, y)
        );
        assert!(!row(&draw(&model(), 160, 32), y).contains("STOPPED"));
    }

    #[test]
    fn faults_are_listed_by_name_with_their_counts() {
        let buf = draw(&model(), 120, 32);
        at(&buf, "Faults (0)");
        at(&buf, " none");

        let mut vm = model();
        vm.faults = Faults {
            status: BTreeMap::from([
                ("decoupler: watchdog".to_string(), 3),
                ("driver-sim: stroke limit".to_string(), 1),
            ]),
            cable: BTreeMap::from([("slack".to_string(), 4)]),
        };
        let buf = draw(&vm, 120, 32);
        at(&buf, "Faults (8)");
        assert!(find(&buf, " none").is_none());
        let expect = [
            ("drives: slack", "4"),
            ("decoupler: watchdog", "3"),
            ("driver-sim: stroke limit", "1"),
        ];
        let mut last_y = 0;
        for (name, count) in expect {
            let (x, y) = at(&buf, name);
            assert!(y > last_y, "{name}: the most frequent come first");
            last_y = y;
            let rest: String = row(&buf, y).chars().skip(usize::from(x)).collect();
            let rest = rest.trim_end_matches(['│', ' ']);
            assert!(rest.ends_with(&format!(" {count}")), "{rest}");
            assert_eq!(fg(&buf, (x, y)), Color::Yellow);
        }
    }

    #[test]
    fn faults_that_do_not_fit_are_counted() {
        let mut vm = model();
        vm.faults.status = (0..30)
            .map(|i| (format!("planner: fault {i:02}"), 1))
            .collect();
        let buf = draw(&vm, 120, 32);
        let shown = (0..30)
            .filter(|i| find(&buf, &format!("planner: fault {i:02}")).is_some())
            .count();
        assert!(shown > 0);
        at(&buf, &format!("… and {} more", 30 - shown));
        // In order: the first ones are those shown.
        at(&buf, &format!("planner: fault {:02}", shown - 1));
    }

    #[test]
    fn the_header_names_the_run_the_time_and_the_recording_and_the_footer_how_to_quit() {
        let buf = draw(&model(), 120, 32);
        let (_, y) = at(&buf, "run r1797140344-3439");
        assert_eq!(y, 0);
        assert_eq!(at(&buf, "elapsed 2:05.3").1, 0);
        assert_eq!(at(&buf, "recording runs/r1797140344-3439.mcap").1, 0);
        assert_eq!(at(&buf, "q: quit").1, 31);

        let mut vm = model();
        vm.recording = None;
        vm.elapsed_s = 3725.0;
        let buf = draw(&vm, 120, 32);
        at(&buf, "not recording");
        at(&buf, "elapsed 1:02:05.0");
    }

    #[test]
    fn each_row_of_bars_is_one_joint_its_two_angles_and_three_cables() {
        let buf = draw(&model(), 120, 32);
        for k in 1..=10 {
            let y = at(&buf, &format!(" Theta{} ", 2 * k - 1)).1;
            assert_eq!(at(&buf, &format!(" Theta{} ", 2 * k)).1, y);
            for m in 0..3 {
                assert_eq!(at(&buf, &format!(" DeltaL{} ", 3 * k - 2 + m)).1, y);
            }
        }
    }

    #[test]
    fn before_any_estimate_the_bars_are_empty() {
        let mut vm = model();
        vm.joints = None;
        vm.cables = None;
        let buf = draw(&vm, 120, 32);
        for name in ["Theta1", "Theta20", "DeltaL1", "DeltaL30"] {
            let b = bar(&buf, name);
            assert_eq!(b.value, "–", "{name}");
            assert!(
                !b.track.contains('█') && b.track.contains('│'),
                "{name}: {}",
                b.track
            );
        }
    }

    #[test]
    fn a_small_terminal_still_draws() {
        let mut vm = model();
        vm.joints = Some([1.0; ANGLES]);
        vm.cables = Some([f64::NAN; CABLES]);
        for (w, h) in [(120, 32), (40, 12), (10, 3), (1, 1)] {
            draw(&vm, w, h);
        }
        let buf = draw(&vm, 200, 40);
        let b = bar(&buf, "DeltaL5");
        assert_eq!(b.value, "NaN");
        assert_eq!(fg(&buf, b.value_end), Color::Red);
    }
}
