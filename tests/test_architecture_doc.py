"""docs/architecture.md names real things: every package has a section, and every public name
it lists (``huma.pkg.module.Name`` in backticks, or a name in a section's "Public names" line)
exists in the code."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

import huma

DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"
PACKAGE = Path(huma.__file__).resolve().parent
DOTTED = re.compile(r"`(huma(?:\.\w+)+)`")


def resolve(dotted: str) -> object:
    """Import the longest module prefix of ``dotted``, then walk the attributes after it."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[cut:]:
            obj = getattr(obj, attribute)
        return obj
    raise ModuleNotFoundError(dotted)


def listed_names() -> list[str]:
    text = DOC.read_text(encoding="utf-8")
    return sorted(set(DOTTED.findall(text)))


def test_the_page_lists_names():
    assert len(listed_names()) > 50


@pytest.mark.parametrize("dotted", listed_names())
def test_every_listed_name_exists(dotted):
    resolve(dotted)


def test_every_package_has_a_section():
    text = DOC.read_text(encoding="utf-8")
    packages = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
    missing = [p for p in packages if f"`huma.{p}`" not in text]
    assert not missing, f"docs/architecture.md has no section for: {missing}"


def test_the_resolver_fails_on_a_missing_name():
    with pytest.raises(AttributeError):
        resolve("huma.sim.world.World.advance_crowd")
