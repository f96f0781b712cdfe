#!/usr/bin/env python3
"""Compare a render against a reference EXR: image means, block means in units of the combined
standard error (needs the reference's .var.exr and optionally ours), and relative MSE.

usage: compare_exr.py OURS.exr REF.exr [--block 16] [--ours-var OURS.var.exr]
Needs numpy and mitsuba (for EXR reading): pip install mitsuba numpy
"""
import argparse
import numpy as np
import mitsuba as mi

mi.set_variant("scalar_rgb")


def load(p):
    return np.array(mi.Bitmap(p), dtype=np.float64)[..., :3]


ap = argparse.ArgumentParser()
ap.add_argument("ours")
ap.add_argument("ref")
ap.add_argument("--block", type=int, default=16)
ap.add_argument("--ours-var")
a = ap.parse_args()
o, r = load(a.ours), load(a.ref)
rv_path = a.ref[:-4] + ".var.exr"
try:
    rv = load(rv_path)
except Exception:
    rv = np.zeros_like(r)
ov = load(a.ours_var) if a.ours_var else np.zeros_like(o)
print("mean ours", o.mean(axis=(0, 1)), "ref", r.mean(axis=(0, 1)), "ratio", o.mean(axis=(0, 1)) / r.mean(axis=(0, 1)))
b = a.block
h, w = r.shape[:2]
def blocks(x):
    return x[: h // b * b, : w // b * b].reshape(h // b, b, w // b, b, 3).mean(axis=(1, 3))
ob, rb = blocks(o), blocks(r)
vb = (blocks(ov) + blocks(rv)) / (b * b)
z = np.abs(ob - rb) / np.sqrt(np.maximum(vb, 1e-30))
rel = np.abs(ob - rb) / np.maximum(np.abs(rb), 1e-4)
print(f"blocks {b}px: worst rel {rel.max():.4f}, worst z {z.max():.2f} (at {np.unravel_index(z.argmax(), z.shape)}), mean z {z.mean():.2f}")
relmse = np.mean((o - r) ** 2 / (r ** 2 + 1e-2))
print(f"relMSE {relmse:.5g}")
