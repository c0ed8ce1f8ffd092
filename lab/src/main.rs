//! The `crumple-lab` command: runs one experiment (or all of them), writes
//! its CSV and SVG files to `--out` and prints one JSON summary on stdout.
//! See the `crumple_lab` crate docs.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use crumple_lab::{
    bandwidth, charts, crush, crush_search, export, lod, report, scaling, scenes, serverload,
    stability, tradeoff, LabError, RunOptions,
};
use crumple_shared::asset::{Axis, Overrides};
use crumple_shared::control::ShellSplit;

#[derive(Parser, Debug)]
#[command(
    name = "crumple-lab",
    about = "Experiments on crumple's deformation core"
)]
struct Cli {
    #[command(subcommand)]
    experiment: Experiment,
}

#[derive(clap::Args, Debug, Clone)]
struct Common {
    /// Output folder for CSV, SVG and summary.json.
    #[arg(long)]
    out: PathBuf,
    /// Reduced sweep (under a minute on two cores), same output shape.
    #[arg(long)]
    quick: bool,
    /// Car file: a description (*.car.toml), a Trigger Rally .vehicle file
    /// or a mesh. Default: the embedded default car.
    #[arg(long, conflicts_with = "mesh")]
    car: Option<PathBuf>,
    /// Car mesh (OBJ or glTF; Trigger Rally OBJs with their .vehicle file are
    /// loaded through it; others get guessed axes, size and mass unless the
    /// flags below say).
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// The mesh's up axis (+X, -X, +Y, -Y, +Z, -Z).
    #[arg(long, allow_hyphen_values = true)]
    up: Option<Axis>,
    /// The mesh's forward axis.
    #[arg(long, allow_hyphen_values = true)]
    forward: Option<Axis>,
    /// The car's length, m (scales the mesh).
    #[arg(long)]
    length_m: Option<f32>,
    /// The car's mass, kg.
    #[arg(long)]
    mass_kg: Option<f32>,
}

/// `--split`: how the shell's prisms are split (`ShellSplit`).
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum Split {
    /// The one split of the points' numbering.
    ByNumbering,
    /// All six splits, averaged.
    Averaged,
}

impl Split {
    /// The split `--split` names, or the core's default without it.
    fn shell(split: Option<Self>) -> ShellSplit {
        match split {
            None => ShellSplit::default(),
            Some(Self::ByNumbering) => ShellSplit::ByNumbering,
            Some(Self::Averaged) => ShellSplit::Averaged,
        }
    }
}

#[derive(Subcommand, Debug)]
enum Experiment {
    /// Vertex error against cost, with the Pareto front.
    Tradeoff(Common),
    /// Largest stable time step: mass-spring (explicit, symplectic), PBD, XPBD.
    Stability(Common),
    /// Tick cost against car count; skinning cost against vertex count.
    Scaling(Common),
    /// Residual crush against speed, Campbell fit, recommended materials.
    Crush {
        #[command(flatten)]
        common: Common,
        /// How the shell's prisms are split into tetrahedra: by the points'
        /// numbering or all six splits averaged (default: the core's
        /// `ShellSplit::default()`, what the server runs).
        #[arg(long, value_enum)]
        split: Option<Split>,
    },
    /// Downstream bits per client against cars and crash rate, with the
    /// naive baselines.
    Bandwidth(Common),
    /// The server tick by phase (world, replication) for 8-64 cars × 8-64
    /// clients.
    Serverload(Common),
    /// Tuning aid: a grid of material tables, each on every car.
    CrushSearch(Common),
    /// The paper's other scenes (car-car, wall slide, rollover) on every car.
    Scenes {
        #[command(flatten)]
        common: Common,
        /// How the shell's prisms are split into tetrahedra (default: the
        /// core's, as for `crush`).
        #[arg(long, value_enum)]
        split: Option<Split>,
    },
    /// Per car and error budget, the cheapest control points and substeps.
    Lod {
        #[command(flatten)]
        common: Common,
        /// Error budgets, mm (comma-separated or repeated).
        #[arg(long, value_delimiter = ',', default_values_t = lod::DEFAULT_BUDGETS_MM)]
        budget_mm: Vec<f64>,
    },
    /// Every car (or --car) as glTF binary before and after a wall crash,
    /// with a displacement heat map: OUT/<car>-rest.glb, OUT/<car>-crashed.glb.
    Export {
        #[command(flatten)]
        common: Common,
        /// Impact speed, km/h.
        #[arg(long, default_value_t = 50.0)]
        speed_kmh: f32,
        /// Top of the colour scale (red) for every car, m; default: each
        /// car's largest displacement.
        #[arg(long, value_name = "M")]
        heat_max_m: Option<f32>,
    },
    /// Every experiment into OUT/<experiment>/ (default car) and
    /// OUT/real-car/ plus OUT/scaling/ (the real car: --mesh, else the cached
    /// Trigger Rally Cordo WRC), then OUT/RESULTS.md.
    All(Common),
    /// Writes OUT/RESULTS.md from the summaries in OUT/<experiment>/.
    Report {
        /// The docs folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Redraws every chart from the CSV tables in FROM/<experiment>/ (runs
    /// nothing).
    Charts {
        /// The docs folder the experiments wrote.
        #[arg(long)]
        from: PathBuf,
        /// Where the SVGs go (default: FROM).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn options(c: &Common) -> RunOptions {
    RunOptions {
        out: c.out.clone(),
        quick: c.quick,
        mesh: c.car.clone().or_else(|| c.mesh.clone()),
        overrides: Overrides {
            up: c.up,
            forward: c.forward,
            length_m: c.length_m,
            mass_kg: c.mass_kg,
            ..Overrides::default()
        },
    }
}

fn run(cli: Cli) -> Result<serde_json::Value, LabError> {
    let single = |c: &Common, f: &dyn Fn(&RunOptions) -> Result<serde_json::Value, LabError>| {
        let o = options(c);
        let s = f(&o)?;
        crumple_lab::output::write_summary(&o.out, &s)?;
        Ok(s)
    };
    match &cli.experiment {
        Experiment::Tradeoff(c) => single(c, &tradeoff::run),
        Experiment::Stability(c) => single(c, &stability::run),
        Experiment::Scaling(c) => single(c, &scaling::run),
        Experiment::Crush { common, split } => {
            single(common, &|o| crush::run(o, Split::shell(*split)))
        }
        Experiment::Bandwidth(c) => single(c, &bandwidth::run_experiment),
        Experiment::Serverload(c) => single(c, &serverload::run),
        Experiment::Scenes { common, split } => {
            single(common, &|o| scenes::run(o, Split::shell(*split)))
        }
        Experiment::CrushSearch(c) => single(c, &crush_search::run),
        Experiment::Lod { common, budget_mm } => single(common, &|o| lod::run(o, budget_mm)),
        Experiment::Export {
            common,
            speed_kmh,
            heat_max_m,
        } => {
            let e = export::ExportOptions {
                speed_kmh: *speed_kmh,
                heat_max_m: *heat_max_m,
            };
            single(common, &|o| export::run(o, &e))
        }
        Experiment::All(c) => report::all(&options(c)),
        Experiment::Report { out } => report::write(out),
        Experiment::Charts { from, out } => charts::redraw(from, out.as_ref().unwrap_or(from)),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(summary) => {
            use std::io::Write as _;
            // One JSON object on stdout; a closed pipe is not an error of ours.
            let _ = writeln!(std::io::stdout(), "{summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("crumple-lab: {e}");
            ExitCode::FAILURE
        }
    }
}
