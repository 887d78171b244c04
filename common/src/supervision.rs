//! What the plant's supervisor reports: why a controller was declared lost and the events of
//! a run (docs/SUPERVISION.md). Plain data, kept in `plant.json`.

use serde::{Deserialize, Serialize};

/// Why the controller was declared lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum LossCause {
    /// No accepted torque for the loss time.
    Timeout,
    /// Its torque publisher is gone (it exited, or died and was cleaned up).
    Gone,
    /// It refused this plant.
    Refused,
}

impl LossCause {
    /// The wire code (1 timeout, 2 gone, 3 refused).
    pub fn code(self) -> u64 {
        match self {
            LossCause::Timeout => 1,
            LossCause::Gone => 2,
            LossCause::Refused => 3,
        }
    }

    /// The cause of a wire code (1 timeout, 2 gone, 3 refused).
    pub fn from_code(c: u64) -> Option<Self> {
        match c {
            1 => Some(LossCause::Timeout),
            2 => Some(LossCause::Gone),
            3 => Some(LossCause::Refused),
            _ => None,
        }
    }

    /// In words.
    pub fn what(self) -> &'static str {
        match self {
            LossCause::Timeout => "no accepted torque for the loss time",
            LossCause::Gone => "its torque publisher is gone (it exited or was killed)",
            LossCause::Refused => "it refused this plant",
        }
    }
}

/// A supervision event, kept for the report and handed to the printer thread.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum SupervisorEvent {
    /// The controller was declared lost at cycle `k`.
    Loss {
        /// Cycle.
        k: u64,
        /// CLOCK_MONOTONIC time of the declaration, ns.
        t_ns: u64,
        /// Why.
        cause: LossCause,
        /// Time since the last accepted torque was received, ns.
        since_accept_ns: u64,
    },
    /// A controller took over at cycle `k`.
    Takeover {
        /// Cycle.
        k: u64,
        /// CLOCK_MONOTONIC time, ns.
        t_ns: u64,
        /// |first applied torque − torque applied in the cycle before|, N·m.
        step: f64,
        /// The controller's incarnation.
        incarnation: u64,
    },
    /// The controller refused this plant.
    Refusal {
        /// Cycle.
        k: u64,
        /// [`crate::wire::Refusal::code`].
        reason: u32,
        /// The controller's model code.
        model: u32,
        /// The controller's period, ns.
        period_ns: u64,
        /// The controller's w0.
        omega0: f64,
    },
}
