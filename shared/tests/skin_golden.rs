//! Golden digests: a fixed generated mesh, fixed control points and a fixed
//! displacement pattern give checked-in digests. They must hold on every
//! machine, in debug and release, and with `--features scalar-math` (glam
//! without SIMD). If one changes, skinning is no longer compatible with
//! peers built from an earlier version: that is a protocol change.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

mod skin_support;

use crumple_shared::digest::Digest;
use crumple_shared::quant::QDisp;
use crumple_shared::skin::{SkinParams, SkinWeights, Skinner};
use skin_support::car_setup;

/// Displacement pattern: integer arithmetic only.
fn pattern(n: usize, phase: i32) -> Vec<QDisp> {
    (0..n as i32)
        .map(|i| {
            QDisp([
                (i * 37 + phase) % 801 - 400,
                (i * 91 + 3 * phase) % 1201 - 600,
                (i * i * 13 + phase) % 2001 - 1000,
            ])
        })
        .collect()
}

struct Golden {
    weights: Digest,
    full: Digest,
    after_update: Digest,
}

fn run(alpha: f32, k: u16) -> Golden {
    let (mesh, cps) = car_setup(20);
    let w =
        SkinWeights::compute(&cps, &mesh.positions, &SkinParams::new(alpha, k).unwrap()).unwrap();
    let weights = w.digest();
    let mut s = Skinner::new(&mesh, w).unwrap();
    s.rebuild_full(&pattern(cps.len(), 0)).unwrap();
    let full = s.digest();
    let mut d = pattern(cps.len(), 0);
    for i in [3usize, 17, 42] {
        d[i] = QDisp([d[i].0[0] + 1000, d[i].0[1] - 333, d[i].0[2] + 77]);
    }
    s.update(&d).unwrap();
    Golden {
        weights,
        full,
        after_update: s.digest(),
    }
}

fn check(alpha: f32, k: u16, want: [u64; 3]) {
    let g = run(alpha, k);
    let got = [g.weights.0, g.full.0, g.after_update.0];
    assert_eq!(
        got.map(|d| format!("{d:#018x}")),
        want.map(|d| format!("{d:#018x}")),
        "alpha {alpha} k {k}: [weights, full, after update]"
    );
}

#[test]
fn skin_golden_alpha4_k8() {
    check(
        4.0,
        8,
        [0x70e579a727a16d00, 0x0b7f8a9c280beb19, 0xe46bf56b9f5eb5cb],
    );
}

#[test]
fn skin_golden_alpha3_dense() {
    check(
        3.0,
        0,
        [0xafb6cabd6438ba1a, 0x96b6cae9322bfdd9, 0x572ab40f140ec4c8],
    );
}

#[test]
fn skin_golden_alpha_3_7_k4() {
    check(
        3.7,
        4,
        [0x0c02dd74cb18fbd2, 0xa2e6ae04ea602314, 0x65099d579cbe9c17],
    );
}
