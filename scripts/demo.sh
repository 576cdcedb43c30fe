#!/usr/bin/env bash
# The main job: set-up on first use (scripts/setup.sh), then `mntf demo` with any options
# (`scripts/demo.sh --help` lists them). mntf confines DDS to loopback itself.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/ros2_ws/install/setup.bash"
set -u
exec mntf demo "$@"
