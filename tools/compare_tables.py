"""Which result cells moved between two versions of results/tables.md.

    python tools/compare_tables.py OLD_TABLES_MD NEW_TABLES_MD
    (e.g. OLD from `git show <rev>:results/tables.md > /tmp/old.md`)

Every "ours [lo, hi] (paper)" cell of the one-shot tables (Table 1, Table 2, tbl:multi_dt,
table:language_stationary) is read from both files; a cell *moved* when its old value lies
outside the new cell's 95% interval.  Prints the moved cells, old -> new [interval] (paper).
"""
from __future__ import annotations

import argparse
import re
import sys

CELL = re.compile(r"^\s*(–|[\d.]+)(?: \[([\d.]+), ([\d.]+)\])?(?: \(([^)]*)\))?\s*$")


def parse(path: str) -> dict:
    """{(table, K, row, column): (value, lo, hi, paper)} of every one-shot cell of a tables.md."""
    out, table, cols = {}, None, None
    with open(path) as fh:
        for line in fh:
            line = line.rstrip("\n")
            if line.startswith("## "):
                m = re.match(r"## Table (\S+)", line)
                table = m.group(1).strip("`():") if m else None
                cols = None
                continue
            if table and line.startswith("| K |"):
                cols = [c.strip() for c in line.strip("|").split("|")]
                continue
            if table and cols and line.startswith("| ") and not line.startswith("|---"):
                cells = [c.strip() for c in line.strip("|").split("|")]
                if len(cells) != len(cols):
                    continue
                key0 = tuple(cells[:2])
                for c, v in zip(cols[2:], cells[2:]):
                    m = CELL.match(v)
                    if not m or m.group(1) == "–":
                        continue
                    out[(table, key0[0], key0[1], c)] = (float(m.group(1)), m.group(2) and float(m.group(2)),
                                                           m.group(3) and float(m.group(3)), m.group(4))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="the earlier tables.md")
    ap.add_argument("new", help="the later tables.md")
    a = ap.parse_args(argv)
    old, new = parse(a.old), parse(a.new)
    moved = []
    for k in sorted(new, key=str):
        if k not in old:
            continue
        v, lo, hi, paper = new[k]
        ov = old[k][0]
        if lo is not None and not (lo <= ov <= hi):
            moved.append((k, ov, v, lo, hi, paper))
    print(f"{len(new)} cells now, {len(old)} before, {len(moved)} moved outside the new 95% interval")
    for k, ov, v, lo, hi, paper in moved:
        print(f"{k[0]:22s} K={k[1]} {k[2]:10s} {k[3]:9s} {ov:5.1f} -> {v:5.1f} [{lo}, {hi}] (paper {paper})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
