#!/usr/bin/env bash
# LESS-Map Fleet demo (for now: the simulator). Builds everything, simulates a 120 m drive
# through a procedural parking lot and writes a data set plus a contact sheet of one frame.
#   deploy/demo.sh            outputs in out/
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
"$root/deploy/build.sh"
build="${LESSMAP_BUILD_DIR:-$root/build}"
mkdir -p out
"$build/bin/lessmap-sim" --out out/demo_dataset --length 120 \
  --contact-sheet out/demo_contact_sheet.png
echo
echo "demo outputs:"
echo "  data set:      $root/out/demo_dataset  (calib/, cam0..cam3/, imu.csv, wheel.csv, groundtruth.tum, world.geojson, meta.yaml)"
echo "  contact sheet: $root/out/demo_contact_sheet.png"
