//! The monitor's screen: one frame drawn from a [`Snapshot`] and the [`Header`] (ratatui
//! widgets only; tested on ratatui's in-memory `TestBackend`).

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table};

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

fn attached(yes: bool) -> Span<'static> {
    if yes {
        Span::styled("attached", Style::new().fg(Color::Green))
    } else {
        Span::styled("absent", Style::new().fg(Color::Red))
    }
}

fn header_lines(h: &Header, s: &Snapshot) -> Vec<Line<'static>> {
    let (period, k) = match &s.last_state {
        Some(m) => (
            format!("{:.3} ms", m.period_ns as f64 * 1e-6),
            m.seq.to_string(),
        ),
        None => ("—".to_string(), "—".to_string()),
    };
    let first = Line::from(vec![
        Span::raw(format!("domain {}", h.domain)).bold(),
        Span::raw("   plant: "),
        attached(h.plant),
        Span::raw("   controller: "),
        attached(h.controller),
        Span::raw(format!(
            "   period {period}   k {k}   window {} s",
            s.window_s
        )),
    ]);
    let keys = "q, Esc or Ctrl-C leaves";
    let status = match h.presence {
        Presence::Waiting { for_s, limit_s } => {
            let limit = if limit_s == 0 {
                "waiting forever".to_string()
            } else {
                format!("giving up after {limit_s} s")
            };
            Span::styled(
                format!(
                    "waiting for the pair in domain {} ({for_s} s, {limit}); {keys}",
                    h.domain
                ),
                Style::new().fg(Color::Yellow),
            )
        }
        Presence::Live => Span::styled(
            format!(
                "live, redrawn every {} ms; {keys} (the pair keeps running)",
                h.refresh_ms
            ),
            Style::new().fg(Color::Green),
        ),
        Presence::Left { ago_s } => Span::styled(
            format!(
                "the pair left domain {} {ago_s} s ago; its last data stays on screen; {keys}",
                h.domain
            ),
            Style::new().fg(Color::Red),
        ),
    };
    vec![first, Line::from(status)]
}

/// y bounds with a margin over every point of the datasets; ±1 without data.
fn y_bounds(series: &[&[(f64, f64)]]) -> [f64; 2] {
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

fn chart<'a>(
    title: &'a str,
    unit: &'a str,
    sets: Vec<Dataset<'a>>,
    data: &[&[(f64, f64)]],
    window_s: f64,
    left: bool,
) -> Chart<'a> {
    let [lo, hi] = y_bounds(data);
    let x_title = if left {
        "s before the pair left"
    } else {
        "s before now"
    };
    Chart::new(sets)
        .block(Block::bordered().title(title))
        .x_axis(
            Axis::default()
                .title(x_title)
                .bounds([-window_s, 0.0])
                .labels([
                    format!("{}", -window_s),
                    format!("{}", -window_s / 2.0),
                    "0".to_string(),
                ]),
        )
        .y_axis(Axis::default().title(unit).bounds([lo, hi]).labels([
            format!("{lo:.3}"),
            format!("{:.3}", (lo + hi) / 2.0),
            format!("{hi:.3}"),
        ]))
        .hidden_legend_constraints((Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)))
}

fn line_set<'a>(name: &'a str, data: &'a [(f64, f64)], color: Color) -> Dataset<'a> {
    Dataset::default()
        .name(name)
        .marker(Marker::Braille)
        .graph_type(GraphType::Line)
        .style(Style::new().fg(color))
        .data(data)
}

fn counter_lines(s: &Snapshot) -> Vec<Line<'static>> {
    let c = &s.counters;
    let mut rows: Vec<(&str, String)> = vec![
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
    rows.into_iter()
        .map(|(k, v)| Line::raw(format!("{k:<24}{v:>12}")))
        .collect()
}

/// ns as µs with three decimals (every ns shows).
fn us(ns: u64) -> String {
    format!("{}.{:03}", ns / 1000, ns % 1000)
}

fn latency_table(s: &Snapshot) -> Table<'static> {
    let cells = |name: &str, v: [String; 4]| {
        let mut c = vec![Cell::from(name.to_string())];
        c.extend(
            v.into_iter()
                .map(|x| Cell::from(Line::from(x).right_aligned())),
        );
        Row::new(c)
    };
    let header = cells("", ["n", "p50 µs", "p99 µs", "max µs"].map(String::from)).bold();
    let rows = LATENCY_ROWS
        .iter()
        .zip(s.latency.iter())
        .map(|(name, sum)| match sum {
            Some(Summary { n, p50, p99, max }) => {
                cells(name, [n.to_string(), us(*p50), us(*p99), us(*max)])
            }
            None => cells(name, ["0", "—", "—", "—"].map(String::from)),
        });
    let w = Constraint::Length;
    Table::new(rows, [w(15), w(7), w(12), w(12), w(12)])
        .header(header)
        .block(Block::bordered().title(format!(
            " latency, last {} s (µs, CLOCK_MONOTONIC; nearest-rank percentiles) ",
            s.window_s
        )))
}

/// Draws one frame.
pub fn draw(frame: &mut Frame, h: &Header, s: &Snapshot) {
    let [top, charts, bottom] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Min(8),
        Constraint::Length(10),
    ])
    .areas(frame.area());
    frame.render_widget(
        Paragraph::new(header_lines(h, s))
            .block(Block::bordered().title(" pendulum-observe monitor ")),
        top,
    );
    let [left_chart, right_chart] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(charts);
    let left = matches!(h.presence, Presence::Left { .. });
    let theta_title = format!(" θ (rad) and r (reference), last {} s ", s.window_s);
    frame.render_widget(
        chart(
            &theta_title,
            "rad",
            vec![
                line_set("θ", &s.theta, Color::Cyan),
                line_set("r", &s.r, Color::Yellow),
            ],
            &[&s.theta, &s.r],
            s.window_s,
            left,
        ),
        left_chart,
    );
    let u_title = format!(" u (N·m), commanded torque, last {} s ", s.window_s);
    frame.render_widget(
        chart(
            &u_title,
            "N·m",
            vec![line_set("u", &s.u, Color::Green)],
            &[&s.u],
            s.window_s,
            left,
        ),
        right_chart,
    );
    let [counters, latency] =
        Layout::horizontal([Constraint::Length(40), Constraint::Min(20)]).areas(bottom);
    frame.render_widget(
        Paragraph::new(counter_lines(s)).block(Block::bordered().title(" counters ")),
        counters,
    );
    frame.render_widget(latency_table(s), latency);
}

/// Runs of points to keep per chart for a terminal `width` columns wide (a chart is half of
/// it, two braille dots per cell, one low and one high point per run).
pub fn buckets(width: u16) -> usize {
    usize::from(width).max(40)
}

#[cfg(test)]
mod tests {
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    use super::*;
    use crate::monitor::model::Counters;

    fn screen(h: &Header, s: &Snapshot) -> String {
        let mut t = Terminal::new(TestBackend::new(120, 40)).unwrap();
        t.draw(|f| draw(f, h, s)).unwrap();
        let buf = t.backend().buffer();
        let mut out = String::new();
        for y in 0..buf.area.height {
            for x in 0..buf.area.width {
                out.push_str(buf[(x, y)].symbol());
            }
            out.push('\n');
        }
        out
    }

    fn header(presence: Presence) -> Header<'static> {
        Header {
            domain: "dom-1",
            plant: true,
            controller: false,
            presence,
            refresh_ms: 250,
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
            latency: [
                Some(Summary {
                    n: 99,
                    p50: 12_300,
                    p99: 45_601,
                    max: 78_900,
                }),
                None,
                None,
                None,
                None,
            ],
            last_state: None,
        };
        let text = screen(&header(Presence::Live), &s);
        for want in [
            "domain dom-1",
            "plant: attached",
            "controller: absent",
            "θ (rad) and r",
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
        let states = text
            .lines()
            .find_map(|l| {
                let rest = l.split_once("│states ")?.1;
                rest.split_whitespace().next()?.parse::<u64>().ok()
            })
            .unwrap_or_else(|| panic!("no states counter in\n{text}"));
        assert_eq!(states, 1234);
    }

    #[test]
    fn waiting_and_left_are_said() {
        let s = Snapshot {
            window_s: 10.0,
            ..Snapshot::default()
        };
        let text = screen(
            &header(Presence::Waiting {
                for_s: 3,
                limit_s: 30,
            }),
            &s,
        );
        assert!(
            text.contains("waiting for the pair in domain dom-1 (3 s, giving up after 30 s)"),
            "{text}"
        );
        let text = screen(&header(Presence::Left { ago_s: 7 }), &s);
        assert!(
            text.contains("the pair left domain dom-1 7 s ago"),
            "{text}"
        );
        assert!(text.contains("s before the pair left"), "{text}");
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
