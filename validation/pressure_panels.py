"""The raw particle pressure of several runs side by side, one panel per variant, on one colour scale (the first
panel's 99th percentile): a speckled panel is noise, whatever its mean.

Reads ``ROOT/<variant>_0/vtk/particles.pvd`` (what ``validation/formulations.py --out OUT`` writes into
``OUT/<case>_<N>``) and draws the frame nearest ``--frac`` of each run's last output time.

    python validation/pressure_panels.py ROOT OUT.png [--variants wcsph,projection,spook,df,df_trapezoidal,df_lps] [--frac 0.57]
"""
import argparse
import os
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vtu  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("root")
    ap.add_argument("out")
    ap.add_argument("--variants", default="wcsph,projection,spook,df,df_trapezoidal,df_lps")
    ap.add_argument("--frac", type=float, default=2.0 / 3.5, help="the frame's time as a fraction of the last output's")
    a = ap.parse_args(argv)
    variants = a.variants.split(",")
    ncols = min(3, len(variants))
    nrows = -(-len(variants) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.0 * nrows), constrained_layout=True, squeeze=False)
    for ax in axes.ravel()[len(variants):]:
        ax.set_visible(False)
    vmax = None
    for ax, v in zip(axes.ravel(), variants):
        ser = vtu.series(os.path.join(a.root, f"{v}_0", "vtk", "particles.pvd"))
        t, path = ser[min(range(len(ser)), key=lambda i: abs(ser[i][0] - ser[-1][0] * a.frac))]
        arr = vtu.read(path)
        x, p = arr["points"], arr["p"]
        fl = arr["kind"] == 0
        vmax = np.percentile(p[fl], 99) if vmax is None else vmax
        sc = ax.scatter(x[fl, 0], x[fl, 1], c=p[fl], s=1.2 if fl.sum() > 2000 else 6, cmap="viridis", vmin=0, vmax=vmax)
        ax.set_aspect("equal")
        ax.set_title(f"{v}, t = {t:.3f} s")
        ax.set_xticks([])
        ax.set_yticks([])
        plt.colorbar(sc, ax=ax, shrink=0.7, label="p (Pa)")
    fig.savefig(a.out, dpi=100)


if __name__ == "__main__":
    main()
