//! The `crumple-lab` command (see the crate docs of `crumple_lab`).

fn main() {}
