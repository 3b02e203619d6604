"""Tables (the paper's format), CSV and plots of the ablation and splits experiments."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from dextag.eval.metrics import format_pm, mean_std
from dextag.utils.atomic import atomic_path, write_text_atomic

ABLATION_FIELDS = ("variant", "seed", "pickups", "completion", "obj", "hand", "agreement", "contact_f1", "train_s",
                   "run")
SPLITS_FIELDS = ("ratio", "split", "train_completion", "eval_completion", "n_train", "n_eval", "train_s", "run")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    """Save a figure as PNG atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    _pyplot().close(fig)


def write_csv(path: Path, fields: tuple[str, ...], rows: list[dict]) -> None:
    """Rows as CSV with the given column order, written atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def _mean(split_eval: dict, key: str) -> float:
    return split_eval["summary"][key]["mean"]


def ablation_rows(results: list[dict]) -> list[dict]:
    """One row per run: the means over its references."""
    rows = []
    for r in results:
        ev = r["eval"]["all"]
        rows.append({"variant": r["tags"]["variant"], "seed": r["tags"]["seed"], "pickups": ev.get("pickups"),
                     "completion": _mean(ev, "completion"),
                     "obj": _mean(ev, "obj"), "hand": _mean(ev, "hand"), "agreement": _mean(ev, "agreement"),
                     "contact_f1": ev["summary"].get("contact_f1", {}).get("mean"),  # absent in older results
                     "train_s": round(r["train_s"], 1), "run": r["run"]})
    return rows


def ablation_table(rows: list[dict], labels: dict[str, str], floor: dict | None, floor_pickups=None) -> str:
    """Markdown: Method | Pickups | Comp. (%) | Obj. | Hand | Agreement, mean ± std over seeds."""
    lines = ["| Method | Pickups | Comp. (%) | Obj. | Hand | Contact agreement | Finger contact F1 | seeds |",
             "|---|---|---|---|---|---|---|---|"]
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant]
        picks = [r["pickups"] for r in mine if r.get("pickups") is not None]
        lines.append(f"| {labels.get(variant, variant)} | {format_pm(picks, 1, 1) if picks else '–'} | "
                     f"{format_pm([r['completion'] for r in mine], 100, 1)} | "
                     f"{format_pm([r['obj'] for r in mine], 1, 3)} | {format_pm([r['hand'] for r in mine], 1, 3)} | "
                     f"{format_pm([r['agreement'] for r in mine], 1, 3)} | "
                     f"{format_pm([r.get('contact_f1') for r in mine], 1, 3)} | {len(mine)} |")
    if floor:
        lines.append(f"| open-loop replay (floor) | {'–' if floor_pickups is None else floor_pickups} | "
                     f"{100 * floor['completion']['mean']:.1f} | "
                     f"{floor['obj']['mean']:.3f} | {floor['hand']['mean']:.3f} | {floor['agreement']['mean']:.3f} | "
                     f"{format_pm([floor.get('contact_f1', {}).get('mean')], 1, 3)} | – |")
    return "\n".join(lines)


def _variant_means(rows: list[dict], variants: tuple[str, ...], key: str) -> dict[str, float]:
    """Mean of `key` over each present variant's seeds, best first."""
    means = {v: mean_std(r[key] for r in rows if r["variant"] == v and r.get(key) is not None)[0] for v in variants}
    return dict(sorted(((v, m) for v, m in means.items() if not math.isnan(m)), key=lambda vm: -vm[1]))


def ordering(rows: list[dict], variants: tuple[str, ...], key: str = "completion") -> list[str]:
    """Variants sorted by the mean of `key` over seeds, best first (only those present)."""
    return list(_variant_means(rows, variants, key))


def order_text(rows: list[dict], variants: tuple[str, ...], key: str = "completion") -> str:
    """`"full > prox_only = no_tactile"`: the variants by mean `key`, best first, ties (equal means) joined by =."""
    means = list(_variant_means(rows, variants, key).items())
    return "".join(v if i == 0 else (" = " if m == means[i - 1][1] else " > ") + v for i, (v, m) in enumerate(means))


def _run_eval(result: dict) -> dict:
    """The run's own eval JSON (`dextag eval` output: per reference, and the replay's per reference)."""
    path = Path(result["run"]) / "eval" / "all.json"
    return json.loads(path.read_text()) if path.exists() else {}


def pickup_summary(results: list[dict]) -> dict:
    """`{"n_refs", "floor_pickups", "seeds": {"<seed>": {"<variant>": pickups}}}`: pickups as integers."""
    seeds: dict[str, dict[str, int]] = {}
    for r in sorted(results, key=lambda r: (r["tags"]["seed"], r["tags"]["variant"])):
        seeds.setdefault(str(r["tags"]["seed"]), {})[r["tags"]["variant"]] = int(r["eval"]["all"]["pickups"])
    first = results[0]["eval"]["all"]
    return {"n_refs": len(first["per_reference"]), "floor_pickups": first.get("floor_pickups"), "seeds": seeds}


def per_reference_table(results: list[dict], labels: dict[str, str]) -> str:
    """Markdown: one row per reference: the replay, then per variant the seeds that lifted it and the mean
    completion over seeds."""
    evals = [(r["tags"]["variant"], _run_eval(r)) for r in results]
    floor = next((e["replay_floor"]["per_reference"] for _, e in evals if e.get("replay_floor")), None)
    variants = list(dict.fromkeys(v for v, _ in evals))
    head = "| reference | replay |" + "".join(f" {labels.get(v, v)} |" for v in variants)
    lines = [head, "|---" * (2 + len(variants)) + "|"]
    refs = [row["ref"] for row in results[0]["eval"]["all"]["per_reference"]]
    for i, ref in enumerate(refs):
        cells = [ref, "–" if floor is None else f"{'lift' if floor[i].get('pickup') else 'no'} / "
                 f"{100 * floor[i]['completion']:.1f}"]
        for v in variants:
            mine = [e["per_reference"][i] for w, e in evals if w == v and e.get("per_reference")]
            lifts = sum(bool(m.get("pickup")) for m in mine)
            cells.append(f"{lifts}/{len(mine)} / {100 * mean_std(m['completion'] for m in mine)[0]:.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_ablation(rows: list[dict], labels: dict[str, str], path: Path) -> None:
    plt = _pyplot()
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    stats = [mean_std(r["completion"] for r in rows if r["variant"] == v) for v in variants]
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.bar([labels.get(v, v) for v in variants], [100 * m for m, _ in stats], yerr=[100 * s for _, s in stats],
           capsize=4, color="tab:blue")
    ax.set_ylabel("Trajectory Completion (%)")
    ax.set_ylim(0, 100)
    fig.tight_layout()
    _save(fig, path)


def read_progress(run: Path) -> list[dict]:
    """The rows of a run's `progress.csv` as floats (empty list without the file)."""
    path = Path(run) / "progress.csv"
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def plot_progress(run: Path, path: Path, floor: float | None = None, final: float | None = None) -> None:
    """Learning curve of one run: training completion and mean episode reward vs env steps.

    `floor` / `final`: eval completions (frame 0, deterministic) of the replay and of the final policy.
    """
    plt = _pyplot()
    rows = read_progress(run)
    steps = [r["env_steps"] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.3))
    a1.plot(steps, [100 * r["completion"] for r in rows], label="training episodes (RSI, stochastic)")
    if floor is not None:
        a1.axhline(100 * floor, color="grey", ls="--", label="eval: open-loop replay floor")
    if final is not None:
        a1.axhline(100 * final, color="tab:green", ls="-.", label="eval: final policy (frame 0)")
    a1.set_xlabel("env steps")
    a1.set_ylabel("completion (%)")
    a1.legend(fontsize=7)
    a2.plot(steps, [r["mean_reward"] for r in rows], color="tab:orange")
    a2.set_xlabel("env steps")
    a2.set_ylabel("mean episode reward")
    fig.tight_layout()
    _save(fig, path)


def plot_learning_curves(results: list[dict], key: str, labels: dict[str, str], path: Path) -> None:
    """Training completion (episode ends) vs env steps, one line per run, coloured by `tags[key]`."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    colours = {}
    for r in results:
        pts = [(x["env_steps"], x["completion"]) for x in read_progress(Path(r["run"])) if not math.isnan(x["completion"])]
        if not pts:
            continue
        group = str(r["tags"][key])
        colour = colours.setdefault(group, f"C{len(colours)}")
        ax.plot([p[0] for p in pts], [100 * p[1] for p in pts], color=colour, alpha=0.8,
                label=labels.get(group, group) if group not in ax.get_legend_handles_labels()[1] else None)
    ax.set_xlabel("env steps")
    ax.set_ylabel("training completion (%)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def write_ablation_report(results: list[dict], out: Path, header: str, labels: dict[str, str],
                          paper_order: tuple[str, ...]) -> str:
    rows = ablation_rows(results)
    write_csv(out / "ablation.csv", ABLATION_FIELDS, rows)
    floor = next((r["eval"]["all"].get("replay_floor") for r in results if r["eval"]["all"].get("replay_floor")), None)
    floor_pickups = next((r["eval"]["all"].get("floor_pickups") for r in results
                          if r["eval"]["all"].get("floor_pickups") is not None), None)
    plot_ablation(rows, labels, out / "ablation_completion.png")
    plot_learning_curves(results, "variant", labels, out / "ablation_learning_curves.png")
    measured = ordering(rows, paper_order)
    text = "\n\n".join([
        header,
        ablation_table(rows, labels, floor, floor_pickups),
        "Pickups: references whose object was lifted 3 cm and carried to the end of the pickup phase (`dextag eval`), "
        "mean ± std over seeds. Comp.: Trajectory Completion of every training reference from frame 0, mean over references, then "
        "mean ± std over seeds. Obj./Hand: average per-step unweighted rewards (object pos + rot; wrist pos + "
        "wrist rot + hand joints). Contact agreement: mean tactile similarity r_tac between simulated and "
        "reference maps over the reference's contact frames (proxy for the paper's grasp-naturalness study; ~0.99 for "
        "every policy, the maps being mostly zeros). Finger contact F1: the simulated map's fingertip gates against "
        "the glove's over the same frames (do the robot's fingers touch where the human's did).",
        f"Ordering by completion (paper: {' > '.join(paper_order)}): measured "
        f"{' > '.join(measured) if measured else 'n/a'} — "
        f"{'same as the paper' if tuple(measured) == tuple(paper_order) else 'differs from the paper'}. "
        f"By pickups: {order_text(rows, paper_order, 'pickups') or 'n/a'}.",
        "Per reference (replay: lifted? / completion %; each variant: seeds that lifted it / mean completion %):\n\n"
        + per_reference_table(results, labels),
        "![completion](ablation_completion.png)\n\n![learning curves](ablation_learning_curves.png)",
    ])
    write_text_atomic(out / "report.md", text + "\n")
    write_text_atomic(out / "results.json", json.dumps(rows, indent=1) + "\n")
    write_text_atomic(out / "pickups.json", json.dumps(pickup_summary(results), indent=1) + "\n")
    return text


def merge_summary(path: Path, task: str, entry: dict) -> None:
    """Merge `task`'s entry into the JSON object at `path` (created if missing): the other tasks, and the seeds and
    variants of this task that `entry` does not hold, are kept (an ablation run for one variant adds to the table)."""
    data = json.loads(path.read_text()) if path.exists() else {}
    seeds = {k: dict(v) for k, v in data.get(task, {}).get("seeds", {}).items()}
    for seed, variants in entry.get("seeds", {}).items():
        seeds.setdefault(seed, {}).update(variants)
    data[task] = {**data.get(task, {}), **entry, "seeds": seeds}
    write_text_atomic(path, json.dumps(data, indent=1, sort_keys=True) + "\n")


def splits_rows(results: list[dict]) -> list[dict]:
    rows = []
    for r in results:
        tr, ev = r["eval"]["train"], r["eval"]["eval"]
        rows.append({"ratio": r["tags"]["ratio"], "split": r["tags"]["split"],
                     "train_completion": _mean(tr, "completion"), "eval_completion": _mean(ev, "completion"),
                     "n_train": len(tr["per_reference"]), "n_eval": len(ev["per_reference"]),
                     "train_s": round(r["train_s"], 1), "run": r["run"]})
    return rows


def write_splits_report(results: list[dict], out: Path, header: str) -> str:
    plt = _pyplot()
    rows = splits_rows(results)
    write_csv(out / "splits.csv", SPLITS_FIELDS, rows)
    ratios = list(dict.fromkeys(r["ratio"] for r in rows))
    lines = ["| Train:Eval | Train (%) | Eval (%) | splits |", "|---|---|---|---|"]
    stats = []
    for ratio in ratios:
        mine = [r for r in rows if r["ratio"] == ratio]
        lines.append(f"| {ratio} | {format_pm([r['train_completion'] for r in mine], 100, 1)} | "
                     f"{format_pm([r['eval_completion'] for r in mine], 100, 1)} | {len(mine)} |")
        stats.append((mean_std(r["train_completion"] for r in mine), mean_std(r["eval_completion"] for r in mine)))
    fig, ax = plt.subplots(figsize=(5, 3.2))
    x = range(len(ratios))
    ax.errorbar(x, [100 * s[0][0] for s in stats], yerr=[100 * s[0][1] for s in stats], marker="o", label="train")
    ax.errorbar(x, [100 * s[1][0] for s in stats], yerr=[100 * s[1][1] for s in stats], marker="s", label="eval")
    ax.set_xticks(list(x), ratios)
    ax.set_xlabel("train:eval ratio")
    ax.set_ylabel("Trajectory Completion (%)")
    ax.legend()
    fig.tight_layout()
    _save(fig, out / "splits_completion.png")
    plot_learning_curves(results, "ratio", {}, out / "splits_learning_curves.png")
    text = "\n\n".join([header, "\n".join(lines),
                        "Completion of every train / held-out eval reference from frame 0 (mean over references), "
                        "mean ± std over random splits.",
                        "![splits](splits_completion.png)\n\n![learning curves](splits_learning_curves.png)"])
    write_text_atomic(out / "report.md", text + "\n")
    return text
