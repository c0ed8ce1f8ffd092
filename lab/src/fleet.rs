//! The cars an experiment runs over: the embedded default car and every
//! Trigger Rally car in the cache (`car::trigger_cars`), each with its mass
//! from its car description (the `.vehicle` file's `mass`), or the one car
//! that `--car`/`--mesh` names.

use std::path::{Path, PathBuf};

use crumple_shared::asset::Overrides;

use crate::{car, LabError, RunOptions};

/// One car of the fleet.
#[derive(Clone, Debug)]
pub struct FleetCar {
    /// The loaded car (mesh, name and asset).
    pub car: car::Car,
    /// Mass, kg.
    pub mass_kg: f32,
    /// Where it came from (`None`: embedded).
    pub path: Option<PathBuf>,
}

/// Every Trigger Rally car in the cache (its `.vehicle` file).
pub fn trigger_rally_paths() -> Result<Vec<PathBuf>, LabError> {
    car::trigger_cars()
}

/// Loads one car (`None`: the embedded default car).
pub fn load(path: Option<&Path>, overrides: &Overrides) -> Result<FleetCar, LabError> {
    let car = car::load_with(path, overrides)?;
    Ok(FleetCar {
        mass_kg: car.asset.mass_kg,
        car,
        path: path.map(Path::to_path_buf),
    })
}

/// The car of an experiment's options.
pub fn load_run(opts: &RunOptions) -> Result<FleetCar, LabError> {
    load(opts.mesh.as_deref(), &opts.overrides)
}

/// The fleet: with `--car`/`--mesh`, that car alone; else the embedded car
/// and every cached Trigger Rally car (an error if the cache is missing).
pub fn fleet(opts: &RunOptions) -> Result<Vec<FleetCar>, LabError> {
    if opts.mesh.is_some() {
        return Ok(vec![load_run(opts)?]);
    }
    let mut out = vec![load(None, &Overrides::default())?];
    for p in trigger_rally_paths()? {
        out.push(load(Some(&p), &Overrides::default())?);
    }
    Ok(out)
}
