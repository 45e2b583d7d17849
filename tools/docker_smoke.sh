#!/usr/bin/env bash
# Build the image and try it: check-config, then a short closed loop against the SITL plant on the host.
# Uses docker or podman, whichever is installed; without either it says so and exits 0 (CI-optional).
set -euo pipefail
cd "$(dirname "$0")/.."
ENGINE="${ENGINE:-$(command -v docker || command -v podman || true)}"
if [ -z "$ENGINE" ] || ! "$ENGINE" info > /dev/null 2>&1; then
    echo "docker-smoke: no working container engine (docker or podman${ENGINE:+: $ENGINE info fails}): skipped"
    exit 0
fi
IMAGE="${IMAGE:-usv-colav:smoke}"
PY="${PY:-.venv/bin/python}"
"$ENGINE" build -t "$IMAGE" .
"$ENGINE" image inspect "$IMAGE" --format 'docker-smoke: image size {{.Size}} bytes'
"$ENGINE" run --rm "$IMAGE" check-config /config/usv-colav.toml > /dev/null
echo "docker-smoke: check-config OK"
PORT="$("$PY" -c 'from protocols.netutil import free_port; print(free_port())')"
RUN_DIR="$(mktemp -d)"
"$PY" -m sim --scenario head_on --speedup 10 --mavlink "tcpin:127.0.0.1:$PORT" --wait-for-client 120 \
    --summary "$RUN_DIR/plant.json" > "$RUN_DIR/plant.log" 2>&1 &
PLANT=$!
trap 'kill "$PLANT" 2>/dev/null || true' EXIT
"$ENGINE" run --rm --network host -e "USV_COLAV__MAVLINK__URL=tcp:127.0.0.1:$PORT" \
    -e USV_COLAV__ZENOH__ENABLED=false -e USV_COLAV__AIS__NMEA_UDP= --stop-timeout 15 \
    "$IMAGE" > "$RUN_DIR/service.log" 2>&1 &
SERVICE=$!
wait "$PLANT"
"$ENGINE" ps -q --filter "ancestor=$IMAGE" | xargs -r "$ENGINE" stop -t 15 > /dev/null
wait "$SERVICE" || true
grep -o 'event=warm_up seconds=[0-9.]*' "$RUN_DIR/service.log" | sed 's/^/docker-smoke: /'
grep -q 'event=started' "$RUN_DIR/service.log"
"$PY" - "$RUN_DIR/plant.json" <<'PYEOF'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"docker-smoke: plant ran {s['runner']['sim_s']} s, collisions {s['collisions']}, final mode {s.get('final_mode')}")
sys.exit(0 if s["collisions"] == 0 else 1)
PYEOF
echo "docker-smoke: OK ($RUN_DIR)"
