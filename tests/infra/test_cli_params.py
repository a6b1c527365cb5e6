"""`consph params CASE` and `consph run --help` read docs/conventions.md: every --set name of every case
is listed with its case default and a documented range and meaning; every run option's help is its
documented meaning."""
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
        assert default == str(getattr(p, name)).split()[0], (case, name)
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
