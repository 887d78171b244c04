//! The processes' SIGINT/SIGTERM/SIGHUP handler: a latched flag (see the [module docs](super#signals)),
//! and the tie to the launcher that started them ([`LAUNCHER_PID_ENV`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use super::TransportError;

static TERMINATION: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The environment variable by which a launcher (`scripts/run.sh`) gives its children its own
/// process id. A process that finds it set to its parent's pid asks the kernel for a SIGTERM
/// when that parent dies (`prctl(PR_SET_PDEATHSIG)`), so a launcher killed by SIGKILL (or any
/// other way) cannot leave two SCHED_FIFO loops running without a supervisor: each stops as on
/// Ctrl-C and writes its results. If the parent is already gone when the process starts (its
/// pid differs from the variable's), the termination flag is raised at once. A launcher sets
/// it for its direct children only (never exported to grandchildren).
pub const LAUNCHER_PID_ENV: &str = "PENDULUM_RT_LAUNCHER_PID";

/// Installs the SIGINT/SIGTERM/SIGHUP handler of the processes (idempotent; see the module
/// docs): the signals set the flag that [`termination_requested`] reads; a SIGINT that arrives
/// when the flag is already set ends the process with status 130 (a second Ctrl-C). SIGHUP (a
/// closed terminal) means exactly what SIGTERM means. Then, if [`LAUNCHER_PID_ENV`] names the
/// parent process, the process follows its launcher (see there).
///
/// signal-hook owns these two signals: every iceoryx2 node of the processes is built with
/// `SignalHandlingMode::Disabled` ([`super::create_node`]), so iceoryx2 installs no handler of
/// its own over this one.
pub fn install_termination_handler() -> Result<(), TransportError> {
    let mut result = Ok(());
    TERMINATION.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let register = || -> std::io::Result<()> {
            // the conditional shutdown first: it acts on the flag as it was before this signal
            signal_hook::flag::register_conditional_shutdown(
                signal_hook::consts::SIGINT,
                130,
                Arc::clone(&flag),
            )?;
            for sig in [
                signal_hook::consts::SIGINT,
                signal_hook::consts::SIGTERM,
                signal_hook::consts::SIGHUP,
            ] {
                signal_hook::flag::register(sig, Arc::clone(&flag))?;
            }
            Ok(())
        };
        if let Err(e) = register() {
            result = Err(TransportError::Signals(e));
        } else if follow_launcher() == Launcher::Gone {
            flag.store(true, Ordering::Relaxed);
        }
        flag
    });
    result
}

/// Whether this process has a launcher to follow, and whether it is still there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Launcher {
    /// [`LAUNCHER_PID_ENV`] is unset or not a pid: nothing is followed.
    None,
    /// The parent is the launcher; the kernel sends SIGTERM when it dies.
    Followed,
    /// The launcher died before we could follow it (we were re-parented already).
    Gone,
}

/// Asks for SIGTERM on the parent's death if [`LAUNCHER_PID_ENV`] names the parent. The check
/// after the `prctl` closes the race with a parent that died in between (the kernel sends the
/// signal only for a death after the call): a parent pid that is no longer the launcher's
/// means it is gone.
fn follow_launcher() -> Launcher {
    let Some(launcher) = std::env::var(LAUNCHER_PID_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<libc::pid_t>().ok())
        .filter(|p| *p > 1)
    else {
        return Launcher::None;
    };
    // SAFETY: prctl(PR_SET_PDEATHSIG, sig) takes an integer signal number; no pointers.
    let rc = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) };
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    if parent == launcher {
        if rc != 0 {
            eprintln!(
                "warning: prctl(PR_SET_PDEATHSIG) failed ({}): this process will not stop by itself if its launcher (pid {launcher}) dies",
                std::io::Error::last_os_error()
            );
        }
        Launcher::Followed
    } else {
        // re-parented (to init or a subreaper) before the prctl: the launcher is gone
        eprintln!(
            "warning: the launcher (pid {launcher}, {LAUNCHER_PID_ENV}) is gone already (parent is pid {parent}): stopping"
        );
        Launcher::Gone
    }
}

/// True once SIGINT or SIGTERM has been received by this process (latched: stays true), after
/// [`install_termination_handler`]. One relaxed atomic load: no lock, no system call, no
/// allocation.
#[inline]
pub fn termination_requested() -> bool {
    TERMINATION.get().is_some_and(|f| f.load(Ordering::Relaxed))
}
