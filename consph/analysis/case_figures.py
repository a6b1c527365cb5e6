"""The pictures a case run writes into its output folder (PNG), drawn from the run's rows and snapshots.

matplotlib is imported on the first drawing, not with this module: a run that draws nothing never
loads it.  The sweep figures are consph.analysis.figures.
"""
import numpy as np


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _series(rows, key):
    return np.array([r["T"] for r in rows]), np.array([r[key] for r in rows])


def draw_histories(path, rows, case, refs):
    """Front Z(T) and probe pressures P(T) against the case's reference data (PNG).

    ``refs``: the (name, source, T, value) of each of ``case.references``
    (consph.cases.references.load_reference).
    """
    plt = _plt()
    probes = [k for k in rows[0] if k.startswith("p_")]
    fig, axes = plt.subplots(1, 2 if probes else 1, figsize=(10 if probes else 5, 4), squeeze=False)
    axes = axes[0]
    T, Z = _series(rows, "Z")
    axes[0].plot(T, Z, "k-", label="consph")
    for k in probes:
        axes[1].plot(T, _series(rows, k)[1] / (1000.0 * 9.81 * case.height), label=f"consph {k}")
    for name, src, Te, Ve in refs:
        if "pressure" in name:
            axes[1].plot(Te, Ve, "o", ms=3, label=name)
        else:
            keep = Te <= T[-1]
            axes[0].plot(Te[keep], Ve[keep], "o", ms=3, label=name)
    axes[0].set(xlabel="T", ylabel="Z = x_front / length", title=f"{case.name}: surge front")
    if probes:
        axes[1].set(xlabel="T", ylabel="p / (rho g H)", title="downstream wall pressure")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def draw_snapshots(path, snaps):
    """Particles coloured by pressure at the snapshot times (PNG)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(snaps), figsize=(3.6 * len(snaps), 3.0), squeeze=False)
    pmax = max(float(np.percentile(s["p"][s["kind"] == 0], 99)) for s in snaps) or 1.0   # spikes clipped
    for ax, s in zip(axes[0], snaps):
        f = s["kind"] == 0
        ax.scatter(s["x"][~f, 0], s["x"][~f, 1], s=1, c="0.6", linewidths=0)
        sc = ax.scatter(s["x"][f, 0], s["x"][f, 1], s=2, c=s["p"][f], cmap="viridis", vmin=0, vmax=pmax,
                        linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(f"T = {s['T']:.2f}", fontsize=9)
        ax.set_xticks([]), ax.set_yticks([])
    fig.colorbar(sc, ax=axes[0].tolist(), label="p (Pa)", shrink=0.8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
