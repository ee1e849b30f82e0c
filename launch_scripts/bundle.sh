#!/usr/bin/env bash
# Packs a relocatable actor deployment: the `actor` binary (and with --with world,recorder those nodes),
# stripped, with the shared libraries from the project's libtorch that they load, each binary's runpath set
# to $ORIGIN/../lib so the folder runs wherever it is unpacked, without LD_LIBRARY_PATH or a checkout; plus
# a checkpoint (default: the embedded STAR-CRDT one, with its sidecar), the shared params file and the
# world file. Prints the bundle's size.
#
#   bundle.sh --out DIR [--with world,recorder] [--checkpoint FILE.safetensors] [--tar] [--no-build]
#
# DIR/run-actor.sh [ACTOR FLAGS] --ros-args -r __ns:=/uav2 --params-file DIR/share/fleet.yaml
# flies the bundled checkpoint as UAV 2; --tar also writes DIR.tar.gz (unpacks to one folder named as DIR).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

out="" with="" tar=0 build=1
checkpoint="$root/launch_scripts/models/star_crdt_m3_cpu.safetensors"
usage() { sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-0}"; }
while (($#)); do
    case "$1" in
        --out) out=$2; shift 2 ;;
        --with) with=$2; shift 2 ;;
        --checkpoint) checkpoint=$2; shift 2 ;;
        --tar) tar=1; shift ;;
        --no-build) build=0; shift ;;
        -h|--help) usage 0 ;;
        *) echo "bundle.sh: unknown option $1" >&2; usage 2 ;;
    esac
done
[ -n "$out" ] || { echo "bundle.sh: --out DIR is required" >&2; usage 2; }
if [ -e "$out" ] && [ -n "$(ls -A "$out" 2>/dev/null)" ]; then
    echo "bundle.sh: $out exists and is not empty" >&2
    exit 2
fi
sidecar="${checkpoint%.safetensors}.json"
for f in "$checkpoint" "$sidecar"; do
    [ -f "$f" ] || { echo "bundle.sh: no checkpoint file $f" >&2; exit 2; }
done
patchelf="$root/.venv/bin/patchelf"
[ -x "$patchelf" ] || { echo "bundle.sh: $patchelf missing: run launch_scripts/setup.sh" >&2; exit 1; }

bins=(actor)
IFS=',' read -r -a extra <<<"$with"
for b in "${extra[@]}"; do
    case "$b" in
        world|recorder) bins+=("$b") ;;
        "") ;;
        *) echo "bundle.sh: --with takes world and recorder, not '$b'" >&2; exit 2 ;;
    esac
done
if ((build)); then
    packages=()
    for b in "${bins[@]}"; do packages+=(-p "aeris-$b"); done
    (cd "$root" && cargo build --release --locked -q "${packages[@]}")
fi

mkdir -p "$out/bin" "$out/lib" "$out/share"
venv=$(realpath "$root/.venv")
for b in "${bins[@]}"; do
    src="$root/target/release/$b"
    [ -x "$src" ] || { echo "bundle.sh: $src not built" >&2; exit 1; }
    strip -o "$out/bin/$b" "$src"
    "$patchelf" --set-rpath '$ORIGIN/../lib' "$out/bin/$b"
    # Every library the loader resolves into the project's Python environment (libtorch and what it
    # loads: libc10, libgomp, the CUDA runtime stubs libtorch_cpu links); system libraries stay system.
    ldd "$src" | awk '$2 == "=>" && $3 ~ /^\// {print $3}' | while read -r lib; do
        real=$(realpath "$lib")
        case "$real" in
            "$venv"/*) [ -e "$out/lib/$(basename "$lib")" ] || cp "$real" "$out/lib/$(basename "$lib")" ;;
        esac
    done
done
model=$(basename "$checkpoint")
cp "$checkpoint" "$out/share/$model"
cp "$sidecar" "$out/share/$(basename "$sidecar")"
cp "$root/launch_scripts/config/fleet.yaml" "$out/share/fleet.yaml"
cp "$root/launch_scripts/config/world.yaml" "$out/share/world.yaml"
cat >"$out/run-actor.sh" <<EOF
#!/usr/bin/env bash
# Runs this bundle's actor with its checkpoint; arguments go to the actor (e.g. --ros-args -r __ns:=/uav1).
here=\$(cd "\$(dirname "\${BASH_SOURCE[0]}")" && pwd)
exec "\$here/bin/actor" --policy "\$here/share/$model" "\$@"
EOF
chmod +x "$out/run-actor.sh"
(cd "$root" && printf 'AERIS-rs bundle of %s, commit %s, checkpoint %s\n' "${bins[*]}" \
    "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" "$model") >"$out/BUNDLE.txt"

echo "bundle: $out ($(du -sh "$out" | cut -f1); bin $(du -sh "$out/bin" | cut -f1), lib $(du -sh "$out/lib" | cut -f1))"
if ((tar)); then
    parent=$(cd "$(dirname "$out")" && pwd)
    tar -C "$parent" -czf "$parent/$(basename "$out").tar.gz" "$(basename "$out")"
    echo "tarball: $parent/$(basename "$out").tar.gz ($(du -sh "$parent/$(basename "$out").tar.gz" | cut -f1))"
fi
