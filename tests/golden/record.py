"""Record the golden missions again: ``python -m tests.golden.record [NAME ...]``.

Only when a change of behaviour is intended; the commit says which and why.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from missions.cli import main as uavsense
from tests.golden.cases import CASES, DATA, fingerprint, paths


def record(names: list[str]) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    for case in CASES:
        if names and case.name not in names:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            code = uavsense(case.argv(out))
            if code != 0:
                raise SystemExit(f"{case.name}: uavsense exited with {code}")
            rec, arrays = fingerprint(out, case.command)
        json_path, npz_path = paths(case)
        json_path.write_text(json.dumps(rec, indent=1) + "\n", encoding="utf-8")
        np.savez_compressed(npz_path, **arrays)
        print(f"recorded {case.name}")


if __name__ == "__main__":
    record(sys.argv[1:])
