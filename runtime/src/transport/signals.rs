//! The processes' SIGINT/SIGTERM handler: a latched flag (see the [module docs](super#signals)).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use super::TransportError;

static TERMINATION: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Installs the SIGINT/SIGTERM handler of the processes (idempotent; see the module docs):
/// the signals set the flag that [`termination_requested`] reads; a SIGINT that arrives when
/// the flag is already set ends the process with status 130 (a second Ctrl-C).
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
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(sig, Arc::clone(&flag))?;
            }
            Ok(())
        };
        if let Err(e) = register() {
            result = Err(TransportError::Signals(e));
        }
        flag
    });
    result
}

/// True once SIGINT or SIGTERM has been received by this process (latched: stays true), after
/// [`install_termination_handler`]. One relaxed atomic load: no lock, no system call, no
/// allocation.
#[inline]
pub fn termination_requested() -> bool {
    TERMINATION.get().is_some_and(|f| f.load(Ordering::Relaxed))
}
