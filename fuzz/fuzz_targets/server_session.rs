//! Fuzz target: `crumple_shared::harness::server_session` on arbitrary session scripts.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

use crumple_shared::world::World;

fn world() -> &'static World {
    static W: OnceLock<World> = OnceLock::new();
    W.get_or_init(|| match crumple_shared::harness::scene() {
        Ok(w) => w,
        Err(e) => panic!("scene: {e}"),
    })
}

fuzz_target!(|data: &[u8]| {
    if let Err(v) = crumple_shared::harness::server_session(world(), data) {
        panic!("{v}");
    }
});
