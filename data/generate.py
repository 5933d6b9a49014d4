"""Regenerate the recordings in data/ from labkit's simulated rig.

    .venv/bin/python data/generate.py            # all of them
    .venv/bin/python data/generate.py pmdc_step  # one

Each dataset's recipe (plant, input, seed) is a function in labkit/recipes.py;
the files' headers say which. The same environment.txt gives the same bytes.
"""

from __future__ import annotations

import sys
from pathlib import Path

from labkit.rig.recipes import RECIPES

HERE = Path(__file__).resolve().parent


def main(names: list[str]) -> int:
    unknown = [n for n in names if n not in RECIPES]
    if unknown:
        print(f"unknown dataset(s) {', '.join(unknown)}; known: {', '.join(RECIPES)}")
        return 2
    for name in names or list(RECIPES):
        path = RECIPES[name]().save(HERE / f"{name}.csv")
        print(f"wrote {path.relative_to(HERE.parent)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
