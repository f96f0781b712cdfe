#!/usr/bin/env bash
# Regenerates the shipped convergence reports in docs/convergence/<scene>/ with the integrators
# that exist now: the glass Cornell box (a surface caustic under the glass sphere) and its
# foggy variant (the sphere also focuses the light into the fog: a volumetric caustic).
#
#   docs/convergence/make.sh [TIME_SECONDS] [RUNS]      (defaults: 30 s, 2 runs; ONLY=scene)
#
# References are Mitsuba 3.9.1 (llvm_ad_rgb) renders at 128x128, committed in refs/ with their
# variance images and JSON sidecars. MAKE_REFS=1 re-renders them with ../shared/tools/
# mitsuba_ref.py and the Python in $MITSUBA_PYTHON (default: python3 with mitsuba installed).
# The timings depend on the machine and its load; the committed run says what it was.
set -euo pipefail
cd "$(dirname "$0")/../.."
TIME=${1:-30}
RUNS=${2:-2}
RES=128
OUT=docs/convergence
BIN=${CARGO_TARGET_DIR:-target}/release/pathspace

# scene | Mitsuba spp of the reference | integrators
SCENES=(
  "cornell-glass|16384|path,volpath,volpathmis"
  "cornell-fog|2048|volpath,volpathmis"
)

cargo build --release --bin pathspace
for entry in "${SCENES[@]}"; do
  IFS='|' read -r scene ref_spp integrators <<<"$entry"
  # ONLY=name regenerates one scene.
  if [ -n "${ONLY:-}" ] && [ "$ONLY" != "$scene" ]; then continue; fi
  ref="$OUT/refs/${scene}_${RES}.exr"
  if [ "${MAKE_REFS:-0}" = 1 ] || [ ! -f "$ref" ]; then
    "${MITSUBA_PYTHON:-python3}" ../shared/tools/mitsuba_ref.py "scenes/$scene.xml" "$ref" \
      --spp "$ref_spp" --pass-spp 128 -D res=$RES
  fi
  "$BIN" converge "scenes/$scene.xml" --reference "$ref" --integrators "$integrators" \
    --time "$TIME" --runs "$RUNS" --seed 0 -D res=$RES -o "$OUT/$scene"
done
echo "reports in $OUT/*/summary.md"
