//! The pure core of pendulum-rt: the paper's plant models, the GPC design, every control law,
//! the Hildreth QP, the offline closed-loop simulator, statistics and the wire types.
//!
//! Nothing here does I/O or calls the operating system; both processes and the tests use it.
//! The math followed is `docs/CONTROL.md` (sections S1–S7), cited in the doc comments as `S…`.

pub mod design;
pub mod error;
pub mod laws;
pub mod linkwire;
pub mod model;
pub mod qp;
pub mod sim;
pub mod supervision;
pub mod wire;

pub use design::{Design, DesignParams, ObserverPoles};
pub use error::DesignError;
pub use laws::{Actuation, ControlLaw, LawConfig, LawFamily, LawKind, Limits, Measurement};
pub use model::{ModelKind, Plant, PlantKind, PlantParams};
pub use qp::{Hildreth, QpSettings, QpStats};
pub use sim::{Metrics, Record, Scenario};
