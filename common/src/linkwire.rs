//! The byte form of [`StateSample`] and [`TorqueSample`] on a network link between two hosts
//! (`pendulum-link`, docs/TWO_HOSTS.md): what a zenoh subscriber in any language decodes.
//!
//! Every field in declaration order, little-endian, no padding, no header: a state is
//! [`STATE_LEN`] = 88 bytes, a torque [`TORQUE_LEN`] = 96 bytes. On a little-endian host this is
//! the `#[repr(C)]` layout of the types byte for byte. In Python's `struct` notation:
//!
//! | payload | format      | fields, in order |
//! |---------|-------------|------------------|
//! | state   | `<4Q5d4I`   | seq, publish_ns, period_ns, incarnation, theta, theta_dot, y, omega0, u_applied, model, layout_version, flags, skipped_periods |
//! | torque  | `<6Q3d6I`   | seq, session, incarnation, state_recv_ns, publish_ns, compute_ns, u, r, du, qp_sweeps, flags, layout_version, refusal, skipped, _reserved |
//!
//! `layout_version` is [`WIRE_VERSION`]: a receiver refuses another one ([`LinkDecodeError`])
//! rather than misread it. The stamps (`publish_ns`, `state_recv_ns`) are the sending host's
//! CLOCK_MONOTONIC in ns, as on one host; the fields mean what the types' docs say.

use crate::wire::{StateSample, TorqueSample, WIRE_VERSION};

/// Bytes of an encoded [`StateSample`].
pub const STATE_LEN: usize = 88;
/// Bytes of an encoded [`TorqueSample`].
pub const TORQUE_LEN: usize = 96;

/// Why a payload is not a sample of this layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkDecodeError {
    /// The payload has `got` bytes, the layout `want`.
    Length {
        /// Bytes received.
        got: usize,
        /// Bytes of the layout.
        want: usize,
    },
    /// The payload's `layout_version` is not [`WIRE_VERSION`].
    Version(u32),
}

impl std::fmt::Display for LinkDecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Length { got, want } => {
                write!(f, "payload of {got} bytes, the layout has {want}")
            }
            Self::Version(v) => write!(f, "layout version {v}, this build speaks {WIRE_VERSION}"),
        }
    }
}

impl std::error::Error for LinkDecodeError {}

/// Writes fields little-endian into a fixed buffer.
struct Put<'a, const N: usize> {
    buf: &'a mut [u8; N],
    at: usize,
}

impl<const N: usize> Put<'_, N> {
    fn u64(&mut self, v: u64) -> &mut Self {
        self.buf[self.at..self.at + 8].copy_from_slice(&v.to_le_bytes());
        self.at += 8;
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.u64(v.to_bits())
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.buf[self.at..self.at + 4].copy_from_slice(&v.to_le_bytes());
        self.at += 4;
        self
    }
}

/// Reads fields little-endian from a slice of checked length.
struct Get<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Get<'_> {
    fn u64(&mut self) -> u64 {
        let v = u64::from_le_bytes(self.buf[self.at..self.at + 8].try_into().expect("8 bytes"));
        self.at += 8;
        v
    }
    fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    fn u32(&mut self) -> u32 {
        let v = u32::from_le_bytes(self.buf[self.at..self.at + 4].try_into().expect("4 bytes"));
        self.at += 4;
        v
    }
}

fn check(bytes: &[u8], want: usize, version_at: usize) -> Result<(), LinkDecodeError> {
    if bytes.len() != want {
        return Err(LinkDecodeError::Length {
            got: bytes.len(),
            want,
        });
    }
    let v = u32::from_le_bytes(
        bytes[version_at..version_at + 4]
            .try_into()
            .expect("4 bytes"),
    );
    if v != WIRE_VERSION {
        return Err(LinkDecodeError::Version(v));
    }
    Ok(())
}

/// The 88 bytes of a state (module docs). Allocation-free.
pub fn encode_state(s: &StateSample) -> [u8; STATE_LEN] {
    let mut buf = [0u8; STATE_LEN];
    let mut p = Put {
        buf: &mut buf,
        at: 0,
    };
    p.u64(s.seq)
        .u64(s.publish_ns)
        .u64(s.period_ns)
        .u64(s.incarnation)
        .f64(s.theta)
        .f64(s.theta_dot)
        .f64(s.y)
        .f64(s.omega0)
        .f64(s.u_applied)
        .u32(s.model)
        .u32(s.layout_version)
        .u32(s.flags)
        .u32(s.skipped_periods);
    debug_assert_eq!(p.at, STATE_LEN);
    buf
}

/// A state from its 88 bytes; refuses another length or layout version. Allocation-free.
/// The fields are not otherwise judged: the controller validates what it receives.
pub fn decode_state(bytes: &[u8]) -> Result<StateSample, LinkDecodeError> {
    check(bytes, STATE_LEN, 76)?;
    let mut g = Get { buf: bytes, at: 0 };
    Ok(StateSample {
        seq: g.u64(),
        publish_ns: g.u64(),
        period_ns: g.u64(),
        incarnation: g.u64(),
        theta: g.f64(),
        theta_dot: g.f64(),
        y: g.f64(),
        omega0: g.f64(),
        u_applied: g.f64(),
        model: g.u32(),
        layout_version: g.u32(),
        flags: g.u32(),
        skipped_periods: g.u32(),
    })
}

/// The 96 bytes of a torque (module docs). Allocation-free.
pub fn encode_torque(t: &TorqueSample) -> [u8; TORQUE_LEN] {
    let mut buf = [0u8; TORQUE_LEN];
    let mut p = Put {
        buf: &mut buf,
        at: 0,
    };
    p.u64(t.seq)
        .u64(t.session)
        .u64(t.incarnation)
        .u64(t.state_recv_ns)
        .u64(t.publish_ns)
        .u64(t.compute_ns)
        .f64(t.u)
        .f64(t.r)
        .f64(t.du)
        .u32(t.qp_sweeps)
        .u32(t.flags)
        .u32(t.layout_version)
        .u32(t.refusal)
        .u32(t.skipped)
        .u32(t._reserved);
    debug_assert_eq!(p.at, TORQUE_LEN);
    buf
}

/// A torque from its 96 bytes; refuses another length or layout version. Allocation-free.
/// The fields are not otherwise judged: the plant validates what it receives.
pub fn decode_torque(bytes: &[u8]) -> Result<TorqueSample, LinkDecodeError> {
    check(bytes, TORQUE_LEN, 80)?;
    let mut g = Get { buf: bytes, at: 0 };
    Ok(TorqueSample {
        seq: g.u64(),
        session: g.u64(),
        incarnation: g.u64(),
        state_recv_ns: g.u64(),
        publish_ns: g.u64(),
        compute_ns: g.u64(),
        u: g.f64(),
        r: g.f64(),
        du: g.f64(),
        qp_sweeps: g.u32(),
        flags: g.u32(),
        layout_version: g.u32(),
        refusal: g.u32(),
        skipped: g.u32(),
        _reserved: g.u32(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> StateSample {
        StateSample {
            seq: 0x0102_0304_0506_0708,
            publish_ns: 11,
            period_ns: 100_000_000,
            incarnation: 0xdead_beef,
            theta: 0.25,
            theta_dot: -1.5,
            y: 0.125,
            omega0: 3.7,
            u_applied: -0.0625,
            model: 2,
            layout_version: WIRE_VERSION,
            flags: 8,
            skipped_periods: 3,
        }
    }

    fn torque() -> TorqueSample {
        TorqueSample {
            seq: 9,
            session: 0xdead_beef,
            incarnation: 77,
            state_recv_ns: 12,
            publish_ns: 13,
            compute_ns: 1400,
            u: 0.5,
            r: 0.0,
            du: -0.25,
            qp_sweeps: 4,
            flags: 1,
            layout_version: WIRE_VERSION,
            refusal: 0,
            skipped: 2,
            _reserved: 0,
        }
    }

    #[test]
    fn samples_round_trip_and_have_the_documented_lengths() {
        assert_eq!(decode_state(&encode_state(&state())), Ok(state()));
        assert_eq!(decode_torque(&encode_torque(&torque())), Ok(torque()));
        assert_eq!(std::mem::size_of::<StateSample>(), STATE_LEN);
        assert_eq!(std::mem::size_of::<TorqueSample>(), TORQUE_LEN);
    }

    /// The documented offsets: little-endian fields in declaration order (the table in the
    /// module docs, which a Python `struct.unpack("<4Q5d4I", ...)` reads).
    #[test]
    fn fields_sit_at_the_documented_offsets() {
        let b = encode_state(&state());
        assert_eq!(&b[0..8], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(f64::from_le_bytes(b[32..40].try_into().unwrap()), 0.25);
        assert_eq!(f64::from_le_bytes(b[64..72].try_into().unwrap()), -0.0625);
        assert_eq!(u32::from_le_bytes(b[72..76].try_into().unwrap()), 2);
        assert_eq!(
            u32::from_le_bytes(b[76..80].try_into().unwrap()),
            WIRE_VERSION
        );
        assert_eq!(u32::from_le_bytes(b[84..88].try_into().unwrap()), 3);
        let t = encode_torque(&torque());
        assert_eq!(u64::from_le_bytes(t[40..48].try_into().unwrap()), 1400);
        assert_eq!(f64::from_le_bytes(t[48..56].try_into().unwrap()), 0.5);
        assert_eq!(u32::from_le_bytes(t[72..76].try_into().unwrap()), 4);
        assert_eq!(
            u32::from_le_bytes(t[80..84].try_into().unwrap()),
            WIRE_VERSION
        );
        assert_eq!(u32::from_le_bytes(t[88..92].try_into().unwrap()), 2);
        // on a little-endian host the encoding is the repr(C) layout itself
        if cfg!(target_endian = "little") {
            let s = state();
            // SAFETY: StateSample is repr(C) plain old data without padding (88 bytes, checked
            // above); reading its bytes is reading initialised memory.
            let raw: [u8; STATE_LEN] = unsafe { std::mem::transmute(s) };
            assert_eq!(raw, b);
        }
    }

    #[test]
    fn another_length_or_version_is_refused_with_what_it_was() {
        let b = encode_state(&state());
        assert_eq!(
            decode_state(&b[..87]),
            Err(LinkDecodeError::Length { got: 87, want: 88 })
        );
        assert_eq!(
            decode_torque(&b),
            Err(LinkDecodeError::Length { got: 88, want: 96 })
        );
        let mut old = state();
        old.layout_version = 4;
        let e = decode_state(&encode_state(&old)).unwrap_err();
        assert_eq!(e, LinkDecodeError::Version(4));
        assert_eq!(
            e.to_string(),
            format!("layout version 4, this build speaks {WIRE_VERSION}")
        );
        let mut t = torque();
        t.layout_version = 99;
        assert_eq!(
            decode_torque(&encode_torque(&t)),
            Err(LinkDecodeError::Version(99))
        );
    }
}
