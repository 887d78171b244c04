//! `controller-proc clean`: removes what runs left behind in a domain (after a SIGKILL, a
//! crash, a power cut), refusing while a live process uses it.

use anyhow::Result;
use clap::Args;
use runtime::cli::UsageError;

/// Flags of `clean`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["domain", "dead"])))]
pub struct CleanCmd {
    /// Remove the files of this domain (refused while a process of it is alive).
    #[arg(long)]
    domain: Option<String>,
    /// Remove the files of every domain on this machine whose processes are all dead.
    #[arg(long)]
    dead: bool,
}

fn print(domain: &str, c: &runtime::transport::Cleaned) {
    for p in &c.removed {
        println!("removed {}", p.display());
    }
    println!(
        "domain {domain}: {} files removed{}",
        c.removed.len(),
        if c.left.is_empty() {
            String::new()
        } else {
            format!(", {} left (owned by another user)", c.left.len())
        }
    );
}

impl CleanCmd {
    /// Cleans.
    pub fn run(self) -> Result<()> {
        if let Some(d) = &self.domain {
            runtime::transport::validate_domain(d).map_err(|e| UsageError(format!("{e:#}")))?;
            let c = runtime::transport::clean_domain(d)?;
            print(d, &c);
            return Ok(());
        }
        let domains = runtime::transport::domains_with_files();
        let mut cleaned = 0;
        for d in &domains {
            match runtime::transport::live_nodes(d) {
                Ok(live) if live.is_empty() => {
                    let c = runtime::transport::clean_domain(d)?;
                    print(d, &c);
                    cleaned += 1;
                }
                Ok(live) => println!(
                    "domain {d}: in use by {} live process(es), kept",
                    live.len()
                ),
                Err(e) => println!("domain {d}: {e:#}, kept"),
            }
        }
        println!("{cleaned} of {} domains with files cleaned", domains.len());
        Ok(())
    }
}
