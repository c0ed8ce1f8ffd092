//! Which car an experiment uses: the embedded default car, or a mesh file.
//!
//! Trigger Rally's car OBJs (fetched by `scripts/fetch-cars.sh`) are +Z up,
//! +Y forward, +X to the side, in the units of their `.vehicle` file's body
//! `scale` attribute (0.01 for centimetres, 0.445 for the Fox). When a
//! `.vehicle` file sits next to the OBJ with the same stem, the lab reads that
//! scale and maps the source `(x, y, z)` to our frame (+X forward, +Y up) as
//! `(y, z, x)`: a cyclic permutation, a proper rotation, so triangle winding
//! is kept. Any other file is loaded as it is (+Y up, +X forward).

use std::path::{Path, PathBuf};

use crumple_shared::mesh::{default_car, load_mesh, LoadOptions, MeshLimits, RenderMesh, UpAxis};
use glam::Vec3;

use crate::LabError;

/// A loaded car and where it came from.
#[derive(Clone, Debug)]
pub struct Car {
    /// The render mesh in our frame, metres, centred.
    pub mesh: RenderMesh,
    /// Short name for charts and tables.
    pub name: String,
}

/// The default cache of fetched cars, relative to the workspace root.
pub const CACHE_DIR: &str = ".cache/cars";

/// The Trigger Rally car the tests and docs use.
pub const REFERENCE_CAR: &str = "vehicles/cordo_wrc/cordo_wrc.obj";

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
    let Some(path) = path else {
        return Ok(Car {
            mesh: default_car(),
            name: "default car".into(),
        });
    };
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("mesh")
        .to_string();
    let vehicle = path.with_extension("vehicle");
    let mesh = if vehicle.is_file() {
        let scale = trigger_body_scale(&vehicle)?;
        let raw = load_mesh(
            path,
            &LoadOptions {
                limits: MeshLimits::default(),
                up_axis: UpAxis::Y,
                recentre: false,
            },
        )?;
        let positions: Vec<Vec3> = raw
            .positions
            .iter()
            .map(|p| Vec3::new(p.y, p.z, p.x) * scale)
            .collect();
        recentred(positions, raw.triangles)?
    } else {
        load_mesh(path, &LoadOptions::default())?
    };
    Ok(Car { mesh, name })
}

fn recentred(mut positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<RenderMesh, LabError> {
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let c = (lo + hi) * 0.5;
    for p in &mut positions {
        *p -= c;
    }
    Ok(RenderMesh::new(
        positions,
        triangles,
        &MeshLimits::default(),
    )?)
}

/// The body model's `scale="..."` in a Trigger Rally `.vehicle` file (the
/// first `scale` attribute after `model=`; `wheelscale` is not it).
fn trigger_body_scale(vehicle: &Path) -> Result<f32, LabError> {
    let text = std::fs::read_to_string(vehicle).map_err(LabError::io(vehicle))?;
    let bad = |reason: &str| LabError::Frame {
        path: vehicle.to_path_buf(),
        reason: reason.into(),
    };
    let after_model = text
        .find("model=\"")
        .map(|i| &text[i..])
        .ok_or_else(|| bad("no body model= attribute"))?;
    let mut rest = after_model;
    loop {
        let i = rest
            .find("scale=\"")
            .ok_or_else(|| bad("no scale= attribute after model="))?;
        let is_body = i == 0 || rest.as_bytes()[i - 1].is_ascii_whitespace();
        let value = &rest[i + 7..];
        if is_body {
            let end = value.find('"').ok_or_else(|| bad("unterminated scale"))?;
            let s: f32 = value[..end]
                .trim()
                .parse()
                .map_err(|_| bad("scale is not a number"))?;
            if !(s.is_finite() && s > 0.0) {
                return Err(bad("scale must be positive"));
            }
            return Ok(s);
        }
        rest = value;
    }
}

/// The reference Trigger Rally car in the cache, or an error telling how to
/// fetch it.
pub fn reference_car_path() -> Result<PathBuf, LabError> {
    let p = cache_dir().join(REFERENCE_CAR);
    if p.is_file() {
        Ok(p)
    } else {
        Err(LabError::Frame {
            path: p,
            reason: "car cache missing: run scripts/fetch-cars.sh first".into(),
        })
    }
}
