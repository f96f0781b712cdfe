#!/usr/bin/env bash
# Long bdpt renders to serve as the references of benches/equal_time.sh (--references DIR):
# each scene at its Mitsuba 3 reference's resolution, bdpt, for --time seconds, with a seed
# (default 12001) that no benchmark run uses, so the reference's error is independent of the
# runs'. Against a reference of relMSE e_ref, a run's relMSE reads e_run + e_ref: a bdpt
# reference rendered 70× longer than a 60-s bdpt run has e_ref ≈ e_bdpt(60 s)/70 (bdpt's error
# falls as 1/t on these scenes, benches/README.md). Writes DIR/<scene>.exr, its .var.exr and
# statistics (DIR/<scene>.json).
#
# usage: benches/make_references.sh --out DIR [--time SECONDS] [--threads T] [--seed S]
#                                   [--scenes "veach-bidir volumetric-caustic"]
# Environment: CARGO_TARGET_DIR (the build to use, default target/); PATHSPACE_BIN: an already
# built binary (skips the build).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
shared="$root/../shared"
# shellcheck source=scene_lib.sh
source "$here/scene_lib.sh"
time_s=3600
threads=0
seed=12001
out=""
scenes="veach-bidir volumetric-caustic"
while [[ $# -gt 0 ]]; do
    case "$1" in
        --time) time_s="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        --scenes) scenes="$2"; shift 2 ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "make_references.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
[[ -n "$out" ]] || { echo "make_references.sh: --out DIR is required" >&2; exit 2; }
if [[ ! -d "$shared/scenes" ]]; then
    echo "make_references.sh: ../shared not found (scenes and references)" >&2
    exit 1
fi
bin="$(pathspace_bin "$root")"
mkdir -p "$out"
for s in $scenes; do
    shared_scene "$shared" "$s"
    "$bin" render "$xml" --integrator bdpt -D "resx=$w" -D "resy=$h" -D "res=$w" \
        --time "$time_s" --threads "$threads" --seed "$seed" --variance -q \
        -o "$out/$s.exr" --stats "$out/$s.json"
    echo "$out/$s.exr"
done
