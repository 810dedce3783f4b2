"""Learning curves like the thesis's figures: mean ± std over trials, one line per variant."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["plot_run", "load_curves", "write_table"]

PANELS = (
    ("mean_reward", "average true reward"),
    ("regret", "regret (best reachable − achieved)"),
    ("correct_option_rate", "correct option"),
    ("success_rate", "success rate"),
    ("queries", "preference queries"),
    ("learning_queries", "learning-phase queries"),
    ("recent_reward_model_concordance", "reward model's ranking (newest rollouts)"),
)


def load_curves(run_dir: Path) -> dict[str, dict]:
    """{variant: aggregated summary} of an experiment directory, or {"default": summary} of a flat one. An
    experiment stopped before its end (no top-level ``summary.json``) gives its finished trials, aggregated per
    variant and marked ``"partial": True``."""
    run_dir = Path(run_dir)
    top = run_dir / "summary.json"
    if not top.exists():
        return _finished_trials(run_dir)
    data = json.loads(top.read_text())
    if "variants" in data:
        return data["variants"]
    return {"default": data}


def _trial_summaries(run_dir: Path) -> dict[str, list[dict]]:
    """{variant: summaries of its finished trials} (``variants/NAME/trial-*/summary.json``), in trial order."""
    out: dict[str, list[dict]] = {}
    for path in sorted(run_dir.glob("variants/*/trial-*/summary.json"), key=lambda p: (p.parts[-3], p.parts[-2])):
        out.setdefault(path.parts[-3], []).append(json.loads(path.read_text()))
    return out


def _finished_trials(run_dir: Path) -> dict[str, dict]:
    from .experiment import aggregate

    return {name: aggregate(s) | {"partial": True} for name, s in _trial_summaries(run_dir).items()}


def plot_run(run_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    run_dir = Path(run_dir)
    curves = load_curves(run_dir)
    if not curves:
        return []
    panels = [
        (k, t) for k, t in PANELS if any(any(row.get(k) is not None for row in c["curve"]) for c in curves.values())
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
    # tab10 repeats its colours after ten lines; more variants get tab20's, so that no two lines share one
    cmap = plt.get_cmap("tab20" if len(curves) > 10 else "tab10")
    colours = [cmap(i) for i in range(cmap.N)]
    for ax, (key, title) in zip(axes[0], panels):
        for i, (name, c) in enumerate(curves.items()):
            colour = colours[i % len(colours)]
            x = np.array([row["rollouts"] for row in c["curve"]], float)
            y = np.array([np.nan if row.get(key) is None else row[key] for row in c["curve"]], float)
            ax.plot(x, y, label=name, color=colour)
            std = [row.get(key + "_std") for row in c["curve"]]
            if all(s is not None for s in std):
                s = np.array(std, float)
                ax.fill_between(x, y - s, y + s, alpha=0.12 if len(curves) > 4 else 0.2, color=colour)
        ax.set_title(title)
        ax.set_xlabel("rollouts")
        ax.grid(alpha=0.3)
        if key in ("correct_option_rate", "success_rate", "recent_reward_model_concordance"):
            ax.set_ylim(0, 1.02)
    if len(curves) > 1:
        axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    out = run_dir / "figures"
    out.mkdir(exist_ok=True)
    path = out / "learning_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    table = write_table(run_dir)
    return [path] + ([table] if table else [])


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    return f"{v:.2f}" if abs(v) < 100 else f"{v:.0f}"


def _at(curve: list[dict], mark: int, key: str):
    """Value of ``key`` at the last evaluation with rollouts <= mark (None if there is none)."""
    if not curve or mark > curve[-1]["rollouts"]:
        return None, None  # the run did not get that far
    rows = [r for r in curve if r["rollouts"] <= mark]
    return (rows[-1].get(key), rows[-1].get(key + "_std")) if rows else (None, None)


def write_table(run_dir: Path) -> Path | None:
    """``figures/table.md``: each variant's metrics at the report marks (mean ± std over trials), with reference."""
    import tomllib

    from .config import ReportConfig

    run_dir = Path(run_dir)
    curves = load_curves(run_dir)
    if not curves:
        return None
    report = ReportConfig()
    cfg_path = run_dir / "config.toml"
    if cfg_path.exists():
        raw = tomllib.loads(cfg_path.read_text()).get("report")
        if raw:
            report = ReportConfig.model_validate(raw)
    marks = report.marks or sorted({c["curve"][-1]["rollouts"] for c in curves.values()})
    cols = [(m, k) for k in report.metrics for m in marks]
    head = "| variant | trials | " + " | ".join(f"{k} @ {m}" for m, k in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 2)]
    for name, c in curves.items():
        cells = []
        ref = report.reference.get(name, {})
        for m, k in cols:
            v, sd = _at(c["curve"], m, k)
            cell = _fmt(v) + (f" ± {_fmt(sd)}" if sd else "")
            if f"{k}@{m}" in ref:
                cell += f" ({report.reference_name}: {_fmt(ref[f'{k}@{m}'])})"
            cells.append(cell)
        trials = f"{c.get('trials', 1)}" + (" (finished so far)" if c.get("partial") else "")
        lines.append(f"| {name} | {trials} | " + " | ".join(cells) + " |")
    lines += _per_context_table(curves)
    lines += _provenance_lines(run_dir)
    out = run_dir / "figures" / "table.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    return out


def _per_context_table(curves: dict[str, dict]) -> list[str]:
    """Success and correct option per context key (the objects of a grasping task) at the end, one row a variant;
    nothing for tasks without a finite set of contexts."""
    finals = {name: c.get("final", {}).get("per_context") for name, c in curves.items()}
    keys = sorted({k for pc in finals.values() if pc for k in pc})
    if not keys:
        return []
    lines = ["", "Per context at the end (success / correct option, mean over trials):", ""]
    lines += ["| variant | " + " | ".join(keys) + " |", "|" + "---|" * (len(keys) + 1)]
    for name, pc in finals.items():
        if not pc:
            continue
        cells = [
            f"{_fmt(pc[k].get('success_rate'))} / {_fmt(pc[k].get('correct_option_rate'))}" if k in pc else "–"
            for k in keys
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _provenance_lines(run_dir: Path) -> list[str]:
    """Where the figures come from: the commit and the package versions recorded in ``summary.json``."""
    top = run_dir / "summary.json"
    if top.exists():
        prov = json.loads(top.read_text()).get("provenance")
    else:  # a stopped experiment: its finished trials record theirs
        prov = next((s.get("provenance") for ss in _trial_summaries(run_dir).values() for s in ss), None)
    if not prov:
        return []
    commit = (prov.get("git_commit") or "an installed package (no git checkout)")[:12]
    dirty = " with uncommitted changes" if prov.get("git_dirty") else ""
    packages = prov.get("packages", {})
    shown = ", ".join(f"{n} {v}" for n, v in packages.items() if not n.startswith("prefgrasp-"))
    return ["", f"Measured at commit {commit}{dirty}; Python {prov.get('python')}; {shown}."]
