//! `pendulum design` (and `controller-proc design`, which runs it): the whole design, readable or as one JSON object.

use anyhow::Result;
use clap::Args;
use nalgebra::DMatrix;

use runtime::cli::DesignFlags;

/// Flags of `design`.
#[derive(Debug, Args)]
pub struct DesignCmd {
    #[command(flatten)]
    design: DesignFlags,
    /// Print one JSON object instead of the readable form.
    #[arg(long)]
    json: bool,
}

fn matrix(name: &str, m: &DMatrix<f64>) -> String {
    let mut s = format!("{name} ({}x{}):\n", m.nrows(), m.ncols());
    for i in 0..m.nrows() {
        s.push_str("  ");
        for j in 0..m.ncols() {
            s.push_str(&format!("{:>14.6}", m[(i, j)]));
        }
        s.push('\n');
    }
    s
}

fn cpx(z: &[f64; 2]) -> String {
    if z[1].abs() <= 1e-9 * z[0].abs().max(1.0) {
        format!("{:.6}", z[0])
    } else {
        format!("{:.6}{:+.6}j", z[0], z[1])
    }
}

impl DesignCmd {
    /// Prints the design.
    pub fn run(self) -> Result<()> {
        let d = self.design.design()?;
        let rep = d.report();
        // each law's closed loop on the linear model (>= 1: not stable with this design)
        let radius: std::collections::BTreeMap<&str, f64> = common::LawKind::ALL
            .iter()
            .map(|&k| (k.name(), common::laws::closed_loop_radius(k, &d)))
            .collect();
        if self.json {
            let mut v = serde_json::to_value(&rep)?;
            v["law_spectral_radius"] = serde_json::to_value(&radius)?;
            println!("{v}");
            return Ok(());
        }
        let dm = |rows: &[Vec<f64>]| DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j]);
        let mut out = String::new();
        out.push_str(&format!(
            "design: model {} (w0 = {} rad/s, Ts = {} s), Np = {}, Nc = {}, r = {}, observer {}\n\n",
            rep.model, rep.omega0, rep.ts, rep.np, rep.nc, rep.r, rep.observer_rule
        ));
        out.push_str(&matrix("Ap", &DMatrix::from_fn(2, 2, |i, j| rep.ap[i][j])));
        out.push_str(&format!(
            "Bp: [{:.6}, {:.6}]\nCp: [{}, {}]\n\n",
            rep.bp[0], rep.bp[1], rep.cp[0], rep.cp[1]
        ));
        out.push_str(&matrix("augmented A", &dm(&rep.a)));
        out.push_str(&format!(
            "augmented B: [{:.6}, {:.6}, {:.6}]\n\n",
            rep.b[0], rep.b[1], rep.b[2]
        ));
        out.push_str(&matrix("F", &dm(&rep.f)));
        out.push_str(&matrix("Phi", &dm(&rep.phi)));
        out.push_str(&matrix("H = Phi'Phi + rI", &dm(&rep.h)));
        out.push_str(&format!(
            "\nKy   = {:.6}\nKmpc = [{:.6}, {:.6}, {:.6}]\n",
            rep.ky, rep.kmpc[0], rep.kmpc[1], rep.kmpc[2]
        ));
        let cl: Vec<String> = rep.closed_loop_eigenvalues.iter().map(cpx).collect();
        out.push_str(&format!(
            "eig(A - B Kmpc) = {} (spectral radius {:.6})\n\n",
            cl.join(", "),
            rep.closed_loop_spectral_radius
        ));
        let op: Vec<String> = rep.observer_poles.iter().map(cpx).collect();
        out.push_str(&format!(
            "observer L = [{:.6}, {:.6}], poles eig(Ap - L Cp) = {}\n\n",
            rep.l_ob[0],
            rep.l_ob[1],
            op.join(", ")
        ));
        out.push_str(&format!(
            "predictive PID (M = 0): beta = [{:.6}, {:.6}, {:.6}], kp = {:.6}, ki = {:.6}, kd = {:.6}\n",
            rep.pid_beta[0], rep.pid_beta[1], rep.pid_beta[2], rep.pid_kp_ki_kd[0], rep.pid_kp_ki_kd[1], rep.pid_kp_ki_kd[2]
        ));
        let pl: Vec<String> = rep.ppid_closed_loop_eigenvalues.iter().map(cpx).collect();
        out.push_str(&format!(
            "ppid loop on the linear plant: eig = {} (spectral radius {:.6}: {})\n",
            pl.join(", "),
            rep.ppid_spectral_radius,
            if rep.ppid_spectral_radius < 1.0 {
                "stable"
            } else {
                "NOT stable"
            }
        ));
        out.push_str(&format!("ppid-eq gamma = {:.6}\n", rep.gamma_eq));
        let laws: Vec<String> = common::LawKind::ALL
            .iter()
            .map(|k| {
                let rho = radius[k.name()];
                format!(
                    "{} {rho:.4} ({})",
                    k.name(),
                    if rho < 1.0 { "stable" } else { "NOT stable" }
                )
            })
            .collect();
        out.push_str(&format!(
            "closed loop on the linear model, spectral radius per law: {}\n",
            laws.join(", ")
        ));
        out.push_str(&format!(
            "ppid-bank (M = {}): beta = [{:.6}, {:.6}, {:.6}]\n",
            rep.bank_m, rep.bank_beta[0], rep.bank_beta[1], rep.bank_beta[2]
        ));
        print!("{out}");
        Ok(())
    }
}
