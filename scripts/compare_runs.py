"""Check that two batch output folders hold the same results, timings aside.

Used to show a refactor keeps behaviour: every record of every ``detections.jsonl`` (with
``timings_ms`` and the thesis diagnostics' ``computation_time_ms`` removed) and every mask PNG must be
byte-identical.

    python scripts/compare_runs.py REFERENCE_DIR RUN_DIR

Prints one line per sequence that differs and a total; exits 1 when anything differs.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path


def _records(path: Path) -> list[str]:
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        record = json.loads(line)
        record.pop("timings_ms", None)
        # The thesis profile's Table 4-1 fields include its computation time: a timing too.
        (record.get("camera") or {}).get("diagnostics", {}).pop("computation_time_ms", None)
        out.append(json.dumps(record, sort_keys=True))
    return out


def _digest(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def compare(ref: Path, run: Path) -> int:
    differing = 0
    frames = masks = 0
    for ref_seq in sorted(p for p in ref.iterdir() if (p / "detections.jsonl").is_file()):
        seq = run / ref_seq.name
        problems = []
        if not (seq / "detections.jsonl").is_file():
            problems.append("missing")
        else:
            a, b = _records(ref_seq / "detections.jsonl"), _records(seq / "detections.jsonl")
            frames += len(a)
            bad = [i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y]
            if len(a) != len(b) or bad:
                problems.append(
                    f"{len(bad)} records differ (first at line {bad[0] + 1 if bad else '-'}), {len(a)} vs {len(b)}"
                )
            ref_masks = sorted((ref_seq / "masks").glob("*.png"))
            masks += len(ref_masks)
            bad_masks = [
                m.name
                for m in ref_masks
                if not (seq / "masks" / m.name).is_file() or _digest(m) != _digest(seq / "masks" / m.name)
            ]
            extra = (
                len(list((seq / "masks").glob("*.png"))) - len(ref_masks)
                if (seq / "masks").is_dir()
                else -len(ref_masks)
            )
            if bad_masks or extra:
                problems.append(f"{len(bad_masks)} masks differ, {extra:+d} mask files")
        if problems:
            differing += 1
            print(f"{ref_seq.name}: " + "; ".join(problems))
    print(f"compared {frames} records and {masks} masks: {differing} sequences differ")
    return 1 if differing else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(compare(Path(sys.argv[1]), Path(sys.argv[2])))
