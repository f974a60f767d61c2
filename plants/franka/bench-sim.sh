#!/usr/bin/env bash
# franka-plant's FCI loop figures against franka-sim, servod servoing:
#   plants/franka/bench-sim.sh [SECONDS] [rt]
# Runs franka-sim (both enforcement flags), franka-plant, the virtual camera
# and servod (classic IBVS) on a private namespace for SECONDS (default 20),
# with `rt`: franka-plant and servod at SCHED_FIFO 80 with locked memory.
# Prints franka-plant's --stats-out report (missed cycles, the robot's
# control_command_success_rate, work and sample → command latency, ns) and
# franka-sim's abort lines (none expected). Needs target/franka-venv and
# builds of franka-plant, servod-virtual-camera and servod (BIN=target/debug
# for the dev profile; default target/release).
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-20}
rt=()
[[ "${2:-}" == rt ]] && rt=(--rt-priority 80 --lock-memory)
bin=${BIN:-target/release}
dir=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
ns="fbench-$$"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
# The Panda MJCF with heavier rotor armature: franka-sim's velocity servo is
# unstable on the light one (see tests/src/franka.rs, sim_mjcf).
m=$PWD/plants/mujoco/panda
sed -e 's/armature="0.1"/armature="0.4"/g; s/armature="0.05"/armature="0.2"/g' \
    -e "s|file=\"meshes/|file=\"$m/meshes/|g" "$m/panda.xml" >"$dir/panda.xml"
FR3_MJCF="$dir/panda.xml" target/franka-venv/bin/run-franka-sim-server \
    --no-gripper --enforce-comm-constraints --enforce-motion-limits --port "$port" >"$dir/sim.log" 2>&1 &
pids+=($!)
until grep -aq "ready for new client" "$dir/sim.log"; do sleep 0.2; done
"$bin/franka-plant" --host "127.0.0.1:$port" --namespace "$ns" --realtime ignore \
    --urdf-out "$dir/fr3.urdf" --enable --duration-s "$secs" --stats-out "$dir/plant.json" \
    "${rt[@]}" 2>"$dir/plant.log" &
plant=$!
until [[ -f "$dir/fr3.urdf" ]]; do sleep 0.05; done
robot=(--robot "urdf:$dir/fr3.urdf" --base link0 --tip link8)
"$bin/servod-virtual-camera" --namespace "$ns" "${robot[@]}" \
    --config plants/franka/camera-fr3.toml 2>"$dir/camera.log" &
pids+=($!)
"$bin/servod" --namespace "$ns" "${robot[@]}" --config plants/franka/servod-fr3.toml \
    --scheme classic "${rt[@]}" 2>"$dir/servod.log" &
pids+=($!)
wait "$plant"
cat "$dir/plant.json"; echo
echo "franka-sim aborts:"
grep -aE "motion limit violated|consecutive lost command cycles|aborting the motion" "$dir/sim.log" || echo "(none)"
grep -a "State Update Stats" "$dir/sim.log" | tail -3
echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"
