"""The memory estimate and the refusal of a run that cannot fit (issue 16, item 6)."""
import numpy as np
import pytest

from consph.cases import get_case
from consph.errors import ParameterError
from consph.run import memory
from consph.run.simulate import run_case
from consph.schemes import get_scheme


def _held(sim):
    """Bytes of the arrays the scheme holds (its own, its neighbour lists', its solver's)."""
    seen, total = set(), 0
    objs = [sim, sim.neighbours.nl] + ([sim.solver] if hasattr(sim, "solver") else [])
    for o in objs:
        for v in vars(o).values():
            if isinstance(v, np.ndarray) and id(v) not in seen:
                seen.add(id(v))
                total += v.nbytes
    return total


@pytest.mark.parametrize("scheme", ["wcsph", "constrained"])
def test_estimate_covers_the_arrays_a_run_holds(scheme):
    c = get_case("dam-break")
    p = c.Params()
    s = c.scene(p, 16)
    cls = get_scheme(scheme)
    sim = cls.from_case(s, p)
    for _ in range(3):
        sim.step(sim.stable_dt())
    est = memory.estimate(cls, s, cls.default_skin()) - memory.BASE
    held = _held(sim)
    assert held <= est <= 6 * held, (held, est)


def test_a_run_too_large_is_refused_before_it_allocates(tmp_path, monkeypatch):
    monkeypatch.setattr(memory, "available", lambda: 300e6)       # 50 MB beyond the interpreter's share
    with pytest.raises(ParameterError, match="resolution") as e:
        run_case(case="dam-break", scheme="constrained", resolution=400, t_end=0.01, out=str(tmp_path))
    assert "GiB" in str(e.value)
    run_case(case="dam-break", scheme="wcsph", resolution=8, t_end=0.002, out=str(tmp_path / "small"))
