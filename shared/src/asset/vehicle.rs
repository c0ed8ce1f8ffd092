//! Trigger Rally `.vehicle` files: the body mesh, its scale, the mass and
//! the centre of mass.
//!
//! Trigger Rally's car OBJs (fetched by `scripts/fetch-cars.sh`) are +Z up,
//! +Y forward, +X right, in the units of the `.vehicle` file's body `scale`
//! attribute (0.01 for centimetres, 0.445 for the Fox). This reads the body
//! part's `model="..."` (resolved against the `.vehicle` file's folder), the
//! first standalone `scale="..."` after it (`wheelscale` is not it) and
//! `<genparams mass="...">`, and the body part's `pos="x, y, z"`: where the
//! body sits relative to the vehicle's origin, Trigger Rally's centre of
//! mass. It is a small attribute scan, not an XML parser: it reads nothing
//! else (wheels, engine, clips are ignored).

use std::path::{Path, PathBuf};

use glam::Vec3;

use super::axis::{Axis, Frame};
use super::AssetError;

/// The nine cars of Trigger Rally's data (`vehicles/<name>/<name>.vehicle`
/// in the cache `scripts/fetch-cars.sh` fills), the project's real cars.
pub const TRIGGER_RALLY_CARS: [&str; 9] = [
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

/// What a `.vehicle` file says about the body.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleFile {
    /// The body mesh, resolved against the `.vehicle` file's folder.
    pub mesh: PathBuf,
    /// Source units to metres.
    pub scale: f32,
    /// Mass, kg.
    pub mass_kg: f32,
    /// Trigger Rally's frame: +Z up, +Y forward.
    pub frame: Frame,
    /// The centre of mass in the scaled mesh's coordinates (Trigger Rally's
    /// frame, metres): the vehicle's origin, where the body part's `pos`
    /// puts the body mesh's origin. `None` if the part has no `pos`.
    pub centre_of_mass: Option<Vec3>,
}

/// Trigger Rally's frame: +Z up, +Y forward (so +X is right).
pub const TRIGGER_FRAME: Frame = match Frame::new_const(Axis::PosZ, Axis::PosY) {
    Some(f) => f,
    None => Frame::CAR,
};

/// Reads a `.vehicle` file.
pub fn read_vehicle(path: &Path) -> Result<VehicleFile, AssetError> {
    let text = std::fs::read_to_string(path).map_err(AssetError::io(path))?;
    parse_vehicle(&text, path)
}

/// Parses the text of a `.vehicle` file at `path` (used for messages and
/// to resolve the mesh).
pub fn parse_vehicle(text: &str, path: &Path) -> Result<VehicleFile, AssetError> {
    let bad = |reason: &str| AssetError::Vehicle {
        path: path.to_path_buf(),
        reason: reason.into(),
    };
    let model_at = find_attr(text, "model").ok_or_else(|| bad("no body model= attribute"))?;
    let model = attr_value(&text[model_at..]).ok_or_else(|| bad("unterminated model="))?;
    if model.trim().is_empty() {
        return Err(bad("empty model="));
    }
    let after_model = &text[model_at..];
    let scale_at =
        find_attr(after_model, "scale").ok_or_else(|| bad("no scale= attribute after model="))?;
    let scale = number(&after_model[scale_at..]).ok_or_else(|| bad("scale is not a number"))?;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(bad("scale must be positive"));
    }
    let mass_at = find_attr(text, "mass").ok_or_else(|| bad("no mass= attribute"))?;
    let mass_kg = number(&text[mass_at..]).ok_or_else(|| bad("mass is not a number"))?;
    if !(mass_kg.is_finite() && mass_kg > 0.0) {
        return Err(bad("mass must be positive"));
    }
    // The body part's own `pos` (an attribute of the tag that names the
    // model, not of the wheels inside the part).
    let tag_at = text[..model_at].rfind('<').unwrap_or(0);
    let tag_end = text[model_at..]
        .find('>')
        .map_or(text.len(), |e| model_at + e);
    let tag = &text[tag_at..tag_end];
    let centre_of_mass = match find_attr(tag, "pos") {
        Some(at) => Some(-vector(&tag[at..]).ok_or_else(|| bad("pos is not three numbers"))?),
        None => None,
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    Ok(VehicleFile {
        mesh: dir.join(model.trim()),
        scale,
        mass_kg,
        frame: TRIGGER_FRAME,
        centre_of_mass,
    })
}

/// Byte offset of the first `name="` whose name is preceded by whitespace
/// (so `scale` does not match `wheelscale`), pointing at the name.
fn find_attr(text: &str, name: &str) -> Option<usize> {
    let pat = format!("{name}=\"");
    let mut from = 0;
    while let Some(i) = text[from..].find(&pat) {
        let at = from + i;
        if at > 0 && text.as_bytes()[at - 1].is_ascii_whitespace() {
            return Some(at);
        }
        from = at + pat.len();
    }
    None
}

/// The quoted value of the attribute at the start of `s` (`name="value"`).
fn attr_value(s: &str) -> Option<&str> {
    let start = s.find('"')? + 1;
    let len = s[start..].find('"')?;
    Some(&s[start..start + len])
}

fn number(s: &str) -> Option<f32> {
    attr_value(s)?.trim().parse().ok()
}

/// Three finite comma-separated numbers (`pos="x, y, z"`).
fn vector(s: &str) -> Option<Vec3> {
    let mut it = attr_value(s)?.split(',').map(|x| x.trim().parse::<f32>());
    let v = Vec3::new(it.next()?.ok()?, it.next()?.ok()?, it.next()?.ok()?);
    (it.next().is_none() && v.is_finite()).then_some(v)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const FOX: &str = r#"<vehicle name="Fox">
        <genparams mass="1100.0" wheelmodel="fox_wrc_wheel.obj" wheelscale="0.033" />
        <part name="body" pos="0.0, -0.2, 0.1" model="fox_wrc.obj" scale="0.445">
    "#;

    #[test]
    fn reads_body_scale_mass_and_mesh() {
        let v = parse_vehicle(FOX, Path::new("/cars/fox/fox_wrc.vehicle")).unwrap();
        assert_eq!(v.scale, 0.445);
        assert_eq!(v.mass_kg, 1100.0);
        assert_eq!(v.mesh, Path::new("/cars/fox/fox_wrc.obj"));
        assert_eq!(v.frame.up(), Axis::PosZ);
        assert_eq!(v.frame.forward(), Axis::PosY);
        // The body sits 0.2 m behind and 0.1 m above the vehicle's origin:
        // the centre of mass is 0.2 m ahead of and 0.1 m below the body's.
        assert_eq!(v.centre_of_mass, Some(Vec3::new(0.0, 0.2, -0.1)));
    }

    #[test]
    fn the_centre_of_mass_is_the_body_part_s_own_pos() {
        let p = Path::new("x.vehicle");
        // No `pos` on the body: none (the loader assumes one); a wheel's
        // `pos` inside the part is not the body's.
        let text = r#"<genparams mass="900" /><part model="a.obj" scale="0.01">
            <wheel pos="0.63, 1.24, -0.17" radius="0.3" /></part>"#;
        assert_eq!(parse_vehicle(text, p).unwrap().centre_of_mass, None);
        // After the model in the same tag.
        let text = r#"<genparams mass="900" /><part model="a.obj" scale="0.01" pos="1, 2, 3">"#;
        assert_eq!(
            parse_vehicle(text, p).unwrap().centre_of_mass,
            Some(Vec3::new(-1.0, -2.0, -3.0))
        );
    }

    #[test]
    fn refuses_what_it_needs_but_lacks() {
        let p = Path::new("x.vehicle");
        for (text, why) in [
            ("<genparams mass=\"900\" />", "model"),
            (
                r#"<genparams mass="900" /><part model="a.obj" wheelscale="1">"#,
                "scale",
            ),
            (r#"<part model="a.obj" scale="-1">"#, "positive"),
            (r#"<part model="a.obj" scale="0.01">"#, "mass"),
            (
                r#"<g mass="nan" /><part model="a.obj" scale="0.01">"#,
                "mass",
            ),
            (
                r#"<g mass="9" /><part model="a.obj" scale="abc">"#,
                "number",
            ),
            (
                r#"<g mass="9" /><part pos="0, 1" model="a.obj" scale="1">"#,
                "pos",
            ),
            (
                r#"<g mass="9" /><part pos="0, nan, 1" model="a.obj" scale="1">"#,
                "pos",
            ),
        ] {
            match parse_vehicle(text, p) {
                Err(AssetError::Vehicle { reason, .. }) => {
                    assert!(reason.contains(why), "{text}: {reason}")
                }
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
