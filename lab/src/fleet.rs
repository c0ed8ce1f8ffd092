//! The cars an experiment runs over: the embedded default car and every
//! Trigger Rally car in the cache (`car::cache_dir()/vehicles/*/`), each with
//! its mass (the `.vehicle` file's `mass`, else the default car's).

use std::path::{Path, PathBuf};

use crumple_shared::mesh::DEFAULT_CAR_MASS_KG;

use crate::{car, LabError};

/// One car of the fleet.
#[derive(Clone, Debug)]
pub struct FleetCar {
    /// The loaded car (mesh and name).
    pub car: car::Car,
    /// Mass, kg.
    pub mass_kg: f32,
    /// Where it came from (`None`: embedded).
    pub path: Option<PathBuf>,
}

/// Every Trigger Rally body in the cache, sorted by name.
pub fn trigger_rally_paths() -> Result<Vec<PathBuf>, LabError> {
    let vehicles = car::cache_dir().join("vehicles");
    let dirs = std::fs::read_dir(&vehicles).map_err(LabError::io(&vehicles))?;
    let mut out: Vec<PathBuf> = dirs
        .filter_map(Result::ok)
        .map(|d| {
            let name = d.file_name().to_string_lossy().into_owned();
            d.path().join(format!("{name}.obj"))
        })
        .filter(|p| p.is_file())
        .collect();
    out.sort();
    Ok(out)
}

/// The mass of a Trigger Rally car: the first `mass="..."` of the
/// `.vehicle` file next to the mesh, if there is one.
pub fn vehicle_mass(mesh: &Path) -> Result<Option<f32>, LabError> {
    let vehicle = mesh.with_extension("vehicle");
    if !vehicle.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&vehicle).map_err(LabError::io(&vehicle))?;
    let bad = |reason: &str| LabError::Frame {
        path: vehicle.clone(),
        reason: reason.into(),
    };
    let Some(i) = text.find("mass=\"") else {
        return Ok(None);
    };
    let value = &text[i + 6..];
    let end = value.find('"').ok_or_else(|| bad("unterminated mass"))?;
    let m: f32 = value[..end]
        .trim()
        .parse()
        .map_err(|_| bad("mass is not a number"))?;
    if !(m.is_finite() && m > 0.0) {
        return Err(bad("mass must be positive"));
    }
    Ok(Some(m))
}

/// Loads one car (`None`: the embedded default car).
pub fn load(path: Option<&Path>) -> Result<FleetCar, LabError> {
    let car = car::load(path)?;
    let mass_kg = match path {
        Some(p) => vehicle_mass(p)?.unwrap_or(DEFAULT_CAR_MASS_KG),
        None => DEFAULT_CAR_MASS_KG,
    };
    Ok(FleetCar {
        car,
        mass_kg,
        path: path.map(Path::to_path_buf),
    })
}

/// The fleet: with `mesh`, that car alone; else the embedded car and every
/// cached Trigger Rally car (an error if the cache is missing).
pub fn fleet(mesh: Option<&Path>) -> Result<Vec<FleetCar>, LabError> {
    if let Some(m) = mesh {
        return Ok(vec![load(Some(m))?]);
    }
    let mut out = vec![load(None)?];
    for p in trigger_rally_paths()? {
        out.push(load(Some(&p))?);
    }
    Ok(out)
}
