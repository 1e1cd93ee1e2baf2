#!/usr/bin/env python3
"""Compare two datasets file by file and, for Parquet files that differ, column by column.

usage: compare_datasets.py DIR_A DIR_B

Prints how many data files are identical (run state, manifest and report left out) and, for
each column of a table that differs, in how many shards. Exit 0 when every file is identical,
1 otherwise. Needs pyarrow (the test venv has it).
"""
import pathlib
import sys

import pyarrow.parquet as pq


def main():
    a, b = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    skip = lambda p: ".dexfarm" in p.parts or "report" in p.parts or p.name == "manifest.json"
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and not skip(p.relative_to(a)))
    same, diff, cols = 0, 0, {}
    for f in files:
        x, y = (a / f).read_bytes(), ((b / f).read_bytes() if (b / f).exists() else None)
        if x == y:
            same += 1
            continue
        diff += 1
        if f.suffix == ".parquet" and y is not None:
            ta, tb = pq.read_table(a / f), pq.read_table(b / f)
            for c in ta.column_names:
                if c not in tb.column_names or not ta.column(c).equals(tb.column(c)):
                    key = f"{f.parts[0]}.{c}"
                    cols[key] = cols.get(key, 0) + 1
        else:
            cols[f"file {f}"] = 1
    print(f"{same} files identical, {diff} differ")
    for k, v in sorted(cols.items()):
        print(f"  {k}: differs in {v} file(s)")
    return 0 if diff == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
