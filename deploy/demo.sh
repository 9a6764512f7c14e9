#!/usr/bin/env bash
# LESS-Map Fleet demo. Builds everything, simulates a 150 m drive through a procedural parking
# lot (four fisheye cameras, IMU, wheels), writes a contact sheet of one frame, then builds the
# lot's map from the vehicle's own sensors and scores it against the simulator's ground truth.
#   deploy/demo.sh            outputs in out/
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
"$root/deploy/build.sh"
bin="${LESSMAP_BUILD_DIR:-$root/build}/bin"
mkdir -p out
echo "== 1/3 simulate a data set"
"$bin/lessmap-sim" --out out/demo_dataset --length 150 --contact-sheet out/demo_contact_sheet.png
echo "== 2/3 build the map (front end, odometry, keyframes, loop closure, pose graph, tiles)"
"$bin/lessmap" map out/demo_dataset --out out/demo_map
echo "== 3/3 evaluate against ground truth"
"$bin/lessmap" eval traj --est out/demo_map/trajectory.tum --gt out/demo_dataset/groundtruth.tum
"$bin/lessmap" eval map --map out/demo_map/map.lmap --world out/demo_dataset/world.geojson \
  --traj out/demo_map/trajectory.tum --gt out/demo_dataset/groundtruth.tum
echo
echo "demo outputs:"
echo "  data set:      $root/out/demo_dataset  (calib/, cam0..cam3/, imu.csv, wheel.csv, groundtruth.tum, world.geojson, meta.yaml)"
echo "  contact sheet: $root/out/demo_contact_sheet.png"
echo "  map:           $root/out/demo_map  (map.lmap, map.geojson, map.png, trajectory.tum)"
