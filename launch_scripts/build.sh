#!/usr/bin/env bash
# Builds the workspace's binaries in release mode (demo.sh and fleet.sh call it). The first build on a
# machine says what it builds and how long it takes, and shows cargo's progress; later builds, which have
# little or nothing to do, stay quiet. Extra arguments go to `cargo build`.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
stamp="$root/target/release/.aeris-built"
if [ -e "$stamp" ]; then
    exec cargo build --release --locked -q --bins "$@"
fi
echo "[build] first release build of the AERIS-rs binaries (world, actor, recorder, trainer, tools) and the" \
    "crates they use, libtorch bindings and DDS included: about 10 minutes on a 2-core machine;" \
    "cargo's progress follows" >&2
start=$SECONDS
cargo build --release --locked --bins "$@"
# Only a build of every binary counts as the first build done.
(($#)) || touch "$stamp"
echo "[build] done in $((SECONDS - start)) s; later builds are incremental and quiet" >&2
