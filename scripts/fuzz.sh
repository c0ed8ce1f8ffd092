#!/usr/bin/env bash
# Runs every fuzz target in fuzz/ (nightly toolchain; not part of CI) for
# RUNS executions each (default 10,000,000) or MAX_S seconds, whichever comes
# first, and prints libFuzzer's final line per target. Crashes land in
# fuzz/artifacts/TARGET/; turn each into a regression case of
# shared/tests/hostile_input.rs once fixed.
#
#   scripts/fuzz.sh [RUNS] [MAX_S]
#
# Inputs are at most 4096 bytes, 1200 (one datagram) for the session
# targets: they read an input as a sequence of stream chunks, datagrams and
# ticks, and grow slow on longer ones without new coverage.
#
# The build is what `cargo fuzz build` does without a sanitizer (the code is
# `#![forbid(unsafe_code)]`, so AddressSanitizer adds little): SanitizerCoverage
# instrumentation, debug assertions and overflow checks on.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
runs="${1:-10000000}"
max_s="${2:-600}"
target=x86_64-unknown-linux-gnu
RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters \
-Cllvm-args=-sanitizer-coverage-pc-table -Cllvm-args=-sanitizer-coverage-trace-compares \
--cfg fuzzing -Cdebug-assertions -Coverflow-checks" \
  cargo +nightly build --release --target "$target" --target-dir target
for spec in decoders:4096 frames:4096 auth_verify:4096 client_session:1200 \
  server_session:1200 server_session_fresh:1200; do
  t="${spec%%:*}"
  max_len="${spec##*:}"
  mkdir -p "corpus/$t" "artifacts/$t"
  echo "== $t"
  "target/$target/release/$t" -runs="$runs" -max_total_time="$max_s" -max_len="$max_len" \
    -artifact_prefix="artifacts/$t/" -print_final_stats=1 "corpus/$t" 2>&1 \
    | grep -E "^(Done|stat::number_of_executed_units|stat::peak_rss_mb|==|SUMMARY|thread)" || true
done
