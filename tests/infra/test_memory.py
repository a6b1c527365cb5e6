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


def test_precheck_extrapolates_the_particle_count_before_placing_them():
    """issue 31, item 5: the estimate from two small builds is within 15 % of the built scene's, and a resolution
    that cannot fit is refused before its particles are placed (it raised numpy's MemoryError at N = 100000)."""
    from consph.cases import get_case
    from consph.run import memory
    from consph.schemes import get_scheme
    for case, scheme, N in (("dam-break", "constrained", 200), ("dam-break-3d", "wcsph", 40)):
        c = get_case(case)
        p = c.Params().for_scheme(scheme)
        cls = get_scheme(scheme)
        pre = memory.precheck(lambda n: c.scene(p, n), cls, 0.3, N, probe=8, have=1e18)
        built = memory.estimate(cls, c.scene(p, N), 0.3)
        assert abs(pre / built - 1) < 0.15, (case, pre, built)
        with pytest.raises(ParameterError, match="resolution"):
            memory.precheck(lambda n: c.scene(p, n), cls, 0.3, N, probe=8, have=0.5 * built)


def test_run_of_an_impossible_resolution_is_refused_not_allocated(tmp_path):
    from consph.run.simulate import run_case
    with pytest.raises(ParameterError, match="extrapolated"):
        run_case("dam-break", resolution=100000, out=str(tmp_path / "big"))
    assert not (tmp_path / "big").exists()
