#!/usr/bin/env bash
# Media overhead on a surface-only scene: renders ../shared/scenes/cbox/cbox.xml with the `path`
# integrator of a commit from before media entered the renderer (BASE) and with `path` and
# `volpath` of the current checkout (HEAD; `volpath` dispatches to its media-free instance on a
# scene without media), in interleaved rounds, and prints a markdown table of samples/s
# (median, min, max over the rounds) and the ratio HEAD / BASE of the medians.
#
# Default BASE = 1bbe74c, the first parent of merge 31d4c23 ("Merge volpath/volpathmis
# integrator, media in the builder, ..."): the last commit of main whose scene, builder and
# integrators know nothing of media. (The media *library* (src/media, src/phase) was merged
# earlier, in 2f5c32e, but nothing in the render path used it before 31d4c23. The commit before
# that library merge, 6934c8b, also predates unrelated BVH speed-ups, so it would hide a
# media overhead behind them.)
#
# usage: benches/media_overhead.sh [--base COMMIT] [--rounds R] [--spp N] [--threads T]
#                                  [--seed S] [--scene PATH] [-D key=value ...]
#   --base COMMIT  the commit to compare against (default 1bbe74c)
#   --rounds R     interleaved rounds (default 5); within each round the order of the three
#                  runs rotates, so a trend in the machine's load hits each about equally
#   --spp N        samples per pixel of every run (default 64)
#   --threads T    worker threads (default 2)
#   --seed S       sampler seed of every run (default 7): all runs render the same image
#   --scene PATH   scene (default ../shared/scenes/cbox/cbox.xml at its 256x256 default)
#
# Environment: CARGO_TARGET_DIR (HEAD's build, default target/); BASE_TARGET_DIR (BASE's
# build, default $CARGO_TARGET_DIR/media-overhead-base, kept between runs so a rerun does not
# rebuild BASE); HEAD_BIN: an already built HEAD binary (skips HEAD's build). BASE is checked out in a temporary `git worktree` that is removed on exit.
# samples/s is the render driver's figure from `--stats` (loading and BVH build excluded).
# Note: `volpath` starts Russian roulette one interaction later than `path` (Mitsuba 3's
# `depth > rr_depth` in volpath against `depth >= rr_depth` in path), so on cbox it traces
# ≈ 10 % more rays per sample; its rays/s column is the like-for-like figure.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"

base=1bbe74c
rounds=5
spp=64
threads=2
seed=7
scene="$root/../shared/scenes/cbox/cbox.xml"
defines=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --base) base="$2"; shift 2 ;;
        --rounds) rounds="$2"; shift 2 ;;
        --spp) spp="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --seed) seed="$2"; shift 2 ;;
        --scene) scene="$2"; shift 2 ;;
        -D) defines+=("$2"); shift 2 ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "media_overhead.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
if [[ ! -f "$scene" ]]; then
    echo "media_overhead.sh: scene '$scene' not found" >&2
    exit 1
fi
base_rev="$(git -C "$root" rev-parse --verify "$base^{commit}")"
head_rev="$(git -C "$root" rev-parse HEAD)"
dirty=""
git -C "$root" diff --quiet HEAD -- src Cargo.toml Cargo.lock || dirty=" (+ uncommitted changes)"

tmp="$(mktemp -d "${TMPDIR:-/tmp}/pathspace-media-overhead.XXXXXX")"
head_target="${CARGO_TARGET_DIR:-$root/target}"
base_target="${BASE_TARGET_DIR:-$head_target/media-overhead-base}"
base_src="$base_target/src"
cleanup() {
    git -C "$root" worktree remove --force "$base_src" 2>/dev/null || true
    rm -rf "$tmp"
}
trap cleanup EXIT
mkdir -p "$base_target"
git -C "$root" worktree remove --force "$base_src" 2>/dev/null || true

echo "building BASE ${base_rev:0:10} in worktree $base_src (target $base_target)" >&2
git -C "$root" worktree add --detach --quiet "$base_src" "$base_rev"
(cd "$base_src" && CARGO_TARGET_DIR="$base_target" cargo build --release --quiet --bin pathspace)
cp "$base_target/release/pathspace" "$tmp/pathspace-base"
if [[ -n "${HEAD_BIN:-}" ]]; then
    cp "$HEAD_BIN" "$tmp/pathspace-head"
else
    echo "building HEAD ${head_rev:0:10}$dirty (target $head_target)" >&2
    (cd "$root" && CARGO_TARGET_DIR="$head_target" cargo build --release --quiet --bin pathspace)
    cp "$head_target/release/pathspace" "$tmp/pathspace-head"
fi

dargs=()
for d in "${defines[@]+"${defines[@]}"}"; do dargs+=(-D "$d"); done

# run NAME BINARY INTEGRATOR ROUND
run() {
    "$tmp/pathspace-$2" render "$scene" -o "$tmp/$1-$4.exr" --spp "$spp" --threads "$threads" \
        --seed "$seed" --integrator "$3" --quiet --stats "$tmp/$1-$4.json" \
        "${dargs[@]+"${dargs[@]}"}"
}
configs=("base-path base path" "head-path head path" "head-volpath head volpath")
read -r load_before _ </proc/loadavg
for ((r = 0; r < rounds; r++)); do
    for ((k = 0; k < 3; k++)); do
        # shellcheck disable=SC2086
        set -- ${configs[$(((r + k) % 3))]}
        echo "round $((r + 1))/$rounds: $1" >&2
        run "$1" "$2" "$3" "$r"
    done
done
read -r load_after _ </proc/loadavg

python3 - "$tmp" "$rounds" "$base_rev" "$head_rev$dirty" "$spp" "$threads" "$seed" \
    "$load_before" "$load_after" "$(realpath --relative-to="$root" "$scene")" <<'EOF'
import json, statistics, sys
tmp, rounds, base_rev, head_rev, spp, threads, seed, lb, la, scene = sys.argv[1:]
rounds = int(rounds)
rate = {}
rays = {}
for name in ("base-path", "head-path", "head-volpath"):
    rate[name] = []
    rays[name] = []
    for r in range(rounds):
        with open(f"{tmp}/{name}-{r}.json") as f:
            st = json.load(f)["stats"]
        rate[name].append(st["samples_per_second"])
        rays[name].append(st["rays_per_second"])
med = {n: statistics.median(v) for n, v in rate.items()}
# Paired ratios (same round, adjacent in time) are less sensitive to load drift than the
# ratio of medians; both are printed.
paired = {n: statistics.median(a / b for a, b in zip(rate[n], rate["base-path"])) for n in rate}
print(f"scene `{scene}`, {spp} spp, {threads} threads, seed {seed}, {rounds} interleaved rounds; "
      f"BASE {base_rev[:10]}, HEAD {head_rev[:10]}{head_rev[40:]}; 1-min load average "
      f"{lb} before, {la} after")
print()
print("| build | integrator | median samples/s | min | max | spread (max−min)/median | "
      "median / BASE median | median of per-round ratios | median rays/s (incl. shadow) |")
print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
for n, label in (("base-path", "BASE path"), ("head-path", "HEAD path"),
                 ("head-volpath", "HEAD volpath")):
    b, i = label.split()
    v = rate[n]
    print(f"| {b} | {i} | {med[n] / 1e6:.4f} M | {min(v) / 1e6:.4f} M | {max(v) / 1e6:.4f} M | "
          f"{(max(v) - min(v)) / med[n]:.3f} | {med[n] / med['base-path']:.3f} | {paired[n]:.3f} | "
          f"{statistics.median(rays[n]) / 1e6:.3f} M |")
print()
print("per-round samples/s (M): " + "; ".join(
    f"{n} " + ", ".join(f"{x / 1e6:.4f}" for x in v) for n, v in rate.items()))
EOF
