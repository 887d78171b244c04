//! Wire types exchanged over iceoryx2 shared memory between `plant-proc` and `controller-proc`.
//!
//! Both are `#[repr(C)]`, plain old data and carry [`WIRE_VERSION`], so a peer built from a
//! different layout is rejected instead of misread. The iceoryx2 type name is fixed with
//! `#[type_name]` (it includes the version), so the crate path does not leak into the match.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Layout version of [`StateSample`] and [`TorqueSample`]. Bump on any change of either.
pub const WIRE_VERSION: u32 = 5;

/// Bit in [`TorqueSample::flags`]: the QP stopped at its iteration limit this cycle.
pub const FLAG_QP_LIMIT_HIT: u32 = 1;

/// Bit in [`StateSample::flags`] and [`TorqueSample::flags`]: a *rehearsal*, not a sample.
///
/// Shortly before cycle k the plant may send a rehearsal state (seq k) that the controller
/// answers at once with a rehearsal torque, without stepping its law. The exchange runs the
/// whole publish/receive path on both cores, so that the real sample a few tens of µs later
/// finds warm caches and TLBs: after an idle period of 100 ms the first publish costs several
/// µs of cache and TLB misses (measured by `runtime/examples/publish_cost.rs`). Rehearsals are
/// never counted as samples, lost or rejected; they are counted on their own.
pub const FLAG_REHEARSAL: u32 = 2;

/// Bit in [`TorqueSample::flags`]: not a torque but the controller's refusal of the plant
/// (its model, w0 or period differ from the controller's design), sent once before the
/// controller exits so that the plant can say why it lost its controller. The reason is in
/// [`TorqueSample::refusal`] (a [`Refusal`] code) and the controller's own design in the
/// sample's fields: `u` = its w0 (rad/s), `compute_ns` = its period (ns), `qp_sweeps` = its
/// model code ([`crate::model::ModelKind::code`]). Never applied as a torque.
pub const FLAG_REFUSAL: u32 = 4;

/// Bit in [`StateSample::flags`]: the plant has declared its controller lost and is applying
/// its safe state (`u_applied` is that state's torque, not a law's answer). A controller that
/// answers such a state is taking the plant over, whether it is a new one or the same one
/// coming back (after a link cut, a stall longer than the loss time): it resumes its law from
/// the state and `u_applied` first ([`crate::laws::ControlLaw::resume`]), so that its first
/// torque continues the applied one instead of kicking. The plant clears the bit once it has
/// accepted a torque again.
pub const FLAG_CONTROLLER_LOST: u32 = 8;

/// Why a controller refused a plant ([`FLAG_REFUSAL`]); the code travels in
/// [`TorqueSample::refusal`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// The plant runs another model.
    Model,
    /// The plant's w0 differs.
    Omega0,
    /// The plant's period differs.
    Period,
}

impl Refusal {
    /// The wire code (never 0: 0 means "no refusal").
    pub fn code(self) -> u32 {
        match self {
            Refusal::Model => 1,
            Refusal::Omega0 => 2,
            Refusal::Period => 3,
        }
    }

    /// The refusal of a wire code, `None` for 0 or an unknown code.
    pub fn from_code(c: u32) -> Option<Self> {
        match c {
            1 => Some(Refusal::Model),
            2 => Some(Refusal::Omega0),
            3 => Some(Refusal::Period),
            _ => None,
        }
    }

    /// What differs, in words.
    pub fn what(self) -> &'static str {
        match self {
            Refusal::Model => "model",
            Refusal::Omega0 => "w0",
            Refusal::Period => "period",
        }
    }
}

/// One plant state, published by the plant at the start of cycle `seq`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pendulum_rt::StateSample::v5")]
pub struct StateSample {
    /// Cycle number k, starting at 0 and increasing by exactly one per cycle.
    pub seq: u64,
    /// Plant's CLOCK_MONOTONIC time (ns) just before the sample was sent.
    pub publish_ns: u64,
    /// Nominal period of the plant's loop in ns (also the model's sample time Ts).
    pub period_ns: u64,
    /// The plant process's *incarnation*: a random 64-bit id drawn at its start (never 0).
    /// A new incarnation is a new session for the controller (a restarted plant).
    pub incarnation: u64,
    /// Pendulum angle θ (rad).
    pub theta: f64,
    /// Angular velocity θ̇ (rad/s).
    pub theta_dot: f64,
    /// Measured output y = Cp·x of the plant's model.
    pub y: f64,
    /// Natural frequency w0 (rad/s) of the plant's model.
    pub omega0: f64,
    /// The torque (N·m) the plant applied over the previous period [(k−1)·Ts, k·Ts), after
    /// its actuator limit (0 at k = 0). A controller that joins a running plant starts its law
    /// from it ([`crate::ControlLaw::resume`]), so the takeover does not kick the pendulum.
    pub u_applied: f64,
    /// [`crate::model::ModelKind::code`] of the plant's model.
    pub model: u32,
    /// Always [`WIRE_VERSION`] for a sample built by this code.
    pub layout_version: u32,
    /// Bit set of `FLAG_*` values ([`FLAG_REHEARSAL`]).
    pub flags: u32,
    /// Periods the plant skipped just before this state (saturating; 0 on every other
    /// state): after a stall of a period or more (the plant process stopped, a vCPU paused)
    /// it re-phases to its absolute schedule instead of running the missed cycles back to
    /// back; the skipped periods are simulated with the torque held and never published, so
    /// the sequence gap before this state is not lost samples. (Layout v5: was padding.)
    pub skipped_periods: u32,
}

/// The controller's answer to [`StateSample`] `seq`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pendulum_rt::TorqueSample::v5")]
pub struct TorqueSample {
    /// The `seq` of the state sample this torque answers.
    pub seq: u64,
    /// The [`StateSample::incarnation`] of the plant whose state this answers (the session).
    pub session: u64,
    /// The controller process's incarnation: a random 64-bit id drawn at its start (never
    /// 0). A new incarnation is a takeover for the plant.
    pub incarnation: u64,
    /// Controller's CLOCK_MONOTONIC time (ns) when it took the state sample.
    pub state_recv_ns: u64,
    /// Controller's CLOCK_MONOTONIC time (ns) just before the torque was sent.
    pub publish_ns: u64,
    /// Time spent inside the control law's `step` for this sample (ns, CLOCK_MONOTONIC).
    pub compute_ns: u64,
    /// Torque u(k) to apply over [k·Ts, (k+1)·Ts).
    pub u: f64,
    /// Reference r(k) the law tracked.
    pub r: f64,
    /// Increment Δu(k) = u(k) − u(k−1).
    pub du: f64,
    /// Hildreth sweeps the QP needed this cycle (0 for laws without a QP).
    pub qp_sweeps: u32,
    /// Bit set of `FLAG_*` values.
    pub flags: u32,
    /// Always [`WIRE_VERSION`] for a sample built by this code.
    pub layout_version: u32,
    /// [`Refusal::code`] when [`FLAG_REFUSAL`] is set, else 0.
    pub refusal: u32,
    /// Valid states of this session the controller skipped as stale (a newer one was queued)
    /// since its previous answer (saturating). The plant does not count the torque sequence
    /// numbers they leave out as lost.
    pub skipped: u32,
    /// Explicit padding so the layout has no implicit holes.
    pub _reserved: u32,
}

/// Why a received sample was rejected (counted as a rejected sample, never applied).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// `layout_version` differs from [`WIRE_VERSION`].
    LayoutVersion,
    /// A floating-point field is NaN or infinite.
    NonFinite,
    /// The sample answers a state the plant did not publish (from the future).
    FutureSequence,
    /// The sequence number is implausibly far ahead of the session's (more cycles than the
    /// time since the last accepted sample allows).
    SequenceJump,
    /// The publish stamp lies in the receiver's future (one CLOCK_MONOTONIC on one host).
    FutureStamp,
    /// The incarnation is neither the current session's nor an acceptable new one.
    Incarnation,
    /// The sequence number is not after the last accepted one of the session.
    OutOfOrder,
}

/// Rejected samples by reason ([`Rejection`]); every received sample that is not used is
/// counted in exactly one of these or in a counter of its own (late, stale, rehearsal).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct RejectionCounts {
    /// Wrong `layout_version`.
    pub layout_version: u64,
    /// A NaN or infinite field.
    pub non_finite: u64,
    /// A torque answering a state not yet published.
    pub future_sequence: u64,
    /// A sequence number implausibly far ahead of the session's.
    pub sequence_jump: u64,
    /// A publish stamp in the receiver's future.
    pub future_stamp: u64,
    /// A foreign incarnation or session.
    pub incarnation: u64,
    /// A sequence number not after the last accepted one.
    pub out_of_order: u64,
}

impl RejectionCounts {
    /// Counts one rejection.
    #[inline]
    pub fn add(&mut self, r: Rejection) {
        let c = match r {
            Rejection::LayoutVersion => &mut self.layout_version,
            Rejection::NonFinite => &mut self.non_finite,
            Rejection::FutureSequence => &mut self.future_sequence,
            Rejection::SequenceJump => &mut self.sequence_jump,
            Rejection::FutureStamp => &mut self.future_stamp,
            Rejection::Incarnation => &mut self.incarnation,
            Rejection::OutOfOrder => &mut self.out_of_order,
        };
        *c += 1;
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        self.layout_version
            + self.non_finite
            + self.future_sequence
            + self.sequence_jump
            + self.future_stamp
            + self.incarnation
            + self.out_of_order
    }
}

/// A publish stamp may lie this far (ns) past the receiver's clock before the sample is
/// rejected as [`Rejection::FutureStamp`]. Both processes read the same CLOCK_MONOTONIC, so a
/// genuine sample is always stamped before it is received; the slack only absorbs the
/// clock's granularity.
pub const STAMP_SLACK_NS: u64 = 1_000_000;

impl StateSample {
    /// True for a rehearsal ([`FLAG_REHEARSAL`]).
    #[inline]
    pub fn is_rehearsal(&self) -> bool {
        self.flags & FLAG_REHEARSAL != 0
    }

    /// Checks the fields a receiver must trust before using the sample.
    pub fn validate(&self) -> Result<(), Rejection> {
        if self.layout_version != WIRE_VERSION {
            return Err(Rejection::LayoutVersion);
        }
        if !(self.theta.is_finite()
            && self.theta_dot.is_finite()
            && self.y.is_finite()
            && self.omega0.is_finite()
            && self.u_applied.is_finite())
        {
            return Err(Rejection::NonFinite);
        }
        Ok(())
    }
}

impl TorqueSample {
    /// A reply to state `s` from the controller of incarnation `incarnation`, with `flags`,
    /// the layout version set, and every other field 0 (fill them with struct update syntax).
    #[inline]
    pub fn reply(s: &StateSample, incarnation: u64, flags: u32) -> Self {
        Self {
            seq: s.seq,
            session: s.incarnation,
            incarnation,
            state_recv_ns: 0,
            publish_ns: 0,
            compute_ns: 0,
            u: 0.0,
            r: 0.0,
            du: 0.0,
            qp_sweeps: 0,
            flags,
            layout_version: WIRE_VERSION,
            refusal: 0,
            skipped: 0,
            _reserved: 0,
        }
    }

    /// True for a rehearsal ([`FLAG_REHEARSAL`]).
    #[inline]
    pub fn is_rehearsal(&self) -> bool {
        self.flags & FLAG_REHEARSAL != 0
    }

    /// Checks the fields a receiver must trust before applying the torque.
    pub fn validate(&self) -> Result<(), Rejection> {
        if self.layout_version != WIRE_VERSION {
            return Err(Rejection::LayoutVersion);
        }
        if !(self.u.is_finite() && self.r.is_finite() && self.du.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> StateSample {
        StateSample {
            seq: 3,
            publish_ns: 10,
            period_ns: 100_000_000,
            incarnation: 7,
            theta: 0.1,
            theta_dot: 0.0,
            y: 0.1,
            omega0: 2.5,
            u_applied: 0.0,
            model: 2,
            layout_version: WIRE_VERSION,
            flags: 0,
            skipped_periods: 0,
        }
    }

    #[test]
    fn state_with_nan_or_wrong_version_is_rejected() {
        assert_eq!(state().validate(), Ok(()));
        let mut s = state();
        s.y = f64::NAN;
        assert_eq!(s.validate(), Err(Rejection::NonFinite));
        let mut s = state();
        s.layout_version = 0;
        assert_eq!(s.validate(), Err(Rejection::LayoutVersion));
    }

    #[test]
    fn layouts_have_no_implicit_padding() {
        assert_eq!(std::mem::size_of::<StateSample>(), 8 * 9 + 4 * 4);
        assert_eq!(std::mem::size_of::<TorqueSample>(), 8 * 9 + 4 * 6);
    }

    #[test]
    fn refusal_codes_round_trip_and_zero_is_none() {
        for r in [Refusal::Model, Refusal::Omega0, Refusal::Period] {
            assert_eq!(Refusal::from_code(r.code()), Some(r));
        }
        assert_eq!(Refusal::from_code(0), None);
    }
}
