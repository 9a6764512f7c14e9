#!/usr/bin/env bash
# LESS-Map Fleet demo. Builds everything, simulates a 150 m drive through a procedural parking
# lot (four fisheye cameras, IMU, wheels), writes a contact sheet of one frame, then builds the
# lot's map from the vehicle's own sensors and scores it against the simulator's ground truth.
# Then the fleet (deploy/fleet.sh): lessmap-server on an embedded SQLite database in
# out/fleet, three simulated vehicles (SDK sessions from rendered pixels): one maps the empty
# lot, the others localize under other lighting with map update on, one drives into an aisle
# nobody mapped, the server is stopped and restarted mid-round, the lot is repainted in part;
# table, figures, map PNG.
#   deploy/demo.sh            outputs in out/ (LESSMAP_DEMO_FLEET=0 skips the fleet)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
"$root/deploy/build.sh"
bin="${LESSMAP_BUILD_DIR:-$root/build}/bin"
mkdir -p out
echo "== 1/4 simulate a data set"
"$bin/lessmap-sim" --out out/demo_dataset --length 150 --contact-sheet out/demo_contact_sheet.png
echo "== 2/4 build the map (front end, odometry, keyframes, loop closure, pose graph, tiles)"
"$bin/lessmap" map out/demo_dataset --out out/demo_map
echo "== 3/4 evaluate against ground truth"
"$bin/lessmap" eval traj --est out/demo_map/trajectory.tum --gt out/demo_dataset/groundtruth.tum
"$bin/lessmap" eval map --map out/demo_map/map.lmap --world out/demo_dataset/world.geojson \
  --traj out/demo_map/trajectory.tum --gt out/demo_dataset/groundtruth.tum --calib out/demo_dataset/calib

fleet_ok=0
if [ "${LESSMAP_DEMO_FLEET:-1}" != 0 ]; then
  echo "== 4/4 fleet: map server + 3 simulated vehicles (first visit, localization, unmapped aisle, outage, repaint)"
  rm -rf out/fleet
  if ROUNDS=4 "$root/deploy/fleet.sh" "$bin" out/fleet --deterministic; then
    fleet_ok=1
  fi
fi

echo
echo "demo outputs:"
echo "  data set:      $root/out/demo_dataset  (calib/, cam0..cam3/, imu.csv, wheel.csv, groundtruth.tum, world.geojson, meta.yaml)"
echo "  contact sheet: $root/out/demo_contact_sheet.png"
echo "  map:           $root/out/demo_map  (map.lmap, map.geojson, map.png, trajectory.tum)"
if [ "$fleet_ok" = 1 ]; then
  echo "  fleet:         $root/out/fleet/report.txt (table and figures), out/fleet/fleet_map.png (+ _r<k> per round), out/fleet/map.db"
fi
