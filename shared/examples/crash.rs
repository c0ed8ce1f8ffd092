//! The crash demo: drives a car (the embedded default car, or `--car FILE`:
//! a car description, a Trigger Rally `.vehicle` file or a bare mesh; or
//! `--mesh FILE` with `--up`, `--forward`, `--length-m`, `--mass-kg`
//! replacing the guesses) head-on into a rigid wall, backs it off, lets it
//! settle, skins the high-detail mesh from the quantised damage and reports
//! the figures. What was assumed about a bare mesh is printed on stderr.
//! (The scene uses the car's mesh, mass and level of detail; its material
//! zones are the default ones, as `scenario::run_crash` builds the model.)
//!
//! `cargo run --release -p crumple-shared --example crash -- --speed-kmh 50 --json`
//! `cargo run --release -p crumple-shared --example crash -- --car cars/box-van/box-van.car.toml`
//!
//! `--gltf FILE` writes the crashed car as glTF binary with a heat map of
//! each vertex's displacement (`crumple_shared::export`), `--gltf-rest FILE`
//! the car before the crash; `--gltf-points` adds the control points,
//! `--heat-max-m M` fixes the top of the colour scale (default: the car's
//! largest displacement):
//! `cargo run --release -p crumple-shared --example crash -- --gltf crashed.glb --gltf-rest rest.glb`

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use crumple_shared::asset::{load_car, Axis, CarAsset, Overrides};
use crumple_shared::export::{write_glb, ControlPoints, DeformedMesh, GlbOptions, HeatRange};
use crumple_shared::quant::QDisp;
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
    /// Control points (level of detail); default: the car's (60 unless its
    /// description says otherwise).
    #[arg(long)]
    control_points: Option<u32>,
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
    /// A car file instead of the embedded default car: a description
    /// (`*.car.toml`), a Trigger Rally `.vehicle` file, or a mesh.
    #[arg(long, conflicts_with = "mesh")]
    car: Option<PathBuf>,
    /// A bare car mesh (OBJ or glTF); its axes, size and mass are guessed
    /// unless given with the flags below.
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
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Write the crashed car as glTF binary (.glb) with a displacement heat map.
    #[arg(long, value_name = "FILE")]
    gltf: Option<PathBuf>,
    /// Write the car before the crash (all blue) as glTF binary.
    #[arg(long, value_name = "FILE")]
    gltf_rest: Option<PathBuf>,
    /// Add the control points to the glTF files (a second node, POINTS).
    #[arg(long)]
    gltf_points: bool,
    /// Top of the heat map's colour scale (red), m; default: the car's
    /// largest displacement.
    #[arg(long, value_name = "M")]
    heat_max_m: Option<f32>,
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
    let overrides = Overrides {
        up: args.up,
        forward: args.forward,
        length_m: args.length_m,
        mass_kg: args.mass_kg,
        ..Overrides::default()
    };
    let car = match args.car.as_ref().or(args.mesh.as_ref()) {
        Some(path) => load_car(path, &overrides)?,
        None if overrides.is_empty() => CarAsset::embedded(),
        None => {
            return Err("--up, --forward, --length-m and --mass-kg need --car or --mesh".into())
        }
    };
    if let Some(line) = &car.assumed {
        eprintln!("crash: {line}");
    }
    let mesh = &car.mesh;
    let cfg = CrashConfig {
        speed_kmh: args.speed_kmh,
        control_points: args.control_points.unwrap_or(car.control_points),
        mass_kg: car.mass_kg,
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
    let report = run_crash(mesh, &cfg)?;
    let skin = SkinParams::new(args.alpha, args.k)?;
    let weights = SkinWeights::compute(&report.rest_points, &mesh.positions, &skin)?;
    let mut skinner = Skinner::new(mesh, weights)?;
    skinner.rebuild_full(&report.damage)?;
    let mesh_digest = skinner.digest();
    let glb_opts = GlbOptions {
        name: car.name.clone(),
        heat: args.heat_max_m.map_or(HeatRange::Largest, HeatRange::Fixed),
    };
    let points = |damage: &[QDisp]| -> Result<Option<ControlPoints>, Box<dyn std::error::Error>> {
        Ok(if args.gltf_points {
            Some(ControlPoints::from_damage(&report.rest_points, damage)?)
        } else {
            None
        })
    };
    if let Some(path) = &args.gltf {
        let glb = write_glb(
            &DeformedMesh::skinned(mesh, &skinner)?,
            points(&report.damage)?.as_ref(),
            &glb_opts,
        )?;
        std::fs::write(path, &glb.bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!(
            "crash: wrote {} ({} bytes, largest displacement {:.3} m, red at {:.3} m)",
            path.display(),
            glb.bytes.len(),
            glb.largest_displacement_m,
            glb.heat_top_m
        );
    }
    if let Some(path) = &args.gltf_rest {
        let zeros = vec![QDisp::ZERO; report.rest_points.len()];
        let glb = write_glb(
            &DeformedMesh::at_rest(mesh),
            points(&zeros)?.as_ref(),
            &glb_opts,
        )?;
        std::fs::write(path, &glb.bytes).map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!(
            "crash: wrote {} ({} bytes, at rest)",
            path.display(),
            glb.bytes.len()
        );
    }
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        v["mesh_digest"] = mesh_digest.to_string().into();
        v["vertices"] = mesh.positions.len().into();
        v["car"] = car.name.clone().into();
        v["mass_kg"] = car.mass_kg.into();
        println!("{v}");
    } else {
        println!(
            "{}: {:.0} km/h, {} control points, {} vertices: residual crush {:.3} m \
             (peak {:.3} m), front {:.3} m, rear {:.4} m, peak {:.1} g, deviation ok: {}\n\
             state digest {}, mesh digest {}",
            car.name,
            report.speed_kmh,
            report.control_points,
            mesh.positions.len(),
            report.residual_crush_m,
            report.peak_crush_m,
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
