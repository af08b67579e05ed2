#!/bin/sh
# Reproduces a shipped model end to end: build, simulate + export data, train, evaluate on the
# held-out seed 11, export ONNX + manifest into models/, measure speed, write the model card.
#
#   tools/train/run.sh lidar [MINUTES]     # models/rangeds-os0-128/  (default 65 + 25 min)
#   tools/train/run.sh lidar512 [MINUTES]  # models/rangeds-os0-128x512/ (default 50 + 20 + 30 min)
#   tools/train/run.sh rgb [MINUTES]       # models/imageds-sim-224x128/      (default 50 min)
#   tools/train/run.sh det [MINUTES]       # models/tinydet-sim-224x128/      (default 40 min)
#   tools/train/run.sh det-thermal [MINUTES]  # models/tinydet-thermal-sim-192x160/ (default 40 min)
#   tools/train/run.sh rgb384 [MINUTES]    # models/imageds-sim-384x224/      (default 65 min)
#   tools/train/run.sh hdl64 [MINUTES]     # models/rangeds-hdl64-64x1024/    (default 55 min)
#   tools/train/run.sh data                # only the dataset export (tools/train/data/)
#
# Everything runs at nice 19 on one thread per process (CPU only). Run it in the background:
#   nohup tools/train/run.sh lidar > /tmp/train-lidar.log 2>&1 &
set -e
cd "$(dirname "$0")/../.."
KIND=${1:?usage: tools/train/run.sh lidar|lidar512|rgb|det|det-thermal|rgb384|hdl64|data [MINUTES]}
PY="nice -n 19 /usr/bin/python3"
DATA=tools/train/data
TRAIN_SEEDS="1 2 3 4 5 6 7 8 9 10 12 13 14 15 16 17 18 19 21 22 23 24 25 26"

if [ ! -x build/release/semfuse ]; then
  export CCACHE_BASEDIR="$(cd .. && pwd)"
  cmake --preset release -DCMAKE_CXX_COMPILER_LAUNCHER=ccache
  nice -n 10 cmake --build --preset release --target semfuse -j2
fi
[ -x build/time_stage ] || nice -n 10 tools/train/build_tools.sh

# Data: 24 randomised training seeds (10 s), validation seed 20 and test seed 11 (default config).
# (rgb384, hdl64 and det-thermal export their own data below.)
case "$KIND" in rgb384|hdl64|det-thermal) ;; *)
  missing=""
  for s in $TRAIN_SEEDS; do [ -f $DATA/lidar_seed$s.npz ] || missing="$missing $s"; done
  [ -z "$missing" ] || $PY tools/train/export.py sim --seeds $missing --seconds 10 --randomise --threads 2
  [ -f $DATA/lidar_seed20.npz ] || $PY tools/train/export.py sim --seeds 20 --seconds 10 --threads 2
  [ -f $DATA/lidar_seed11.npz ] || $PY tools/train/export.py sim --seeds 11 --seconds 20 --threads 2 \
    --keep-points --frame-stride 3
  ;;
esac

SEQ11=/tmp/semfuse-seed11-3s
seq11() {
  [ -f $SEQ11/sequence.yaml ] || nice -n 19 build/release/semfuse sim --seed 11 --seconds 3 --out $SEQ11 --no-progress
}

case "$KIND" in
  data) ;;
  rgb384)
    # The RGB segmenter at 384x224 (1.7x the linear resolution of imageds-sim-224x128), trained
    # on 224x128 crops at the network scale of frames exported at 424x240 (tools/train/data424).
    MIN=${2:-65}
    D=tools/train/data424
    E="--cams-only --rgb-size 424 240 --data $D --tmp /tmp/seq424 --threads 2"
    missing=""
    for s in $TRAIN_SEEDS; do [ -f $D/cams_seed$s.npz ] || missing="$missing $s"; done
    [ -z "$missing" ] || $PY tools/train/export.py sim --seeds $missing --seconds 10 --randomise $E
    [ -f $D/cams_seed20.npz ] || $PY tools/train/export.py sim --seeds 20 --seconds 10 $E
    [ -f $D/cams_seed11.npz ] || $PY tools/train/export.py sim --seeds 11 --seconds 20 --frame-stride 3 $E
    CMD="nice -n 19 /usr/bin/python3 tools/train/train_rgb.py --data $D --out tools/train/runs/rgb384 --minutes $MIN --input 384 224 --crop 224 128 --rare-zoom 0.4"
    $PY tools/train/train_rgb.py --data $D --out tools/train/runs/rgb384 --minutes "$MIN" \
      --input 384 224 --crop 224 128 --rare-zoom 0.4
    seq11
    $PY tools/train/evaluate_rgb.py --ckpt tools/train/runs/rgb384/last.pt --data $D \
      --name imageds-sim-384x224 --models models --cpp-seq $SEQ11 --cpp-frames 10
    $PY tools/train/make_card.py rgb --run tools/train/runs/rgb384 --name imageds-sim-384x224 --command "$CMD"
    ;;
  hdl64)
    # KITTI's sensor: the same network for the simulated HDL-64E at a car's roof height
    # (export.py kitti_like_config), 64x1024, then the sim-to-real check on real KITTI scans.
    MIN=${2:-55}
    D=tools/train/data_hdl64
    E="--randomise --kitti-like --lidar-only --threads 2 --data $D --tmp /tmp/seqhdl"
    [ -f $D/lidar_seed20.npz ] || $PY tools/train/export.py sim --seeds 20 --seconds 10 $E
    [ -f $D/lidar_seed11.npz ] || $PY tools/train/export.py sim --seeds 11 --seconds 10 $E --keep-points --scan-stride 2
    missing=""
    for s in $TRAIN_SEEDS; do [ -f $D/lidar_seed$s.npz ] || missing="$missing $s"; done
    [ -z "$missing" ] || $PY tools/train/export.py sim --seeds $missing --seconds 10 $E
    ARCH='{"n3": 3, "n4": 3}'
    R=tools/train/runs/hdl64
    CMD="nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --data $D --out $R --minutes $MIN --arch '$ARCH' --crop-width 256 --rare-crop 0.3 --no-intensity --row-jitter 0.03 --row-noise-deg 0.1"
    $PY tools/train/train_lidar.py --data $D --out $R --minutes "$MIN" --arch "$ARCH" --crop-width 256 --rare-crop 0.3 \
      --no-intensity --row-jitter 0.03 --row-noise-deg 0.1
    $PY tools/train/evaluate_lidar.py --ckpt $R/last.pt --data $D --lidar velodyne-hdl64 \
      --name rangeds-hdl64-64x1024 --models models --cpp-check 20 --knn-window 3 --knn-k 3
    $PY tools/train/evaluate_kitti.py --manifest models/rangeds-hdl64-64x1024/rangeds-hdl64-64x1024.yaml \
      --out $R/eval_kitti.json
    $PY tools/train/make_card.py lidar --run $R --name rangeds-hdl64-64x1024 --command "$CMD"
    ;;
  lidar)
    MIN=${2:-65}
    ARCH='{"n3": 3, "n4": 3}'
    CMD1="nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --out tools/train/runs/lidar --minutes $MIN --arch '$ARCH'"
    CMD2="nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --init tools/train/runs/lidar/last.pt --out tools/train/runs/lidar_ft --minutes 25 --lr 1e-3 --warmup 20 --rare-crop 0.6 --eval-every-min 8 --arch '$ARCH'"
    # phase 1: from scratch; phase 2: lower lr, crops centred on rare classes (kept because the
    # validation seed improved: 55.6 -> 59.5 pixel mIoU in the shipped run)
    $PY tools/train/train_lidar.py --out tools/train/runs/lidar --minutes "$MIN" --arch "$ARCH"
    $PY tools/train/train_lidar.py --init tools/train/runs/lidar/last.pt --out tools/train/runs/lidar_ft \
      --minutes 25 --lr 1e-3 --warmup 20 --rare-crop 0.6 --eval-every-min 8 --arch "$ARCH"
    $PY tools/train/evaluate_lidar.py --ckpt tools/train/runs/lidar_ft/last.pt --name rangeds-os0-128 \
      --models models --scan-stride 2 --cpp-check 20
    $PY tools/train/make_card.py lidar --run tools/train/runs/lidar_ft --phases tools/train/runs/lidar \
      --name rangeds-os0-128 --command "$CMD1
$CMD2"
    ;;
  lidar512)
    # The same network on range images of half the columns (128x512: the closest of each pair
    # of OS0-128 columns keeps the pixel), kNN of 3 over 3x3: the whole stage in <= 20 ms on one core.
    MIN=${2:-50}
    ARCH='{"n3": 3, "n4": 3}'
    OPT="--width-stride 2 --crop-width 128"
    R=tools/train/runs
    CMD1="nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --out $R/lidar512 --minutes $MIN --arch '$ARCH' $OPT"
    CMD2="nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --init $R/lidar512/last.pt --out $R/lidar512_ft --minutes 20 --lr 1e-3 --warmup 20 --rare-crop 0.6 --eval-every-min 8 --arch '$ARCH' $OPT"
    CMD3="nice -n 19 /usr/bin/python3 tools/train/train_lidar.py --init $R/lidar512_ft/last.pt --out $R/lidar512_ft2 --minutes 30 --lr 5e-4 --warmup 20 --rare-crop 0.6 --eval-every-min 10 --arch '$ARCH' $OPT"
    # The three phases run exactly as the card records them (the third, slower one 2026-12-24:
    # map +1.7 on the validation seeds, model card).
    eval "$CMD1"
    eval "$CMD2"
    eval "$CMD3"
    $PY tools/train/evaluate_lidar.py --ckpt $R/lidar512_ft2/last.pt --name rangeds-os0-128x512 \
      --models models --scan-stride 2 --cpp-check 20 --knn-window 3 --knn-k 3
    $PY tools/train/make_card.py lidar --run $R/lidar512_ft2 --phases $R/lidar512,$R/lidar512_ft \
      --name rangeds-os0-128x512 --command "$CMD1
$CMD2
$CMD3"
    ;;
  rgb)
    MIN=${2:-50}
    CMD="nice -n 19 /usr/bin/python3 tools/train/train_rgb.py --out tools/train/runs/rgb --minutes $MIN"
    $PY tools/train/train_rgb.py --out tools/train/runs/rgb --minutes "$MIN"
    SEQ=/tmp/semfuse-seed11-3s
    [ -f $SEQ/sequence.yaml ] || nice -n 19 build/release/semfuse sim --seed 11 --seconds 3 --out $SEQ --no-progress
    $PY tools/train/evaluate_rgb.py --ckpt tools/train/runs/rgb/last.pt --name imageds-sim-224x128 \
      --models models --cpp-seq $SEQ --cpp-frames 10
    $PY tools/train/make_card.py rgb --run tools/train/runs/rgb --name imageds-sim-224x128 --command "$CMD"
    ;;
  det)
    MIN=${2:-40}
    CMD="nice -n 19 /usr/bin/python3 tools/train/train_det.py --out tools/train/runs/det --minutes $MIN"
    $PY tools/train/train_det.py --out tools/train/runs/det --minutes "$MIN"
    SEQ=/tmp/semfuse-seed11-3s
    [ -f $SEQ/sequence.yaml ] || nice -n 19 build/release/semfuse sim --seed 11 --seconds 3 --out $SEQ --no-progress
    $PY tools/train/evaluate_det.py --ckpt tools/train/runs/det/last.pt --name tinydet-sim-224x128 \
      --models models --cpp-seq $SEQ --cpp-frames 10
    $PY tools/train/make_card.py det --run tools/train/runs/det --name tinydet-sim-224x128 --command "$CMD"
    ;;
  det-thermal)
    # The detector for the thermal camera: its own frames (640x512 area-downscaled to the
    # 192x160 network input, the camera's aspect), the thermal camera at 5 Hz with randomised
    # noise and gain control (export.py thermal_config), the RGB cameras at a token rate.
    MIN=${2:-40}
    D=tools/train/data_thermal
    E="--cams-only --thermal-size 192 160 --data $D --tmp /tmp/seqth --threads 2"
    [ -f $D/cams_seed20.npz ] || $PY tools/train/export.py sim --seeds 20 --seconds 10 $E
    [ -f $D/cams_seed11.npz ] || $PY tools/train/export.py sim --seeds 11 --seconds 20 --frame-stride 2 $E
    missing=""
    for s in $TRAIN_SEEDS; do [ -f $D/cams_seed$s.npz ] || missing="$missing $s"; done
    [ -z "$missing" ] || $PY tools/train/export.py sim --seeds $missing --seconds 10 --randomise --thermal-rate 5 $E
    R=tools/train/runs/det_thermal
    CMD="nice -n 19 /usr/bin/python3 tools/train/train_det.py --data $D --cameras thermal --input 192 160 --out $R --minutes $MIN"
    eval "$CMD"
    seq11
    $PY tools/train/evaluate_det.py --ckpt $R/last.pt --data $D --name tinydet-thermal-sim-192x160 \
      --models models --cpp-seq $SEQ11 --cpp-frames 10
    $PY tools/train/make_card.py det --run $R --name tinydet-thermal-sim-192x160 --command "$CMD"
    ;;
  *) echo "unknown kind $KIND (lidar | lidar512 | rgb | det | det-thermal | rgb384 | hdl64 | data)" >&2; exit 2 ;;
esac
