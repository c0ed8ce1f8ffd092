//! The cars the crash tests run: the embedded default car and every Trigger
//! Rally car in the cache that `scripts/fetch-cars.sh` fills
//! (`$CRUMPLE_CARS_DIR`, else `<workspace>/.cache/cars`).
//!
//! A tiny local `.vehicle` reader (body `scale`, `mass`; +Z up, +Y forward
//! mapped to our +Y up, +X forward as `(y, z, x)`), until crumple-shared has
//! its own car-description loader; then this uses that.

#![allow(dead_code, clippy::unwrap_used)] // tests unwrap what they set up

use std::path::{Path, PathBuf};

use crumple_shared::mesh::{
    default_car, load_mesh, LoadOptions, MeshLimits, RenderMesh, UpAxis, DEFAULT_CAR_MASS_KG,
};
use glam::Vec3;

/// A car of the test fleet.
pub(crate) struct TestCar {
    /// `default` or the Trigger Rally folder name.
    pub(crate) name: String,
    /// The render mesh in our frame, metres, centred.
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
pub(crate) const TRIGGER_CARS: [&str; 9] = [
    "cordo_kitcar",
    "cordo_super500",
    "cordo_wrc",
    "evo_kitcar",
    "evo_super500",
    "evo_wrc",
    "fox_kitcar",
    "fox_super500",
    "fox_wrc",
];

/// The embedded default car.
pub(crate) fn default() -> TestCar {
    TestCar {
        name: "default".into(),
        mesh: default_car(),
        mass_kg: DEFAULT_CAR_MASS_KG,
    }
}

/// A Trigger Rally car from the cache (panics with how to fetch it).
pub(crate) fn trigger(name: &str) -> TestCar {
    let dir = cache_dir().join("vehicles").join(name);
    let obj = dir.join(format!("{name}.obj"));
    let vehicle =
        std::fs::read_to_string(dir.join(format!("{name}.vehicle"))).unwrap_or_else(|e| {
            panic!(
                "{}: {e}: car cache missing: run scripts/fetch-cars.sh first",
                dir.display()
            )
        });
    let scale = attr(&vehicle, "scale=\"", true);
    let mass_kg = attr(&vehicle, "mass=\"", false);
    let raw = load_mesh(
        &obj,
        &LoadOptions {
            limits: MeshLimits::default(),
            up_axis: UpAxis::Y,
            recentre: false,
        },
    )
    .unwrap();
    let mut positions: Vec<Vec3> = raw
        .positions
        .iter()
        .map(|p| Vec3::new(p.y, p.z, p.x) * scale)
        .collect();
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let c = (lo + hi) * 0.5;
    for p in &mut positions {
        *p -= c;
    }
    TestCar {
        name: name.into(),
        mesh: RenderMesh::new(positions, raw.triangles, &MeshLimits::default()).unwrap(),
        mass_kg,
    }
}

/// The first value of `key` (after the body `model=` for the scale, where
/// `wheelscale=` does not count).
fn attr(text: &str, key: &str, after_model: bool) -> f32 {
    let mut rest = if after_model {
        &text[text.find("model=\"").unwrap()..]
    } else {
        text
    };
    loop {
        let i = rest.find(key).unwrap();
        let value = &rest[i + key.len()..];
        if i == 0 || rest.as_bytes()[i - 1].is_ascii_whitespace() {
            return value[..value.find('"').unwrap()].trim().parse().unwrap();
        }
        rest = value;
    }
}

/// The default car and every Trigger Rally car.
pub(crate) fn fleet() -> Vec<TestCar> {
    std::iter::once(default())
        .chain(TRIGGER_CARS.iter().map(|n| trigger(n)))
        .collect()
}
