"""The tests' layout (issue 28, item 7): every test file sits in a role folder of tests/ (unit, schemes,
cases, infra, docs); only the shared conftest.py and scenes.py stay at tests/ root.

The role folders are no packages (no __init__.py), so pytest imports each test file by its basename:
the basenames must stay unique across the folders."""
import collections
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
ROLES = ("unit", "schemes", "cases", "infra", "docs")
SHARED = ("conftest.py", "scenes.py")


def test_no_test_file_directly_in_tests():
    loose = sorted(p.name for p in TESTS.glob("*.py") if p.name not in SHARED)
    assert not loose, f"tests/ holds {loose}: move them into a role folder, one of {', '.join(ROLES)}"


def test_test_files_sit_in_a_role_folder_with_unique_basenames():
    files = sorted(TESTS.rglob("test_*.py"))
    assert files
    outside = sorted(str(p.relative_to(TESTS)) for p in files if p.parent.parent != TESTS or p.parent.name not in ROLES)
    assert not outside, f"test files outside tests/{{{','.join(ROLES)}}}/: {outside}"
    by_name = collections.defaultdict(list)
    for p in files:
        by_name[p.name].append(str(p.relative_to(TESTS)))
    twice = {k: v for k, v in by_name.items() if len(v) > 1}
    assert not twice, f"test file basenames must be unique (no __init__.py in the role folders): {twice}"
