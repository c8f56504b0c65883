"""Training curves from metrics.csv, like the paper's figures (matplotlib, Agg).

:func:`plot_runs` draws three columns: test success rate, actor loss and
critic loss, against epochs, env steps or wall-clock seconds. Runs are
overlaid in one row with one legend under it; with ``layout="rows"`` (the default when
exactly two runs are given, e.g. sparse vs dense) each run gets its own row.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from ddpg_jax.run_logging import read_metrics_csv
from ddpg_jax.spec import RunError, reach_gain, reach_term_text

X_AXES = {"epoch": "epoch", "env_steps": "env steps", "wall_time": "wall-clock seconds"}
PANELS = (
    ("test/is_success", "test success rate", 100.0),
    ("loss/actor", "actor loss", 1.0),
    ("loss/critic", "critic loss", 1.0),
)
LAYOUTS = ("auto", "overlay", "rows")


def run_label(run_dir: Path) -> str:
    """'s2 sparse (dirname)' from config.json ('s1 dense, reach term 1 (dirname)' for a
    run with the reach term, which is not the paper's reward), else the directory name."""
    try:
        spec = json.loads((run_dir / "config.json").read_text())["spec"]
        env = spec["env"]
        name = env
        if env == "fetch":
            config = spec["env_config"]
            name = f"{config['scenario']} {config['reward']}"
            if reach_gain(config) > 0:
                name += f", {reach_term_text(reach_gain(config))}"
        return f"{name} ({run_dir.name})"
    except (OSError, ValueError, KeyError, TypeError):
        return run_dir.name


def load_curves(run_dir: str | Path, x: str) -> dict:
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunError(f"{run_dir}: no such run directory")
    rows = read_metrics_csv(run_dir / "metrics.csv")
    if not rows:
        raise RunError(f"{run_dir} has no metrics.csv rows to plot")
    missing = [c for c in (x, *(p[0] for p in PANELS)) if c not in rows[0]]
    if missing:
        raise RunError(f"{run_dir / 'metrics.csv'} lacks columns {missing}")
    try:
        columns = {c: [float(r[c]) for r in rows] for c in (x, *(p[0] for p in PANELS))}
    except (TypeError, ValueError) as e:
        raise RunError(f"{run_dir / 'metrics.csv'}: unreadable value: {e}") from None
    return {"label": run_label(run_dir), "columns": columns}


def plot_runs(
    run_dirs: Sequence[str | Path],
    out: str | Path,
    *,
    x: str = "epoch",
    layout: str = "auto",
    labels: Sequence[str] | None = None,
) -> Path:
    """Writes the PNG figure ``out``; returns its path."""
    if x not in X_AXES:
        raise RunError(f"--x must be one of {tuple(X_AXES)}, got {x!r}")
    if layout not in LAYOUTS:
        raise RunError(f"--layout must be one of {LAYOUTS}, got {layout!r}")
    if not run_dirs:
        raise RunError("--plot needs at least one --run")
    curves = [load_curves(d, x) for d in run_dirs]
    if labels is not None:
        for curve, label in zip(curves, labels, strict=True):
            curve["label"] = label
    out = Path(out)
    if out.parent and not out.parent.exists():
        raise RunError(f"--plot {out}: directory {out.parent} does not exist")
    fig = figure(curves, x=x, layout=layout)
    import matplotlib.pyplot as plt

    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def figure(curves: Sequence[dict], *, x: str, layout: str):
    """The matplotlib figure for ``curves`` (from :func:`load_curves`). An overlay has one
    legend, under the panels, so that it hides no curve however many runs it names; with
    ``rows`` each row's titles name its run."""
    if layout == "auto":
        layout = "rows" if len(curves) == 2 else "overlay"
    groups = [[c] for c in curves] if layout == "rows" else [curves]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = min(3, len(curves))
    legend_rows = -(-len(curves) // ncol) if layout == "overlay" else 0
    legend_inches = 0.22 * legend_rows + (0.15 if legend_rows else 0.0)
    height = 3.2 * len(groups) + legend_inches
    fig, axes = plt.subplots(
        len(groups), len(PANELS), figsize=(4.2 * len(PANELS), height), squeeze=False
    )
    for row, group in enumerate(groups):
        for col, (column, title, scale) in enumerate(PANELS):
            ax = axes[row][col]
            for curve in group:
                xs = curve["columns"][x]
                ys = [scale * v for v in curve["columns"][column]]
                ax.plot(xs, ys, label=curve["label"], marker="." if len(xs) < 30 else None)
            ax.set_title(
                title if layout == "overlay" else f"{title}: {group[0]['label']}", fontsize=9
            )
            ax.set_xlabel(X_AXES[x])
            if column == "test/is_success":
                ax.set_ylabel("success %")
                ax.set_ylim(-2, 102)
            ax.grid(alpha=0.3)
    if legend_rows:
        handles, names = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, names, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, legend_inches / height, 1, 1))
    return fig
