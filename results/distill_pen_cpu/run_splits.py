"""Controller split table at a reduced CPU budget (one split per ratio). Provenance script, run as
`.venv/bin/python results/distill_pen_cpu/run_splits.py`. NOTE: every split distils the SAME teacher
(trained on all 10 references), not a per-split teacher as in the paper."""

import json
from pathlib import Path

import torch

from dextag.eval.experiments import parse_ratios, reference_ids, split_references
from dextag.rl.config import load_config
from dextag.rl.distill import budget_config, distill_split
from dextag.utils.atomic import write_text_atomic

torch.set_num_threads(1)
root = Path("results/distill_pen_cpu")
teacher = root / "teacher"
ids = reference_ids(load_config(teacher / "config.json").refs)
rows = {}
for r in parse_ratios("1:9,5:5,9:1"):
    name = f"r{r[0]}-{r[1]}"
    split = root / "splits" / f"{name}.json"
    if not split.exists():
        write_text_atomic(split, json.dumps(split_references(ids, r, seed=0), indent=1))
    rows[f"{r[0]}:{r[1]}"] = distill_split(teacher, str(split), root / "splits" / name,
                                           budget_config("cpu", iterations=6), progress=False)
    print(name, rows[f"{r[0]}:{r[1]}"], flush=True)
lines = ["| Train:Eval | student train / eval (%) | teacher train / eval (%) |", "|---|---|---|"]
for k, v in rows.items():
    lines.append(f"| {k} | {100 * v['train']['student']:.1f} / {100 * v['eval']['student']:.1f} | "
                 f"{100 * v['train']['teacher']:.1f} / {100 * v['eval']['teacher']:.1f} |")
write_text_atomic(root / "splits_table.md", "\n".join(lines) + "\n")
print("\n".join(lines))
