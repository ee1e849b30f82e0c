#!/usr/bin/env bash
# Runs every test of the workspace (unit, property, integration and SITL tests) after making sure the
# set-up is in place, then the unit tests of the published RustDDS and mcap with our patches. Extra
# arguments go to `cargo test` (e.g. `-p isac`) and leave those out.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
# Release mode: the SITL and training tests run real fleets and real libtorch steps.
if [ ! -e target/release/.aeris-tests-built ]; then
    echo "[test] first release build of every crate and test target: about 14 minutes on a 2-core" \
        "machine, and the SITL tests then build the binaries once more with the workspace's features" \
        "(about 4 minutes); cargo's progress follows, then the tests" >&2
fi
status=0
cargo test --workspace --release --locked "$@" || status=$?
touch target/release/.aeris-tests-built
# The unit tests the published RustDDS and mcap packages ship, on their code with our patch series (each
# crate's PATCHED.md); with arguments (a selection of the workspace's tests) they are left out.
if [ "$#" -eq 0 ]; then
    for crate in rustdds mcap; do
        nodes/third_party/check-patches.sh "$crate" --unit-tests || status=$?
    done
fi
exit "$status"
