"""Reference data of the cases (package data, ``consph/cases/data``) and the errors of a run against them."""
from importlib.resources import files

import numpy as np

DATA = files("consph.cases") / "data"


def load_reference(name):
    """(name, source line, T, value) of a reference CSV of consph/cases/data (line 1 cites it)."""
    res = DATA / (name + ".csv")
    if not res.is_file():
        raise FileNotFoundError(f"reference data {name}.csv not found in {DATA}")
    with res.open("r", encoding="utf-8") as fh:
        source = fh.readline().lstrip("# ").strip()
        arr = np.loadtxt(fh, delimiter=",", skiprows=1)
    return name, source, arr[:, 0], arr[:, 1]


def _series(rows, key):
    return np.array([r["T"] for r in rows]), np.array([r[key] for r in rows])


# the key of a compare function's result holding {error name: why it is None} (the runner moves it to metrics.json
# "not_measured"); a run that covers too little of a reference reports no error against it, not a perfect one
NOT_MEASURED = "_not_measured"
MIN_POINTS = 3
MIN_COVER = 0.5


def covers_too_little(T, Te):
    """The reason a run sampled at times ``T`` cannot be compared with a reference sampled at ``Te`` (its window), or
    "" when it can: at least MIN_POINTS reference points inside the run and MIN_COVER of the window covered."""
    if len(Te) == 0:
        return "the reference has no point in the window"
    inside = int(np.count_nonzero((Te >= T[0]) & (Te <= T[-1])))
    span = float(Te.max() - Te.min())
    cover = (min(T[-1], Te.max()) - max(T[0], Te.min())) / span if span > 0 else float(inside > 0)
    if inside < MIN_POINTS or cover < MIN_COVER:
        return (f"the run (to T = {T[-1]:.4g}) covers {inside} of the reference's {len(Te)} points and {max(cover, 0):.0%} "
                f"of its window [{Te.min():.4g}, {Te.max():.4g}]; at least {MIN_POINTS} points and {MIN_COVER:.0%} needed")
    return ""


def compare_front(rows, refs, T_max):
    """RMS and max relative error of Z(T) for T <= T_max against each front data set.

    Also the time shift dT (in T units, sim later by dT when positive) that minimises the
    RMS error: a start delay (Martin & Moyce's gate) shows up here instead of being tuned away.
    """
    T, Z = _series(rows, "Z")
    out = {}
    for name, _, Te, Ze in refs:
        m = (Te <= T_max) & (Te >= T[0]) & (Te <= T[-1])
        short = covers_too_little(T, Te[Te <= T_max])
        if short:
            keys = [f"front_{k}_{name}" for k in ("rms_rel", "max_rel", "best_shift_T")]
            out.update({k: None for k in keys})
            out.setdefault(NOT_MEASURED, {}).update({k: short for k in keys})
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
        short = covers_too_little(T, Te[me])
        if short or not (np.any(ms) and np.any(me)):
            keys = [f"{key}_peak_T", f"{key}_peak_P", f"{key}_peak_T_rel_{name}", f"{key}_peak_P_rel_{name}",
                    f"{key}_rms_{name}"]
            out.update({k: None for k in keys})
            out.setdefault(NOT_MEASURED, {}).update({k: short or "no sample in the peak window" for k in keys})
            continue
        i, j = np.argmax(np.where(ms, P, -np.inf)), np.argmax(np.where(me, Pe, -np.inf))
        out[f"{key}_peak_T"], out[f"{key}_peak_P"] = float(T[i]), float(P[i])
        out[f"{key}_peak_T_rel_{name}"] = float((T[i] - Te[j]) / Te[j])
        out[f"{key}_peak_P_rel_{name}"] = float((P[i] - Pe[j]) / Pe[j])
        mr = (Te >= T_rms[0]) & (Te <= T_rms[1]) & (Te <= T[-1])
        short = covers_too_little(T, Te[(Te >= T_rms[0]) & (Te <= T_rms[1])])
        if short:
            out[f"{key}_rms_{name}"] = None
            out.setdefault(NOT_MEASURED, {})[f"{key}_rms_{name}"] = short
        elif np.any(mr):
            out[f"{key}_rms_{name}"] = float(np.sqrt(np.mean((np.interp(Te[mr], T, P) - Pe[mr]) ** 2)))
    return out
