"""The table of docs/robots.md "Robots from the field": every URDF of
example-robot-data loaded here and in Pinocchio, on a fixed and a free base.

    python scripts/corpus_table.py > table.md

Needs the test dependencies (``pip install -e ".[test]"``: pin,
example-robot-data).  Each row: the file, its actuated joints (mimic joints
independent / coupled), the result on each base, the largest relative
difference from Pinocchio over M, C v + g, forward dynamics, centre of mass
and kinetic energy (3 random states per base), and what was warned.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from support.corpus import compare, corpus_files, corpus_id  # noqa: E402


def _warned(messages) -> str:
    kinds = []
    for key, label in (("mimic joint", "mimic"), ("inertia is not physical", "inertia"),
                       ("skipped", "skipped tags"), ("no <limit>", "no limit"),
                       ("has a mass; ignored", "world mass")):
        n = sum(key in m for m in messages)
        if n:
            kinds.append(label if key != "inertia is not physical" else f"inertia x{n}")
    return ", ".join(kinds) or "-"


def main() -> int:
    files = corpus_files()
    if not files:
        print("example-robot-data is not installed", file=sys.stderr)
        return 1
    print("| file | joints | fixed base | free base | worst difference from Pinocchio "
          "| warned |")
    print("|---|---|---|---|---|---|")
    loaded = pin_loaded = 0
    for path in files:
        cells, worst, notes, joints = [], 0.0, [], "-"
        mimic = "<mimic" in path.read_text(encoding="utf-8")
        for base in ("fixed", "free"):
            r = compare(path, base)
            if base == "fixed":
                pin_loaded += r["pinocchio"]
                loaded += r["spacearm"] == "ok"
            if r["spacearm"] == "ok":
                cells.append("loads" if r["pinocchio"] else "loads (Pinocchio refuses)")
                worst = max([worst, *r["errors"].values()])
                notes = r["warnings"]
                joints = str(r["n_joints"])
                if mimic:
                    c = compare(path, base, mimic="couple")
                    if c["spacearm"] == "ok":
                        joints = f"{r['n_joints']} / {c['n_joints']} coupled"
                        worst = max([worst, *c["errors"].values()])
            else:
                msg = r["spacearm"].split(": ", 1)[-1]
                cells.append(f"refused: {msg[:90]}{'...' if len(msg) > 90 else ''}"
                             + ("" if r["pinocchio"] else " (Pinocchio too)"))
        diff = f"{worst:.1e}" if joints != "-" else "-"
        print(f"| `{corpus_id(path)}` | {joints} | {cells[0]} | {cells[1]} | {diff} "
              f"| {_warned(notes)} |")
    print(f"\n{loaded} of {len(files)} files load; Pinocchio loads {pin_loaded}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
