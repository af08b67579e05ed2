#!/usr/bin/env bash
# Plants forbidden includes in a copy of the module folders; check-layering.py must name each.
set -uo pipefail
SRC=$1
WORK=$2
rm -rf "$WORK" && mkdir -p "$WORK"
cp -r "$SRC/include" "$SRC/src" "$SRC/scripts" "$SRC/web" "$WORK/"
echo '#include "semfuse/map/semantic_map.hpp"' >>"$WORK/src/semfuse/io/ply.cpp"
echo '#include "semfuse/sim/simulator.hpp"' >>"$WORK/src/semfuse/eval/confusion.cpp"
echo '#include "semfuse/perception/detector.hpp"' >>"$WORK/include/semfuse/fusion/cloud_fusion.hpp"
echo '#include "semfuse/viewer/viewer_sink.hpp"' >>"$WORK/src/semfuse/pipeline/sinks.cpp"
echo '#include "semfuse/map/semantic_map.hpp"' >>"$WORK/web/server/viewer_server.cpp"
out=$(/usr/bin/python3 "$WORK/scripts/check-layering.py" --root "$WORK" 2>&1)
code=$?
[ "$code" -eq 1 ] || { echo "expected exit 1, got $code: $out"; exit 1; }
for f in src/semfuse/io/ply.cpp src/semfuse/eval/confusion.cpp include/semfuse/fusion/cloud_fusion.hpp \
         src/semfuse/pipeline/sinks.cpp web/server/viewer_server.cpp; do
  grep -q "$f" <<<"$out" || { echo "violation in $f not reported: $out"; exit 1; }
done
echo "ok: $(grep -c '^layering: .*:' <<<"$out") violations reported"
