//! `pendulum`, the launcher of pendulum-rt: `pendulum run` starts the plant, the controller
//! and the recorder as one run and prints the merged report. It knows every flag of both
//! processes because it reads their clap commands ([`flags`]); how it holds the run is in
//! [`launch`]. `pendulum compare`, `soak` and `pairs` ([`tools`]) are many such runs;
//! `pendulum design`, `simulate` and `report` ([`offline`]) are the controller's offline commands.

pub mod completions;
pub mod flags;
pub mod launch;
pub mod offline;
pub mod replay;
pub mod tools;
