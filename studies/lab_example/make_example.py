"""Write the SYNTHETIC example raw data of ``calibrate lab`` (seeded, reproducible).

Nothing here is a real measurement.  The numbers are drawn around the published means of
Study A (bare cotton seed, see docs/sources.md) so that the example looks plausible:
axes near 9.32 / 5.00 / 4.57 mm, density near 954 kg/m^3, restitution near 0.46 from a
150 mm drop, sliding and rolling friction near 0.51 and 0.21, a stacking angle near 24.9 deg.
The compression records follow Hertz' law (ASAE S368.4) for a made-up modulus of 35 MPa,
Poisson 0.19, between flat plates across the seed thickness, plus noise, so the example
also shows that the reduction recovers the modulus it was generated with.

Run:  python studies/lab_example/make_example.py   (rewrites the files next to it)
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # the repository root, for calibrate/dem

from calibrate.lab import elastic_modulus_asae  # noqa: E402

SEED = 20240501
HEADER = "# SYNTHETIC example data written by make_example.py (seed {seed}); not a measurement\n"

E_TRUE_PA = 35e6        # made up, for the compression records
POISSON = 0.19
MEAN_AXES_MM = (9.32, 5.00, 4.57)  # Study A means; the contours below are drawn from them


def write_csv(path, columns, rows, fmt):
    with open(path, "w", newline="") as fh:
        fh.write(HEADER.format(seed=SEED))
        fh.write(",".join(columns) + "\n")
        for r in rows:
            fh.write(",".join(f.format(v) for f, v in zip(fmt, r)) + "\n")


def axes(rng, n=100):
    # a common size factor plus independent shape noise: axes are positively correlated
    size = rng.normal(1.0, 0.035, n)
    L = MEAN_AXES_MM[0] * size * rng.normal(1.0, 0.03, n)
    W = MEAN_AXES_MM[1] * size * rng.normal(1.0, 0.04, n)
    T = MEAN_AXES_MM[2] * size * rng.normal(1.0, 0.04, n)
    write_csv(HERE / "axes.csv", ["seed", "length_mm", "width_mm", "thickness_mm"],
              zip(range(1, n + 1), L, W, T), ["{}", "{:.2f}", "{:.2f}", "{:.2f}"])


def density(rng, n=6):
    mass = rng.uniform(9.0, 11.0, n)
    rho = rng.normal(954.0, 8.0, n)
    vol = mass / rho * 1000.0  # ml
    write_csv(HERE / "density.csv", ["sample", "mass_g", "displaced_volume_ml"],
              zip(range(1, n + 1), mass, vol), ["{}", "{:.3f}", "{:.2f}"])


def drop(rng, n=10, H=150.0):
    e = rng.normal(0.46, 0.03, n)
    write_csv(HERE / "drop.csv", ["pair", "repeat", "drop_height_mm", "rebound_height_mm"],
              [("seed-steel", i + 1, H, H * ei**2) for i, ei in enumerate(e)],
              ["{}", "{}", "{:.1f}", "{:.1f}"])


def tilt(rng, n=10):
    rows = []
    for motion, mu, sd in (("sliding", 0.51, 0.03), ("rolling", 0.21, 0.02)):
        for i in range(n):
            rows.append(("seed-steel", motion, i + 1, math.degrees(math.atan(rng.normal(mu, sd)))))
    write_csv(HERE / "tilt.csv", ["pair", "motion", "repeat", "angle_deg"], rows,
              ["{}", "{}", "{}", "{:.1f}"])


def contours(rng):
    """The seed's L-T section as contour points and its W-T section as a photo."""
    L, W, T = MEAN_AXES_MM
    t = np.sort(rng.random(360)) * 2 * np.pi
    x = L / 2 * np.cos(t) + rng.normal(0, 0.01, t.size)
    y = T / 2 * np.sin(t) + rng.normal(0, 0.01, t.size)
    write_csv(HERE / "contour_LT.csv", ["x_mm", "y_mm"], zip(x, y), ["{:.4f}", "{:.4f}"])
    px = 0.01  # mm per pixel
    h, w = int(T / px) + 80, int(W / px) + 80
    yy, xx = np.mgrid[0:h, 0:w]
    inside = ((xx + 0.5 - w / 2) / (W / 2 / px)) ** 2 + ((yy + 0.5 - h / 2) / (T / 2 / px)) ** 2 <= 1
    img = np.where(inside, 70.0, 215.0) + rng.normal(0, 12, inside.shape)
    Image.fromarray(np.clip(img, 0, 255).astype(np.uint8)).save(HERE / "contour_WT.png")
    # the radii the reduction should find: a^2 / b of each section
    return ((L / 2) ** 2 / (T / 2) * 1e-3, (W / 2) ** 2 / (T / 2) * 1e-3)


def compression(rng, radii, n_seeds=5):
    rows = []
    for s in range(1, n_seeds + 1):
        E = rng.normal(E_TRUE_PA, 3e6)
        # invert the standard's formula: F = E D^1.5 / (0.338 (1 - mu^2) (...)^1.5)
        C = E / elastic_modulus_asae(1.0, 1.0, POISSON, radii)  # N per m^1.5
        for d in np.arange(0.0, 0.81, 0.02):
            f = C * (d * 1e-3) ** 1.5 * (1 + rng.normal(0, 0.01)) if d > 0 else 0.0
            rows.append((s, d, max(f, 0.0)))
    write_csv(HERE / "compression.csv", ["seed", "deformation_mm", "force_N"], rows,
              ["{}", "{:.3f}", "{:.4f}"])


def pile_photos(rng, n=5, angle=24.9, px_mm=0.1):
    """Side photos of a cone pile (dark seed on a light background) on the image bottom."""
    names = []
    for k in range(1, n + 1):
        a = rng.normal(angle, 0.5)
        h, w = 320, 900
        half = 380 + rng.integers(-10, 10)
        yy, xx = np.mgrid[0:h, 0:w]
        cx = w / 2 + rng.normal(0, 5)
        prof = (half - np.abs(xx + 0.5 - cx)) * math.tan(math.radians(a))
        prof = np.minimum(prof, prof.max() - 5) + rng.normal(0, 1.5, w)[None, :]  # rounded top, seed bumps
        inside = (h - 0.5 - yy) < prof
        img = np.where(inside, 65.0, 205.0)[:, :, None] + rng.normal(0, 18, (h, w, 3))
        name = f"pile_{k}.png"
        Image.fromarray(np.clip(img, 0, 255).astype(np.uint8)).save(HERE / name)
        names.append(name)
    return names


def raw_yaml(photos):
    text = f"""# SYNTHETIC example raw data for `calibrate lab` (written by make_example.py, seed {SEED}).
# Paths are relative to this file.  Run:  calibrate lab studies/lab_example/raw.yaml
name: cotton seed (synthetic example, around Study A)
poisson_ratio: {POISSON}
axes: axes.csv
density:
  displacement: density.csv
  thousand_seed_mass_g: [71.6, 72.3, 71.1]
  model_void_fraction: 0.1025        # 440 spheres of 0.35 mm fill ~90 % of the seed (Study A: 954 -> 1063)
restitution: drop.csv
friction: tilt.csv
compression:
  file: compression.csv
  fit_range_mm: [0.05, 0.6]
  at_deformation_mm: 0.6
  contours:
    - contour_LT.csv
    - {{file: contour_WT.png, pixel_size_mm: 0.01}}
piles:
  stacking_angle:
    kind: cone
    photos: [{", ".join(photos)}]
    pixel_size_mm: 0.1
"""
    (HERE / "raw.yaml").write_text(text)


def main():
    rng = np.random.default_rng(SEED)
    axes(rng)
    density(rng)
    drop(rng)
    tilt(rng)
    radii = contours(rng)
    compression(rng, radii)
    raw_yaml(pile_photos(rng))
    print(f"wrote the synthetic example into {HERE}")


if __name__ == "__main__":
    main()
