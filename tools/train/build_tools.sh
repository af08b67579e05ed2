#!/bin/sh
# Builds the small C++ helpers of tools/train into build/ (needs OpenCV 4.6; time_stage also the
# release build of semfuse: cmake --preset release && cmake --build --preset release --target semfuse).
set -e
cd "$(dirname "$0")/../.."
mkdir -p build
CV="$(pkg-config --cflags --libs opencv4)"
g++ -O2 -std=c++17 tools/train/time_onnx.cpp -o build/time_onnx $CV
g++ -O2 -std=c++17 tools/train/img_pack.cpp -o build/img_pack $CV
B=build/release/src/semfuse
if [ -f $B/perception/libsemfuse_perception.a ]; then
  g++ -O2 -std=c++20 -Iinclude -I/usr/include/eigen3 tools/train/time_stage.cpp -o build/time_stage -Wno-deprecated-enum-enum-conversion \
    $B/config/libsemfuse_config.a $B/io/libsemfuse_io.a $B/perception/libsemfuse_perception.a $B/core/libsemfuse_core.a \
    $CV -lfmt -lspdlog -lyaml-cpp -ltbb -lpthread
fi
echo "built build/time_onnx build/img_pack $( [ -f build/time_stage ] && echo build/time_stage)"
