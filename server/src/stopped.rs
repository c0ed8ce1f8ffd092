//! The line the server prints when it stops: every car's final quantised
//! damage digest, the digest of the mesh a client rebuilds from it (positions
//! only, as the bots rebuild it), and the tick it last changed. A bot run
//! checks its final state against this (`crumple-client bot --expect`).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crumple_shared::mesh::default_car;
use crumple_shared::session::SessionParams;
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use crumple_shared::world::{CarId, World, DEFAULT_ASSET};

/// One car at the stop.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StoppedCar {
    /// The car.
    pub car: u32,
    /// Hex digest of its quantised damage state.
    pub state_digest: String,
    /// Hex digest of the mesh rebuilt from it (empty: asset not built in).
    pub mesh_digest: String,
    /// The tick of its last change (0: never damaged).
    pub last_changed_tick: u64,
}

/// The server's final state.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stopped {
    /// The last tick stepped.
    pub tick: u64,
    /// Every car, in id order.
    pub cars: Vec<StoppedCar>,
}

impl Stopped {
    /// The final state of `world`, meshes skinned as `params` tells clients.
    pub fn of(world: &World, params: &SessionParams) -> Self {
        let skin = SkinParams::new(params.skin_alpha, params.skin_k).ok();
        let mesh = default_car();
        let cars = (0..world.car_count() as u32)
            .filter_map(|i| {
                let damage = world.damage(CarId(i)).ok()?;
                let model = world.model(CarId(i)).ok()?;
                let mesh_digest = (model.asset == DEFAULT_ASSET
                    && model.mesh_digest == mesh.digest())
                .then(|| {
                    let rest: Vec<Vec3> = model.control.rest.clone();
                    let w = SkinWeights::compute(&rest, &mesh.positions, skin.as_ref()?).ok()?;
                    let mut s = Skinner::positions_only(&mesh, w).ok()?;
                    s.rebuild_full(damage.points()).ok()?;
                    Some(s.digest().to_string())
                })
                .flatten()
                .unwrap_or_default();
                Some(StoppedCar {
                    car: i,
                    state_digest: damage.digest().to_string(),
                    mesh_digest,
                    last_changed_tick: damage.last_changed(),
                })
            })
            .collect();
        Self {
            tick: world.tick(),
            cars,
        }
    }

    /// The JSON line: `{"stopped":{"tick":T,"cars":[...]}}`.
    pub fn line(&self) -> String {
        serde_json::json!({ "stopped": self }).to_string()
    }

    /// Parses [`Self::line`] (surrounding whitespace allowed).
    pub fn parse_line(line: &str) -> Result<Self, serde_json::Error> {
        #[derive(Deserialize)]
        struct Line {
            stopped: Stopped,
        }
        serde_json::from_str::<Line>(line.trim()).map(|l| l.stopped)
    }
}
