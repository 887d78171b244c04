//! iceoryx2's log messages as the processes' own lines: one line each off the loop, counted
//! (never printed) on the loop's thread.
//!
//! iceoryx2 0.10 prints its warnings and errors with its default logger as multi-line dumps
//! (`[W] …` with the origin's whole `Debug` form on the next lines), straight to stderr, from
//! whichever thread it runs on — the real-time loop's included, when a peer comes or goes.
//! [`install`] replaces that logger (once per process, before the first node): a message from
//! a thread inside its real-time section ([`crate::lifecycle::RtSection`]) only increments a
//! relaxed atomic counter (no allocation, no system call, no lock), read after the loop with
//! [`loop_messages`] and reported in one line by the process; any other message becomes one
//! line `PROGRAM: iceoryx2 warning: MESSAGE (ORIGIN)`, with every newline folded and the
//! origin cut to [`ORIGIN_CHARS`] characters. The level is iceoryx2's `IOX2_LOG_LEVEL` from
//! the environment, else warnings and above.

use std::cell::Cell;
use std::io::Write as _;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2_log::{Log, LogLevel};

/// Longest origin kept in a line (iceoryx2 puts a whole `Debug` dump of the object there).
pub const ORIGIN_CHARS: usize = 120;

static PROGRAM: OnceLock<&'static str> = OnceLock::new();
static LOOP_MESSAGES: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static IN_LOOP: Cell<bool> = const { Cell::new(false) };
}

/// Marks the calling thread as inside (or outside) its real-time section.
pub(crate) fn set_in_loop(on: bool) {
    IN_LOOP.with(|c| c.set(on));
}

/// Messages iceoryx2 logged from a loop thread so far (counted, not printed).
pub fn loop_messages() -> u64 {
    LOOP_MESSAGES.load(Ordering::Relaxed)
}

struct OneLine;

impl Log for OneLine {
    fn log(&self, level: LogLevel, origin: std::fmt::Arguments, message: std::fmt::Arguments) {
        if IN_LOOP.with(Cell::get) {
            LOOP_MESSAGES.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let program = PROGRAM.get().copied().unwrap_or("pendulum-rt");
        let line = one_line(program, level, &origin.to_string(), &message.to_string());
        // one write(2): lines of several threads do not interleave; never panics
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }
}

/// The line of one message: `PROGRAM: iceoryx2 LEVEL: MESSAGE (ORIGIN)`, whitespace runs and
/// newlines folded into single spaces, the origin cut to [`ORIGIN_CHARS`], ending in `\n`.
pub fn one_line(program: &str, level: LogLevel, origin: &str, message: &str) -> String {
    let fold = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut origin = fold(origin);
    if origin.chars().count() > ORIGIN_CHARS {
        origin = origin.chars().take(ORIGIN_CHARS).collect::<String>() + "…";
    }
    let level = match level {
        LogLevel::Trace => "trace",
        LogLevel::Debug => "debug",
        LogLevel::Info => "info",
        LogLevel::Warn => "warning",
        LogLevel::Error => "error",
        LogLevel::Fatal => "fatal error",
    };
    let message = fold(message);
    if origin.is_empty() {
        format!("{program}: iceoryx2 {level}: {message}\n")
    } else {
        format!("{program}: iceoryx2 {level}: {message} ({origin})\n")
    }
}

static LOGGER: OneLine = OneLine;

/// Installs the one-line logger for `program` (idempotent; see the module docs).
pub fn install(program: &'static str) {
    let _ = PROGRAM.set(program);
    iceoryx2_log::set_log_level_from_env_or(LogLevel::Warn);
    let _ = iceoryx2_log::set_logger(&LOGGER);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_multi_line_dump_becomes_one_line_with_a_short_origin() {
        let origin = format!("Node {{\n    id: 7,\n    details: {}\n}}", "x".repeat(300));
        let l = one_line("plant-proc", LogLevel::Warn, &origin, "Unable to\n  remove");
        assert!(
            l.starts_with("plant-proc: iceoryx2 warning: Unable to remove (Node { id: 7,"),
            "{l}"
        );
        assert_eq!(l.matches('\n').count(), 1, "{l}");
        assert!(l.ends_with("…)\n"), "{l}");
        assert_eq!(
            one_line("p", LogLevel::Error, "", "m"),
            "p: iceoryx2 error: m\n"
        );
    }

    #[test]
    fn on_the_loop_thread_a_message_is_only_counted() {
        let before = loop_messages();
        set_in_loop(true);
        LOGGER.log(LogLevel::Warn, format_args!("o"), format_args!("m"));
        set_in_loop(false);
        assert_eq!(loop_messages(), before + 1);
    }
}
