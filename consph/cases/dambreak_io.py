"""Dam-break histories against experiments: reference data, error measures, pictures."""
import os

import numpy as np

DATA_DIRS = (os.path.join(os.path.dirname(__file__), "..", "..", "validation", "data"),)


def load_reference(name):
    """(name, source line, T, value) of a reference CSV of validation/data (line 1 cites it)."""
    for d in DATA_DIRS:
        path = os.path.join(d, name + ".csv")
        if os.path.exists(path):
            with open(path) as fh:
                source = fh.readline().lstrip("# ").strip()
            arr = np.loadtxt(path, delimiter=",", skiprows=2)
            return name, source, arr[:, 0], arr[:, 1]
    raise FileNotFoundError(f"reference data {name}.csv not found in {DATA_DIRS}")


def _series(rows, key):
    return np.array([r["T"] for r in rows]), np.array([r[key] for r in rows])


def compare_front(rows, refs, T_max):
    """RMS and max relative error of Z(T) for T <= T_max against each front data set.

    Also the time shift dT (in T units, sim later by dT when positive) that minimises the
    RMS error: a start delay (Martin & Moyce's gate) shows up here instead of being tuned away.
    """
    T, Z = _series(rows, "Z")
    out = {}
    for name, _, Te, Ze in refs:
        m = (Te <= T_max) & (Te >= T[0]) & (Te <= T[-1])
        if not np.any(m):
            continue
        rel = (np.interp(Te[m], T, Z) - Ze[m]) / Ze[m]
        out[f"front_rms_rel_{name}"] = float(np.sqrt(np.mean(rel ** 2)))
        out[f"front_max_rel_{name}"] = float(np.max(np.abs(rel)))
        shifts = np.linspace(-1.0, 1.0, 401)
        rms = [np.sqrt(np.mean(((np.interp(Te[m] + s, T, Z) - Ze[m]) / Ze[m]) ** 2)) for s in shifts]
        out[f"front_best_shift_T_{name}"] = float(-shifts[int(np.argmin(rms))])
    return out


def compare_pressure(rows, data, rho_g_H, T_peak, T_rms):
    """First peak (largest value for T in T_peak) and RMS error over T_rms, P = p / (rho g H)."""
    out = {}
    for frac, (name, _, Te, Pe) in data.items():
        key = f"p_{frac:g}"
        if key not in rows[0]:
            continue
        T, P = _series(rows, key)
        P = P / rho_g_H
        ms, me = (T >= T_peak[0]) & (T <= T_peak[1]), (Te >= T_peak[0]) & (Te <= T_peak[1])
        if not (np.any(ms) and np.any(me)):
            continue
        i, j = np.argmax(np.where(ms, P, -np.inf)), np.argmax(np.where(me, Pe, -np.inf))
        out[f"{key}_peak_T"], out[f"{key}_peak_P"] = float(T[i]), float(P[i])
        out[f"{key}_peak_T_rel_{name}"] = float((T[i] - Te[j]) / Te[j])
        out[f"{key}_peak_P_rel_{name}"] = float((P[i] - Pe[j]) / Pe[j])
        mr = (Te >= T_rms[0]) & (Te <= T_rms[1]) & (Te <= T[-1])
        if np.any(mr):
            out[f"{key}_rms_{name}"] = float(np.sqrt(np.mean((np.interp(Te[mr], T, P) - Pe[mr]) ** 2)))
    return out


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def draw_histories(path, rows, case, p):
    """Front Z(T) and probe pressures P(T) against the case's reference data (PNG)."""
    plt = _plt()
    probes = [k for k in rows[0] if k.startswith("p_")]
    fig, axes = plt.subplots(1, 2 if probes else 1, figsize=(10 if probes else 5, 4), squeeze=False)
    axes = axes[0]
    T, Z = _series(rows, "Z")
    axes[0].plot(T, Z, "k-", label="consph")
    for k in probes:
        axes[1].plot(T, _series(rows, k)[1] / (1000.0 * 9.81 * case.height), label=f"consph {k}")
    for ref in case.references:
        name, src, Te, Ve = load_reference(ref)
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


def draw_snapshots(path, snaps, case, p):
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
