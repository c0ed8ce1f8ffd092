#!/usr/bin/env bash
# Soak test: a server with AI cars and a bounded churn of bots (join, drive,
# leave, late join) on loopback for MINUTES (default 10), then a JSON report
# (soak-report.json, or $SOAK_REPORT): RSS samples, tick time percentiles
# (from the metrics endpoint's histogram), overruns, sessions accepted and
# ended, and errors (bot problems, server exit status).
#
#   scripts/soak.sh [MINUTES]
#
# SOAK_CARS sets the arena size (default 8).
# Builds the release binaries unless CRUMPLE_BIN_DIR names a directory that
# holds crumple-server and crumple-client. Needs python3 for the report.
set -euo pipefail
cd "$(dirname "$0")/.."

minutes="${1:-10}"
report="${SOAK_REPORT:-soak-report.json}"
work="$(mktemp -d)"
bin="${CRUMPLE_BIN_DIR:-}"
if [ -z "$bin" ]; then
  cargo build --release -p crumple-server -p crumple-client
  bin=target/release
fi

"$bin/crumple-server" --bind 127.0.0.1:0 --metrics-bind 127.0.0.1:0 \
  --cars "${SOAK_CARS:-8}" --max-clients 32 --ai-duty 10,20 --log warn --log-format json \
  >"$work/server.out" 2>"$work/server.err" &
server_pid=$!
cleanup() { kill "$server_pid" 2>/dev/null || true; }
trap cleanup EXIT

for _ in $(seq 100); do
  [ -s "$work/server.out" ] && break
  sleep 0.1
done
read -r addr fp metrics < <(python3 -c '
import json,sys
l=json.loads(open(sys.argv[1]).readline())
print(l["listening"], l["cert_sha256"], l["metrics"])' "$work/server.out")

end=$(( $(date +%s) + minutes * 60 ))
wave=0
: >"$work/samples.jsonl"
sample() {
  local rss
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$server_pid/status")
  curl -s "http://$metrics/metrics" >"$work/metrics.txt" || true
  python3 - "$work/metrics.txt" "$rss" "$(date +%s)" >>"$work/samples.jsonl" <<'EOF'
import json, sys
m = {}
for line in open(sys.argv[1]):
    if line.startswith("#") or not line.strip():
        continue
    k, v = line.rsplit(" ", 1)
    m[k] = float(v)
print(json.dumps({"t": int(sys.argv[3]), "rss_kb": int(sys.argv[2]), "metrics": m}))
EOF
}

# Churn: a wave of 4 bots every 30 s (each drives 16 s, settles 4 s, one
# late joiner after 10 s), on an absolute schedule so waves never overlap.
# The AI drives the first 10 s of every 30 s (--ai-duty 10,20) and brakes
# after: every wave ends on a settled world, so its bots must agree exactly.
start=$(date +%s)
while [ "$(date +%s)" -lt "$end" ]; do
  "$bin/crumple-client" bot --server "$addr" --cert-sha256 "$fp" --bots 4 \
    --seconds 20 --settle-s 4 --late-join-after 10 --seed "$((wave + 1))" \
    --report "$work/bots-$wave.json" >/dev/null 2>>"$work/bots.err" &
  wave=$((wave + 1))
  next=$((start + wave * 30))
  while [ "$(date +%s)" -lt "$next" ]; do
    sample
    sleep 5
  done
done
wait $(jobs -p | grep -v "^$server_pid$") 2>/dev/null || true
sleep 2
sample
kill -TERM "$server_pid"
server_status=0
wait "$server_pid" || server_status=$?
trap - EXIT

python3 - "$work" "$report" "$server_status" "$wave" <<'EOF'
import glob, json, os, sys
work, out, status, waves = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
samples = [json.loads(l) for l in open(os.path.join(work, "samples.jsonl")) if l.strip()]
t0 = samples[0]["t"]
rss = [(s["t"] - t0, s["rss_kb"]) for s in samples]
after_1min = [r for t, r in rss if t >= 60] or [r for _, r in rss]
last = samples[-1]["metrics"]
buckets = sorted(
    (float(k.split('le="')[1].rstrip('"}')) if "+Inf" not in k else float("inf"), v)
    for k, v in last.items()
    if k.startswith('crumple_tick_seconds_bucket{phase="total"')
)
count = last.get('crumple_tick_seconds_count{phase="total"}', 0.0)
def pct(p):
    # The upper bound of the bucket holding the p-quantile, seconds
    # ("+Inf": over the largest bucket, 50 ms).
    for le, c in buckets:
        if c >= p * count:
            return "+Inf" if le == float("inf") else le
    return None
problems, bots = [], 0
for f in sorted(glob.glob(os.path.join(work, "bots-*.json"))):
    try:
        r = json.load(open(f))
    except ValueError as e:
        problems.append(f"{os.path.basename(f)}: {e}")
        continue
    bots += len(r.get("bots", []))
    problems += [f"{os.path.basename(f)}: {p}" for p in r.get("problems", [])]
accepted = last.get("crumple_sessions_accepted_total", 0.0)
clients = last.get("crumple_clients", 0.0)
closed = {k.split('reason="')[1].rstrip('"}'): v for k, v in last.items()
          if k.startswith("crumple_sessions_closed_total") and v}
errors = problems + ([f"server exit status {status}"] if status else [])
report = {
    "minutes": (samples[-1]["t"] - t0) / 60,
    "bot_waves": waves,
    "bots": bots,
    "rss_kb": rss,
    "rss_growth_after_1min_pct": 100.0 * (after_1min[-1] - after_1min[0]) / after_1min[0],
    "tick_s": {"p50_le": pct(0.5), "p99_le": pct(0.99), "p999_le": pct(0.999),
               "mean": last.get('crumple_tick_seconds_sum{phase="total"}', 0.0) / max(count, 1)},
    "ticks": count,
    "overruns": last.get("crumple_tick_overruns_total", 0.0),
    "sessions_accepted": accepted,
    "sessions_ended": accepted - clients,
    "sessions_closed_by_server": closed,
    "errors": errors,
}
json.dump(report, open(out, "w"), indent=1)
print(json.dumps({k: v for k, v in report.items() if k != "rss_kb"}, indent=1))
EOF
