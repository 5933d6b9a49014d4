"""``make report``: every figure and table of the lab report, regenerated from labkit.

:func:`build` writes each report item — figures as PNG and SVG, tables as CSV
and Markdown — and a ``README.md`` that lists every file, what it shows and
which notebook makes it. Items are computed with the same labkit calls the
notebooks use, from the recorded datasets in ``data/``.

The output is deterministic: two builds give byte-identical files (the inputs
are recorded files, the simulations and fits draw no random numbers, SVGs use a
fixed ``svg.hashsalt`` and no date, PNGs carry no timestamp or software version).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import matplotlib as mpl
import numpy as np
import pandas as pd

__all__ = ["Item", "ITEMS", "build", "markdown_table", "save_table", "save_figure"]

_HASHSALT = "labkit-report"
_SVG_METADATA = {"Date": None, "Creator": None}
_PNG_METADATA = {"Software": None}


@dataclass(frozen=True)
class Item:
    """One report item: ``make(out_dir)`` writes its files and returns their paths."""

    name: str
    notebook: str
    description: str
    make: Callable[[Path], list[Path]]


# --- writers ----------------------------------------------------------------------------------

def _fmt(value, digits: int = 4) -> str:
    if isinstance(value, float | np.floating):
        return "—" if not np.isfinite(value) else f"{value:.{digits}g}"
    return str(value).replace("|", "\\|")


def markdown_table(table: pd.DataFrame, digits: int = 4) -> str:
    """A GitHub-flavoured Markdown table of ``table`` (index included), floats to ``digits``."""
    frame = table.reset_index()
    lines = ["| " + " | ".join(_fmt(c) for c in frame.columns) + " |",
             "|" + "---|" * len(frame.columns)]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v, digits) for v in row) + " |")
    return "\n".join(lines) + "\n"


def save_table(table: pd.DataFrame, out, stem: str, title: str) -> list[Path]:
    """Write ``table`` as ``out/stem.csv`` (10 significant digits) and ``out/stem.md``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv, md = out / f"{stem}.csv", out / f"{stem}.md"
    table.to_csv(csv, float_format="%.10g", lineterminator="\n")
    md.write_text(f"# {title}\n\n{markdown_table(table)}", encoding="utf-8")
    return [csv, md]


def save_figure(fig, out, stem: str) -> list[Path]:
    """Write ``fig`` as ``out/stem.png`` and ``out/stem.svg``, the same bytes on every run."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    png, svg = out / f"{stem}.png", out / f"{stem}.svg"
    with mpl.rc_context({"svg.hashsalt": _HASHSALT}):
        fig.savefig(png, metadata=_PNG_METADATA)
        fig.savefig(svg, metadata=_SVG_METADATA)
    return [png, svg]


# --- items (each mirrors a notebook cell) -------------------------------------------------------

def _table_iv(out: Path) -> list[Path]:
    from .papers import table_iv_sedc

    return save_table(table_iv_sedc(), out, "table_iv_sedc",
                       "Table IV (GA-tuned PID, separately excited motor): paper vs labkit")


def _table_iv_steps(out: Path) -> list[Path]:
    from .controllers import PID
    from .models import DCMotor
    from .plots import response_figure
    from .sim import closed_loop

    sedc = DCMotor.preset("separately_excited")
    t = np.linspace(0, 0.6, 6001)
    responses = [closed_loop(sedc, PID(100, 100), t, label="conventional: kp=100, ki=100"),
                 closed_loop(sedc, PID(2.182, 35.81), t, label="tuned: kp=2.182, ki=35.81")]
    fig = response_figure(responses, title="Table IV loops on the separately excited motor")
    return save_figure(fig, out, "table_iv_steps")


def _eq8_model():
    from .data import load
    from .identify import tfest

    data = load("datadriven_pmdc_id")
    return data, tfest(data, poles=2, zeros=0)


def _eq6_vs_eq8(out: Path) -> list[Path]:
    from .papers import eq6_vs_eq8

    return save_table(eq6_vs_eq8(_eq8_model()[1]), out, "eq6_vs_eq8",
                      "Identified model vs 1000/(s²+11s+1010) (eq. 8) and the paper's eq. 6")


def _eq8_fit(out: Path) -> list[Path]:
    from .identify import fit_percent
    from .plots import figure

    data, model = _eq8_model()
    y_hat = model.simulate(data)
    fig, axes = figure(figsize=(8, 4))
    ax = axes[0, 0]
    ax.plot(data.t, data.y, "k", lw=2.5, alpha=0.35, label="measured")
    ax.plot(data.t, y_hat, lw=1.2, label=f"tfest, 2 poles (fit {fit_percent(data.y, y_hat):.1f} %)")
    ax.set(xlabel="time t (s)", ylabel=f"y ({data.units.get('y', '')})",
           title="eq. 8 identification on datadriven_pmdc_id: measured vs simulated")
    ax.legend(loc="lower left", ncol=2)
    return save_figure(fig, out, "eq8_fit")


def _leadscrew_table2(out: Path) -> list[Path]:
    from .data import load
    from .identify import fit_second_order_gn, narx
    from .papers import leadscrew_table2

    s_est, s_val = load("leadscrew_random").split(0.7)
    table = leadscrew_table2(fit_second_order_gn(s_est), narx(s_est, ny=2, nu=2, degree=3),
                             s_val)
    table.index.name = "model"
    return save_table(table, out, "leadscrew_table2",
                      "Lead-screw Table 2: validation MSE, second-order vs NARX")


_DATASET_NOTEBOOK = {"datadriven_pmdc_id": "02_first_principles_vs_data.ipynb",
                     "pmdc_prbs": "02_first_principles_vs_data.ipynb",
                     "leadscrew_random": "03_nonlinear_arx.ipynb",
                     "pmdc_step": "04_ziegler_nichols.ipynb"}


def _dataset_item(name: str) -> Item:
    def make(out: Path) -> list[Path]:
        from .data import load

        return save_figure(load(name).plot(), out, f"dataset_{name}")

    return Item(f"dataset_{name}", _DATASET_NOTEBOOK.get(name, "—"),
                f"the recorded dataset data/{name}.csv: input u and output y against time", make)


def _items() -> list[Item]:
    from .data import DATA_DIR

    items = [
        Item("table_iv_sedc", "01_first_principles.ipynb",
             "Table IV of the GA paper (rise, settling, overshoot, peak): paper vs labkit",
             _table_iv),
        Item("table_iv_steps", "01_first_principles.ipynb",
             "step responses of the Table IV loops, PI(100, 100) and PI(2.182, 35.81)",
             _table_iv_steps),
        Item("eq6_vs_eq8", "02_first_principles_vs_data.ipynb",
             "tfest coefficients vs the physical eq. 8 and the paper's identified eq. 6",
             _eq6_vs_eq8),
        Item("eq8_fit", "02_first_principles_vs_data.ipynb",
             "the eq. 8 identification: measured vs simulated output", _eq8_fit),
        Item("leadscrew_table2", "03_nonlinear_arx.ipynb",
             "lead-screw Table 2: validation MSE of the second-order model vs NARX",
             _leadscrew_table2),
    ]
    names = sorted(p.stem for p in DATA_DIR.glob("*.csv")) if DATA_DIR.is_dir() else []
    return items + [_dataset_item(n) for n in names]


ITEMS = _items()
"""Every report item, in report order."""


def _select(only: Iterable[str] | None) -> list[Item]:
    if only is None:
        return list(ITEMS)
    wanted = list(dict.fromkeys(only))
    known = {item.name for item in ITEMS}
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise ValueError(f"no report item {', '.join(map(repr, unknown))}; "
                         f"known: {', '.join(sorted(known))}")
    return [item for item in ITEMS if item.name in wanted]


def _readme(out: Path, written: list[tuple[Item, list[Path]]], partial: bool) -> Path:
    lines = ["# labkit report", "",
             "Generated by `make report` (`labkit report --out reports`); do not edit: "
             "every file here is rebuilt from the recorded datasets in `data/` by "
             "`labkit.report.build`.", ""]
    if partial:
        lines += ["Partial build (`--only " + " ".join(i.name for i, _ in written) + "`).", ""]
    lines += ["| file | shows | made in notebook |", "|---|---|---|"]
    for item, paths in written:
        for p in paths:
            lines.append(f"| [`{p.name}`]({p.name}) | {item.description} | "
                         f"`notebooks/{item.notebook}` |")
    path = out / "README.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def build(out_dir, *, only: Iterable[str] | None = None) -> list[Path]:
    """Write the report's figures and tables into ``out_dir``; returns the files written.

    Parameters
    ----------
    out_dir : path
        Output folder (made if missing).
    only : iterable of str, optional
        Build just these items (names from :data:`ITEMS`); all by default.

    Raises
    ------
    ValueError
        If ``only`` names an unknown item.
    """
    from .plots import STYLE

    selected = _select(only)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    with mpl.style.context(STYLE), mpl.rc_context({"svg.hashsalt": _HASHSALT}):
        for item in selected:
            written.append((item, item.make(out)))
    files = [p for _, paths in written for p in paths]
    return files + [_readme(out, written, partial=only is not None)]
