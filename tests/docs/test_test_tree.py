"""The test tree collects on a clean clone: pytest imports test files by basename (no packages), so two test
modules with one name in different folders stop the whole run with "import file mismatch"."""

from collections import Counter

from _shared import REPO


def test_test_module_names_are_unique():
    names = Counter(p.name for p in (REPO / "tests").rglob("test_*.py"))
    assert names, "no test modules found"
    assert [n for n, c in names.items() if c > 1] == []
