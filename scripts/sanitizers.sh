#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UBSan and under ThreadSanitizer: the nightly
# sanitizer job. It builds the `asan-ubsan` and `tsan` presets (build/asan-ubsan, build/tsan),
# runs every test of each (`ctest --preset asan-ubsan|tsan`) and writes a summary with the wall
# time of each step to build/sanitizers.log.
#   bash scripts/sanitizers.sh              both presets
#   bash scripts/sanitizers.sh tsan         one of them (asan-ubsan | tsan)
# Environment: JOBS (build and test jobs, default nproc), CTEST_ARGS (e.g. "-L faults").
# Tests labelled wall-clock (ros_node_trajectory: a bag replayed in real time against the
# launched node and RViz, checked for what arrives when) are left out: a sanitizer's 3-10x
# slowdown on two cores breaks their timing, not the code (its ASan run left no report).
# Exit status: 0 when every test passed under every preset asked for, 1 otherwise.
# Fits CI's 90 minutes on a 2-core machine (see README "Sanitizers" for measured times); the
# per-commit CI (.ci/run) runs the release suite only.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${JOBS:-$(nproc)}
PRESETS=("$@")
[ ${#PRESETS[@]} -eq 0 ] && PRESETS=(asan-ubsan tsan)
for p in "${PRESETS[@]}"; do
  case $p in asan-ubsan | tsan) ;; *)
    echo "sanitizers.sh: unknown preset '$p' (asan-ubsan or tsan)" >&2
    exit 2
    ;;
  esac
done
bash scripts/install-deps.sh
mkdir -p build
LOG=build/sanitizers.log
: >"$LOG"
status=0
step() { # NAME COMMAND...: runs it, logs its wall time and result
  local name=$1 t0 rc=0
  shift
  t0=$(date +%s)
  "$@" || rc=$?
  echo "$name: rc=$rc, $(($(date +%s) - t0)) s" | tee -a "$LOG"
  return $rc
}
for p in "${PRESETS[@]}"; do
  step "$p configure" cmake --preset "$p" >/dev/null || { status=1; continue; }
  step "$p build" cmake --build --preset "$p" -j "$JOBS" || { status=1; continue; }
  # shellcheck disable=SC2086
  step "$p tests" ctest --preset "$p" -j "$JOBS" -LE wall-clock ${CTEST_ARGS:-} || status=1
done
echo "sanitizers.sh: $([ $status -eq 0 ] && echo 'all passed' || echo 'FAILURES') (log: $LOG)"
exit $status
