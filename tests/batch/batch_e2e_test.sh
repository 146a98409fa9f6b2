#!/usr/bin/env bash
# End to end: a sweep of 2 simulated flights x 2 parameter values (vio -> depth -> eval) run by a
# local pool, then the same sweep through a real one-node Slurm on localhost (munged, slurmctld,
# slurmd; tests/batch/slurm_localhost.sh) with the table checked equal to the local run's; a
# sweep with a corrupt log (reported failed with its error, the rest complete); a cancelled
# sweep (reported cancelled); a rerun that skips finished jobs.
#   tests/batch/batch_e2e_test.sh OMNI_BINARY
# Exit 77 (skipped) when Slurm cannot run here, unless OMNI_REQUIRE_SLURM=1 (CI), then 1.
set -euo pipefail
omni="$(realpath "${1:?omni binary}")"
work="$(mktemp -d /tmp/omni_batch_e2e.XXXXXX)"
cluster="$work/cluster"
cleanup() {
  [[ -d "$cluster" ]] && tests/batch/slurm_localhost.sh stop "$cluster" >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
metrics() { cut -d, -f1-9 "$1"; }  # results.csv without the error text and run time.

# Two short flights (8 s, 6 s moving) with their ground truth and scene cloud.
for n in c1 i1; do
  sc=circle; [[ $n == i1 ]] && sc=infinity
  "$omni" sim --scenario $sc --duration 8 --resolution 640x360 --out "$work/$n.mcap" --gt-tum "$work/$n.gt.tum" --gt-cloud "$work/$n.ply" >/dev/null
done
cat > "$work/sweep.yaml" <<EOF
name: e2e
logs:
  - log: "*1.mcap"
    ground_truth: "{dir}/{stem}.gt.tum"
    cloud_ground_truth: "{dir}/{stem}.ply"
steps: [vio, depth, eval]
depth: {every: 6}
eval: {rpe_delta_m: 0.5}
grid:
  vio.max_features: [60, 100]
slurm: {time: "00:20:00", mem: 2G, cpus_per_task: 1, max_concurrent: 2}
EOF

echo "== local pool"
"$omni" batch run "$work/sweep.yaml" --out "$work/local" --jobs 2
"$omni" batch collect "$work/local"
[[ $(grep -c ',ok,' "$work/local/results.csv") == 4 ]] || fail "local: not every job ok"
# Every job has its ATE, RPE and cloud metrics, and they are good.
awk -F, 'NR > 1 { if ($5 == "" || $6 == "" || $7 == "" || $8 == "") bad = 1; if ($5 > 0.05 || $8 > 0.1) bad = 1 } END { exit bad }' \
  "$work/local/results.csv" || fail "local: missing or poor metrics: $(cat "$work/local/results.csv")"
grep -q '<svg' "$work/local/report.html" || fail "report has no plot"
# A rerun skips the finished jobs.
"$omni" batch run "$work/sweep.yaml" --out "$work/local" --jobs 2 | grep -q '; 0 to run' || fail "rerun did not skip finished jobs"

# Slurm.
if ! out=$(tests/batch/slurm_localhost.sh start "$cluster" 2>&1); then
  echo "$out" >&2
  if [[ "${OMNI_REQUIRE_SLURM:-0}" == 1 ]]; then fail "Slurm is required here (OMNI_REQUIRE_SLURM=1) but did not start"; fi
  echo "SKIP: no Slurm here"
  exit 77
fi
eval "$out"  # export SLURM_CONF=...
echo "== slurm"
"$omni" batch run "$work/sweep.yaml" --out "$work/slurm" --slurm --wait
"$omni" batch collect "$work/slurm"
grep -q -- '--array=0,1,2,3%2' "$work/slurm/slurm/array_0.sh" || fail "array script: $(cat "$work/slurm/slurm/array_0.sh")"
diff <(metrics "$work/local/results.csv") <(metrics "$work/slurm/results.csv") || fail "Slurm table differs from the local one"
"$omni" batch status "$work/slurm" | grep -q '4 jobs: 4 ok' || fail "status after the Slurm run"

echo "== slurm: a corrupt log fails with its error, the others complete"
head -c 3000000 "$work/c1.mcap" > "$work/bad.mcap"
printf 'garbage' | dd of="$work/bad.mcap" bs=1 seek=100 conv=notrunc status=none
cp "$work/c1.gt.tum" "$work/bad.gt.tum"
cat > "$work/vio_sweep.yaml" <<EOF
name: e2e_vio
logs:
  - log: "*.mcap"
    ground_truth: "{dir}/{stem}.gt.tum"
steps: [vio, eval]
eval: {rpe_delta_m: 0.5}
slurm: {time: "00:10:00", mem: 1G}
EOF
if "$omni" batch run "$work/vio_sweep.yaml" --out "$work/bad" --slurm --wait; then fail "a sweep with a corrupt log succeeded"; fi
"$omni" batch collect "$work/bad" > "$work/bad.txt" || true
grep -q '| bad | (defaults) | failed: vio exited with 1' "$work/bad.txt" || fail "corrupt log not reported: $(cat "$work/bad.txt")"
grep -q 'bad.mcap' "$work/bad.txt" || fail "the error does not name the log: $(cat "$work/bad.txt")"
[[ $(grep -c ',ok,' "$work/bad/results.csv") == 2 ]] || fail "the other jobs did not complete: $(cat "$work/bad/results.csv")"

echo "== slurm: cancel"
"$omni" batch run "$work/vio_sweep.yaml" --out "$work/cancel" --slurm --max-concurrent 1
# Wait for the first task to start, then cancel the array (running and pending tasks).
for _ in $(seq 1 100); do
  "$omni" batch status "$work/cancel" | grep -q running && break
  sleep 0.2
done
"$omni" batch cancel "$work/cancel"
for _ in $(seq 1 100); do
  "$omni" batch status "$work/cancel" | grep -qE 'running|pending' || break
  sleep 0.2
done
"$omni" batch status "$work/cancel" | tee "$work/cancel.txt"
grep -q 'cancelled' "$work/cancel.txt" || fail "cancelled jobs not reported as cancelled"
if head -1 "$work/cancel.txt" | grep -qE '[0-9]+ ok|running|pending'; then fail "jobs still running or finished after cancel"; fi
# A rerun resumes the cancelled jobs.
"$omni" batch run "$work/vio_sweep.yaml" --out "$work/cancel" --slurm --wait --rerun-failed || true
[[ $(cat "$work"/cancel/jobs/*/result.json | grep -c "\"status\": \"ok\"") == 2 ]] || fail "cancelled jobs did not complete on rerun"
echo "PASS"
