//! Which car an experiment uses: the embedded default car, or a car file
//! loaded with crumple-shared's one loader ([`crumple_shared::asset`]): a
//! car description (`*.car.toml`), a Trigger Rally `.vehicle` file, or a
//! bare mesh (axes, size and mass guessed unless the `--up`, `--forward`,
//! `--length-m`, `--mass-kg` flags say; what was assumed is printed on
//! stderr).
//!
//! One lab convenience on top: a mesh with a `.vehicle` file of the same
//! stem beside it (Trigger Rally's layout, e.g.
//! `vehicles/cordo_wrc/cordo_wrc.obj`) is loaded through that `.vehicle`
//! file (+Z up, +Y forward, its body scale and mass), so `--mesh` on a
//! cached Trigger Rally OBJ does what it always did.

use std::path::{Path, PathBuf};

use crumple_shared::asset::{load_car, CarAsset, Overrides};
use crumple_shared::mesh::RenderMesh;

use crate::{LabError, RunOptions};

/// A loaded car and where it came from.
#[derive(Clone, Debug)]
pub struct Car {
    /// The render mesh in our frame, metres, origin at the assumed centre of mass.
    pub mesh: RenderMesh,
    /// Short name for charts and tables.
    pub name: String,
    /// The whole asset: name, mass, default control points, material zones
    /// ([`CarAsset::model`] builds its car model).
    pub asset: CarAsset,
}

/// The default cache of fetched cars, relative to the workspace root.
pub const CACHE_DIR: &str = ".cache/cars";

/// The Trigger Rally car the tests and docs use.
pub const REFERENCE_CAR: &str = "vehicles/cordo_wrc/cordo_wrc.obj";

/// The nine Trigger Rally cars (`vehicles/<name>/<name>.vehicle`).
pub const TRIGGER_CARS: [&str; 9] = crumple_shared::asset::TRIGGER_RALLY_CARS;

/// The cache folder: `$CRUMPLE_CARS_DIR`, else `<workspace>/.cache/cars`.
pub fn cache_dir() -> PathBuf {
    match std::env::var_os("CRUMPLE_CARS_DIR") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(CACHE_DIR),
    }
}

/// Loads the car: `None` is the embedded default car.
pub fn load(path: Option<&Path>) -> Result<Car, LabError> {
    load_with(path, &Overrides::default())
}

/// Loads the car of an experiment's options (`--car`/`--mesh` and the
/// override flags).
pub fn load_run(opts: &RunOptions) -> Result<Car, LabError> {
    load_with(opts.mesh.as_deref(), &opts.overrides)
}

/// Loads the car with `overrides` replacing what the file says or what is
/// guessed: `None` is the embedded default car (overrides ignored).
pub fn load_with(path: Option<&Path>, overrides: &Overrides) -> Result<Car, LabError> {
    let Some(path) = path else {
        return Ok(Car {
            mesh: crumple_shared::mesh::default_car(),
            name: "default car".into(),
            asset: CarAsset::embedded(),
        });
    };
    let vehicle = path.with_extension("vehicle");
    let is_mesh = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| ["obj", "gltf", "glb"].contains(&e.to_ascii_lowercase().as_str()));
    let file = if is_mesh && vehicle.is_file() {
        vehicle.as_path()
    } else {
        path
    };
    let asset = load_car(file, overrides)?;
    if let Some(line) = &asset.assumed {
        eprintln!("crumple-lab: {line}");
    }
    Ok(Car {
        mesh: asset.mesh.clone(),
        name: asset.name.clone(),
        asset,
    })
}

/// The reference Trigger Rally car in the cache, or an error telling how to
/// fetch it.
pub fn reference_car_path() -> Result<PathBuf, LabError> {
    let p = cache_dir().join(REFERENCE_CAR);
    if p.is_file() {
        Ok(p)
    } else {
        Err(missing(p))
    }
}

/// The `.vehicle` files of all nine Trigger Rally cars in the cache, in
/// [`TRIGGER_CARS`] order, or an error telling how to fetch them.
pub fn trigger_cars() -> Result<Vec<PathBuf>, LabError> {
    let dir = cache_dir().join("vehicles");
    TRIGGER_CARS
        .iter()
        .map(|name| {
            let p = dir.join(name).join(format!("{name}.vehicle"));
            if p.is_file() {
                Ok(p)
            } else {
                Err(missing(p))
            }
        })
        .collect()
}

fn missing(path: PathBuf) -> LabError {
    LabError::Frame {
        path,
        reason: "car cache missing: run scripts/fetch-cars.sh first".into(),
    }
}
