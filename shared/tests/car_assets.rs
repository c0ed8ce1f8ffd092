//! Car assets: the example description, every bad-description error, the
//! bare-mesh guesses, overrides, and (when the cache is there) every
//! Trigger Rally `.vehicle` file.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests unwrap what they set up

use std::path::{Path, PathBuf};

use crumple_shared::asset::guess::guess;
use crumple_shared::asset::{find_in_dir, load_car, AssetError, Axis, CarSource, Overrides};
use crumple_shared::mesh::RenderMesh;
use crumple_shared::solver::MaterialTable;
use glam::Vec3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn box_van() -> PathBuf {
    repo().join("cars/box-van/box-van.car.toml")
}

/// Signed volume enclosed by the triangles (positive when they wind
/// counter-clockwise seen from outside).
fn signed_volume(m: &RenderMesh) -> f32 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[test]
fn example_description_loads_in_the_car_frame() {
    let car = load_car(&box_van(), &Overrides::default()).unwrap();
    assert_eq!(car.name, "box-van");
    assert_eq!(car.mass_kg, 1900.0);
    assert_eq!(car.control_points, 60);
    assert!(car.assumed.is_none());
    assert!(matches!(car.source, CarSource::Description(_)));
    let (lo, hi) = car.mesh.bounds();
    let size = hi - lo;
    // 4.8 m long (length_m), 2.0 m wide, 1.9 m tall: +X forward, +Y up.
    assert!((size.x - 4.8).abs() < 1e-4, "{size}");
    assert!((size.z - 2.0 * 4.8 / 4.8).abs() < 1e-3, "{size}");
    assert!((size.y - 1.9).abs() < 1e-3, "{size}");
    // The origin is the assumed centre of mass: centred in length and
    // width, CENTRE_OF_MASS_HEIGHT of the height above the bottom.
    let h = crumple_shared::mesh::CENTRE_OF_MASS_HEIGHT;
    assert!(
        (lo.x + hi.x).abs() < 1e-4 && (lo.z + hi.z).abs() < 1e-4,
        "centred: {lo} {hi}"
    );
    assert!(
        (-lo.y / (hi.y - lo.y) - h).abs() < 1e-4,
        "origin height: {lo} {hi}"
    );
    // The front bumper (an OBJ object) is at the front (+X): the -Y forward
    // axis was honoured.
    let front: Vec<Vec3> = (0..car.mesh.positions.len())
        .filter(|&v| car.parts.vertex_has_name(v, "front_bumper"))
        .map(|v| car.mesh.positions[v])
        .collect();
    assert!(!front.is_empty());
    assert!(front.iter().all(|p| p.x > 2.2), "front bumper not at +X");
    // The body is above the bumpers: +Z up became +Y.
    assert!(front.iter().all(|p| p.y < lo.y + 0.45));
    // Winding kept (a proper rotation): the closed boxes enclose a positive
    // volume, about the body's 4.5 x 1.9 x 1.85 m scaled to 4.8 m.
    let v = signed_volume(&car.mesh);
    let s = 4.8 / 4.8;
    let expect = (4.5 * 1.85 * 1.9 + 2.0 * 0.15 * 0.4 * 2.0) * s;
    assert!(
        (v - expect).abs() < 0.05 * expect,
        "volume {v}, expected {expect}"
    );
}

#[test]
fn zones_give_bumper_to_the_rubber_parts_and_steel_elsewhere() {
    let car = load_car(&box_van(), &Overrides::default()).unwrap();
    let model = car.model().unwrap();
    assert_eq!(model.asset, "box-van");
    assert_eq!(model.mesh_digest, car.mesh.digest());
    assert_eq!(model.materials.len(), 60);
    let (lo, hi) = model.bounds;
    let mut bumper = 0;
    for (p, m) in model.control.rest.iter().zip(&model.materials) {
        // Control points lie on the hull, not on vertices: a point on the
        // hull's floor next to a bumper has a bumper vertex nearest.
        let near_end = p.x > hi.x - 0.35 || p.x < lo.x + 0.35;
        if *m == MaterialTable::BUMPER {
            bumper += 1;
            // Every bumper point sits on or next to a bumper (the rubber
            // parts span 0.15 m at each end) or in the nose's lowest 10 %.
            assert!(near_end, "bumper point {p} is not at an end");
        } else {
            assert_eq!(*m, MaterialTable::STEEL);
        }
    }
    assert!(bumper >= 4, "only {bumper} bumper points");
    // A zone by one part's name only: the front bumper object is bumper,
    // the rear one (same material "rubber", other object name) is not.
    let dir = tempfile::tempdir().unwrap();
    let p = write_description(
        dir.path(),
        &format!("{GOOD}[[zone]]\nmaterial = \"bumper\"\nmesh_part = \"front_bumper\"\n"),
    );
    let front_only = load_car(&p, &Overrides::default())
        .unwrap()
        .model()
        .unwrap();
    let at = |m: &crumple_shared::world::CarModel, front: bool| {
        m.control
            .rest
            .iter()
            .zip(&m.materials)
            .filter(|(p, mat)| **mat == MaterialTable::BUMPER && (p.x > 0.0) == front)
            .count()
    };
    assert!(at(&front_only, true) >= 2, "{}", at(&front_only, true));
    assert_eq!(at(&front_only, false), 0);
    assert!(
        at(&model, false) >= 2,
        "the rubber zone covers the rear too"
    );
}

fn write_description(dir: &Path, body: &str) -> PathBuf {
    let obj = repo().join("cars/box-van/box-van.obj");
    let text = format!("mesh = {:?}\n{body}", obj.to_str().unwrap());
    let p = dir.join("test.car.toml");
    std::fs::write(&p, text).unwrap();
    p
}

const GOOD: &str = "up = \"+Z\"\nforward = \"-Y\"\nscale = 0.01\nmass_kg = 1500\n";

#[test]
fn a_minimal_description_loads_with_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let car = load_car(&write_description(dir.path(), GOOD), &Overrides::default()).unwrap();
    assert_eq!(car.name, "test");
    assert_eq!(car.control_points, 60);
    let (lo, hi) = car.mesh.bounds();
    // scale 0.01: the centimetre mesh is 4.8 m long.
    assert!(((hi - lo).x - 4.8).abs() < 1e-3);
    // No [[zone]]: the default zones.
    assert_eq!(car.zones, Default::default());
}

/// `centre_of_mass`, in the mesh's units and axes, becomes the origin; with
/// none the origin is at 30 % of the height.
#[test]
fn a_description_s_centre_of_mass_is_the_origin() {
    let dir = tempfile::tempdir().unwrap();
    let load =
        |body: &str| load_car(&write_description(dir.path(), body), &Overrides::default()).unwrap();
    let assumed = load(GOOD);
    let (lo, hi) = assumed.mesh.bounds();
    assert!((-lo.y / (hi.y - lo.y) - 0.3).abs() < 1e-3, "{lo} {hi}");
    // The mesh is +Z up, -Y forward, in centimetres: (0, -20, 70) is 20 cm
    // ahead of (0, 0, 60) and 10 cm above it.
    let at = |c: &str| load(&format!("{GOOD}centre_of_mass = {c}\n"));
    let (zero, moved) = (at("[0, 0, 60]"), at("[0, -20, 70]"));
    for (a, b) in zero.mesh.positions.iter().zip(&moved.mesh.positions) {
        assert!(
            (*a - *b - Vec3::new(0.2, 0.1, 0.0)).length() < 1e-4,
            "{a} {b}"
        );
    }
}

/// A check that an error is the expected one.
type IsError = fn(&AssetError) -> bool;

#[test]
fn bad_descriptions_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let load = |body: &str| load_car(&write_description(dir.path(), body), &Overrides::default());
    let cases: Vec<(String, IsError)> = vec![
        (
            GOOD.replace("+Z", "up"),
            |e| matches!(e, AssetError::UnknownAxis(a) if a == "up"),
        ),
        (GOOD.replace("-Y", "+Z"), |e| {
            matches!(
                e,
                AssetError::AxesNotPerpendicular {
                    up: Axis::PosZ,
                    forward: Axis::PosZ
                }
            )
        }),
        (GOOD.replace("-Y", "-Z"), |e| {
            matches!(e, AssetError::AxesNotPerpendicular { .. })
        }),
        (
            GOOD.replace("1500", "-5"),
            |e| matches!(e, AssetError::BadMass(m) if *m == -5.0),
        ),
        (
            GOOD.replace("1500", "nan"),
            |e| matches!(e, AssetError::BadMass(m) if m.is_nan()),
        ),
        (GOOD.replace("1500", "0"), |e| {
            matches!(e, AssetError::BadMass(_))
        }),
        (
            GOOD.replace("scale = 0.01", "scale = 0.01\nlength_m = 4"),
            |e| matches!(e, AssetError::ConflictingScale),
        ),
        (
            format!("{GOOD}centre_of_mass = [0, nan, 1]\n"),
            |e| matches!(e, AssetError::BadCentreOfMass(c) if c[1].is_nan()),
        ),
        // 8 m above a 1.9 m tall van.
        (
            format!("{GOOD}centre_of_mass = [0, 0, 1000]\n"),
            |e| matches!(e, AssetError::CentreOfMassOutside(c) if c[2] == 1000.0),
        ),
        (GOOD.replace("scale = 0.01", "length_m = -4"), |e| {
            matches!(
                e,
                AssetError::BadScale {
                    field: "length_m",
                    ..
                }
            )
        }),
        (
            format!("{GOOD}[[zone]]\nmaterial = \"titanium\"\nregion = {{ front = 0.1 }}\n"),
            |e| matches!(e, AssetError::UnknownMaterial { name, .. } if name == "titanium"),
        ),
        (
            format!("{GOOD}default_material = \"wood\"\n"),
            |e| matches!(e, AssetError::UnknownMaterial { name, .. } if name == "wood"),
        ),
        (
            format!("{GOOD}[[zone]]\nmaterial = \"bumper\"\nmesh_part = \"spoiler\"\n"),
            |e| matches!(e, AssetError::UnknownMeshPart { name, known } if name == "spoiler" && known.contains("rubber")),
        ),
        (
            format!("{GOOD}[[zone]]\nmaterial = \"bumper\"\nregion = {{ front = 1.5 }}\n"),
            |e| matches!(e, AssetError::BadZone { zone: 0, .. }),
        ),
        (format!("{GOOD}[[zone]]\nmaterial = \"bumper\"\n"), |e| {
            matches!(e, AssetError::BadZone { zone: 0, .. })
        }),
        (
            format!("{GOOD}[[zone]]\nmaterial = \"bumper\"\nregion = {{ fornt = 0.1 }}\n"),
            |e| matches!(e, AssetError::Toml { message, .. } if message.contains("fornt")),
        ),
        (
            format!("{GOOD}colour = \"red\"\n"),
            |e| matches!(e, AssetError::Toml { message, .. } if message.contains("colour")),
        ),
        (
            GOOD.replace("mass_kg = 1500\n", ""),
            |e| matches!(e, AssetError::Toml { message, .. } if message.contains("mass_kg")),
        ),
        (format!("{GOOD}up = "), |e| {
            matches!(e, AssetError::Toml { .. })
        }),
        (format!("{GOOD}control_points = 3\n"), |e| {
            matches!(e, AssetError::BadControlPoints { value: 3, .. })
        }),
        (
            format!("{GOOD}name = \"../etc\"\n"),
            |e| matches!(e, AssetError::BadName(n) if n == "../etc"),
        ),
    ];
    for (body, is) in &cases {
        match load(body) {
            Err(e) => assert!(is(&e), "{body}\n -> {e:?}"),
            Ok(_) => panic!("accepted:\n{body}"),
        }
    }
    // A mesh that does not exist.
    let p = dir.path().join("missing.car.toml");
    std::fs::write(&p, format!("mesh = \"nope.obj\"\n{GOOD}")).unwrap();
    match load_car(&p, &Overrides::default()) {
        Err(AssetError::MissingMesh { path }) => assert_eq!(path, dir.path().join("nope.obj")),
        other => panic!("{other:?}"),
    }
    // Not a car file at all.
    assert!(matches!(
        load_car(Path::new("car.stl"), &Overrides::default()),
        Err(AssetError::UnknownFormat { .. })
    ));
}

/// The box van's OBJ rewritten in another frame and unit.
fn van_obj_as(dir: &Path, name: &str, to_source: impl Fn(Vec3) -> Vec3) -> PathBuf {
    let car = load_car(&box_van(), &Overrides::default()).unwrap();
    let mut text = String::new();
    for p in &car.mesh.positions {
        let s = to_source(*p);
        text.push_str(&format!("v {} {} {}\n", s.x, s.y, s.z));
    }
    for t in &car.mesh.triangles {
        text.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn bare_obj_gets_documented_guesses() {
    let dir = tempfile::tempdir().unwrap();
    // +Y up, length along +Z, millimetres: car (x, y, z) -> (-z, y, x) mm
    // (a proper rotation: forward +Z, up +Y, so right is -X).
    let p = van_obj_as(dir.path(), "van_mm.obj", |q| {
        Vec3::new(-q.z, q.y, q.x) * 1000.0
    });
    let car = load_car(&p, &Overrides::default()).unwrap();
    let line = car.assumed.clone().unwrap();
    for said in [
        "up +Y",
        "forward +Z (longest horizontal extent)",
        "units millimetres",
        "mass 1270 kg",
    ] {
        assert!(line.contains(said), "{line:?} lacks {said:?}");
    }
    assert_eq!(car.name, "van_mm");
    let (lo, hi) = car.mesh.bounds();
    assert!(((hi - lo).x - 4.8).abs() < 1e-3, "{:?}", hi - lo);
    assert!(signed_volume(&car.mesh) > 0.0);
    // Overrides replace guesses: 6 m long, 2000 kg, and the line says so.
    let o = Overrides {
        length_m: Some(6.0),
        mass_kg: Some(2000.0),
        ..Overrides::default()
    };
    let car = load_car(&p, &o).unwrap();
    let (lo, hi) = car.mesh.bounds();
    assert!(((hi - lo).x - 6.0).abs() < 1e-3);
    assert_eq!(car.mass_kg, 2000.0);
    assert!(car.assumed.unwrap().contains("length 6 m (given)"));
    // A wrong override is an error, not a guess.
    let o = Overrides {
        up: Some(Axis::PosZ),
        forward: Some(Axis::NegZ),
        ..Overrides::default()
    };
    assert!(matches!(
        load_car(&p, &o),
        Err(AssetError::AxesNotPerpendicular { .. })
    ));
}

#[test]
fn gltf_guesses_follow_the_spec_and_units_fall_back() {
    // X is longer, but glTF's forward is +Z by the spec.
    let pts = [Vec3::ZERO, Vec3::new(5.0, 1.5, 2.0)];
    let g = guess(Path::new("car.glb"), &pts, &Overrides::default()).unwrap();
    assert_eq!(g.frame.forward(), Axis::PosZ);
    assert_eq!(g.frame.up(), Axis::PosY);
    // 2 m along Z is no car in any unit: scaled to 4.5 m.
    assert_eq!(g.scale, 4.5 / 2.0);
    assert!(
        g.summary.contains("forward +Z (glTF spec)"),
        "{}",
        g.summary
    );
    // 400 units along Z: centimetres.
    let pts = [Vec3::ZERO, Vec3::new(150.0, 140.0, 400.0)];
    let g = guess(Path::new("car.gltf"), &pts, &Overrides::default()).unwrap();
    assert_eq!(g.scale, 0.01);
    // OBJ, longest horizontal extent X: forward +X, metres.
    let pts = [Vec3::ZERO, Vec3::new(4.2, 1.4, 1.8)];
    let g = guess(Path::new("car.obj"), &pts, &Overrides::default()).unwrap();
    assert_eq!(g.frame.forward(), Axis::PosX);
    assert_eq!(g.scale, 1.0);
    // 180 inches.
    let pts = [Vec3::ZERO, Vec3::new(180.0 / 0.0254 * 0.0254, 1.0, 1.0)];
    let g = guess(Path::new("car.obj"), &pts, &Overrides::default()).unwrap();
    assert_eq!(g.scale, 0.0254, "{}", g.summary);
}

#[test]
fn assets_are_found_by_name_in_a_folder() {
    let cars = repo().join("cars");
    assert_eq!(
        find_in_dir(&cars, "box-van"),
        Some(cars.join("box-van/box-van.car.toml"))
    );
    assert_eq!(find_in_dir(&cars, "nothing-here"), None);
    assert_eq!(find_in_dir(&cars, "../cars/box-van"), None);
    assert_eq!(find_in_dir(&cars, ""), None);
}

fn cars_cache() -> PathBuf {
    std::env::var_os("CRUMPLE_CARS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join(".cache/cars"))
}

#[test]
fn every_trigger_rally_vehicle_loads_as_a_car() {
    let vehicles = cars_cache().join("vehicles");
    let Ok(dirs) = std::fs::read_dir(&vehicles) else {
        eprintln!(
            "SKIPPED: car cache {} missing: run scripts/fetch-cars.sh",
            vehicles.display()
        );
        return;
    };
    let mut files: Vec<PathBuf> = dirs
        .filter_map(Result::ok)
        .map(|d| {
            let n = d.file_name().to_string_lossy().into_owned();
            d.path().join(format!("{n}.vehicle"))
        })
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert_eq!(files.len(), 9, "{files:?}");
    for f in &files {
        let car = load_car(f, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
        let (lo, hi) = car.mesh.bounds();
        let s = hi - lo;
        // +X forward (longest), +Y up (lowest), metres.
        assert!(
            (3.0..5.5).contains(&s.x) && s.x > s.z && s.y < s.z && s.z > 1.2,
            "{}: {s}",
            car.name
        );
        assert!((800.0..=1700.0).contains(&car.mass_kg), "{}", car.mass_kg);
        assert!(
            signed_volume(&car.mesh) > 0.0,
            "{}: winding flipped",
            car.name
        );
        let model = car.model_with_points(24).unwrap();
        assert_eq!(model.asset, car.name);
        assert_eq!(
            find_in_dir(&cars_cache(), &car.name).as_deref(),
            Some(f.as_path())
        );
    }
    let cordo = load_car(
        &vehicles.join("cordo_wrc/cordo_wrc.vehicle"),
        &Overrides::default(),
    )
    .unwrap();
    assert_eq!(cordo.name, "cordo_wrc");
    assert_eq!(cordo.mass_kg, 1270.0);
}
