#!/usr/bin/env python3
"""Helper of compare_mitsuba.sh. Two subcommands:

  render  (run with a Python that has mitsuba): load SCENE in one Mitsuba variant and time
          `mi.render(scene, spp=N)` calls only (loading excluded). scalar_* variants: one timed
          render. llvm_*/cuda_* variants: the first render of the process (JIT compilation
          included: "cold"), then a warm-up render at low spp, then a timed render at N ("warm").
          Writes a JSON record; with --pathspace-exr also records that image's mean, so the
          table can show that both renderers produced the same picture.
  table   (any python3): read the JSON records and print a markdown table with
          samples/s = width * height * spp / seconds and the ratio pathspace / Mitsuba.
"""
import argparse
import json
import os
import platform
import sys
import time


def cmd_render(a):
    if a.variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ:
        for cand in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/llvm-19/lib/libLLVM.so"):
            if os.path.exists(cand):
                os.environ["DRJIT_LIBLLVM_PATH"] = cand
                break
    import numpy as np
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(a.variant)
    if a.threads > 0:
        dr.set_thread_count(a.threads)
    params = dict(d.split("=", 1) for d in a.D)
    t0 = time.perf_counter()
    scene = mi.load_file(a.scene, **params)
    load_s = time.perf_counter() - t0
    w, h = (int(x) for x in scene.sensors()[0].film().crop_size())

    def timed(spp, seed):
        t = time.perf_counter()
        img = mi.render(scene, spp=spp, seed=seed)
        # Evaluation is lazy in the JIT variants: the timed call must include the kernel run.
        dr.eval(img)
        dr.sync_thread()
        return time.perf_counter() - t, img

    out = dict(renderer="mitsuba", variant=a.variant, mitsuba=mi.__version__, spp=a.spp,
               width=w, height=h, load_seconds=load_s, threads=dr.thread_count(),
               loadavg_before=os.getloadavg()[0])
    jit = not a.variant.startswith("scalar")
    if jit:
        cold_s, _ = timed(a.spp, 0)
        warm_spp = max(1, min(a.warmup_spp, a.spp))
        timed(warm_spp, 1)
        warm_s, img = timed(a.spp, 2)
        out.update(seconds=warm_s, cold_seconds=cold_s, warmup_spp=warm_spp)
    else:
        s, img = timed(a.spp, 0)
        out.update(seconds=s)
    out["loadavg_after"] = os.getloadavg()[0]
    arr = np.array(img, dtype=np.float64)[..., :3]
    out["mean_rgb"] = [float(x) for x in arr.reshape(-1, 3).mean(0)]
    if a.pathspace_exr:
        ps = np.array(mi.Bitmap(a.pathspace_exr), dtype=np.float64)[..., :3]
        out["pathspace_mean_rgb"] = [float(x) for x in ps.reshape(-1, 3).mean(0)]
    with open(a.json, "w") as f:
        json.dump(out, f, indent=1)


def fmt_rate(x):
    return f"{x / 1e6:.3f} M" if x >= 1e5 else f"{x / 1e3:.1f} k"


def cmd_table(a):
    with open(a.pathspace) as f:
        ps = json.load(f)
    st = ps["stats"]
    w, h = ps["width"], ps["height"]
    spp = st["spp_min"]
    ps_rate = w * h * spp / st["seconds"]
    rows = [("pathspace", f"{ps.get('integrator', 'path')}, f32 RGB", st["seconds"], ps_rate, "1.00")]
    notes = [
        f"pathspace: {st['threads']} threads, {st['rays_per_second'] / 1e6:.2f} M rays/s "
        f"(incl. shadow rays), load {ps['load_seconds']:.2f} s, BVH {ps['bvh_build_seconds'] * 1e3:.1f} ms"
        + (f"; 1-min load average {a.pathspace_loadavg[0]} before, {a.pathspace_loadavg[1]} after"
           if a.pathspace_loadavg else "")
    ]
    means = []
    for path in a.mitsuba:
        with open(path) as f:
            m = json.load(f)
        if (m["width"], m["height"], m["spp"]) != (w, h, spp):
            sys.exit(f"{path}: {m['width']}x{m['height']} at {m['spp']} spp does not match "
                     f"pathspace's {w}x{h} at {spp} spp")
        rate = w * h * spp / m["seconds"]
        label = m["variant"]
        if "cold_seconds" in m:
            label += f" (warm: after a {m['warmup_spp']} spp warm-up)"
        rows.append((f"Mitsuba {m['mitsuba']}", label, m["seconds"], rate, f"{ps_rate / rate:.2f}"))
        if "cold_seconds" in m:
            cold = w * h * spp / m["cold_seconds"]
            rows.append((f"Mitsuba {m['mitsuba']}", f"{m['variant']} (cold: first render, JIT compile included)",
                         m["cold_seconds"], cold, f"{ps_rate / cold:.2f}"))
        notes.append(f"Mitsuba {m['variant']}: {m['threads']} threads, load {m['load_seconds']:.2f} s; "
                     f"1-min load average {m['loadavg_before']:.2f} before, {m['loadavg_after']:.2f} after")
        means.append((m["variant"], m["mean_rgb"]))
        if "pathspace_mean_rgb" in m and not any(n == "pathspace" for n, _ in means):
            means.insert(0, ("pathspace", m["pathspace_mean_rgb"]))

    print(f"scene `{a.scene_label}`, {w}x{h}, {spp} spp, {platform.node() or 'host'} "
          f"({os.cpu_count()} cores), {time.strftime('%Y-%m-%d')}")
    print()
    print("| renderer | variant | render s | samples/s | pathspace / this |")
    print("|---|---|---:|---:|---:|")
    for r, v, s, rate, ratio in rows:
        print(f"| {r} | {v} | {s:.2f} | {fmt_rate(rate)} | {ratio} |")
    print()
    for n in notes:
        print(f"- {n}")
    if means:
        print("- image means (R, G, B): " + "; ".join(
            f"{n} {', '.join(f'{c:.4f}' for c in rgb)}" for n, rgb in means))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("scene")
    r.add_argument("--variant", required=True)
    r.add_argument("--spp", type=int, required=True)
    r.add_argument("--warmup-spp", type=int, default=4)
    r.add_argument("--threads", type=int, default=0)
    r.add_argument("--pathspace-exr")
    r.add_argument("--json", required=True)
    r.add_argument("-D", action="append", default=[])
    t = sub.add_parser("table")
    t.add_argument("--pathspace", required=True, help="pathspace's --stats JSON")
    t.add_argument("--scene-label", required=True)
    t.add_argument("--pathspace-loadavg", nargs=2, help="1-min load average before and after")
    t.add_argument("mitsuba", nargs="*", help="JSON records of `render`")
    a = ap.parse_args()
    cmd_render(a) if a.cmd == "render" else cmd_table(a)


if __name__ == "__main__":
    main()
