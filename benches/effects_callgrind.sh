#!/usr/bin/env bash
# Instruction counts of the specialised loop against the forced general one, for `volpath` and
# `bdpt` (and what else --integrators names), on every shipped scene and the `../shared` scenes:
# one small single-threaded render per configuration under `valgrind --tool=callgrind`, whose
# counts, unlike wall time, do not depend on the load of the machine. Prints a markdown table of
# the instructions inside `sample_pixel` (the per-sample work: loading, analysis, BVH build
# and film accumulation excluded; the inclusive cost callgrind_annotate reports for it), the
# ratio general / specialised (> 1: the general loop executes more instructions) and whether
# the two EXRs are byte-identical (same seed: they must be).
#
# usage: benches/effects_callgrind.sh [--spp N] [--res N] [--seed S] [--integrators "volpath bdpt"]
#                                     [--scenes "cornell-glass cbox ..."]
#   --spp N          samples per pixel (default 4)
#   --res N          film width and height (default 32)
#   --seed S         sampler seed (default 7)
#   --integrators L  integrators to measure (default "volpath bdpt")
#   --scenes L       labels of the scenes to measure (default: all below that exist)
#
# Environment: CARGO_TARGET_DIR (build, default target/); PATHSPACE_BIN: an already built
# binary (skips the build). Needs valgrind and callgrind_annotate.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
shared="$root/../shared/scenes"

spp=4
res=32
seed=7
integrators="volpath bdpt"
only=""
while [[ $# -gt 0 ]]; do
    case "$1" in
        --spp) spp="$2"; shift 2 ;;
        --res) res="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --integrators) integrators="$2"; shift 2 ;;
        --scenes) only="$2"; shift 2 ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "effects_callgrind.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

if [[ -n "${PATHSPACE_BIN:-}" ]]; then
    bin="$PATHSPACE_BIN"
else
    target="${CARGO_TARGET_DIR:-$root/target}"
    (cd "$root" && cargo build --release --quiet --bin pathspace)
    bin="$target/release/pathspace"
fi

tmp="$(mktemp -d "${TMPDIR:-/tmp}/pathspace-callgrind.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

# label|scene|defines (the film size defines each scene understands)
scenes=(
    "cornell-glass|$root/scenes/cornell-glass.xml|res=$res"
    "cornell-fog|$root/scenes/cornell-fog.xml|res=$res"
    "cbox|$shared/cbox/cbox.xml|res=$res"
    "cornell-box|$shared/cornell-box/scene.xml|resx=$res resy=$res"
    "veach-mis|$shared/veach-mis/scene.xml|resx=$res resy=$res"
    "veach-bidir|$shared/veach-bidir/scene.xml|resx=$res resy=$res"
    "volumetric-caustic|$shared/volumetric-caustic/scene.xml|resx=$res resy=$res"
)

# Inclusive instructions of sample_pixel in a callgrind output file (render_tile is inlined).
render_ir() {
    callgrind_annotate --inclusive=yes "$1" 2>/dev/null |
        awk '!found && /render::sample_pixel \[/ { gsub(",", "", $1); print $1; found = 1 }'
}

rows=()
for entry in "${scenes[@]}"; do
    IFS='|' read -r label scene defs <<<"$entry"
    if [[ -n "$only" && " $only " != *" $label "* ]]; then continue; fi
    if [[ ! -f "$scene" ]]; then
        echo "skipping $label: $scene not found" >&2
        continue
    fi
    dargs=()
    for d in $defs; do dargs+=(-D "$d"); done
    for integ in $integrators; do
        for cfg in spec gen; do
            extra=()
            if [[ "$cfg" == gen ]]; then extra=(--force-media-code); fi
            echo "$label $integ: $cfg" >&2
            valgrind --tool=callgrind --callgrind-out-file="$tmp/$label-$integ-$cfg.cg" \
                "$bin" render "$scene" -o "$tmp/$label-$integ-$cfg.exr" --spp "$spp" \
                --threads 1 --seed "$seed" --integrator "$integ" --quiet \
                --stats "$tmp/$label-$integ-$cfg.json" "${dargs[@]}" \
                "${extra[@]+"${extra[@]}"}" 2>"$tmp/$label-$integ-$cfg.log"
            render_ir "$tmp/$label-$integ-$cfg.cg" >"$tmp/$label-$integ-$cfg.ir"
        done
        same=differ
        if cmp -s "$tmp/$label-$integ-spec.exr" "$tmp/$label-$integ-gen.exr"; then same=same; fi
        rows+=("$label $integ $same")
    done
done

python3 - "$tmp" "$spp" "$res" "$seed" "$(git -C "$root" rev-parse --short HEAD)" \
    "${rows[@]}" <<'EOF'
import json, sys
tmp, spp, res, seed, rev, *rows = sys.argv[1:]
print(f"callgrind, {spp} spp, {res}x{res}, 1 thread, seed {seed}, commit {rev}; instructions "
      "inclusive of sample_pixel (the per-sample work only)")
print()
print("| scene | integrator | media | loop (specialised) | specialised Ir | general (forced) Ir "
      "| ratio gen/spec | same EXR bytes |")
print("|---|---|---|---|---:|---:|---:|---|")
for row in rows:
    label, integ, same = row.split()
    ir = {}
    for cfg in ("spec", "gen"):
        ir[cfg] = int(open(f"{tmp}/{label}-{integ}-{cfg}.ir").read().split()[0])
    d = json.load(open(f"{tmp}/{label}-{integ}-spec.json"))
    fam = "bdpt" if integ in ("bdpt", "pssmlt", "mmlt") else "volpath"
    loop = d["decisions"][f"{fam}_loop"]["media_loop"]
    print(f"| {label} | {integ} | {d['effects']['media']['kind']} | {loop} | "
          f"{ir['spec'] / 1e6:.1f} M | {ir['gen'] / 1e6:.1f} M | {ir['gen'] / ir['spec']:.4f} "
          f"| {same} |")
EOF
