"""The README's lists are the registries' (issue 31, item 10): its case list is CASES, its --set list names every
common and constrained-scheme parameter."""
import os
import re

from consph.cases import CASES
from consph.cases.base import CaseParams
from consph.schemes.constrained.params import ConstrainedOptions
from consph.schemes.params import StepParams

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
README = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()


def _paragraph(start):
    i = README.index(start)
    return README[i:README.index("\n\n", i) if "\n\n" in README[i:] else len(README)]


def test_readme_lists_every_case():
    text = _paragraph("Cases: ")
    listed = re.findall(r"`([a-z0-9-]+)`", text.split("(")[0])
    assert listed == list(CASES), f"README 'Cases:' lists {listed}, the registry has {list(CASES)}"


def test_readme_lists_every_common_and_constrained_set_name():
    import dataclasses
    text = _paragraph("`--set` takes the common parameters")
    named = set(re.findall(r"`([A-Za-z0-9_]+)`", text))
    case_own = {f.name for c in CASES.values() for f in dataclasses.fields(c.Params)} - \
        {f.name for f in dataclasses.fields(CaseParams)}
    common = {f.name for f in dataclasses.fields(CaseParams)} - {f.name for f in dataclasses.fields(ConstrainedOptions)}
    constrained = {f.name for f in dataclasses.fields(ConstrainedOptions)}
    missing = sorted((common | constrained) - named)
    assert not missing, f"README's --set paragraph omits {missing}"
    assert {f.name for f in dataclasses.fields(StepParams)} <= named
    assert case_own & named, "the README names some case-own parameters as examples"
