//! The monitor's screen: one frame drawn from a [`Snapshot`] and the [`Header`], laid out by
//! [`super::layout::plan`] for the terminal's size and rendered with ratatui widgets (tested
//! on ratatui's in-memory `TestBackend` at many sizes).

use ratatui::Frame;
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, Paragraph};

use super::layout::{COUNTERS_TITLE, ChartSpec, Plan, plan};
pub use super::layout::{Header, Presence};
use super::model::Snapshot;

fn line_set<'a>(name: &'a str, data: &'a [(f64, f64)], color: Color) -> Dataset<'a> {
    Dataset::default()
        .name(name)
        .marker(Marker::Braille)
        .graph_type(GraphType::Line)
        .style(Style::new().fg(color))
        .data(data)
}

/// A chart as `spec` lays it out, on an area `w` columns wide: no axis titles and no legend
/// drawn over the plot (the block's title says both).
fn chart<'a>(spec: &ChartSpec, w: u16, sets: Vec<Dataset<'a>>, window_s: f64) -> Chart<'a> {
    Chart::new(sets)
        .block(Block::bordered().title(spec.title(w)))
        .x_axis(
            Axis::default()
                .bounds([-window_s, 0.0])
                .labels(spec.x_labels.clone()),
        )
        .y_axis(
            Axis::default()
                .bounds(spec.bounds)
                .labels(spec.y_labels.clone()),
        )
        .legend_position(None)
}

/// Draws one frame: [`plan`] for the frame's size, then each part where the plan puts it.
pub fn draw(frame: &mut Frame, h: &Header, s: &Snapshot) {
    let p = plan(h, s, frame.area());
    render(frame, &p, s);
}

fn render(frame: &mut Frame, p: &Plan, s: &Snapshot) {
    frame.render_widget(Paragraph::new(p.header.clone()), p.header_area);
    if let Some(r) = p.theta {
        let sets = vec![
            line_set("θ", &s.theta, Color::Cyan),
            line_set("r", &s.r, Color::Yellow),
        ];
        frame.render_widget(chart(&p.theta_chart, r.width, sets, s.window_s), r);
    }
    if let Some(r) = p.u {
        let sets = vec![line_set("u", &s.u, Color::Green)];
        frame.render_widget(chart(&p.u_chart, r.width, sets, s.window_s), r);
    }
    if let Some(r) = p.counters {
        frame.render_widget(
            Paragraph::new(p.counter_panel.lines()).block(Block::bordered().title(COUNTERS_TITLE)),
            r,
        );
    }
    if let Some(r) = p.latency {
        frame.render_widget(
            Paragraph::new(p.table.lines(p.dropped))
                .block(Block::bordered().title(p.table.title(r.width))),
            r,
        );
    }
}

/// Runs of points to keep per chart for a terminal `width` columns wide (a chart is half of
/// it, two braille dots per cell, one low and one high point per run).
pub fn buckets(width: u16) -> usize {
    usize::from(width).max(40)
}

#[cfg(test)]
pub(crate) mod tests {
    use std::collections::BTreeSet;

    use common::wire::{StateSample, WIRE_VERSION};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use ratatui::layout::Rect;

    use super::*;
    use crate::monitor::layout::y_bounds;
    use crate::monitor::model::{Counters, LATENCY_ROWS};
    use crate::monitor::store::Summary;

    /// One rendered frame: its rows as text, and the plan it was drawn from.
    struct Screen {
        w: u16,
        h: u16,
        rows: Vec<Vec<char>>,
        plan: Plan,
    }

    impl Screen {
        fn row(&self, y: usize) -> String {
            self.rows[y].iter().collect()
        }
        fn text(&self) -> String {
            (0..self.rows.len()).map(|y| self.row(y) + "\n").collect()
        }
        /// The text of row `y` between columns `x0` and `x1` (exclusive).
        fn span(&self, y: usize, x0: usize, x1: usize) -> String {
            self.rows[y][x0..x1].iter().collect()
        }
    }

    fn render(w: u16, h: u16, hd: &Header, s: &Snapshot) -> Screen {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| draw(f, hd, s)).unwrap();
        let buf = t.backend().buffer();
        let rows = (0..buf.area.height)
            .map(|y| {
                (0..buf.area.width)
                    .map(|x| buf[(x, y)].symbol().chars().next().unwrap_or(' '))
                    .collect()
            })
            .collect();
        Screen {
            w,
            h,
            rows,
            plan: plan(hd, s, Rect::new(0, 0, w, h)),
        }
    }

    fn header(presence: Presence) -> Header<'static> {
        Header {
            domain: "dom-x",
            plant: true,
            controller: false,
            presence,
            refresh_ms: 250,
        }
    }

    fn last_state() -> recording::StateMsg {
        recording::StateMsg::from(&StateSample {
            seq: 98_765_432,
            publish_ns: 5_000_000_000,
            period_ns: 10_000_000,
            incarnation: 7,
            theta: 0.1,
            theta_dot: 0.0,
            y: 0.0,
            omega0: 2.5,
            u_applied: 0.0,
            model: 0,
            layout_version: WIRE_VERSION,
            flags: 0,
            skipped_periods: 0,
        })
    }

    fn sum(n: usize, p50: u64, p99: u64, max: u64) -> Option<Summary> {
        Some(Summary { n, p50, p99, max })
    }

    /// Large figures: 8-digit counters, 6-digit n, latencies up to 9999.999 µs (all in µs,
    /// 8 characters each); with `period_error` the |period error| row's p99 and max.
    fn big(period_error: (u64, u64)) -> Snapshot {
        let theta: Vec<(f64, f64)> = (0..400)
            .map(|i| (-10.0 + i as f64 * 0.025, (i as f64 * 0.05).sin() * 0.8))
            .collect();
        let r = theta.iter().map(|&(t, _)| (t, 0.5)).collect();
        // a torque of ±12345.678 N·m: wide y labels
        let u = theta.iter().map(|&(t, v)| (t, v * 15_432.097_5)).collect();
        let mut counters = Counters {
            states: 12_345_678,
            torques: 12_345_677,
            refusals: 0,
            qp_sweeps_max: 87_654_321,
            qp_limit_hits: 99_999_999,
            ..Counters::default()
        };
        counters.pairer.rehearsals = 24_691_356;
        counters.pairer.states_lost = 10_000_001;
        counters.pairer.torques_lost = 3;
        counters.pairer.plant_incarnations = 2;
        Snapshot {
            window_s: 10.0,
            theta,
            r,
            u,
            counters,
            latency: [
                sum(123_456, 12_300, 45_601, 3_563_324),
                sum(123_456, 120_001, 999_999, 9_999_999),
                None,
                sum(123_455, 1_234_567, 2_345_678, 9_876_543),
                sum(123_455, 5_432, period_error.0, period_error.1),
            ],
            last_state: Some(last_state()),
        }
    }

    /// `ns` in `unit` with three decimals, computed apart from the monitor's own formatting.
    fn oracle(ns: u64, unit: &str) -> String {
        let per = match unit {
            "µs" => 1e3,
            "ms" => 1e6,
            "s" => 1e9,
            other => panic!("unit {other:?}"),
        };
        format!("{:.3}", ns as f64 / per)
    }

    /// The unit a column of values must have: the finest with at most 4 digits before the
    /// point.
    fn rule_unit(values: &[u64]) -> &'static str {
        for (u, per) in [("µs", 1e3), ("ms", 1e6)] {
            if values.iter().all(|&v| (v as f64 / per) < 9999.9995) {
                return u;
            }
        }
        "s"
    }

    /// Number tokens of a line: a run of digits and points (with a leading `-`) that does not
    /// continue a word (`p50`, `t123`).
    fn numbers(line: &str) -> Vec<String> {
        let c: Vec<char> = line.chars().collect();
        let mut out = Vec::new();
        let mut i = 0;
        while i < c.len() {
            let starts = c[i].is_ascii_digit()
                || (c[i] == '-' && c.get(i + 1).is_some_and(|d| d.is_ascii_digit()));
            let after_word = i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '.');
            if starts && !after_word {
                let mut j = i + 1;
                while j < c.len() && (c[j].is_ascii_digit() || c[j] == '.') {
                    j += 1;
                }
                out.push(
                    c[i..j]
                        .iter()
                        .collect::<String>()
                        .trim_end_matches('.')
                        .to_string(),
                );
                i = j;
            } else {
                let mut j = i + 1;
                // skip the rest of a word
                while after_word && j < c.len() && (c[j].is_alphanumeric() || c[j] == '.') {
                    j += 1;
                }
                i = j;
            }
        }
        out
    }

    /// A bordered panel found on screen by its title's start (`┌ latency`).
    #[derive(Debug, Clone, Copy)]
    struct Panel {
        x0: usize,
        y0: usize,
        x1: usize, // the right border's column
        y1: usize, // the bottom border's row
    }

    fn find_panel(s: &Screen, title: &str) -> Option<Panel> {
        let pat = format!("┌{title}");
        for y in 0..s.rows.len() {
            let row = s.row(y);
            if let Some(b) = row.find(&pat) {
                let x0 = row[..b].chars().count();
                let x1 = (x0 + 1..s.rows[y].len()).find(|&x| s.rows[y][x] == '┐')?;
                let y1 = (y + 1..s.rows.len()).find(|&yy| s.rows[yy][x0] == '└')?;
                return Some(Panel { x0, y0: y, x1, y1 });
            }
        }
        None
    }

    /// What the header says is hidden (`everything` names every part) and the size it says
    /// shows all; checks the message names this terminal's size.
    fn hidden_parts(s: &Screen) -> (Vec<String>, Option<(u16, u16)>) {
        let top = (0..s.rows.len())
            .find(|&y| s.rows[y].contains(&'┌'))
            .unwrap_or(s.rows.len());
        let joined = (0..top).map(|y| s.row(y)).collect::<Vec<_>>().join(" ");
        let joined = joined.split_whitespace().collect::<Vec<_>>().join(" ");
        let Some(at) = joined.find("terminal ") else {
            return (Vec::new(), None);
        };
        let rest = &joined[at + "terminal ".len()..];
        let (size, rest) = rest.split_once(": ").expect("terminal W×H:");
        assert_eq!(size, format!("{}×{}", s.w, s.h), "{}", s.text());
        let (items, rest) = rest.split_once(" hidden, needs ").expect("hidden, needs");
        let needs = rest.split_whitespace().next().expect("the size needed");
        let (nw, nh) = needs.split_once('×').expect("W×H");
        let items = items
            .replace(" and ", ", ")
            .split(", ")
            .flat_map(|i| {
                if i == "everything" {
                    ["θ chart", "u chart", "counters panel", "latency panel"]
                        .map(String::from)
                        .to_vec()
                } else {
                    vec![i.to_string()]
                }
            })
            .collect();
        (items, Some((nw.parse().unwrap(), nh.parse().unwrap())))
    }

    /// The latency columns on screen (`n`, `p50`, …) with their units; checks every row's
    /// cells against the snapshot, whole, in the header's unit, and the unit against the rule.
    fn check_latency(s: &Screen, snap: &Snapshot, p: Panel, allowed: &mut BTreeSet<String>) {
        let head: Vec<String> = s
            .span(p.y0 + 1, p.x0 + 1, p.x1)
            .split_whitespace()
            .map(String::from)
            .collect();
        let mut cols: Vec<(String, Option<String>)> = Vec::new();
        let mut it = head.into_iter();
        while let Some(t) = it.next() {
            if t == "n" {
                cols.push((t, None));
            } else {
                let unit = it
                    .next()
                    .unwrap_or_else(|| panic!("{t} has no unit in\n{}", s.text()));
                cols.push((t, Some(unit)));
            }
        }
        assert!(cols.iter().any(|c| c.0 == "max"), "{}", s.text());
        for (name, unit) in &cols {
            let Some(unit) = unit else { continue };
            let i = ["p50", "p99", "max"]
                .iter()
                .position(|c| c == name)
                .unwrap();
            let values: Vec<u64> = snap
                .latency
                .iter()
                .flatten()
                .map(|m| [m.p50, m.p99, m.max][i])
                .collect();
            assert_eq!(unit, rule_unit(&values), "the unit of {name}");
        }
        for (r, label) in LATENCY_ROWS.iter().enumerate() {
            let text = s.span(p.y0 + 2 + r, p.x0 + 1, p.x1);
            let rest = text
                .strip_prefix(label)
                .unwrap_or_else(|| panic!("{label:?} not at the start of {text:?}"));
            let got: Vec<&str> = rest.split_whitespace().collect();
            let want: Vec<String> = cols
                .iter()
                .map(|(name, unit)| match (&snap.latency[r], unit) {
                    (None, None) => "0".to_string(),
                    (None, Some(_)) => "—".to_string(),
                    (Some(m), None) => m.n.to_string(),
                    (Some(m), Some(u)) => {
                        let v = match name.as_str() {
                            "p50" => m.p50,
                            "p99" => m.p99,
                            _ => m.max,
                        };
                        oracle(v, u)
                    }
                })
                .collect();
            assert_eq!(got, want, "{label}: cut or wrong figures in\n{}", s.text());
            allowed.extend(want);
        }
    }

    fn check_counters(s: &Screen, snap: &Snapshot, p: Panel, allowed: &mut BTreeSet<String>) {
        let c = &snap.counters;
        let want = [
            ("states", c.states),
            ("torques", c.torques),
            ("rehearsals", c.pairer.rehearsals),
            ("states lost", c.pairer.states_lost),
            ("torques lost", c.pairer.torques_lost),
            ("plant incarnations", c.pairer.plant_incarnations),
            ("max QP sweeps (window)", u64::from(c.qp_sweeps_max)),
            ("QP limit hits (window)", c.qp_limit_hits),
        ];
        for (label, v) in want {
            let found = (p.y0 + 1..p.y1).any(|y| {
                let t = s.span(y, p.x0 + 1, p.x1);
                t.strip_prefix(label).is_some_and(|rest| {
                    rest.starts_with(' ')
                        && rest.split_whitespace().collect::<Vec<_>>() == [v.to_string()]
                })
            });
            assert!(found, "counter {label} = {v} not whole in\n{}", s.text());
            allowed.insert(v.to_string());
        }
    }

    /// A chart: its title says the x axis, its x and y labels are whole and right, nothing
    /// but the plot (braille or blank) is drawn right of the y axis above the x axis.
    fn check_chart(
        s: &Screen,
        p: Panel,
        data: &[&[(f64, f64)]],
        x_meaning: &str,
        win: &str,
    ) -> Vec<String> {
        let title = s.span(p.y0, p.x0, p.x1 + 1);
        assert!(title.contains(x_meaning), "{title:?} lacks {x_meaning:?}");
        for y in p.y0 + 1..=p.y1 {
            assert!(
                !s.span(y, p.x0, p.x1 + 1).contains("before"),
                "an axis title in the chart's row {y}:\n{}",
                s.text()
            );
        }
        // the axes' corner
        let (ax, ay) = (p.y0 + 1..p.y1)
            .find_map(|y| {
                (p.x0 + 1..p.x1)
                    .find(|&x| s.rows[y][x] == '└')
                    .map(|x| (x, y))
            })
            .unwrap_or_else(|| panic!("no axes in\n{}", s.text()));
        assert_eq!(ay + 2, p.y1, "the x labels are the chart's last row");
        let x_labels: Vec<String> = s
            .span(ay + 1, p.x0 + 1, p.x1)
            .split_whitespace()
            .map(String::from)
            .collect();
        let w: f64 = win.parse().unwrap();
        assert_eq!(
            x_labels,
            [format!("{}", -w), format!("{}", -w / 2.0), "0".to_string()],
            "x labels"
        );
        let [lo, hi] = y_bounds(data);
        let want_y = [lo, (lo + hi) / 2.0, hi].map(|v| format!("{v:.3}"));
        let mut got_y: Vec<String> = (p.y0 + 1..ay)
            .map(|y| s.span(y, p.x0 + 1, ax).trim().to_string())
            .filter(|t| !t.is_empty())
            .collect();
        got_y.reverse();
        assert_eq!(got_y, want_y, "y labels in\n{}", s.text());
        for y in p.y0 + 1..ay {
            for x in ax + 1..p.x1 {
                let ch = s.rows[y][x];
                assert!(
                    ch == ' ' || ('\u{2800}'..='\u{28FF}').contains(&ch),
                    "{ch:?} over the plot at ({x}, {y}):\n{}",
                    s.text()
                );
            }
        }
        x_labels.into_iter().chain(want_y).collect()
    }

    /// Every rule at once on one frame: what is hidden is named with the size that shows it
    /// (and that size does), what is shown is whole and right, and no number on the screen
    /// is other than one the model holds (formatted in its unit), a label, or a size.
    fn check(s: &Screen, hd: &Header, snap: &Snapshot, depth: u32) {
        let (hidden, needs) = hidden_parts(s);
        assert_eq!(hidden, s.plan.hidden, "{}", s.text());
        let named = |part: &str| hidden.iter().any(|h| h == part);
        let mut allowed: BTreeSet<String> = BTreeSet::new();
        let win = snap.window_s.to_string();
        let x_meaning = if matches!(hd.presence, Presence::Left { .. }) {
            "s before the pair left"
        } else {
            "s before now"
        };
        for (title, part, data) in [
            (" θ", "θ chart", vec![&snap.theta[..], &snap.r[..]]),
            (" u ", "u chart", vec![&snap.u[..]]),
        ] {
            match find_panel(s, title) {
                Some(p) => {
                    assert!(!named(part), "{part} shown and named hidden:\n{}", s.text());
                    allowed.extend(check_chart(s, p, &data, x_meaning, &win));
                }
                None => assert!(named(part), "{part} missing, not named:\n{}", s.text()),
            }
        }
        match find_panel(s, " counters ") {
            Some(p) => {
                assert!(!named("counters panel"), "{}", s.text());
                check_counters(s, snap, p, &mut allowed);
            }
            None => assert!(named("counters panel"), "counters missing:\n{}", s.text()),
        }
        match find_panel(s, " latency") {
            Some(p) => {
                assert!(!named("latency panel"), "{}", s.text());
                check_latency(s, snap, p, &mut allowed);
                let head = s.span(p.y0 + 1, p.x0 + 1, p.x1);
                let shown: Vec<&str> = head
                    .split_whitespace()
                    .filter(|t| ["n", "p50", "p99", "max"].contains(t))
                    .collect();
                let dropped: Vec<String> = hidden
                    .iter()
                    .filter_map(|h| {
                        h.strip_prefix("latency columns ")
                            .or(h.strip_prefix("latency column "))
                    })
                    .flat_map(|l| l.split('/').map(String::from).collect::<Vec<_>>())
                    .collect();
                for c in ["n", "p50", "p99", "max"] {
                    assert!(
                        shown.contains(&c) != dropped.iter().any(|d| d == c),
                        "column {c}: shown {shown:?}, named hidden {dropped:?}\n{}",
                        s.text()
                    );
                }
            }
            None => assert!(named("latency panel"), "latency missing:\n{}", s.text()),
        }
        // the header's figures
        if let Some(m) = &snap.last_state {
            allowed.insert(format!("{:.3}", m.period_ns as f64 * 1e-6));
            allowed.insert(m.seq.to_string());
        }
        allowed.insert(win.clone());
        allowed.insert(hd.refresh_ms.to_string());
        match hd.presence {
            Presence::Waiting { for_s, limit_s } => {
                allowed.extend([for_s.to_string(), limit_s.to_string()]);
            }
            Presence::Live => {}
            Presence::Left { ago_s } => {
                allowed.insert(ago_s.to_string());
            }
        }
        allowed.extend([s.w.to_string(), s.h.to_string()]);
        if let Some((nw, nh)) = needs {
            allowed.extend([nw.to_string(), nh.to_string()]);
        }
        for y in 0..s.rows.len() {
            for t in numbers(&s.row(y)) {
                assert!(
                    allowed.contains(&t),
                    "{t:?} on row {y} is no figure of the model (cut?):\n{}",
                    s.text()
                );
            }
        }
        match needs {
            Some((nw, nh)) if depth == 0 => {
                assert!((nw, nh) > (0, 0));
                let all = render(nw, nh, hd, snap);
                assert!(
                    all.plan.hidden.is_empty() && !all.text().contains("hidden"),
                    "at the size named, {nw}×{nh}, still hidden: {:?}\n{}",
                    all.plan.hidden,
                    all.text()
                );
                check(&all, hd, snap, 1);
            }
            Some(_) => {}
            None => assert!(s.plan.hidden.is_empty()),
        }
    }

    const SIZES: [(u16, u16); 5] = [(80, 24), (60, 20), (40, 12), (110, 34), (200, 50)];

    fn presences() -> [Presence; 3] {
        [
            Presence::Live,
            Presence::Left { ago_s: 12 },
            Presence::Waiting {
                for_s: 3,
                limit_s: 30,
            },
        ]
    }

    #[test]
    fn large_figures_show_whole_at_every_size_or_are_named_hidden() {
        // all under 10 ms: every column in µs, 3563.324 and 9934.587 whole wherever shown
        let s = big((9_934_587, 9_999_000));
        for (w, h) in SIZES {
            for pr in presences() {
                let hd = header(pr);
                let scr = render(w, h, &hd, &s);
                check(&scr, &hd, &s, 0);
                if scr.plan.latency.is_some() {
                    let text = scr.text();
                    assert!(text.contains("3563.324"), "{w}×{h}:\n{text}");
                    assert!(!text.contains(" 563.324"), "{w}×{h}:\n{text}");
                    if !scr.plan.hidden.iter().any(|x| x.contains("p99")) {
                        assert!(text.contains("9934.587"), "{w}×{h}:\n{text}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_column_over_9999_999_us_rescales_to_ms_and_over_9999_999_ms_to_s() {
        // p99 19934.587 µs: the p99 column in ms (19.935); max 123 s: the max column in s
        let s = big((19_934_587, 123_456_789_012));
        for (w, h) in SIZES {
            let hd = header(Presence::Live);
            let scr = render(w, h, &hd, &s);
            check(&scr, &hd, &s, 0);
            let text = scr.text();
            assert!(!text.contains("934.587"), "{w}×{h}:\n{text}");
            if scr.plan.latency.is_some() {
                assert!(text.contains("max s"), "{w}×{h}:\n{text}");
                assert!(text.contains("123.457"), "{w}×{h}:\n{text}");
                assert!(text.contains("0.004"), "3563.324 µs in s: {w}×{h}:\n{text}");
                if !scr.plan.hidden.iter().any(|x| x.contains("p99")) {
                    assert!(text.contains("p99 ms") && text.contains("19.935"), "{text}");
                }
            }
        }
        let s = big((19_934_587, 25_000_123));
        let scr = render(200, 50, &header(Presence::Live), &s);
        let text = scr.text();
        for want in [
            "p50 µs", "p99 ms", "max ms", "3.563", "19.935", "25.000", "12.300",
        ] {
            assert!(text.contains(want), "{want:?} missing:\n{text}");
        }
    }

    #[test]
    fn what_each_size_hides_is_named_with_the_size_that_shows_it() {
        let s = big((9_934_587, 9_999_000));
        let hd = header(Presence::Live);
        let at = |w, h| render(w, h, &hd, &s).plan;
        // 200×50 and 110×34 show everything
        assert!(at(200, 50).hidden.is_empty());
        assert!(at(110, 34).hidden.is_empty(), "{:?}", at(110, 34).hidden);
        // 80×24: too narrow for the counters beside the whole table
        let p = at(80, 24);
        assert!(!p.hidden.is_empty());
        assert!(
            p.latency.is_some() && p.counters.is_some(),
            "{:?}",
            p.hidden
        );
        let scr = render(40, 12, &hd, &s);
        assert!(scr.text().contains("terminal 40×12:"), "{}", scr.text());
        let needs = scr.plan.needs;
        assert!(at(needs.0, needs.1).hidden.is_empty());
    }

    #[test]
    fn no_text_is_drawn_over_the_plots() {
        let s = big((9_934_587, 9_999_000));
        for pr in presences() {
            let hd = header(pr);
            let scr = render(110, 34, &hd, &s);
            assert!(scr.plan.theta.is_some() && scr.plan.u.is_some());
            // check_chart looks at every plot cell
            check(&scr, &hd, &s, 0);
        }
    }

    #[test]
    fn every_size_keeps_the_rules() {
        let s = big((19_934_587, 25_000_123));
        let empty = Snapshot {
            window_s: 7.0,
            ..Snapshot::default()
        };
        for snap in [&s, &empty] {
            for w in (20..=230).step_by(7) {
                for h in (5..=64).step_by(4) {
                    for pr in presences() {
                        let hd = header(pr);
                        let scr = render(w, h, &hd, snap);
                        check(&scr, &hd, snap, 0);
                    }
                }
            }
        }
    }

    #[test]
    fn the_screen_shows_every_figure_with_its_unit() {
        let s = Snapshot {
            window_s: 10.0,
            theta: vec![(-5.0, 0.1), (-1.0, 0.4)],
            r: vec![(-5.0, 0.5), (-1.0, 0.5)],
            u: vec![(-5.0, 2.0), (-1.0, -3.0)],
            counters: Counters {
                states: 1234,
                torques: 1233,
                qp_limit_hits: 3,
                ..Counters::default()
            },
            latency: [sum(99, 12_300, 45_601, 78_900), None, None, None, None],
            last_state: None,
        };
        let hd = header(Presence::Live);
        let scr = render(120, 40, &hd, &s);
        check(&scr, &hd, &s, 0);
        let text = scr.text();
        for want in [
            "domain dom-x",
            "plant: attached",
            "controller: absent",
            "θ (rad) and r",
            "x: s before now",
            "u (N·m)",
            "p50 µs",
            "p99 µs",
            "max µs",
            "state latency",
            "|period error|",
            "12.300",
            "45.601",
            "78.900",
            "QP limit hits (window)",
            "live, redrawn every 250 ms",
        ] {
            assert!(text.contains(want), "{want:?} missing from\n{text}");
        }
        assert!(!text.contains("hidden"), "{text}");
    }

    #[test]
    fn waiting_and_left_are_said() {
        let s = Snapshot {
            window_s: 10.0,
            ..Snapshot::default()
        };
        let text = render(
            120,
            40,
            &header(Presence::Waiting {
                for_s: 3,
                limit_s: 30,
            }),
            &s,
        )
        .text();
        assert!(
            text.contains("waiting for the pair in domain dom-x (3 s, giving up after 30 s)"),
            "{text}"
        );
        let text = render(120, 40, &header(Presence::Left { ago_s: 7 }), &s).text();
        assert!(
            text.contains("the pair left domain dom-x 7 s ago"),
            "{text}"
        );
        assert!(text.contains("s before the pair left"), "{text}");
    }

    #[test]
    fn a_terminal_too_small_for_anything_says_so() {
        let s = big((9_934_587, 9_999_000));
        for (w, h) in [(20, 5), (30, 6), (24, 8)] {
            let scr = render(w, h, &header(Presence::Live), &s);
            let text = scr.text();
            assert!(text.contains(&format!("terminal {w}×{h}:")), "{text}");
            check(&scr, &header(Presence::Live), &s, 0);
        }
        // even smaller: nothing panics
        for (w, h) in [(1, 1), (5, 2), (12, 3), (0, 0)] {
            let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
            t.draw(|f| draw(f, &header(Presence::Live), &s)).unwrap();
        }
    }

    #[test]
    fn units_round_half_up_and_rescale_past_four_digits() {
        use crate::monitor::layout::Unit;
        assert_eq!(Unit::Us.format(3_563_324), "3563.324");
        assert_eq!(Unit::Ms.format(19_934_587), "19.935");
        assert_eq!(Unit::Ms.format(1_499), "0.001");
        assert_eq!(Unit::Ms.format(1_500), "0.002");
        assert_eq!(Unit::S.format(123_456_789_012), "123.457");
        assert_eq!(Unit::Us.format(u64::MAX), "18446744073709551.615");
        let f = |v: &[u64]| Unit::fitting(v.iter().copied());
        assert_eq!(f(&[]), Unit::Us);
        assert_eq!(f(&[9_999_999]), Unit::Us);
        assert_eq!(f(&[10_000_000]), Unit::Ms);
        assert_eq!(f(&[5, 9_999_999_499]), Unit::Ms);
        // rounds to 10000.000 ms: seconds
        assert_eq!(f(&[9_999_999_500]), Unit::S);
        assert_eq!(Unit::S.format(9_999_999_500), "10.000");
    }

    #[test]
    fn y_bounds_cover_the_data_with_a_margin() {
        assert_eq!(y_bounds(&[]), [-1.0, 1.0]);
        let [lo, hi] = y_bounds(&[&[(0.0, 1.0), (1.0, 3.0)], &[(0.0, -1.0)]]);
        assert!(
            (lo + 1.2).abs() < 1e-12 && (hi - 3.2).abs() < 1e-12,
            "{lo} {hi}"
        );
        let [lo, hi] = y_bounds(&[&[(0.0, 0.5)]]);
        assert!(lo < 0.5 && hi > 0.5);
    }
}
