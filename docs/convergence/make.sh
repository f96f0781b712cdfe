#!/usr/bin/env bash
# Regenerates the shipped convergence reports in docs/convergence/<scene>/ with the integrators
# that exist now: the glass Cornell box (a surface caustic under the glass sphere) and its
# foggy variant (the sphere also focuses the light into the fog: a volumetric caustic).
#
#   docs/convergence/make.sh [TIME_SECONDS] [RUNS]      (defaults: 30 s, 2 runs; ONLY=scene)
#
# References at 128x128 are committed in refs/ with their variance images and JSON sidecars:
# cornell-glass from Mitsuba 3.9.1 (llvm_ad_rgb, ../shared/tools/mitsuba_ref.py with the Python
# in $MITSUBA_PYTHON), cornell-fog from a long pathspace volpath render (Mitsuba 3 is about 8 %
# dark on that scene: its shadow rays that leave the fog cube at grazing angles are blocked, see
# tests/cornell_fog.rs). MAKE_REFS=1 re-renders them.
# The timings depend on the machine and its load; the committed run says what it was.
set -euo pipefail
cd "$(dirname "$0")/../.."
TIME=${1:-30}
RUNS=${2:-2}
RES=128
OUT=docs/convergence
BIN=${CARGO_TARGET_DIR:-target}/release/pathspace

# scene | reference renderer | its spp | integrators compared
SCENES=(
  "cornell-glass|mitsuba|16384|path,volpath,bdpt,pssmlt,mmlt,mlt"
  "cornell-fog|pathspace|8192|volpath,volpathmis,bdpt,pssmlt,mmlt,mlt"
)

cargo build --release --bin pathspace
for entry in "${SCENES[@]}"; do
  IFS='|' read -r scene ref_by ref_spp integrators <<<"$entry"
  # ONLY=name regenerates one scene.
  if [ -n "${ONLY:-}" ] && [ "$ONLY" != "$scene" ]; then continue; fi
  ref="$OUT/refs/${scene}_${RES}.exr"
  if [ "${MAKE_REFS:-0}" = 1 ] || [ ! -f "$ref" ]; then
    if [ "$ref_by" = mitsuba ]; then
      "${MITSUBA_PYTHON:-python3}" ../shared/tools/mitsuba_ref.py "scenes/$scene.xml" "$ref" \
        --spp "$ref_spp" --pass-spp 128 -D res=$RES
    else
      # A seed no converge run uses (they derive theirs from seed 0).
      "$BIN" render "scenes/$scene.xml" --integrator volpath --spp "$ref_spp" -D res=$RES \
        --seed 987654 --variance --stats "${ref%.exr}.json" -q -o "$ref"
    fi
  fi
  "$BIN" converge "scenes/$scene.xml" --reference "$ref" --integrators "$integrators" \
    --time "$TIME" --runs "$RUNS" --seed 0 -D res=$RES -o "$OUT/$scene"
done
echo "reports in $OUT/*/summary.md"
