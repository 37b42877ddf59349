# Sourced by the ROS launch scripts: builds `dac` once, keeps DDS on loopback unless the caller
# opened it (ROS_AUTOMATIC_DISCOVERY_RANGE), and stops every node started with `start` on
# Ctrl-C or exit (SIGTERM: each node checkpoints and leaves the graph cleanly).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash launch_scripts/setup.sh >&2
cargo build --locked --release --bin dac >&2
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
dac="$root/target/release/dac"
pids=()
start() {
  "$dac" "$@" &
  pids+=("$!")
}
stop_all() {
  trap - INT TERM EXIT
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  wait
}
trap stop_all INT TERM EXIT
