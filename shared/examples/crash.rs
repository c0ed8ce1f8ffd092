//! The crash demo: drives a car (the embedded default car, or `--mesh FILE`)
//! head-on into a rigid wall, backs it off, lets it settle, skins the
//! high-detail mesh from the quantised damage and reports the figures.
//!
//! `cargo run --release -p crumple-shared --example crash -- --speed-kmh 50 --json`

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use crumple_shared::mesh::{default_car, load_mesh, LoadOptions, DEFAULT_CAR_MASS_KG};
use crumple_shared::scenario::{run_crash, Barrier, CrashConfig};
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::solver::{SimParams, SolverKind};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Solver {
    Xpbd,
    Pbd,
}

/// Head-on crash of one car into a rigid wall.
#[derive(Debug, Parser)]
struct Args {
    /// Impact speed in km/h.
    #[arg(long, default_value_t = 50.0)]
    speed_kmh: f32,
    /// Control points (level of detail).
    #[arg(long, default_value_t = 60)]
    control_points: u32,
    /// Substeps per tick.
    #[arg(long, default_value_t = 4)]
    substeps: u32,
    /// Constraint solver.
    #[arg(long, value_enum, default_value_t = Solver::Xpbd)]
    solver: Solver,
    /// Skinning falloff power alpha (Eq. 1).
    #[arg(long, default_value_t = 4.0)]
    alpha: f32,
    /// Skinning influences per vertex (0 = dense).
    #[arg(long, default_value_t = 8)]
    k: u16,
    /// Offset pole (radius 0.2 m, 0.5 m to the side) instead of the wall.
    #[arg(long)]
    pole: bool,
    /// A car mesh (OBJ or glTF, +Y up) instead of the embedded default car.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("crash: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let mesh = match &args.mesh {
        Some(path) => load_mesh(path, &LoadOptions::default())?,
        None => default_car(),
    };
    let cfg = CrashConfig {
        speed_kmh: args.speed_kmh,
        control_points: args.control_points,
        mass_kg: DEFAULT_CAR_MASS_KG,
        sim: SimParams {
            substeps: args.substeps,
            solver: match args.solver {
                Solver::Xpbd => SolverKind::Xpbd,
                Solver::Pbd => SolverKind::Pbd,
            },
            ..SimParams::default()
        },
        barrier: if args.pole {
            Barrier::Pole {
                radius_m: 0.2,
                offset_m: 0.5,
            }
        } else {
            Barrier::Wall
        },
        ..CrashConfig::default()
    };
    let report = run_crash(&mesh, &cfg)?;
    let skin = SkinParams::new(args.alpha, args.k)?;
    let weights = SkinWeights::compute(&report.rest_points, &mesh.positions, &skin)?;
    let mut skinner = Skinner::new(&mesh, weights)?;
    skinner.rebuild_full(&report.damage)?;
    let mesh_digest = skinner.digest();
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        v["mesh_digest"] = mesh_digest.to_string().into();
        v["vertices"] = mesh.positions.len().into();
        println!("{v}");
    } else {
        println!(
            "{:.0} km/h, {} control points, {} vertices: residual crush {:.3} m, \
             front {:.3} m, rear {:.4} m, peak {:.1} g, deviation ok: {}\n\
             state digest {}, mesh digest {}",
            report.speed_kmh,
            report.control_points,
            mesh.positions.len(),
            report.residual_crush_m,
            report.front_displacement_m,
            report.rear_displacement_m,
            report.peak_decel_g,
            report.max_deviation_ok,
            report.state_digest,
            mesh_digest
        );
    }
    Ok(())
}
