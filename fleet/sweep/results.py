"""A sweep's output directory: the spec, one Parquet part per finished task, and the joined table.

    DIR/spec.toml          the spec as written        DIR/sweep.json   its digest, points, laws, keys
    DIR/parts/<task>.parquet   rows of one task, written when it finishes (resuming skips these)
    DIR/results.parquet    every row, one per point and law, with every varied parameter

Vector values (offsets, forces) are stored as JSON text; numbers as float64 columns.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from flightcore.errors import ConfigError

RESULT_COLUMNS = ("final_rms_m", "final_max_m", "recovery_s", "max_tilt_deg", "diverged", "diverged_at_s",
                  "diverged_reason", "engine")


class SweepDir:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.parts = self.root / "parts"

    def open(self, spec, n_points: int) -> set[str]:
        """Create or reopen the directory for `spec`; the task keys already finished."""
        meta = {"digest": spec.digest(), "points": n_points, "laws": list(spec.laws), "keys": spec.keys,
                "base": spec.base, "seed": spec.seed}
        marker = self.root / "sweep.json"
        if marker.exists():
            old = json.loads(marker.read_text())
            if old.get("digest") != meta["digest"]:
                raise ConfigError(f"--out {self.root}: holds a different sweep ({old.get('base')}, digest "
                                  f"{old.get('digest')}); give another directory or remove it")
        elif self.root.exists() and any(self.root.iterdir()):
            raise ConfigError(f"--out {self.root}: exists and is not a sweep directory")
        self.parts.mkdir(parents=True, exist_ok=True)
        marker.write_text(json.dumps(meta, indent=1))
        (self.root / "spec.toml").write_text(spec.text)
        return {p.stem for p in self.parts.glob("*.parquet")}

    def write_part(self, key: str, rows: list[dict]) -> None:
        tmp = self.parts / f".{key}.tmp"
        pq.write_table(to_table(rows), tmp)
        os.replace(tmp, self.parts / f"{key}.parquet")      # a killed sweep leaves no half part

    def read_parts(self) -> list[dict]:
        rows = []
        for part in sorted(self.parts.glob("*.parquet")):
            rows += pq.read_table(part).to_pylist()
        return rows

    def write_results(self, rows: list[dict]) -> Path:
        path = self.root / "results.parquet"
        pq.write_table(to_table(rows), path)
        return path


def _cell(value):
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    return float(value)


def to_table(rows: list[dict]) -> pa.Table:
    """Rows (dicts with a "params" dict) flattened to one column per parameter and result."""
    flat = [{"point": r["point"], "law": r["law"], **{k: _cell(v) for k, v in r["params"].items()},
             **{k: r[k] for k in RESULT_COLUMNS}} if "params" in r else r for r in rows]
    return pa.Table.from_pylist(flat)


def json_document(rows: list[dict], keys: list[str], n_points: int, wall_s: float, speed: dict | None = None) -> dict:
    """The `fleet sweep --json` document; `speed` the run's figures (pairs_per_s, flying_s, ...)."""
    results = []
    for r in sorted(rows, key=lambda r: (r["point"], r["law"])):
        params = {k: (json.loads(r[k]) if isinstance(r[k], str) and r[k][:1] in "[{" else r[k]) for k in keys}
        results.append({"point": r["point"], "params": params, "law": r["law"],
                        **{k: (None if isinstance(r[k], float) and math.isnan(r[k]) else r[k])
                           for k in RESULT_COLUMNS if k != "engine"}})
    return {"points": n_points, "results": results, "wall_s": round(wall_s, 3), **(speed or {})}
