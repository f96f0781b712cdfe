#!/usr/bin/env bash
# Equal-time comparison of integrators (default volpath, bdpt, pssmlt, mmlt, mlt; issues 5, 6
# and 7; `bdpt_equal_time.sh` and `mlt_equal_time.sh` run it with their lists): each renders each scene for the same
# wall time (default 60 s) through `pathspace converge` (one run, fixed seed), and the relative
# MSE (ε = 0.01, the converge metric) of the final image against the Mitsuba 3 reference in
# ../shared/references is printed as a markdown table with the ratio to volpath's relMSE
# (< 1: better than volpath at equal time). relMSE against a noisy caustic reference includes
# the reference's own error (see ../shared/README.md): compare the columns with each other.
#
# usage: benches/equal_time.sh [--integrators LIST] [--time SECONDS] [--threads T] [--seed S]
#                              [--out DIR] [--scenes "veach-bidir volumetric-caustic"] [--references DIR]
#   --integrators LIST  comma-separated, volpath first (the ratios are to it; default
#                   volpath,bdpt,pssmlt,mmlt,mlt)
#   --time SECONDS  wall time of every render (default 60)
#   --threads T     worker threads (default 2)
#   --seed S        seed (default 1)
#   --out DIR       where the converge reports go (default a temporary folder, removed)
#   --scenes LIST   scene folders under ../shared/scenes (default veach-bidir volumetric-caustic)
#   --references DIR  take each scene's reference from DIR/<scene>.exr instead of the Mitsuba 3
#                   one (for example a long pathspace bdpt render, whose own error is far
#                   below the Mitsuba reference's on volumetric-caustic; see benches/README.md);
#                   the resolution is still the Mitsuba reference's
# A second table lists the Metropolis integrators' acceptance per mutation (python3 reads it
# from the reports). An entry of LIST may carry integrator parameters, as `pathspace converge
# --integrators` takes them (`mlt:lens_perturbation=false`); it is reported under that entry, or
# under a label given as `LABEL=NAME:...`.
# Environment: CARGO_TARGET_DIR (the build to use, default target/); PATHSPACE_BIN: an already
# built binary (skips the build).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
shared="$root/../shared"
# shellcheck source=scene_lib.sh
source "$here/scene_lib.sh"
time_s=60
threads=2
seed=1
out=""
refdir=""
scenes="veach-bidir volumetric-caustic"
integrators="volpath,bdpt,pssmlt,mmlt,mlt"
while [[ $# -gt 0 ]]; do
    case "$1" in
        --time) time_s="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        --scenes) scenes="$2"; shift 2 ;;
        --references) refdir="$2"; shift 2 ;;
        --integrators) integrators="$2"; shift 2 ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "equal_time.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
if [[ ! -d "$shared/scenes" ]]; then
    echo "equal_time.sh: ../shared not found (scenes and references)" >&2
    exit 1
fi
bin="$(pathspace_bin "$root")"
if [[ -z "$out" ]]; then
    out="$(mktemp -d)"
    trap 'rm -rf "$out"' EXIT
else
    mkdir -p "$out"
fi

echo "| scene | integrator | seconds | spp / mutations per pixel | relMSE | relMSE / volpath |"
echo "|---|---|---|---|---|---|"
for s in $scenes; do
    shared_scene "$shared" "$s"
    if [[ -n "$refdir" ]]; then
        ref="$refdir/$s.exr"
        [[ -f "$ref" ]] || { echo "equal_time.sh: no reference $ref" >&2; exit 1; }
    fi
    dir="$out/$s"
    "$bin" converge "$xml" --time "$time_s" --reference "$ref" \
        --integrators "$integrators" --runs 1 --seed "$seed" -o "$dir" \
        -D "resx=$w" -D "resy=$h" -D "res=$w" >/dev/null 2>"$dir.log" || {
        echo "equal_time.sh: converge failed on $s (see $dir.log)" >&2
        cat "$dir.log" >&2
        exit 1
    }
    # The last time point of each integrator.
    awk -F, -v scene="$s" '
        NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
        { if ($2 >= last[$1]) { last[$1] = $2; row[$1] = $0 } order[$1] = order[$1] ? order[$1] : ++n; names[n] = $1 }
        END {
            split(row["volpath"], v, ","); base = v[col["rel_mse_mean"]]
            for (k = 1; k <= n; k++) {
                name = names[k]; split(row[name], r, ",")
                rel = r[col["rel_mse_mean"]]
                printf "| %s | %s | %.1f | %s | %.4g | %.3g |\n", scene, name, r[col["seconds"]], r[col["spp"]], rel, (base > 0 ? rel / base : 0)
            }
        }' "$dir/results.csv"
done
# Per-mutation acceptance of the Metropolis integrators (their runs' statistics in
# results.json); `camera_walks` counts walks and the walks that found a path (not proposals).
echo
echo "| scene | integrator | mutation | proposals | acceptance |"
echo "|---|---|---|---|---|"
for s in $scenes; do
    python3 - "$s" "$out/$s/results.json" <<'PY'
import json, sys
scene, path = sys.argv[1], sys.argv[2]
for rec in json.load(open(path))["integrators"]:
    for run in rec["runs"]:
        mlt = run["stats"].get("mlt")
        if not mlt:
            continue
        for m in mlt.get("mutations_detail", []):
            if m["proposals"] == 0:
                continue
            what = "walks found a path" if m["name"] == "camera_walks" else ""
            print(f"| {scene} | {rec['name']} | {m['name']} | {m['proposals']} | "
                  f"{m['acceptances'] / m['proposals']:.4g} {what}|")
PY
done
