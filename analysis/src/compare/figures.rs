//! The traces of Fig. 2 and Fig. 3: `ppid` and `gpc` on the ramp and the step, from the
//! plant's `trace.csv` of a two-process run, else from an offline simulation.

use anyhow::{Context, Result, anyhow};
use common::sim::simulate;
use common::{
    Design, DesignParams, LawConfig, LawKind, ModelKind, PlantKind, PlantParams, Scenario,
};

use crate::compare::Comparison;
use crate::run::Run;

/// The laws the paper's Fig. 2/3 show, in drawing order.
pub const FIGURE_LAWS: [LawKind; 2] = [LawKind::Ppid, LawKind::Gpc];

/// Where a two-process trace came from: its run's model and period.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceRun {
    /// Model name.
    pub model: String,
    /// Sample period, ns.
    pub period_ns: f64,
}

/// One law's trace for a figure: time (s), r, y (rad), u (torque), and where it came from.
#[derive(Debug, Clone)]
pub struct Trace {
    /// The law.
    pub law: LawKind,
    /// t, s (the plant's sample time k·Ts).
    pub t: Vec<f64>,
    /// Reference r, rad.
    pub r: Vec<f64>,
    /// Output y = θ, rad.
    pub y: Vec<f64>,
    /// Torque u.
    pub u: Vec<f64>,
    /// "two-process run DIR" or "offline simulation".
    pub source: String,
    /// Short form for the title: "comparison run", "extra run" or "offline simulation".
    pub kind: &'static str,
    /// Length of the whole run, s (the figure may show less).
    pub run_s: f64,
    /// Two-process: the run's model and period; `None` for a simulation.
    pub run: Option<TraceRun>,
}

/// Reads t, r, y, u of the run's `trace.csv`, the first `seconds`.
fn read_trace(run: &Run, seconds: f64, kind: &'static str) -> Result<Trace> {
    let path = run.trace_path();
    let table = runfiles::trace::Table::read(&path)?;
    let col = |n: &str| table.col(n).with_context(|| path.display().to_string());
    let (ct, cr, cy, cu) = (col("t")?, col("r")?, col("y")?, col("u")?);
    let mut tr = Trace {
        law: run.law(),
        t: vec![],
        r: vec![],
        y: vec![],
        u: vec![],
        source: format!("two-process run {}", run.dir().display()),
        kind,
        run_s: run.report().cycles as f64 * run.period_ns() as f64 / 1e9,
        run: Some(TraceRun {
            model: run.model().to_string(),
            period_ns: run.period_ns() as f64,
        }),
    };
    for v in &table.rows {
        if v[ct] > seconds + 1e-9 {
            break;
        }
        tr.t.push(v[ct]);
        tr.r.push(v[cr]);
        tr.y.push(v[cy]);
        tr.u.push(v[cu]);
    }
    Ok(tr)
}

/// The offline S7 simulation of `law` on the comparison's model and period (paper design,
/// nonlinear plant, x(0) = the runs' x0 or rest) — used only when no run was given.
fn simulated(cmp: &Comparison, law: LawKind, scenario: &str, seconds: f64) -> Result<Trace> {
    let f = cmp.first();
    let model = ModelKind::from_name(f.model()).unwrap_or(ModelKind::Inverted);
    let ts = f.period_ns() as f64 / 1e9;
    let d = Design::new(DesignParams::paper_defaults(PlantParams::new(
        model, 2.5, ts,
    )?))?;
    let sc = Scenario::from_name(scenario, None, None)
        .ok_or_else(|| anyhow!("unknown scenario {scenario}"))??;
    let x0 = f.x0().unwrap_or([0.0, 0.0]);
    let mut l = common::laws::build(law, &d, &LawConfig::default())?;
    let n = (seconds / ts).round() as u64 + 1;
    let recs = simulate(d.params.plant, PlantKind::Nonlinear, l.as_mut(), &sc, n, x0);
    Ok(Trace {
        law,
        t: recs.iter().map(|r| r.t).collect(),
        r: recs.iter().map(|r| r.r).collect(),
        y: recs.iter().map(|r| r.y).collect(),
        u: recs.iter().map(|r| r.u).collect(),
        source: "offline simulation (controller-proc simulate)".into(),
        kind: "offline simulation",
        run_s: seconds,
        run: None,
    })
}

/// The [`FIGURE_LAWS`] on `scenario`: from the compared runs, else from `extra`, else
/// simulated offline (with a warning).
pub fn traces(cmp: &Comparison, extra: &[Run], scenario: &str, seconds: f64) -> Result<Vec<Trace>> {
    let mut out = Vec::new();
    for law in FIGURE_LAWS {
        let main = cmp
            .rows
            .iter()
            .map(|r| &r.run)
            .find(|r| r.law() == law && r.scenario() == scenario);
        let found = main.map(|r| (r, "the comparison's run")).or_else(|| {
            extra
                .iter()
                .find(|r| r.law() == law && r.scenario() == scenario)
                .map(|r| (r, "a short extra run"))
        });
        out.push(match found {
            Some((run, kind)) => read_trace(run, seconds, kind)?,
            None => {
                eprintln!(
                    "{} compare: warning: no two-process run of {law} on {scenario}: its curve \
                     in the figure is an offline simulation",
                    crate::PROGRAM
                );
                simulated(cmp, law, scenario, seconds)?
            }
        });
    }
    Ok(out)
}
