#!/usr/bin/env bash
# The whole test suite: set-up on first use (scripts/setup.sh), then pytest over tests/.
# Every ROS process the tests start is confined to loopback with a per-run domain id; the
# harness (tests/conftest.py) sets that for its children, and this script sets it too.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${MNTF_TEST_DOMAIN_ID:-$(( (RANDOM % 101) + 1 ))}"
unset ROS_LOCALHOST_ONLY
set +u
# shellcheck disable=SC1091
source "$ROOT/ros2_ws/install/setup.bash"
set -u
cd "$ROOT"
exec python -m pytest tests "$@"
