#!/usr/bin/env bash
# The memory estimate against the memory used (issue 9): renders cases that each make one kind
# of allocation large, and prints, per case, the estimate the limits were checked against
# (`src/scene/builder/limits.rs`, from the stats JSON) beside the process's peak resident set
# size (VmHWM, in the same JSON), both less the `base` case (a 16² film of the same scene:
# binary, thread pools, scene), and their ratio. A ratio above 1 means the estimate is larger
# than what the case used; the estimate is meant to refuse the absurd, so it should not fall
# far below 1 for any case.
#
# Cases (inputs generated into the output folder by python3, no numpy needed):
#   film        cornell-glass at 2048², path, 1 spp            (FILM_BYTES_PER_PIXEL)
#   mesh        a 2 × 10⁶-triangle binary PLY grid, 16², 1 spp  (MESH_BYTES_PER_VERTEX/TRIANGLE)
#   mesh-small  the same at 5 × 10⁵ triangles (is the cost linear?)
#   grid        a 256³ heterogeneous sigma_t grid, volpath      (GRID_BYTES_PER_VALUE)
#   mlt-film    mlt at 1024², 8 chains, 1 mutation per pixel   (MLT_FILM_BYTES_PER_PIXEL)
#   mlt-chains  mlt at 16², 65 536 chains, one mutation each   (MLT_CHAIN_BYTES[_PER_SEGMENT])
#   furnace-8   mlt on a rho = 0.98 furnace, 65 536 chains, max_depth 8 (long paths)
#   furnace-32  the same at max_depth 32           (MLT_CHAIN_BYTES_PER_SEGMENT)
#   mlt-boot    mlt at 16², 4 × 10⁶ bootstrap samples          (MLT_BOOTSTRAP_BYTES_PER_SAMPLE)
#
# usage: benches/memory.sh [--out DIR] [--threads T]
# Environment: CARGO_TARGET_DIR (the build to use, default target/); PATHSPACE_BIN: an already
# built binary (skips the build).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
out=""
threads=2
while [[ $# -gt 0 ]]; do
    case "$1" in
        --out) out="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "memory.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
bin="${PATHSPACE_BIN:-}"
if [[ -z "$bin" ]]; then
    (cd "$root" && cargo build --release --quiet)
    bin="${CARGO_TARGET_DIR:-$root/target}/release/pathspace"
fi
if [[ -z "$out" ]]; then
    out="$(mktemp -d)"
    trap 'rm -rf "$out"' EXIT
else
    mkdir -p "$out"
fi

# Inputs: the mesh (1001² vertices, 2 × 10⁶ triangles) and the grid (256³ values).
python3 - "$out" <<'PY'
import array, struct, sys
out = sys.argv[1]
for n, name in [(1000, "big"), (500, "small")]:
    with open(f"{out}/{name}.ply", "wb") as f:
        f.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {(n + 1) ** 2}\n"
                 "property float x\nproperty float y\nproperty float z\n"
                 f"element face {2 * n * n}\nproperty list uchar int vertex_indices\n"
                 "end_header\n").encode())
        v = array.array("f")
        for j in range(n + 1):
            for i in range(n + 1):
                v.extend((i / n * 2 - 1, j / n * 2 - 1, 0.0))
        f.write(v.tobytes())
        face = struct.Struct("<Biii")
        rows = bytearray()
        for j in range(n):
            for i in range(n):
                a = j * (n + 1) + i
                rows += face.pack(3, a, a + 1, a + n + 2)
                rows += face.pack(3, a, a + n + 2, a + n + 1)
        f.write(rows)
r = 256
with open(f"{out}/fog.vol", "wb") as f:
    f.write(b"VOL" + bytes([3]) + struct.pack("<iiiii", 1, r, r, r, 1))
    f.write(struct.pack("<6f", -1, -1, -1, 1, 1, 1))
    f.write((array.array("f", [1.0]) * (r * r * r)).tobytes())
PY

# A scene around an extra shape: a camera, a diffuse floor facing it and a light.
scene() {
    cat <<EOF
<scene version="3.0.0">
    <default name="res" value="16"/>
    <integrator type="$1"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="\$res"/><integer name="height" value="\$res"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="3"/><translate z="-1.5"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="2.5" z="2"/><float name="radius" value="0.3"/>
        <emitter type="area"><rgb name="radiance" value="20, 20, 20"/></emitter>
    </shape>
    $2
</scene>
EOF
}
for m in big small; do
    scene path "<shape type=\"ply\"><string name=\"filename\" value=\"$m.ply\"/><bsdf type=\"diffuse\"/></shape>" > "$out/mesh-$m.xml"
done
scene volpath '<shape type="cube"><transform name="to_world"><scale value="0.8"/></transform><bsdf type="null"/><medium type="heterogeneous" name="interior"><volume type="gridvolume" name="sigma_t"><string name="filename" value="fog.vol"/></volume></medium></shape>' > "$out/grid.xml"
# A furnace (rho = 0.98 inside and outside), where chains' paths grow with max_depth.
cat > "$out/furnace.xml" <<'EOF'
<scene version="3.0.0">
    <default name="max_depth" value="8"/>
    <integrator type="mlt"><integer name="max_depth" value="$max_depth"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film>
    </sensor>
    <shape type="sphere"><float name="radius" value="1"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.98"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="0.1"/></emitter></shape>
    <shape type="sphere"><float name="radius" value="10"/><boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.98"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="0.1"/></emitter></shape>
</scene>
EOF
cbox="$root/scenes/cornell-glass.xml"

# case name | scene | render arguments
cases=(
    "base|$cbox|-D res=16 --spp 1 --integrator path"
    "film|$cbox|-D res=2048 --spp 1 --integrator path"
    "mesh|$out/mesh-big.xml|--spp 1"
    "mesh-small|$out/mesh-small.xml|--spp 1"
    "grid|$out/grid.xml|--spp 1"
    "mlt-base|$cbox|-D res=16 --spp 1 --integrator mlt:chains=8:luminance_samples=1000"
    "mlt-film|$cbox|-D res=1024 --spp 1 --integrator mlt:chains=8:luminance_samples=1000"
    "mlt-chains|$cbox|-D res=16 --spp 256 --integrator mlt:chains=65536:luminance_samples=1000"
    "furnace-8|$out/furnace.xml|--spp 256 --integrator mlt:chains=65536:luminance_samples=1000"
    "furnace-32|$out/furnace.xml|-D max_depth=32 --spp 256 --integrator mlt:chains=65536:luminance_samples=1000"
    "mlt-boot|$cbox|-D res=16 --spp 1 --integrator mlt:chains=8:luminance_samples=4000000"
)
for c in "${cases[@]}"; do
    IFS='|' read -r name xml args <<<"$c"
    # shellcheck disable=SC2086
    "$bin" render "$xml" $args --threads "$threads" --quiet -o "$out/$name.exr" \
        --stats "$out/$name.json" 2>"$out/$name.log" || {
        echo "memory.sh: case $name failed (see $out/$name.log)" >&2
        cat "$out/$name.log" >&2
        exit 1
    }
done

python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
def load(name):
    m = json.load(open(f"{out}/{name}.json"))["memory"]
    return m["estimate"], m["estimate_total"], m["peak_resident_bytes"]
MiB = 1 << 20
print("| case | base | estimate (film, meshes, grids, MLT) | estimate − base | peak RSS | RSS − base | estimate / used |")
print("|---|---|---|---:|---:|---:|---:|")
for name, base in [("base", None), ("film", "base"), ("mesh", "base"), ("mesh-small", "base"),
                   ("grid", "base"), ("mlt-base", None), ("mlt-film", "mlt-base"),
                   ("mlt-chains", "mlt-base"), ("furnace-8", "mlt-base"),
                   ("furnace-32", "mlt-base"),
                   ("mlt-boot", "mlt-base")]:
    est, total, rss = load(name)
    parts = ", ".join(f"{est[k] / MiB:.1f}" for k in ("film", "meshes", "grids", "mlt"))
    if base is None:
        print(f"| {name} | – | {parts} MiB | – | {rss / MiB:.1f} MiB | – | – |")
        continue
    _, btotal, brss = load(base)
    de, du = total - btotal, rss - brss
    ratio = f"{de / du:.2f}" if du > 0 else "–"
    print(f"| {name} | {base} | {parts} MiB | {de / MiB:.1f} MiB | {rss / MiB:.1f} MiB | "
          f"{du / MiB:.1f} MiB | {ratio} |")
PY
