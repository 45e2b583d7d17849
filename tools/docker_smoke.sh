#!/usr/bin/env bash
# Build the image and try it: check-config, then a short closed loop against the SITL plant on the host.
# Uses the first of docker and podman that answers `info` (a docker CLI without a daemon falls through
# to podman); without a working engine it says so and exits 0 (CI-optional).
#   ENGINE=podman                         force one engine
#   BUILD_ARGS="--build-arg PYTHON_IMAGE=localhost/my-base:tag --pull=never"   extra `build` options
#                                         (a base from a local registry, a proxy's CA mounted with -v ...)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${ENGINE:-}" ]; then
    for candidate in docker podman; do
        if command -v "$candidate" > /dev/null 2>&1 && "$candidate" info > /dev/null 2>&1; then
            ENGINE="$candidate"
            break
        fi
        command -v "$candidate" > /dev/null 2>&1 && echo "docker-smoke: $candidate is installed but '$candidate info' fails"
    done
fi
if [ -z "${ENGINE:-}" ] || ! "$ENGINE" info > /dev/null 2>&1; then
    echo "docker-smoke: no working container engine (docker or podman): skipped"
    exit 0
fi
echo "docker-smoke: engine $ENGINE"
IMAGE="${IMAGE:-usv-colav:smoke}"
PY="${PY:-.venv/bin/python}"
# shellcheck disable=SC2086  # BUILD_ARGS is a list of options
"$ENGINE" build ${BUILD_ARGS:-} -t "$IMAGE" .
"$ENGINE" image inspect "$IMAGE" --format '{{.Size}}' \
    | awk '{printf "docker-smoke: image size %d bytes (%.0f MB)\n", $1, $1 / 1e6}'
"$ENGINE" run --rm "$IMAGE" check-config /config/usv-colav.toml > /dev/null
echo "docker-smoke: check-config OK"
PORT="$("$PY" -c 'from protocols.netutil import free_port; print(free_port())')"
RUN_DIR="$(mktemp -d)"
"$PY" -m sim --scenario head_on --speedup 10 --mavlink "tcpin:127.0.0.1:$PORT" --wait-for-client 120 \
    --summary "$RUN_DIR/plant.json" > "$RUN_DIR/plant.log" 2>&1 &
PLANT=$!
# the service's container by name: podman names a local image localhost/NAME, so an ancestor filter
# on NAME finds nothing there and the container would outlive the script
NAME="usv-colav-smoke-$$"
trap 'kill "$PLANT" 2>/dev/null || true; "$ENGINE" rm -f "$NAME" > /dev/null 2>&1 || true' EXIT
"$ENGINE" run --rm --name "$NAME" --network host -e "USV_COLAV__MAVLINK__URL=tcp:127.0.0.1:$PORT" \
    -e USV_COLAV__ZENOH__ENABLED=false -e USV_COLAV__AIS__NMEA_UDP= --stop-timeout 15 \
    "$IMAGE" > "$RUN_DIR/service.log" 2>&1 &
SERVICE=$!
wait "$PLANT"
"$ENGINE" stop -t 15 "$NAME" > /dev/null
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
