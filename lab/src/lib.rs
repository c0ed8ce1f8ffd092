//! crumple-lab: the experiments behind crumple's figures (issue 4).
//!
//! What it does: runs the deterministic core (`crumple-shared`) through
//! parameter sweeps and writes, per experiment, CSV tables, an SVG chart and
//! one JSON summary:
//! - [`tradeoff`]: vertex error of the skinned mesh against a high-resolution
//!   reference versus cost per car per tick, over control points, solver,
//!   substeps and skinning parameters, with the Pareto front;
//! - [`stability`]: explicit and symplectic Euler mass-spring integrators
//!   ([`mass_spring`], written here) against the crate's PBD and XPBD over
//!   time step, stiffness and impact speed;
//! - [`scaling`]: world tick cost against the number of cars (sleeping and
//!   crashing), skinning cost against vertex count with a memory-bandwidth
//!   reference measured in the same run;
//! - [`crush`]: the crash targets on every car with one material table
//!   (Campbell fit, crush at 5/56/100 km/h, clamp/NaN/roll, crush across N
//!   and substeps);
//! - [`scenes`]: the paper's other scenes (two cars head-on, a slide along
//!   a wall, a rollover) on every car;
//! - [`lod`]: per car and error budget, the cheapest N and substeps;
//! - [`export`]: every car as glTF binary before and after a crash, with
//!   the displacement heat map;
//! - [`report`]: docs/RESULTS.md from the summaries;
//! - [`charts`]: every chart redrawn from the saved CSV tables.
//!
//! - [`serverload`]: the server tick by phase (world, every client's
//!   replication) for 8-64 cars × 8-64 clients;
//! - [`bandwidth`]: the replication protocol's downstream bits per client
//!   against cars and crash rate, with the naive baselines;
//!
//! What it does not do: no sockets (the protocol runs sans-IO over a
//! simulated link; `crumple-client`'s bot report measures real QUIC), no change to the core's constants (the lab
//! passes materials in through `CrashConfig::materials`), no committed
//! third-party meshes (Trigger Rally's GPL cars are fetched into a cache by
//! `scripts/fetch-cars.sh`). Timings use the wall clock of this machine and
//! are only comparable within one run.

pub mod bandwidth;
pub mod car;
pub mod chart;
pub mod charts;
pub mod crush;
pub mod crush_search;
pub mod error;
pub mod export;
pub use crumple_shared::fit;
pub mod fleet;
pub(crate) mod link;
pub mod lod;
pub mod mass_spring;
pub mod output;
pub mod progress;
pub mod report;
pub mod scaling;
pub mod scene;
pub mod scenes;
pub mod serverload;
pub mod stability;
pub mod timing;
pub mod tradeoff;
pub(crate) mod wall_row;

pub use error::LabError;

/// Options every experiment takes.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output folder (created if missing).
    pub out: std::path::PathBuf,
    /// Reduced sweep (under a minute on two cores, same output shape).
    pub quick: bool,
    /// The car file: a description, a `.vehicle` file or a mesh (`None`:
    /// the embedded default car). See [`car`].
    pub mesh: Option<std::path::PathBuf>,
    /// The `--up`, `--forward`, `--length-m`, `--mass-kg` flags.
    pub overrides: crumple_shared::asset::Overrides,
}
