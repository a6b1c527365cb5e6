"""A non-editable install works: the package, its data files and the ``consph`` script.

Builds the working tree's package into a fresh virtual environment (offline: no
download, no build isolation) and runs ``consph run dam-break`` from an empty
working directory with that environment's console script.

The new environment is made with ``python -m venv --system-site-packages``; since
the interpreter running the tests may itself be a venv whose base lacks numpy,
numba, scipy, osqp, ..., a .pth file in the new environment lists the running
interpreter's site-packages.  A directory named by a .pth line is only appended to
``sys.path``: the .pth files inside it are not processed, so the editable install's
finder (``__editable__*consph*.pth`` in the development venv) is not installed in the
new environment, and its own site-packages come first on ``sys.path`` anyway; the
test checks that ``import consph`` finds the installed copy.

How it is installed:

- ``pip install --no-deps --no-build-isolation --no-index --ignore-installed`` of a
  copy of the sources (a copy, so that the build writes no build/ or egg-info into
  the repository), when the running environment can build a wheel offline:
  setuptools >= 70.1 (bdist_wheel built in) or the ``wheel`` package.
  ``--ignore-installed`` keeps pip from even trying to uninstall the development
  venv's editable consph, which it sees through the .pth file.
- otherwise (setuptools < 70.1 without ``wheel``, as a venv made by Python 3.11
  has), setuptools' own non-editable install of the same copy
  (``setup.py install --single-version-externally-managed``, what pip did for
  projects before PEP 517): the same setuptools configuration (packages, package
  data, console script) into the same place.

The first run compiles numba's kernels from cold (the cache lives in __pycache__ next
to the installed sources); a second process then loads every specialisation from that
cache without compiling and ends in the same state.
"""
import glob
import importlib.util
import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig

import numpy as np

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
RUN = ["run", "dam-break", "--resolution", "8", "--t-end", "0.01", "--quiet"]
TIMEOUT = 900          # s, per subprocess: a hung step fails instead of hanging the suite


def _run(cmd, cwd, env, what):
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT)
    if p.returncode != 0:
        pytest.fail(f"{what} failed (exit status {p.returncode}): {' '.join(map(str, cmd))}\n"
                    f"--- stdout\n{p.stdout[-4000:]}\n--- stderr\n{p.stderr[-6000:]}", pytrace=False)
    return p


def _can_build_wheel():
    """bdist_wheel reachable offline: setuptools >= 70.1 has it, older ones need ``wheel``."""
    return (importlib.util.find_spec("setuptools.command.bdist_wheel") is not None
            or importlib.util.find_spec("wheel") is not None)


def _copy_sources(dst):
    """The files the build reads: the top-level files (pyproject.toml, README.md, LICENSE, ...) and consph/."""
    os.makedirs(dst)
    for name in os.listdir(ROOT):
        if os.path.isfile(os.path.join(ROOT, name)):
            shutil.copy2(os.path.join(ROOT, name), dst)
    shutil.copytree(os.path.join(ROOT, "consph"), os.path.join(dst, "consph"),
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info"))


def _venv_paths(venv):
    scheme = "venv" if "venv" in sysconfig.get_scheme_names() else ("nt" if os.name == "nt" else "posix_prefix")
    paths = sysconfig.get_paths(scheme=scheme, vars={"base": venv, "platbase": venv})
    return paths["purelib"], paths["scripts"]


def _parent_dirs():
    """The running interpreter's package folders (numpy, numba, scipy, osqp, pip, setuptools, ...).

    Its site-packages, then the other folders on its sys.path (those that .pth files
    added, which the new venv would not process), less the standard library, any
    folder holding a consph package (the repository) and the repository's other
    folders (tests/, which pytest inserts).
    """
    stdlib = {os.path.realpath(sysconfig.get_paths()[k]) for k in ("stdlib", "platstdlib")}
    out = []
    user = [site.getusersitepackages()] if site.ENABLE_USER_SITE else []
    for p in site.getsitepackages() + user + sys.path:
        if not p or not os.path.isdir(p) or os.path.exists(os.path.join(p, "consph", "__init__.py")):
            continue                # a folder with a consph package in it (the repository) would shadow the install
        if _under(p, ROOT) and not {"site-packages", "dist-packages"} & set(os.path.normpath(p).split(os.sep)):
            continue                # tests/ and the like (a development venv inside the repository is kept)
        real = os.path.realpath(p)
        if real in stdlib or real in out or (os.path.dirname(real) in stdlib and os.path.basename(real) == "lib-dynload"):
            continue
        out.append(real)
    return out


def _under(path, folder):
    path, folder = os.path.realpath(path), os.path.realpath(folder)
    return os.path.commonpath([path, folder]) == folder


@pytest.mark.slow
def test_non_editable_install_runs_dam_break(tmp_path):
    if importlib.util.find_spec("setuptools") is None:
        pytest.skip("setuptools is not importable in the test environment: nothing to build the package offline")
    if importlib.util.find_spec("venv") is None:
        pytest.skip("the venv module is absent from this Python")
    base_python = getattr(sys, "_base_executable", None) or sys.executable
    venv = tmp_path / "venv"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    env["PIP_NO_INPUT"] = "1"

    _run([base_python, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], tmp_path, env,
         "creating the virtual environment")
    purelib, scripts = _venv_paths(str(venv))
    python = os.path.join(scripts, "python")
    assert os.path.isdir(purelib), purelib
    with open(os.path.join(purelib, "_consph_test_parent_env.pth"), "w") as fh:
        fh.write("\n".join(_parent_dirs()) + "\n")

    src = tmp_path / "src"
    _copy_sources(str(src))
    if _can_build_wheel():
        _run([python, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index", "--ignore-installed",
              "-q", str(src)], src, env, "pip install (non-editable)")
    else:
        print("no bdist_wheel offline (setuptools < 70.1 and no 'wheel' package): installing with setuptools' "
              "own non-editable install instead of pip")
        _run([python, "-c", "from setuptools import setup; setup()", "-q", "install",
              "--single-version-externally-managed", "--record", str(tmp_path / "installed.txt")],
             src, env, "setuptools install (non-editable)")

    work = tmp_path / "work"
    work.mkdir()
    # the imported consph is the installed copy, not the repository (nor the editable finder)
    where = _run([python, "-c", "import consph; print(consph.__file__)"], work, env, "import consph").stdout.strip()
    assert _under(where, purelib), f"consph imported from {where}, not from the new venv's {purelib}"
    assert not _under(where, ROOT), f"consph imported from the repository: {where}"
    installed = os.path.join(purelib, "consph")
    data = glob.glob(os.path.join(installed, "cases", "data", "*.csv"))
    repo_data = glob.glob(os.path.join(ROOT, "consph", "cases", "data", "*.csv"))
    assert len(data) == len(repo_data), f"package data: installed {sorted(map(os.path.basename, data))}, " \
                                        f"repository {sorted(map(os.path.basename, repo_data))}"

    script = os.path.join(scripts, "consph")
    assert os.path.isfile(script), f"no console script {script}"
    out = tmp_path / "out"
    p = _run([script, *RUN, "--out", str(out)], work, env, "consph run dam-break")
    metrics = out / "metrics.json"
    assert metrics.is_file(), f"no {metrics}; stdout:\n{p.stdout}\nstderr:\n{p.stderr}"
    m = json.loads(metrics.read_text())
    assert m["status"] == "ok", m
    assert m["n_steps"] > 0 and m["compile"]["n_compilations"] > 0
    # numba cached the kernels next to the installed sources: the run's code was the installed copy
    assert glob.glob(os.path.join(installed, "**", "__pycache__", "*.nbi"), recursive=True), \
        f"no numba cache index under {installed}"
    assert not os.listdir(work), f"the run wrote into its working directory: {os.listdir(work)}"
    # a second process finds every specialisation in numba's disk cache: it runs without compiling,
    # and ends in the same state, bit for bit
    out2 = tmp_path / "out2"
    _run([script, *RUN, "--out", str(out2)], work, env, "consph run dam-break (second process)")
    m2 = json.loads((out2 / "metrics.json").read_text())
    assert m2["status"] == "ok" and m2["compile"]["n_compilations"] == 0, m2["compile"]
    with np.load(out / "final.npz") as a, np.load(out2 / "final.npz") as b:
        for k in a.files:
            assert a[k].tobytes() == b[k].tobytes(), k
