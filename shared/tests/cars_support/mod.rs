//! The cars the crash tests run: the embedded default car and every Trigger
//! Rally car in the cache that `scripts/fetch-cars.sh` fills
//! (`$CRUMPLE_CARS_DIR`, else `<workspace>/.cache/cars`).
//!
//! Trigger Rally cars load through `crumple_shared::asset::load_car` (the
//! `.vehicle` file's scale, axes and mass).

#![allow(dead_code, clippy::unwrap_used)] // tests unwrap what they set up

use std::path::{Path, PathBuf};

use crumple_shared::asset::{load_car, Overrides};
use crumple_shared::mesh::{default_car, RenderMesh, DEFAULT_CAR_MASS_KG};

/// A car of the test fleet.
pub(crate) struct TestCar {
    /// `default` or the Trigger Rally folder name.
    pub(crate) name: String,
    /// The render mesh in our frame, metres, origin at the assumed centre of mass.
    pub(crate) mesh: RenderMesh,
    /// Mass, kg.
    pub(crate) mass_kg: f32,
}

/// The car cache.
pub(crate) fn cache_dir() -> PathBuf {
    match std::env::var_os("CRUMPLE_CARS_DIR") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(".cache/cars"),
    }
}

/// The nine Trigger Rally cars.
pub(crate) const TRIGGER_CARS: [&str; 9] = crumple_shared::asset::TRIGGER_RALLY_CARS;

/// The embedded default car.
pub(crate) fn default() -> TestCar {
    TestCar {
        name: "default".into(),
        mesh: default_car(),
        mass_kg: DEFAULT_CAR_MASS_KG,
    }
}

/// A Trigger Rally car from the cache, through crumple-shared's car loader
/// (its `.vehicle` file: scale, axes, mass); panics with how to fetch it.
pub(crate) fn trigger(name: &str) -> TestCar {
    let vehicle = cache_dir()
        .join("vehicles")
        .join(name)
        .join(format!("{name}.vehicle"));
    let asset = load_car(&vehicle, &Overrides::default()).unwrap_or_else(|e| {
        panic!(
            "{}: {e}: car cache missing? run scripts/fetch-cars.sh first",
            vehicle.display()
        )
    });
    TestCar {
        name: name.into(),
        mesh: asset.mesh,
        mass_kg: asset.mass_kg,
    }
}

/// The default car and every Trigger Rally car.
pub(crate) fn fleet() -> Vec<TestCar> {
    std::iter::once(default())
        .chain(TRIGGER_CARS.iter().map(|n| trigger(n)))
        .collect()
}
