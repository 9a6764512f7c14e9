#!/usr/bin/env bash
# deploy/fleet.sh BIN WORK [lessmap-fleet flags]: the fleet on a fresh server and SQLite
# database in WORK (deleted first): three vehicles, ROUNDS rounds (default 5), the server
# stopped and restarted in round 2, the lot repainted (moved markings) from round 3. Writes
# WORK/report.txt, WORK/fleet_map.png (+ _r<k> per round), WORK/map.db and the vehicles' work
# in WORK/fleet. deploy/demo.sh runs it with ROUNDS=4; the fleet figures in
# tests/bench/RESULTS.md come from
#   LESSMAP_FLEET_STALE=1 deploy/fleet.sh build/bin /tmp/fleet3 --seed 3 --deterministic
# (LESSMAP_FLEET_STALE=1 also prints each map line left on removed paint).
set -euo pipefail
if [ $# -lt 2 ]; then echo "usage: $0 BIN WORK [lessmap-fleet flags]" >&2; exit 2; fi
bin=$1 work=$2; shift 2
if [ ! -x "$bin/lessmap-fleet" ]; then echo "$0: no lessmap-fleet in $bin" >&2; exit 2; fi
# WORK is deleted first: only an empty directory or an earlier run's (it has map.db).
if [ -d "$work" ] && [ -n "$(ls -A "$work")" ] && [ ! -f "$work/map.db" ]; then
  echo "$0: $work is not empty and holds no earlier fleet run (map.db); not deleting it" >&2; exit 2
fi
rm -rf "$work"; mkdir -p "$work"
db="$work/map.db"
port=$((40000 + RANDOM % 20000)); addr="127.0.0.1:$port"
op_token="$("$bin/lessmap-server" --db "$db" --create-token operator 2>/dev/null)"
vehicles=()
for v in car-0 car-1 car-2; do
  vehicles+=(--vehicle "$v=$("$bin/lessmap-server" --db "$db" --create-token vehicle --vehicle-id "$v" 2>/dev/null)")
done
start_server="'$bin/lessmap-server' --listen $addr --db '$db' >>'$work/server.log' 2>&1 & echo \$! >'$work/server.pid'"
stop_server="kill \$(cat '$work/server.pid') 2>/dev/null; sleep 0.3"
eval "$start_server"
trap 'kill $(cat "$work/server.pid") 2>/dev/null || true' EXIT
for _ in $(seq 50); do (echo >"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break; sleep 0.1; done
"$bin/lessmap-fleet" --server "$addr" --operator-token "$op_token" "${vehicles[@]}" \
  --rounds "${ROUNDS:-5}" --repaint-round 3 --repaint-variant moved --laps 0.6 \
  --outage-round 2 --outage-stop "$stop_server" --outage-start "$start_server" \
  --work-dir "$work/fleet" --png "$work/fleet_map.png" "$@" | tee "$work/report.txt"
"$bin/lessmap-admin" --server "$addr" --token "$op_token" stats lot || true
(umask 077; echo "$op_token" > "$work/op_token")  # for lessmap-admin on map.db afterwards
