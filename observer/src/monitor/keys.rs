//! The keyboard, read directly from the controlling terminal (`/dev/tty`, in the raw mode
//! ratatui set) with `poll(2)`: q, Q, Esc and Ctrl-C leave, and a terminal that hangs up
//! (closed window, killed tmux session) is seen as such. crossterm's own event reader is not
//! used: on a hung-up terminal its read loop never returns (0.29: `read` gives EOF or EIO
//! forever and the loop only stops on a parsed event), which would leave the monitor spinning
//! with its node in the domain.

use std::fs::File;
use std::io::{ErrorKind, Read};
use std::os::fd::AsRawFd;
use std::time::Duration;

/// What a wait on the keyboard found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// Nothing that matters (no key, another key, or a signal arrived).
    Nothing,
    /// A key that leaves.
    Quit,
    /// The terminal hung up.
    Hangup,
}

/// True if the bytes of one read hold a key that leaves: `q`, `Q`, Ctrl-C (0x03, a key in
/// raw mode), or an Esc on its own. An escape sequence (an arrow key, a function key: ESC
/// followed by `[` or `O` and the rest of the sequence in the same read) is skipped; ESC and
/// another byte is Alt plus that key (Alt-q leaves too).
pub fn quits(bytes: &[u8]) -> bool {
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'q' | b'Q' | 0x03 => return true,
            0x1b if i + 1 == bytes.len() => return true,
            0x1b if bytes[i + 1] == b'[' => {
                // CSI: parameters and intermediates, then one final byte 0x40..=0x7e
                i += 2;
                while i < bytes.len() && !(0x40..=0x7e).contains(&bytes[i]) {
                    i += 1;
                }
            }
            0x1b if bytes[i + 1] == b'O' => i += 2, // SS3: one more byte
            _ => {}
        }
        i += 1;
    }
    false
}

/// The controlling terminal, opened for reading.
#[derive(Debug)]
pub struct Keyboard {
    tty: File,
}

impl Keyboard {
    /// Opens `/dev/tty`.
    pub fn open() -> std::io::Result<Self> {
        Ok(Self {
            tty: File::open("/dev/tty")?,
        })
    }

    /// Waits up to `timeout` for a key (a signal ends the wait early: [`Input::Nothing`]).
    pub fn wait(&mut self, timeout: Duration) -> Input {
        let mut fds = libc::pollfd {
            fd: self.tty.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: `fds` is one valid pollfd for the duration of the call.
        let n = unsafe { libc::poll(&mut fds, 1, ms) };
        if n < 0 {
            // EINTR: a signal (SIGTERM, SIGWINCH, ...); the caller looks at its flags
            return Input::Nothing;
        }
        if n == 0 {
            return Input::Nothing;
        }
        if fds.revents & libc::POLLIN != 0 {
            let mut buf = [0u8; 64];
            return match self.tty.read(&mut buf) {
                Ok(0) => Input::Hangup,
                Ok(k) if quits(&buf[..k]) => Input::Quit,
                Ok(_) => Input::Nothing,
                Err(e) if matches!(e.kind(), ErrorKind::Interrupted | ErrorKind::WouldBlock) => {
                    Input::Nothing
                }
                Err(_) => Input::Hangup, // EIO: the terminal is gone
            };
        }
        if fds.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
            return Input::Hangup;
        }
        Input::Nothing
    }
}

#[cfg(test)]
mod tests {
    use super::quits;

    #[test]
    fn quit_keys_and_escape_sequences() {
        for leaves in [
            &b"q"[..],
            b"Q",
            b"\x03",
            b"\x1b",
            b"abcq",
            b"\x1b[Aq",
            b"\x1bq",
        ] {
            assert!(quits(leaves), "{leaves:?}");
        }
        for stays in [
            &b""[..],
            b"a",
            b"\x1b[A",    // up arrow
            b"\x1b[1;5C", // Ctrl-right
            b"\x1bOP",    // F1
            b"\x1b[15~",  // F5
            b"\x1b[A\x1b[B",
            b"x\x1bOQ",
        ] {
            assert!(!quits(stays), "{stays:?}");
        }
    }
}
