"""`consph params CASE` and `consph run --help` read docs/conventions.md: every --set name of every case
is listed with its case default and a documented range and meaning; every run option's help is its
documented meaning."""
import json
import os

import pytest

from consph.cases import CASES
from consph.run import cli
from consph.run.docs import option_help, tables


@pytest.mark.parametrize("case", list(CASES))
def test_params_lists_every_set_name_with_its_default_and_documented_range(case, capsys):
    assert cli.main(["params", case]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [ln.split()[0] for ln in lines]
    assert names == list(CASES[case].Params.set_names())
    p = CASES[case].Params()
    for ln in lines:
        name, default = ln.split()[:2]
        # printed as --set writes it, and --set takes it back to the default (issue 31, item 9)
        assert default == cli.set_syntax(getattr(p, name)), (case, name)
        back = CASES[case].Params.from_overrides({name: cli.parse_value(default)})
        assert getattr(back, name) == getattr(p, name), (case, name, default)
        rest = ln.split(None, 4)
        assert len(rest) == 5 and rest[3] != "-" and rest[4].strip(), (case, ln)     # a range and a meaning


def test_run_help_is_the_documented_meaning(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    out = "".join(capsys.readouterr().out.split())          # argparse wraps lines (also at hyphens)
    docs = option_help("run")
    assert set(docs) >= {"CASE", "--scheme", "--resolution", "--t-end", "--out", "--set", "--checkpoint-every",
                         "--quiet"}
    for meaning in docs.values():
        assert "".join(meaning.replace("%%", "%").split()) in out


def test_tables_reads_the_document():
    t = tables()
    assert "Common parameters" in t and any(r["name"] == "cfl" for r in t["Common parameters"])


def test_version_and_python_m(capsys):
    import subprocess
    import sys
    from consph import __version__
    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"consph {__version__}"
    p = subprocess.run([sys.executable, "-m", "consph", "cases"], capture_output=True, text=True)
    assert p.returncode == 0 and "dam-break" in p.stdout


def test_unknown_set_name_suggests_the_nearest(capsys):
    assert cli.main(["run", "dam-break", "--set", "cfll=0.2"]) == 2
    err = capsys.readouterr().err
    assert "did you mean cfl?" in err and len(err.strip().splitlines()) == 1


def test_non_finite_value_is_refused_as_not_finite(capsys):
    assert cli.main(["run", "dam-break", "--set", "nu=inf"]) == 2
    assert "allowed finite, >= 0" in capsys.readouterr().err


def test_out_naming_a_file_is_refused_in_one_line(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert cli.main(["run", "dam-break", "--resolution", "8", "--t-end", "0.01", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "'--out'" in err and "a file of that name exists" in err and len(err.splitlines()) == 1


def test_a_refused_run_leaves_no_out_folder(tmp_path, capsys):
    out = tmp_path / "never"
    assert cli.main(["run", "dam-break", "--resolution", "2", "--out", str(out)]) == 2      # below the range
    assert not out.exists()


def test_out_holding_another_run_is_refused_unless_overwrite(tmp_path, capsys):
    """A second case into the same --out is refused (exit 2, one line); --overwrite removes the first run's files,
    its VTU frames and checkpoints included, before writing its own (issue 31, item 3)."""
    out = str(tmp_path / "run")
    assert cli.main(["run", "dam-break", "--scheme", "wcsph", "--resolution", "8", "--t-end", "0.05", "--out", out,
                     "--checkpoint-every", "5", "--quiet"]) == 0
    first = set(os.listdir(os.path.join(out, "vtk")))
    assert cli.main(["run", "hydrostatic", "--scheme", "wcsph", "--resolution", "8", "--t-end", "0.02", "--out", out,
                     "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "'--out'" in err and "--overwrite" in err and len(err.splitlines()) == 1
    assert json.load(open(os.path.join(out, "metrics.json")))["case"] == "dam-break"        # untouched
    assert cli.main(["run", "hydrostatic", "--scheme", "wcsph", "--resolution", "8", "--t-end", "0.02", "--out", out,
                     "--overwrite", "--quiet"]) == 0
    assert json.load(open(os.path.join(out, "metrics.json")))["case"] == "hydrostatic"
    assert not os.path.exists(os.path.join(out, "checkpoints"))                             # none of the first run's
    pvd = open(os.path.join(out, "vtk", "particles.pvd")).read()
    assert all(f in pvd for f in os.listdir(os.path.join(out, "vtk")) if f.endswith(".vtu"))  # no stale frame
    assert first                                                                             # the first run had frames


@pytest.mark.parametrize("cmd", ["restart", "sweep", "stability"])
def test_every_command_help_is_the_documented_meaning(cmd, capsys):
    with pytest.raises(SystemExit):
        cli.main([cmd, "--help"])
    out = "".join(capsys.readouterr().out.split())
    docs = option_help(cmd)
    assert docs, cmd
    for option, meaning in docs.items():
        assert "".join(meaning.replace("%%", "%").split()) in out, (cmd, option)
