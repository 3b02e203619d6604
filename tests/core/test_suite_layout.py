"""The suite's own layout rules: pytest imports test modules by basename (rootdir mode)."""

from collections import Counter
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]


def test_test_module_basenames_are_unique():
    names = Counter(p.name for p in TESTS.rglob("test_*.py"))
    assert [n for n, c in names.items() if c > 1] == []


def test_every_package_has_tests():
    src = TESTS.parent / "src" / "dextag"
    packages = sorted(p.name for p in src.iterdir() if (p / "__init__.py").exists() and p.name != "utils")
    tested = {p.name for p in TESTS.iterdir() if p.is_dir()}
    missing = [p for p in packages if p not in tested]
    assert missing == [], f"packages without a tests/<package> folder: {missing}"
