#!/usr/bin/env bash
# Fuzzing the readers (fuzz/fuzz_<target>.cpp) with libFuzzer, ASan and UBSan (Debian's clang;
# libFuzzer is in libclang-rt-14-dev).
#   bash scripts/fuzz.sh                    lists the targets
#   bash scripts/fuzz.sh TARGET [SECONDS]   builds build/fuzz (preset fuzz) if needed and fuzzes
#                                           TARGET for SECONDS (default 60)
# The corpus grows in build/fuzz/corpus/TARGET: the committed seeds (fuzz/seeds, fuzz/regress)
# plus, at run time, files from configs/, models/ and ../shared/data (read, never copied into the
# tree). A crash lands in build/fuzz/artifacts/TARGET/; once fixed, commit it to
# fuzz/regress/TARGET/ so that `ctest -L fuzz-regress` replays it in every build.
# Environment: FUZZ_JOBS (build jobs, default 2), FUZZ_NICE (default 10).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
SHARED=$ROOT/../shared/data

targets() { for f in fuzz/fuzz_*.cpp; do basename "$f" .cpp | sed 's/^fuzz_//'; done; }

if [ $# -eq 0 ]; then
  echo "fuzz targets (bash scripts/fuzz.sh TARGET [SECONDS]):"
  targets | sed 's/^/  /'
  exit 0
fi
TARGET=$1
SECONDS_TO_RUN=${2:-60}
case " $(targets | tr '\n' ' ') " in *" $TARGET "*) ;; *) false ;; esac || {
  echo "fuzz.sh: unknown target '$TARGET' (run without arguments for the list)" >&2
  exit 2
}
command -v clang++ >/dev/null || {
  echo "fuzz.sh: clang++ not found (apt-get install clang libclang-rt-14-dev)" >&2
  exit 2
}

# Build (ccache when present; the fuzz preset compiles the libraries with coverage + sanitizers).
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$ROOT}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
[ -f build/fuzz/build.ninja ] || nice -n "${FUZZ_NICE:-10}" cmake --preset fuzz "${launcher[@]}" >/dev/null
nice -n "${FUZZ_NICE:-10}" cmake --build --preset fuzz --target "fuzz_$TARGET" -j "${FUZZ_JOBS:-2}"

# Corpus: committed seeds and crashers, then seeds found in the tree and in the shared data.
CORPUS=build/fuzz/corpus/$TARGET
ARTIFACTS=build/fuzz/artifacts/$TARGET
mkdir -p "$CORPUS" "$ARTIFACTS"
for d in "fuzz/seeds/$TARGET" "fuzz/regress/$TARGET"; do
  [ -d "$d" ] && cp -n "$d"/* "$CORPUS"/ 2>/dev/null || true
done
add() { [ -f "$1" ] && cp -n "$1" "$CORPUS/$(echo "$1" | tr '/' '_')" || true; }
add_head() { [ -f "$1" ] && head -c "$2" "$1" >"$CORPUS/head_$(basename "$1")" || true; }
case "$TARGET" in
  pipeline_config) for f in configs/*.yaml; do add "$f"; done ;;
  sim_config) for f in configs/sim/*.yaml; do add "$f"; done ;;
  taxonomy) for f in configs/taxonomy/*.yaml; do add "$f"; done ;;
  label_mapping) for f in configs/mappings/*.yaml; do add "$f"; done ;;
  model_manifest) for f in models/*.yaml; do add "$f"; done ;;
  skitti_mapping) for f in "$SHARED"/semantickitti_config/*/*.yaml; do add "$f"; done ;;
  kitti_calib) for f in "$SHARED"/kitti_object_samples/calib/*.txt; do add "$f"; done ;;
  kitti_label) for f in "$SHARED"/kitti_object_samples/label_2/*.txt; do add "$f"; done ;;
  kitti_bin) for f in "$SHARED"/kitti_object_samples/velodyne/*.bin; do add_head "$f" 1024; done ;;
  skitti_label)
    for f in "$SHARED"/mmdet3d_testdata_tiny/semantickitti/sequences/*/labels/*.label; do
      add_head "$f" 1024
    done
    ;;
esac

echo "fuzzing $TARGET for $SECONDS_TO_RUN s (corpus $CORPUS: $(ls "$CORPUS" | wc -l) files)"
status=0
nice -n "${FUZZ_NICE:-10}" "build/fuzz/fuzz_$TARGET" "$CORPUS" -max_total_time="$SECONDS_TO_RUN" \
  -print_final_stats=1 -artifact_prefix="$ARTIFACTS/" -timeout=10 -rss_limit_mb=2048 \
  >"build/fuzz/$TARGET.log" 2>&1 || status=$?
grep -E "(DONE|==ERROR|SUMMARY|Test unit written|uncaught|deadly)" "build/fuzz/$TARGET.log" | tail -8 || true
execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "build/fuzz/$TARGET.log" | tail -1)
echo "fuzz.sh: $TARGET: ${execs:-?} executions in $SECONDS_TO_RUN s, exit $status (log build/fuzz/$TARGET.log)"
exit "$status"
