#!/usr/bin/env bash
# Renders a scene with pathspace and with Mitsuba 3 (llvm_ad_rgb and scalar_rgb) at equal spp
# and prints a markdown table of samples/s = width * height * spp / render seconds, with the
# ratio pathspace / Mitsuba. Only the render is timed: pathspace's `stats.seconds` (the render
# driver, scene loading and BVH build excluded) and Mitsuba's `mi.render(scene, spp=N)` call
# (scene loading excluded). For llvm_ad_rgb it reports the warm number (after a low-spp warm-up
# render, kernels compiled) and the cold one (the first render of a process whose Dr.Jit kernel
# cache is empty: JIT compilation included).
#
# usage: benches/compare_mitsuba.sh [--spp N] [--scene PATH] [-D key=value ...]
#                                   [--threads N] [--variants "llvm_ad_rgb scalar_rgb"]
#                                   [--warmup-spp K]
#   --spp N        samples per pixel for every renderer (default 256)
#   --scene PATH   Mitsuba 3 XML scene (default ../shared/scenes/cbox/cbox.xml, 256x256)
#   -D key=value   scene parameter, passed to both renderers (repeatable)
#   --threads N    worker threads for both renderers (default: all cores)
#   --media        instead of --scene: the two media scenes at 256x256 with `volpath`, one
#                  table each, in one run (../shared/scenes/cornell-vol/cornell-vol.xml -D res=256
#                  and ../shared/scenes/volumetric-caustic/scene.xml -D resx=256 -D resy=256,
#                  the scenes' default max_depth 12 and 7, as the references in ../shared)
#
# Environment:
#   MITSUBA_PYTHON       a python that already has mitsuba and numpy (skips the venv); otherwise
#                        .venv-bench/ is created in the repository root (git-ignored) with
#                        `pip install mitsuba numpy`
#   DRJIT_LIBLLVM_PATH   libLLVM for the llvm variants; otherwise libLLVM-19 is looked up and,
#                        when missing and running as root, `apt-get install -y libllvm19`
#   CARGO_TARGET_DIR     where `cargo build --release` puts pathspace (default target/)
#   PATHSPACE_BIN        an already built pathspace binary (skips the build)
#
# Everything rendered goes to a temporary directory that is removed on exit. The 1-min load
# average before and after each renderer is printed: on a shared machine, compare runs with
# similar load only.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"

spp=256
scene="$root/../shared/scenes/cbox/cbox.xml"
threads=0
variants="llvm_ad_rgb scalar_rgb"
warmup_spp=4
defines=()
media=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --spp) spp="$2"; shift 2 ;;
        --scene) scene="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --variants) variants="$2"; shift 2 ;;
        --warmup-spp) warmup_spp="$2"; shift 2 ;;
        --media) media=1; shift ;;
        -D) defines+=("$2"); shift 2 ;;
        -D*) defines+=("${1#-D}"); shift ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "compare_mitsuba.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
tmp="$(mktemp -d "${TMPDIR:-/tmp}/pathspace-compare.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT

# --- Mitsuba's Python -------------------------------------------------------------------------
if [[ -n "${MITSUBA_PYTHON:-}" ]]; then
    py="$MITSUBA_PYTHON"
else
    venv="$root/.venv-bench"
    if [[ ! -x "$venv/bin/python" ]]; then
        echo "creating $venv" >&2
        python3 -m venv "$venv"
    fi
    py="$venv/bin/python"
    if ! "$py" -c "import mitsuba, numpy" 2>/dev/null; then
        "$venv/bin/pip" install --quiet mitsuba numpy
    fi
fi
"$py" -c "import mitsuba, numpy" || { echo "compare_mitsuba.sh: $py cannot import mitsuba and numpy" >&2; exit 1; }

# --- libLLVM for the llvm variants ------------------------------------------------------------
find_llvm() {
    for cand in /usr/lib/x86_64-linux-gnu/libLLVM-19.so /usr/lib/llvm-19/lib/libLLVM.so; do
        if [[ -e "$cand" ]]; then echo "$cand"; return 0; fi
    done
    return 1
}
if [[ " $variants " == *" llvm"* && -z "${DRJIT_LIBLLVM_PATH:-}" ]]; then
    if ! llvm="$(find_llvm)"; then
        if [[ "$(id -u)" == 0 ]] && command -v apt-get >/dev/null; then
            echo "installing libllvm19" >&2
            export DEBIAN_FRONTEND=noninteractive
            apt-get install -y -qq libllvm19 >&2 || { apt-get update -qq >&2 && apt-get install -y -qq libllvm19 >&2; }
        fi
        llvm="$(find_llvm)" || llvm=""
    fi
    if [[ -n "$llvm" ]]; then
        export DRJIT_LIBLLVM_PATH="$llvm"
    else
        echo "compare_mitsuba.sh: no libLLVM-19 found; skipping the llvm variants" >&2
        variants="$(tr ' ' '\n' <<<"$variants" | grep -v '^llvm' | tr '\n' ' ')"
    fi
fi

# --- pathspace --------------------------------------------------------------------------------
if [[ -n "${PATHSPACE_BIN:-}" ]]; then
    bin="$PATHSPACE_BIN"
else
    (cd "$root" && cargo build --release --quiet --bin pathspace)
    bin="${CARGO_TARGET_DIR:-$root/target}/release/pathspace"
fi

# bench_one SCENE [key=value ...]: one table for one scene.
bench_one() {
    local scene="$1"; shift
    local defines=("$@")
    if [[ ! -f "$scene" ]]; then
        echo "compare_mitsuba.sh: scene '$scene' not found" >&2
        exit 1
    fi
    scene="$(cd "$(dirname "$scene")" && pwd)/$(basename "$scene")"
    local out
    out="$(mktemp -d "$tmp/scene.XXXXXX")"
    local dargs=()
    for d in "${defines[@]+"${defines[@]}"}"; do dargs+=(-D "$d"); done

    echo "pathspace: $spp spp" >&2
    read -r load_before _ </proc/loadavg || load_before="?"
    "$bin" render "$scene" -o "$out/pathspace.exr" --spp "$spp" --threads "$threads" \
        --stats "$out/pathspace.json" --quiet "${dargs[@]+"${dargs[@]}"}"
    read -r load_after _ </proc/loadavg || load_after="?"

    # --- Mitsuba ----------------------------------------------------------------------------------
    local records=()
    for v in $variants; do
        echo "Mitsuba $v: $spp spp" >&2
        # An empty HOME gives Dr.Jit an empty on-disk kernel cache (~/.drjit), so the first render
        # of the llvm variant really compiles.
        mkdir -p "$out/home-$v"
        HOME="$out/home-$v" "$py" "$here/compare_mitsuba.py" render "$scene" --variant "$v" \
            --spp "$spp" --warmup-spp "$warmup_spp" --threads "$threads" \
            --pathspace-exr "$out/pathspace.exr" --json "$out/mitsuba-$v.json" "${dargs[@]+"${dargs[@]}"}"
        records+=("$out/mitsuba-$v.json")
    done

    local label
    label="$(realpath --relative-to="$root" "$scene" 2>/dev/null || echo "$scene")"
    for d in "${defines[@]+"${defines[@]}"}"; do label+=" -D $d"; done
    python3 "$here/compare_mitsuba.py" table --pathspace "$out/pathspace.json" \
        --scene-label "$label" --pathspace-loadavg "$load_before" "$load_after" "${records[@]+"${records[@]}"}"
}

if [[ "$media" == 1 ]]; then
    shared="$root/../shared/scenes"
    echo "## cornell-vol"
    bench_one "$shared/cornell-vol/cornell-vol.xml" res=256 "${defines[@]+"${defines[@]}"}"
    echo
    echo "## volumetric-caustic"
    bench_one "$shared/volumetric-caustic/scene.xml" resx=256 resy=256 "${defines[@]+"${defines[@]}"}"
else
    bench_one "$scene" "${defines[@]+"${defines[@]}"}"
fi
