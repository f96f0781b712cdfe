#!/usr/bin/env bash
# Cost of running medium code where a scene needs none: for each scene and integrator (`volpath`
# and `bdpt` by default), renders as the scene analysis specialises it (the surface-only loop
# on a media-free scene) and with the general loop forced on (`--force-media-code`), in
# interleaved rounds, and prints
# a markdown table of samples/s (median over rounds) and the overhead ratio
# specialised / general (> 1: the specialisation is faster). On scenes with media both runs
# take the general loop, so their ratio shows the noise of the measurement. The ratio of the
# best (fastest) rounds is printed too: on a loaded machine it is the less disturbed figure.
#
# usage: benches/effects.sh [--rounds R] [--spp N] [--res N] [--threads T] [--seed S]
#                           [--integrators "volpath bdpt"]
#   --rounds R   interleaved rounds (default 3); the order of the two runs alternates
#   --spp N      samples per pixel of every run (default 16)
#   --res N      film width and height for every scene (default 128)
#   --threads T  worker threads (default 2)
#   --seed S     sampler seed (default 7): both runs of a scene render the same samples
#   --integrators L  integrators to compare (default "volpath bdpt")
#
# Environment: CARGO_TARGET_DIR (build, default target/); PATHSPACE_BIN: an already built
# binary (skips the build). Scenes of ../shared are skipped (with a note) when it is absent.
# samples/s is the render driver's figure from `--stats` (loading, analysis and BVH build
# excluded); `auto` is what `--integrator auto` would pick, from the same stats file.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
shared="$root/../shared/scenes"

rounds=3
spp=16
res=128
threads=2
seed=7
integrators="volpath bdpt"
while [[ $# -gt 0 ]]; do
    case "$1" in
        --rounds) rounds="$2"; shift 2 ;;
        --spp) spp="$2"; shift 2 ;;
        --res) res="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --integrators) integrators="$2"; shift 2 ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "effects.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done

if [[ -n "${PATHSPACE_BIN:-}" ]]; then
    bin="$PATHSPACE_BIN"
else
    target="${CARGO_TARGET_DIR:-$root/target}"
    (cd "$root" && cargo build --release --quiet --bin pathspace)
    bin="$target/release/pathspace"
fi

tmp="$(mktemp -d "${TMPDIR:-/tmp}/pathspace-effects.XXXXXX")"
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

read -r load_before _ </proc/loadavg
ran=()
for entry in "${scenes[@]}"; do
    IFS='|' read -r label scene defs <<<"$entry"
    if [[ ! -f "$scene" ]]; then
        echo "skipping $label: $scene not found" >&2
        continue
    fi
    dargs=()
    for d in $defs; do dargs+=(-D "$d"); done
    for integ in $integrators; do
    run="$label-$integ"
    ran+=("$run")
    for ((r = 0; r < rounds; r++)); do
        order=("spec" "gen")
        if ((r % 2 == 1)); then order=("gen" "spec"); fi
        for cfg in "${order[@]}"; do
            extra=()
            if [[ "$cfg" == gen ]]; then extra=(--force-media-code); fi
            echo "$label $integ round $((r + 1))/$rounds: $cfg" >&2
            "$bin" render "$scene" -o "$tmp/$run-$cfg-$r.exr" --spp "$spp" --threads "$threads" \
                --seed "$seed" --integrator "$integ" --quiet --stats "$tmp/$run-$cfg-$r.json" \
                "${dargs[@]}" "${extra[@]+"${extra[@]}"}"
        done
    done
    if cmp -s "$tmp/$run-spec-0.exr" "$tmp/$run-gen-0.exr"; then
        echo same >"$tmp/$run.same"
    else
        echo differ >"$tmp/$run.same"
    fi
    done
done
read -r load_after _ </proc/loadavg

python3 - "$tmp" "$rounds" "$spp" "$res" "$threads" "$seed" "$load_before" "$load_after" \
    "$(git -C "$root" rev-parse --short HEAD)" "${ran[@]}" <<'EOF'
import json, statistics, sys
tmp, rounds, spp, res, threads, seed, lb, la, rev, *labels = sys.argv[1:]
rounds = int(rounds)
print(f"{spp} spp, {res}x{res}, {threads} threads, seed {seed}, {rounds} interleaved "
      f"rounds, commit {rev}; 1-min load average {lb} before, {la} after")
print()
print("| scene | integrator | media | loop (specialised) | auto picks | specialised samples/s | "
      "general (forced) samples/s | overhead ratio spec/gen (medians) | ratio of best rounds | "
      "per-round ratios | same EXR bytes |")
print("|---|---|---|---|---|---:|---:|---:|---:|---|---|")
for label in labels:
    rate = {"spec": [], "gen": []}
    info = None
    for cfg in rate:
        for r in range(rounds):
            with open(f"{tmp}/{label}-{cfg}-{r}.json") as f:
                d = json.load(f)
            rate[cfg].append(d["stats"]["samples_per_second"])
            if cfg == "spec" and info is None:
                info = d
    ms, mg = statistics.median(rate["spec"]), statistics.median(rate["gen"])
    per = ", ".join(f"{a / b:.3f}" for a, b in zip(rate["spec"], rate["gen"]))
    same = open(f"{tmp}/{label}.same").read().strip()
    scene, integ = label.rsplit("-", 1)
    fam = "bdpt" if integ in ("bdpt", "pssmlt", "mmlt") else "volpath"
    print(f"| {scene} | {integ} | {info['effects']['media']['kind']} | "
          f"{info['decisions'][fam + '_loop']['media_loop']} | "
          f"{info['decisions']['auto_integrator']['name']} | {ms / 1e6:.4f} M | {mg / 1e6:.4f} M | "
          f"{ms / mg:.3f} | {max(rate['spec']) / max(rate['gen']):.3f} | {per} | {same} |")
EOF
