//! Fuzz target: `crumple_shared::harness::frames` on arbitrary bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(v) = crumple_shared::harness::frames(data) {
        panic!("{v}");
    }
});
