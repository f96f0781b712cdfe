#!/usr/bin/env python3
"""Side-by-side speed of pathspace builds and Mitsuba 3 (llvm_ad_rgb, warm) on the same scenes
at the same spp, repeated in interleaved rounds, with medians and the load average.

For every round and every scene it renders once with each pathspace binary (`--stats`; the
render driver's `stats.seconds`: loading and BVH build excluded) and once with Mitsuba through
`compare_mitsuba.py render` (a process that renders cold, then a warm-up, then the timed warm
render; only the warm `mi.render` + `dr.eval` is used). samples/s = width * height * spp /
seconds. The order of the renderers rotates from round to round so that a load trend does not
favour one of them. It prints per scene: median, min and max samples/s of each renderer, the
median of the per-round ratios pathspace / Mitsuba, and whether the pathspace builds wrote
byte-identical EXRs (same seed: a speed-only change must give the same bytes).

usage: benches/speed_vs_mitsuba.py --bin NAME=PATH [--bin NAME=PATH ...] [--rounds 3]
           [--threads 2] [--seed 7] [--mitsuba-python /work/venv-mi/bin/python]
           [--scene NAME=PATH:SPP[:key=value,...]] ...
Defaults: scenes cbox (../shared/scenes/cbox/cbox.xml, 64 spp) and cornell-fog
(scenes/cornell-fog.xml, 16 spp), 3 rounds, 2 threads. Environment: DRJIT_LIBLLVM_PATH as for
compare_mitsuba.sh (libLLVM-19 is looked up in the usual places otherwise).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def load():
    return os.getloadavg()[0]


def render_pathspace(binary, scene, spp, defines, threads, seed, out):
    stats = out + ".json"
    cmd = [binary, "render", scene, "-o", out, "--spp", str(spp), "--threads", str(threads),
           "--seed", str(seed), "--stats", stats, "--quiet"]
    for d in defines:
        cmd += ["-D", d]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(stats) as f:
        s = json.load(f)
    return s["width"] * s["height"] * s["stats"]["spp_min"] / s["stats"]["seconds"]


def render_mitsuba(py, scene, spp, defines, threads, tmp):
    rec = os.path.join(tmp, "mitsuba.json")
    env = dict(os.environ)
    if "DRJIT_LIBLLVM_PATH" not in env:
        for cand in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM.so"):
            if os.path.exists(cand):
                env["DRJIT_LIBLLVM_PATH"] = cand
                break
    cmd = [py, os.path.join(HERE, "compare_mitsuba.py"), "render", scene, "--variant",
           "llvm_ad_rgb", "--spp", str(spp), "--threads", str(threads), "--json", rec]
    for d in defines:
        cmd += ["-D", d]
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
    with open(rec) as f:
        m = json.load(f)
    return m["width"] * m["height"] * spp / m["seconds"]


def fmt(x):
    return f"{x / 1e6:.3f} M" if x >= 1e5 else f"{x / 1e3:.1f} k"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", action="append", required=True, help="NAME=PATH of a pathspace binary")
    ap.add_argument("--scene", action="append", help="NAME=PATH:SPP[:key=value,...]")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--mitsuba-python", default="/work/venv-mi/bin/python")
    a = ap.parse_args()
    bins = [tuple(b.split("=", 1)) for b in a.bin]
    scenes = a.scene or [
        f"cbox={ROOT}/../shared/scenes/cbox/cbox.xml:64",
        f"cornell-fog={ROOT}/scenes/cornell-fog.xml:16",
    ]
    parsed = []
    for sc in scenes:
        name, rest = sc.split("=", 1)
        parts = rest.split(":")
        defines = parts[2].split(",") if len(parts) > 2 and parts[2] else []
        parsed.append((name, os.path.abspath(parts[0]), int(parts[1]), defines))

    renderers = [n for n, _ in bins] + ["mitsuba llvm_ad_rgb"]
    rates = {(s[0], r): [] for s in parsed for r in renderers}
    same_bytes = {}
    load_log = [load()]
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="pathspace-speed.") as tmp:
        for rnd in range(a.rounds):
            for name, scene, spp, defines in parsed:
                order = renderers[rnd % len(renderers):] + renderers[:rnd % len(renderers)]
                exrs = {}
                for r in order:
                    if r == "mitsuba llvm_ad_rgb":
                        rate = render_mitsuba(a.mitsuba_python, scene, spp, defines, a.threads, tmp)
                    else:
                        out = os.path.join(tmp, f"{name}-{r}-{rnd}.exr")
                        rate = render_pathspace(dict(bins)[r], scene, spp, defines, a.threads,
                                                a.seed, out)
                        exrs[r] = out
                    rates[(name, r)].append(rate)
                    print(f"round {rnd + 1} {name} {r}: {fmt(rate)} samples/s (load {load():.2f})",
                          file=sys.stderr)
                blobs = {r: open(p, "rb").read() for r, p in exrs.items()}
                first = next(iter(blobs.values()))
                same_bytes[name] = same_bytes.get(name, True) and all(b == first for b in blobs.values())
            load_log.append(load())

    print(f"{a.rounds} rounds, {a.threads} threads, seed {a.seed}, {time.strftime('%Y-%m-%d %H:%M')}, "
          f"{time.time() - t0:.0f} s; 1-min load average per round boundary: "
          + ", ".join(f"{x:.2f}" for x in load_log))
    print()
    print("| scene | spp | renderer | median samples/s | min | max | median / Mitsuba | per-round ratios |")
    print("|---|---:|---|---:|---:|---:|---:|---|")
    for name, _, spp, _ in parsed:
        mi = rates[(name, "mitsuba llvm_ad_rgb")]
        for r in renderers:
            v = rates[(name, r)]
            ratios = [x / m for x, m in zip(v, mi)]
            print(f"| {name} | {spp} | {r} | {fmt(statistics.median(v))} | {fmt(min(v))} | {fmt(max(v))} | "
                  f"{statistics.median(v) / statistics.median(mi):.2f} | "
                  + ", ".join(f"{x:.2f}" for x in ratios) + " |")
    if len(bins) > 1:
        print()
        for name, *_ in parsed:
            print(f"- {name}: pathspace builds' EXRs (seed {a.seed}) "
                  + ("byte-identical" if same_bytes[name] else "DIFFER"))


if __name__ == "__main__":
    main()
