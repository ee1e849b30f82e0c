#!/usr/bin/env bash
# The Transformer step in PyTorch eager beside tch: installs the full PyPI torch==2.13.0 (about 4.7 GB,
# with its CUDA dependencies; the slim set-up cannot `import torch`) into .venv-torch-full, then runs
# tests/python/bench_transformer.py and the tch bench with the same thread count.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
threads=${1:-2}
venv="$root/.venv-torch-full"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import torch" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/python" -m pip install -q --disable-pip-version-check torch==2.13.0
fi
echo "PyTorch eager ($threads threads):"
"$venv/bin/python" "$root/tests/python/bench_transformer.py" "$threads"
echo "tch ($threads threads):"
(cd "$root" && cargo bench -q -p aeris-learn --bench steps -- --threads "$threads" | grep -E "network|transformer")
