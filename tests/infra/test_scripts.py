"""Every script of validation/, benchmarks/ and paper_figures/ imports without running.

The validation and benchmark scripts are run as ``python validation/X.py``: each is
loaded here from its file the same way (its own folder first on ``sys.path``, so that
``import study`` finds the sibling) but under a name other than ``__main__``, so the
``if __name__ == "__main__":`` block must not run.  paper_figures is a package
(``python -m paper_figures``): its modules are imported as ``paper_figures.X``.

Work at import time is caught: parsing the command line (ArgumentParser.parse_args)
fails the test, and so does a file or folder written into the working directory or
the script's folder.  The id of each test is the script's path, and a failing import
names it.
"""
import argparse
import glob
import importlib
import importlib.util
import os
import sys
import traceback

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SCRIPT_DIRS = ("validation", "benchmarks")


def _rel(path):
    return os.path.relpath(path, ROOT).replace(os.sep, "/")


SCRIPTS = sorted(_rel(p) for d in SCRIPT_DIRS for p in glob.glob(os.path.join(ROOT, d, "*.py")))
PACKAGE_MODULES = sorted("paper_figures" if n == "__init__" else f"paper_figures.{n}"
                         for n in (os.path.splitext(os.path.basename(p))[0]
                                   for p in glob.glob(os.path.join(ROOT, "paper_figures", "*.py"))))


def _listing(*dirs):
    return {d: sorted(os.listdir(d)) for d in dirs}


@pytest.fixture
def guarded(monkeypatch, tmp_path):
    """Run the import in an empty working directory, with the command line left unparsed."""
    def refuse(self, *a, **k):
        raise AssertionError(f"{self.prog}: parses its command line at import time "
                             f"(its main is not behind `if __name__ == \"__main__\":`)")

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", refuse)
    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", refuse)
    monkeypatch.setattr(sys, "argv", ["imported-by-test_scripts"])
    monkeypatch.chdir(tmp_path)
    saved_path = list(sys.path)
    before = set(sys.modules)
    yield tmp_path
    sys.path[:] = saved_path
    # forget the script folders' own modules (study, vtu, ...) imported here, so that
    # they do not leak into other tests under these top-level names
    folders = tuple(os.path.join(ROOT, d) + os.sep for d in SCRIPT_DIRS)
    for name in set(sys.modules) - before:
        f = getattr(sys.modules[name], "__file__", None) or ""
        if name.startswith("_script_") or os.path.abspath(f).startswith(folders):
            del sys.modules[name]


def _fail(what, exc):
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__, limit=-6))
    pytest.fail(f"importing {what} failed: {type(exc).__name__}: {exc}\n{tb}", pytrace=False)


@pytest.mark.parametrize("script", SCRIPTS)
def test_script_imports(script, guarded):
    path = os.path.join(ROOT, script)
    folder = os.path.dirname(path)
    watched = _listing(str(guarded), folder)
    name = "_script_" + script[:-3].replace("/", "_")
    sys.path.insert(0, folder)            # what `python validation/X.py` does
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:          # SystemExit too: a script that exits on import
        _fail(script, exc)
    assert module.__name__ != "__main__"
    assert _listing(str(guarded), folder) == watched, f"importing {script} wrote files"


@pytest.mark.parametrize("module", PACKAGE_MODULES)
def test_paper_figures_imports(module, guarded, monkeypatch):
    monkeypatch.syspath_prepend(ROOT)
    folder = os.path.join(ROOT, "paper_figures")
    watched = _listing(str(guarded), folder)
    try:
        importlib.import_module(module)
    except BaseException as exc:
        _fail(f"{module} ({_rel(os.path.join(folder, module.split('.')[-1] + '.py'))})", exc)
    assert _listing(str(guarded), folder) == watched, f"importing {module} wrote files"


def test_found_the_scripts():
    assert any(s.startswith("validation/") for s in SCRIPTS)
    assert any(s.startswith("benchmarks/") for s in SCRIPTS)
    assert "paper_figures.__main__" in PACKAGE_MODULES
