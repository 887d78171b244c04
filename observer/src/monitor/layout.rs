//! The monitor's layout: [`plan`] turns one frame's figures ([`Snapshot`], [`Header`]) and the
//! terminal's size into a [`Plan`], what is drawn where, as text already formatted. Pure (no
//! terminal): [`super::view`] only renders a plan, and the tests check plans and their
//! renderings at any size.
//!
//! # The rules
//!
//! - **No number is cut.** Every figure is formatted first and every cell, label and title
//!   is sized from the formatted text; a part that does not fit whole is not drawn at all.
//! - **Units rescale.** Each latency column (`p50`, `p99`, `max`) has one unit, named in its
//!   header: the finest of µs, ms and s in which every figure of the column has at most four
//!   digits before the point (see [`Unit`]). A column of values under 10 ms is in µs with
//!   every ns shown; 19 934 587 ns in a column makes it ms (`19.935`).
//! - **Whole parts go, and the header says so.** When the terminal is too small, whole
//!   latency columns (`n` first, then `p50`, then `p99`; the label and `max` columns stay as
//!   long as the table does) and whole panels are left out, keeping what matters most: the
//!   latency table with its `max` column, then its `p99` column, the counters panel, the
//!   `p50` column, the θ chart, the u chart, the `n` column. The header then ends with a line
//!   such as `terminal 40×12: counters panel and latency columns n/p50 hidden, needs 82×21`:
//!   the terminal's size, what is hidden, and a size that shows everything (of the two
//!   arrangements, the bottom panels side by side or one above the other, the one nearer the
//!   present size).
//! - **Header segments wrap** onto more lines instead of being clipped (at spaces; each
//!   segment whole if it fits a line). When that costs a panel, the status drops its extra
//!   advice (which keys leave, that the data stays) before a panel is dropped.
//! - **Charts say their x axis in their title** (`x: s before now`), not in an axis title
//!   drawn over the plot; the title is also the legend (θ cyan, r yellow, u green). Their y
//!   labels and x labels get the room they need: a chart narrower than that is hidden.

use ratatui::layout::Rect;
use ratatui::style::{Color, Style, Stylize};
use ratatui::text::{Line, Span};

use super::model::{LATENCY_ROWS, Snapshot};
use super::store::Summary;

/// Whether the pair is there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Presence {
    /// Neither process has been seen yet: waiting `for_s` seconds so far, giving up after
    /// `limit_s` (0: never).
    Waiting {
        /// Seconds waited.
        for_s: u64,
        /// `--wait-s`.
        limit_s: u64,
    },
    /// At least one of the two is attached.
    Live,
    /// Both have left, `ago_s` seconds ago; the last data stays, its time axis ends at the
    /// moment the departure was seen.
    Left {
        /// Seconds since.
        ago_s: u64,
    },
}

/// What the header says besides the snapshot.
#[derive(Debug, Clone, Copy)]
pub struct Header<'a> {
    /// The domain watched.
    pub domain: &'a str,
    /// A plant publishes states.
    pub plant: bool,
    /// A controller publishes torques.
    pub controller: bool,
    /// Whether the pair is there.
    pub presence: Presence,
    /// `--refresh-ms`.
    pub refresh_ms: u64,
}

/// The lowest chart: its border (2 rows), its x labels and x axis (1 row each) and a plot of
/// 3 rows, one per y label.
pub const CHART_MIN_HEIGHT: u16 = 7;
/// The narrowest plot of a chart (columns right of its y axis; 2 braille dots per column).
pub const PLOT_MIN_WIDTH: u16 = 12;
/// Between two header segments on one line.
const SEPARATOR: &str = "   ";

/// Display width of a text (as the terminal shows it: `µ`, `θ`, `×`, `→` are one column).
fn width(s: &str) -> u16 {
    u16::try_from(Span::raw(s).width()).unwrap_or(u16::MAX)
}

/// The unit of a latency column: always three decimals, so a figure in µs shows every ns, in
/// ms it is rounded to the µs, in s to the ms (half up).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Microseconds.
    Us,
    /// Milliseconds.
    Ms,
    /// Seconds.
    S,
}

impl Unit {
    /// The unit's name as the table's header shows it.
    pub fn name(self) -> &'static str {
        match self {
            Unit::Us => "µs",
            Unit::Ms => "ms",
            Unit::S => "s",
        }
    }

    /// `ns` in thousandths of the unit, rounded half up.
    fn thousandths(self, ns: u64) -> u128 {
        let per: u128 = match self {
            Unit::Us => 1,
            Unit::Ms => 1_000,
            Unit::S => 1_000_000,
        };
        (u128::from(ns) + per / 2) / per
    }

    /// `ns` in this unit with three decimals (`3563.324` for 3 563 324 ns in µs).
    pub fn format(self, ns: u64) -> String {
        let t = self.thousandths(ns);
        format!("{}.{:03}", t / 1000, t % 1000)
    }

    /// The finest unit in which every value (ns) has at most four digits before the point
    /// (at most `9999.999`); seconds however large.
    pub fn fitting(values: impl Iterator<Item = u64> + Clone) -> Unit {
        for u in [Unit::Us, Unit::Ms] {
            if values.clone().all(|v| u.thousandths(v) < 10_000_000) {
                return u;
            }
        }
        Unit::S
    }
}

/// Names of the latency table's columns; column 0 holds the row labels.
pub const COLUMNS: [&str; 5] = ["", "n", "p50", "p99", "max"];
/// The latency columns in the order they are dropped when the table does not fit.
pub const DROP_ORDER: [usize; 3] = [1, 2, 3];

/// The latency table of one frame, formatted: per row of [`LATENCY_ROWS`] the label, the
/// number of values `n` and the nearest-rank `p50`, `p99` and `max` (ns of CLOCK_MONOTONIC,
/// shown in each column's [`Unit`]; `—` without values).
#[derive(Debug, Clone)]
pub struct LatencyTable {
    /// The units of `p50`, `p99` and `max`.
    pub units: [Unit; 3],
    /// The header cells (`n`, `p50 µs`, …).
    pub header: [String; 5],
    /// The cells, one row per [`LATENCY_ROWS`] entry.
    pub rows: [[String; 5]; 5],
    /// Each column's width: its widest cell.
    pub widths: [u16; 5],
    window: String,
}

impl LatencyTable {
    fn new(s: &Snapshot) -> Self {
        let column = |i: usize| {
            s.latency
                .iter()
                .flatten()
                .map(move |m| [m.p50, m.p99, m.max][i])
        };
        let units = [0, 1, 2].map(|i| Unit::fitting(column(i)));
        let header = [
            String::new(),
            "n".to_string(),
            format!("p50 {}", units[0].name()),
            format!("p99 {}", units[1].name()),
            format!("max {}", units[2].name()),
        ];
        let rows = std::array::from_fn(|r| match &s.latency[r] {
            Some(Summary { n, p50, p99, max }) => [
                LATENCY_ROWS[r].to_string(),
                n.to_string(),
                units[0].format(*p50),
                units[1].format(*p99),
                units[2].format(*max),
            ],
            None => [LATENCY_ROWS[r], "0", "—", "—", "—"].map(String::from),
        });
        let widths = std::array::from_fn(|c| {
            rows.iter()
                .map(|row: &[String; 5]| width(&row[c]))
                .chain([width(&header[c])])
                .max()
                .unwrap_or(0)
        });
        Self {
            units,
            header,
            rows,
            widths,
            window: s.window_s.to_string(),
        }
    }

    /// The columns shown when the first `dropped` of [`DROP_ORDER`] are left out.
    pub fn kept(dropped: usize) -> Vec<usize> {
        (0..COLUMNS.len())
            .filter(|c| !DROP_ORDER[..dropped].contains(c))
            .collect()
    }

    /// The panel's width (borders included) with `dropped` columns left out.
    pub fn width(&self, dropped: usize) -> u16 {
        let kept = Self::kept(dropped);
        let cells: u16 = kept.iter().map(|&c| self.widths[c]).sum();
        (cells + kept.len() as u16 - 1 + 2).max(width(" latency ") + 2)
    }

    /// The panel's height: borders, the header row and one row per [`LATENCY_ROWS`] entry.
    pub fn height(&self) -> u16 {
        2 + 1 + LATENCY_ROWS.len() as u16
    }

    /// The panel's title for a panel `w` columns wide: the longest that fits.
    pub fn title(&self, w: u16) -> String {
        let win = self.window.as_str();
        fitting_title(
            [
                format!(
                    " latency over the last {win} s (CLOCK_MONOTONIC, nearest-rank percentiles) "
                ),
                format!(" latency, last {win} s, nearest rank "),
                format!(" latency, last {win} s "),
                " latency ".to_string(),
            ],
            w,
        )
    }

    /// The table's text with `dropped` columns left out: the header row (bold), then the rows;
    /// labels left-aligned, figures right-aligned, one space between columns.
    pub fn lines(&self, dropped: usize) -> Vec<Line<'static>> {
        let kept = Self::kept(dropped);
        let line = |cells: &[String; 5]| {
            let text: Vec<String> = kept
                .iter()
                .map(|&c| {
                    let pad = " ".repeat(usize::from(self.widths[c] - width(&cells[c])));
                    if c == 0 {
                        format!("{}{pad}", cells[c])
                    } else {
                        format!("{pad}{}", cells[c])
                    }
                })
                .collect();
            text.join(" ")
        };
        let mut out = vec![Line::raw(line(&self.header)).bold()];
        out.extend(self.rows.iter().map(|r| Line::raw(line(r))));
        out
    }
}

/// The first of `titles` (longest first) that fits a block `w` columns wide (between its
/// corners); the last one otherwise.
fn fitting_title(titles: impl IntoIterator<Item = String>, w: u16) -> String {
    let mut last = String::new();
    for t in titles {
        if width(&t) + 2 <= w {
            return t;
        }
        last = t;
    }
    last
}

/// The counters panel of one frame, formatted: label and value per line.
#[derive(Debug, Clone)]
pub struct CountersPanel {
    /// `(label, value)` per line, in order.
    pub rows: Vec<(&'static str, String)>,
    label_w: u16,
    value_w: u16,
}

/// The counters panel's title.
pub const COUNTERS_TITLE: &str = " counters ";

impl CountersPanel {
    fn new(s: &Snapshot) -> Self {
        let c = &s.counters;
        let mut rows: Vec<(&'static str, String)> = vec![
            ("states", c.states.to_string()),
            ("torques", c.torques.to_string()),
            ("rehearsals", c.pairer.rehearsals.to_string()),
            ("states lost", c.pairer.states_lost.to_string()),
            ("torques lost", c.pairer.torques_lost.to_string()),
            (
                "plant incarnations",
                c.pairer.plant_incarnations.to_string(),
            ),
            ("max QP sweeps (window)", c.qp_sweeps_max.to_string()),
            ("QP limit hits (window)", c.qp_limit_hits.to_string()),
        ];
        if c.refusals > 0 {
            rows.push(("refusals (controller)", c.refusals.to_string()));
        }
        let label_w = rows.iter().map(|r| width(r.0)).max().unwrap_or(0);
        let value_w = rows.iter().map(|r| width(&r.1)).max().unwrap_or(0);
        Self {
            rows,
            label_w,
            value_w,
        }
    }

    /// The panel's width, borders included.
    pub fn width(&self) -> u16 {
        (self.label_w + 1 + self.value_w + 2).max(width(COUNTERS_TITLE) + 2)
    }

    /// The panel's height, borders included.
    pub fn height(&self) -> u16 {
        self.rows.len() as u16 + 2
    }

    /// One line per counter: the label left-aligned, the value right-aligned after it.
    pub fn lines(&self) -> Vec<Line<'static>> {
        let (lw, vw) = (usize::from(self.label_w), usize::from(self.value_w));
        self.rows
            .iter()
            .map(|(k, v)| Line::raw(format!("{k:<lw$} {v:>vw$}")))
            .collect()
    }
}

/// y bounds with a margin over every point of the datasets; ±1 without data.
pub fn y_bounds(series: &[&[(f64, f64)]]) -> [f64; 2] {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|s| s.iter()) {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return [-1.0, 1.0];
    }
    let span = hi - lo;
    let pad = if span > 1e-9 {
        span * 0.05
    } else {
        lo.abs().max(1.0) * 0.1
    };
    [lo - pad, hi + pad]
}

/// One chart of one frame: its titles (longest first; each also the legend), bounds and axis
/// labels, formatted.
#[derive(Debug, Clone)]
pub struct ChartSpec {
    titles: Vec<Line<'static>>,
    /// The y range drawn (the data's, with a 5 % margin).
    pub bounds: [f64; 2],
    /// The y labels, bottom to top: the range's ends and middle, three decimals.
    pub y_labels: [String; 3],
    /// The x labels, left to right: −window, −window/2, 0 (s before now).
    pub x_labels: [String; 3],
}

impl ChartSpec {
    fn new(titles: Vec<Line<'static>>, data: &[&[(f64, f64)]], window_s: f64) -> Self {
        let [lo, hi] = y_bounds(data);
        Self {
            titles,
            bounds: [lo, hi],
            y_labels: [lo, (lo + hi) / 2.0, hi].map(|v| format!("{v:.3}")),
            x_labels: [-window_s, -window_s / 2.0, 0.0].map(|v| {
                if v == 0.0 {
                    "0".to_string() // not "-0"
                } else {
                    format!("{v}")
                }
            }),
        }
    }

    /// The narrowest inner width (inside the border) at which ratatui's chart draws every
    /// label whole: it gives the y labels (and the part of the first x label left of the y
    /// axis) at most a third of the width; the plot right of the y axis is cut into three
    /// ticks, the middle x label centred in one tick less a column, the last right-aligned in
    /// one.
    fn min_inner_width(&self) -> u16 {
        let ylw = self.y_labels.iter().map(|l| width(l)).max().unwrap_or(0);
        let [first, mid, last] = self.x_labels.each_ref().map(|l| width(l));
        let left = ylw.max(first.saturating_sub(1));
        let plot = PLOT_MIN_WIDTH.max(3 * (mid + 1)).max(3 * last);
        (3 * left).max(left + 1 + plot)
    }

    /// The narrowest the chart may be, borders included: its labels and its shortest title
    /// whole.
    pub fn min_width(&self) -> u16 {
        let title = self.titles.iter().map(|t| t.width()).min().unwrap_or(0);
        (self.min_inner_width() + 2).max(u16::try_from(title).unwrap_or(u16::MAX) + 2)
    }

    /// The longest title that fits a chart `w` columns wide.
    pub fn title(&self, w: u16) -> Line<'static> {
        self.titles
            .iter()
            .find(|t| t.width() + 2 <= usize::from(w))
            .or(self.titles.last())
            .cloned()
            .unwrap_or_default()
    }
}

/// The chart titles, longest first: `name` spans (coloured as their datasets: the legend),
/// then each variant's tail, every one saying what the x axis counts.
fn chart_titles(head: &[Vec<Span<'static>>], tails: &[String]) -> Vec<Line<'static>> {
    head.iter()
        .zip(tails)
        .map(|(h, t)| {
            let mut spans = vec![Span::raw(" ")];
            spans.extend(h.iter().cloned());
            spans.push(Span::raw(t.clone()));
            Line::from(spans)
        })
        .collect()
}

/// A header segment: styled pieces kept on one line if they fit, else wrapped at spaces.
type Segment = Vec<Span<'static>>;

fn seg(text: impl Into<String>) -> Segment {
    vec![Span::raw(text.into())]
}

fn seg_width(s: &Segment) -> u16 {
    s.iter()
        .map(|p| u16::try_from(p.width()).unwrap_or(u16::MAX))
        .fold(0, u16::saturating_add)
}

/// The words of a segment (split at spaces, each piece keeping its style).
fn words(s: &Segment) -> Vec<Segment> {
    let mut out = Vec::new();
    let mut cur: Segment = Vec::new();
    for piece in s {
        for (i, part) in piece.content.split(' ').enumerate() {
            if i > 0 && !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            if !part.is_empty() {
                cur.push(Span::styled(part.to_string(), piece.style));
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Lines of at most `w` columns.
struct Packer {
    w: u16,
    lines: Vec<Line<'static>>,
    cur: Segment,
    cur_w: u16,
}

impl Packer {
    fn new(w: u16) -> Self {
        Self {
            w: w.max(1),
            lines: Vec::new(),
            cur: Vec::new(),
            cur_w: 0,
        }
    }

    fn break_line(&mut self) {
        if !self.cur.is_empty() {
            self.lines.push(Line::from(std::mem::take(&mut self.cur)));
        }
        self.cur_w = 0;
    }

    /// Puts `item` (at most `w` wide) after `sep` on this line, or on the next.
    fn put(&mut self, item: Segment, sep: &str) {
        let iw = seg_width(&item);
        if self.cur_w > 0 && self.cur_w + width(sep) + iw > self.w {
            self.break_line();
        }
        if self.cur_w > 0 {
            self.cur.push(Span::raw(sep.to_string()));
            self.cur_w += width(sep);
        }
        self.cur.extend(item);
        self.cur_w += iw;
    }

    /// A segment: whole if it fits a line, else word by word (a word wider than a line is
    /// split, which only a terminal narrower than its longest word sees).
    fn segment(&mut self, s: &Segment) {
        if seg_width(s) <= self.w {
            self.put(s.clone(), SEPARATOR);
            return;
        }
        for (i, word) in words(s).into_iter().enumerate() {
            let sep = if i == 0 { SEPARATOR } else { " " };
            if seg_width(&word) <= self.w {
                self.put(word, sep);
                continue;
            }
            self.break_line();
            for piece in word {
                for ch in piece.content.chars() {
                    let c = ch.to_string();
                    if self.cur_w + width(&c) > self.w {
                        self.break_line();
                    }
                    self.cur_w += width(&c);
                    self.cur.push(Span::styled(c, piece.style));
                }
            }
        }
    }

    /// Groups of segments, each group from a new line.
    fn groups<'a>(w: u16, groups: impl IntoIterator<Item = &'a [Segment]>) -> Vec<Line<'static>> {
        let mut p = Packer::new(w);
        for g in groups {
            for s in g {
                p.segment(s);
            }
            p.break_line();
        }
        p.lines
    }
}

fn attached(yes: bool) -> Span<'static> {
    if yes {
        Span::styled("attached", Style::new().fg(Color::Green))
    } else {
        Span::styled("absent", Style::new().fg(Color::Red))
    }
}

/// The header's two groups: the pair's identity and figures, and the status (`compact`: its
/// first segment only, without the advice).
fn header_groups(h: &Header, s: &Snapshot, compact: bool) -> [Vec<Segment>; 2] {
    let (period, k) = match &s.last_state {
        Some(m) => (
            format!("{:.3} ms", m.period_ns as f64 * 1e-6),
            m.seq.to_string(),
        ),
        None => ("—".to_string(), "—".to_string()),
    };
    let first = vec![
        vec![Span::raw(format!("domain {}", h.domain)).bold()],
        vec![Span::raw("plant: "), attached(h.plant)],
        vec![Span::raw("controller: "), attached(h.controller)],
        seg(format!("period {period}")),
        seg(format!("k {k}")),
        seg(format!("window {} s", s.window_s)),
    ];
    let keys = "q, Esc or Ctrl-C leaves";
    let styled = |t: String, c: Color| vec![Span::styled(t, Style::new().fg(c))];
    let mut status = match h.presence {
        Presence::Waiting { for_s, limit_s } => {
            let limit = if limit_s == 0 {
                "waiting forever".to_string()
            } else {
                format!("giving up after {limit_s} s")
            };
            vec![
                styled(
                    format!(
                        "waiting for the pair in domain {} ({for_s} s, {limit});",
                        h.domain
                    ),
                    Color::Yellow,
                ),
                styled(keys.to_string(), Color::Yellow),
            ]
        }
        Presence::Live => vec![
            styled(
                format!("live, redrawn every {} ms;", h.refresh_ms),
                Color::Green,
            ),
            styled(format!("{keys} (the pair keeps running)"), Color::Green),
        ],
        Presence::Left { ago_s } => vec![
            styled(
                format!("the pair left domain {} {ago_s} s ago;", h.domain),
                Color::Red,
            ),
            styled("its last data stays on screen;".to_string(), Color::Red),
            styled(keys.to_string(), Color::Red),
        ],
    };
    if compact {
        status.truncate(1);
        if let Some(last) = status[0].last_mut() {
            // the first segment's ';' led to the advice
            let t = last.content.trim_end_matches(';').to_string();
            last.content = t.into();
        }
    }
    [first, status]
}

/// What a layout shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Config {
    /// The status without its advice.
    compact: bool,
    /// 0: no chart, 1: θ only, 2: θ and u.
    charts: u8,
    counters: bool,
    /// `Some(d)`: the latency table with the first `d` of [`DROP_ORDER`] left out.
    latency: Option<usize>,
    /// Counters above the latency table rather than beside it.
    stacked: bool,
}

impl Config {
    const FULL: Config = Config {
        compact: false,
        charts: 2,
        counters: true,
        latency: Some(0),
        stacked: false,
    };

    fn all() -> impl Iterator<Item = Config> {
        let mut out = Vec::new();
        for compact in [false, true] {
            for charts in 0..=2 {
                for counters in [false, true] {
                    for latency in [None, Some(0), Some(1), Some(2), Some(3)] {
                        for stacked in [false, true] {
                            if stacked && !(counters && latency.is_some()) {
                                continue;
                            }
                            out.push(Config {
                                compact,
                                charts,
                                counters,
                                latency,
                                stacked,
                            });
                        }
                    }
                }
            }
        }
        out.into_iter()
    }

    /// Larger is better: what matters most first (see the module's rules), then the full
    /// status, then the panels side by side.
    fn score(&self) -> [bool; 9] {
        let shown = |d: usize| self.latency.is_some_and(|x| x < d);
        [
            self.latency.is_some(),
            shown(3), // p99
            self.counters,
            shown(2), // p50
            self.charts >= 1,
            self.charts >= 2,
            shown(1), // n
            !self.compact,
            !self.stacked,
        ]
    }

    /// What it leaves out, as the header names it.
    fn hidden(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.charts < 1 {
            out.push("θ chart".to_string());
        }
        if self.charts < 2 {
            out.push("u chart".to_string());
        }
        if !self.counters {
            out.push("counters panel".to_string());
        }
        match self.latency {
            None => out.push("latency panel".to_string()),
            Some(0) => {}
            Some(1) => out.push(format!("latency column {}", COLUMNS[DROP_ORDER[0]])),
            Some(d) => out.push(format!(
                "latency columns {}",
                DROP_ORDER[..d]
                    .iter()
                    .map(|&c| COLUMNS[c])
                    .collect::<Vec<_>>()
                    .join("/")
            )),
        }
        out
    }
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The header's last line(s) when something is hidden: the terminal's size, what is hidden,
/// the size that shows everything.
pub fn hidden_message(size: (u16, u16), hidden: &[String], needs: (u16, u16)) -> String {
    format!(
        "terminal {}×{}: {} hidden, needs {}×{}",
        size.0,
        size.1,
        and_list(hidden),
        needs.0,
        needs.1
    )
}

/// Everything one frame shows, formatted, and where.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The header's lines (wrapped to the width; the last ones say what is hidden).
    pub header: Vec<Line<'static>>,
    /// Where the header goes.
    pub header_area: Rect,
    /// The θ and r chart's area, if shown.
    pub theta: Option<Rect>,
    /// The u chart's area, if shown.
    pub u: Option<Rect>,
    /// The counters panel's area, if shown.
    pub counters: Option<Rect>,
    /// The latency panel's area, if shown.
    pub latency: Option<Rect>,
    /// Latency columns left out (the first this many of `n`, `p50`, `p99`, in that order).
    pub dropped: usize,
    /// What is hidden, as the header names it (empty: everything shows).
    pub hidden: Vec<String>,
    /// A terminal size that shows everything.
    pub needs: (u16, u16),
    /// The latency table's cells.
    pub table: LatencyTable,
    /// The counters' lines.
    pub counter_panel: CountersPanel,
    /// The θ and r chart.
    pub theta_chart: ChartSpec,
    /// The u chart.
    pub u_chart: ChartSpec,
}

/// The parts of a frame, formatted once and laid out many ways.
struct Parts<'a> {
    h: &'a Header<'a>,
    s: &'a Snapshot,
    table: LatencyTable,
    counters: CountersPanel,
    theta: ChartSpec,
    u: ChartSpec,
}

impl Parts<'_> {
    fn header(&self, compact: bool, hidden: Option<String>, w: u16) -> Vec<Line<'static>> {
        let [first, status] = header_groups(self.h, self.s, compact);
        let last: Vec<Segment> = hidden
            .map(|m| {
                vec![vec![Span::styled(
                    m,
                    Style::new().fg(Color::Magenta).bold(),
                )]]
            })
            .unwrap_or_default();
        Packer::groups(w, [&first[..], &status[..], &last[..]])
    }

    /// The bottom row's (width, height) for a configuration.
    fn bottom(&self, c: &Config) -> (u16, u16) {
        let counters = c
            .counters
            .then(|| (self.counters.width(), self.counters.height()));
        let latency = c
            .latency
            .map(|d| (self.table.width(d), self.table.height()));
        match (counters, latency) {
            (Some(a), Some(b)) if c.stacked => (a.0.max(b.0), a.1 + b.1),
            (Some(a), Some(b)) => (a.0 + b.0, a.1.max(b.1)),
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => (0, 0),
        }
    }

    fn charts_fit(&self, charts: u8, w: u16) -> bool {
        match charts {
            0 => true,
            1 => w >= self.theta.min_width(),
            _ => w / 2 >= self.theta.min_width() && w - w / 2 >= self.u.min_width(),
        }
    }

    /// The rows below the header that `c` needs, if it fits `w` columns.
    fn rows_needed(&self, c: &Config, w: u16) -> Option<u16> {
        let (bw, bh) = self.bottom(c);
        if bw > w || !self.charts_fit(c.charts, w) {
            return None;
        }
        Some(bh + if c.charts > 0 { CHART_MIN_HEIGHT } else { 0 })
    }

    /// The size that shows everything: of the two arrangements of the bottom panels, the one
    /// that needs the least growth from `w`×`h` (then the smaller).
    fn needs(&self, w: u16, h: u16) -> (u16, u16) {
        let charts_w = 2 * self.theta.min_width().max(self.u.min_width());
        [false, true]
            .map(|stacked| {
                let c = Config {
                    stacked,
                    ..Config::FULL
                };
                let nw = self.bottom(&c).0.max(charts_w);
                let rows = self.rows_needed(&c, nw).unwrap_or(u16::MAX / 2);
                (nw, self.header(false, None, nw).len() as u16 + rows)
            })
            .into_iter()
            .min_by_key(|&(nw, nh)| {
                (
                    u32::from(nw.saturating_sub(w)) + u32::from(nh.saturating_sub(h)),
                    u32::from(nw) * u32::from(nh),
                )
            })
            .unwrap_or((w, h))
    }
}

/// Lays one frame out on `area` (the terminal): the best configuration that fits (see the
/// module's rules), its areas, and what the header says about the rest.
pub fn plan(h: &Header, s: &Snapshot, area: Rect) -> Plan {
    let left = matches!(h.presence, Presence::Left { .. });
    let x = if left {
        "s before the pair left"
    } else {
        "s before now"
    };
    let win = s.window_s;
    let cyan = |t: &str| Span::styled(t.to_string(), Style::new().fg(Color::Cyan));
    let yellow = |t: &str| Span::styled(t.to_string(), Style::new().fg(Color::Yellow));
    let green = |t: &str| Span::styled(t.to_string(), Style::new().fg(Color::Green));
    let theta = ChartSpec::new(
        chart_titles(
            &[
                vec![cyan("θ"), Span::raw(" (rad) and "), yellow("r")],
                vec![cyan("θ"), Span::raw(" and "), yellow("r")],
                vec![cyan("θ"), Span::raw(", "), yellow("r")],
            ],
            &[
                format!(" (reference), last {win} s; x: {x} "),
                format!(" (rad); x: {x} "),
                format!(" rad; {x} "),
            ],
        ),
        &[&s.theta, &s.r],
        win,
    );
    let u = ChartSpec::new(
        chart_titles(
            &[vec![green("u")], vec![green("u")], vec![green("u")]],
            &[
                format!(" (N·m), commanded torque, last {win} s; x: {x} "),
                format!(" (N·m); x: {x} "),
                format!(" N·m; {x} "),
            ],
        ),
        &[&s.u],
        win,
    );
    let parts = Parts {
        h,
        s,
        table: LatencyTable::new(s),
        counters: CountersPanel::new(s),
        theta,
        u,
    };
    let (w, ht) = (area.width, area.height);
    let needs = parts.needs(w, ht);
    let mut best: Option<(Config, Vec<Line<'static>>)> = None;
    for c in Config::all() {
        if best.as_ref().is_some_and(|(b, _)| b.score() >= c.score()) {
            continue;
        }
        let Some(rows) = parts.rows_needed(&c, w) else {
            continue;
        };
        let hidden = c.hidden();
        let message = (!hidden.is_empty()).then(|| hidden_message((w, ht), &hidden, needs));
        let header = parts.header(c.compact, message, w);
        if header.len() as u32 + u32::from(rows) <= u32::from(ht) {
            best = Some((c, header));
        }
    }
    let Some((c, header)) = best else {
        // not even the header fits: the message first, then as much of the header as fits
        let none = Config {
            compact: true,
            charts: 0,
            counters: false,
            latency: None,
            stacked: false,
        };
        let hidden = none.hidden();
        let mut header = parts.header(true, None, w);
        let mut message = Packer::groups(
            w,
            [&[seg(hidden_message(
                (w, ht),
                &["everything".to_string()],
                needs,
            ))][..]],
        );
        message.append(&mut header);
        return Plan {
            header: message,
            header_area: area,
            theta: None,
            u: None,
            counters: None,
            latency: None,
            dropped: 0,
            hidden,
            needs,
            table: parts.table,
            counter_panel: parts.counters,
            theta_chart: parts.theta,
            u_chart: parts.u,
        };
    };
    let hl = header.len() as u16;
    let (_, bh) = parts.bottom(&c);
    let charts_h = if c.charts > 0 { ht - hl - bh } else { 0 };
    let row = |y: u16, x0: u16, cw: u16, rh: u16| Rect::new(area.x + x0, area.y + y, cw, rh);
    let (theta_area, u_area) = match c.charts {
        0 => (None, None),
        1 => (Some(row(hl, 0, w, charts_h)), None),
        _ => (
            Some(row(hl, 0, w / 2, charts_h)),
            Some(row(hl, w / 2, w - w / 2, charts_h)),
        ),
    };
    let yb = hl + charts_h;
    let (counters_area, latency_area) = match (c.counters, c.latency.is_some()) {
        (true, true) if c.stacked => {
            let ch = parts.counters.height();
            (
                Some(row(yb, 0, w, ch)),
                Some(row(yb + ch, 0, w, parts.table.height())),
            )
        }
        (true, true) => {
            let cw = parts.counters.width();
            (Some(row(yb, 0, cw, bh)), Some(row(yb, cw, w - cw, bh)))
        }
        (true, false) => (Some(row(yb, 0, w, bh)), None),
        (false, true) => (None, Some(row(yb, 0, w, bh))),
        (false, false) => (None, None),
    };
    Plan {
        header,
        header_area: row(0, 0, w, hl),
        theta: theta_area,
        u: u_area,
        counters: counters_area,
        latency: latency_area,
        dropped: c.latency.unwrap_or(0),
        hidden: c.hidden(),
        needs,
        table: parts.table,
        counter_panel: parts.counters,
        theta_chart: parts.theta,
        u_chart: parts.u,
    }
}
