//! The offline commands of the controller, kept out of the real-time binary: `design` (the
//! whole design), `simulate` (the closed loop offline, docs/CONTROL.md S7) and `report` (the
//! merge of a run's two process reports). `controller-proc design|simulate|report` runs them
//! (it replaces itself by `pendulum` with the same arguments), so the loop's binary carries
//! neither their code nor their printing (docs/USAGE.md has the `size` of both).

pub mod design;
pub mod report;
pub mod simulate;
