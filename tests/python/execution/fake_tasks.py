"""Tasks for the execution tests: importable by name in a spawned worker (tests/python is on the path)."""

import json
from pathlib import Path


def write_square(payload: dict, run_dir: str) -> dict:
    """Writes its run directory; counts its calls in payload["counter"] (a file) when given."""
    out = Path(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    if payload.get("fail"):
        raise ValueError(f"run {payload['x']} was told to fail")
    if payload.get("counter"):
        with open(payload["counter"], "a", encoding="utf-8") as fh:
            fh.write(f"{payload['x']}\n")
    (out / "square.json").write_text(json.dumps({"square": payload["x"] ** 2}), encoding="utf-8")
    return {"name": f"r{payload['x']}", "x": payload["x"], "square": payload["x"] ** 2}
