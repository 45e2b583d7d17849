"""Write the JSON Schemas of the Zenoh messages to ``docs/schemas/<name>.schema.json``.

Run ``python -m protocols.schema_gen [OUT_DIR]`` (default: ``docs/schemas`` of the repository);
``--check`` exits 1 if the files on disk differ from freshly generated ones (for CI).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from protocols.schemas import SCHEMA_MODELS, json_schema

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "schemas"


def render(name: str) -> str:
    """The exact text committed for one schema (2-space indent, trailing newline)."""
    return json.dumps(json_schema(name), indent=2, ensure_ascii=False) + "\n"


def generate(out_dir: Path = DEFAULT_OUT) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in SCHEMA_MODELS:
        path = out_dir / f"{name}.schema.json"
        path.write_text(render(name), encoding="utf-8")
        written.append(path)
    return written


def check(out_dir: Path = DEFAULT_OUT) -> list[str]:
    """Names whose file is missing or differs from the generated text."""
    bad = []
    for name in SCHEMA_MODELS:
        path = out_dir / f"{name}.schema.json"
        if not path.is_file() or path.read_text(encoding="utf-8") != render(name):
            bad.append(name)
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m protocols.schema_gen", description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    args = ap.parse_args(argv)
    if args.check:
        bad = check(args.out_dir)
        for name in bad:
            print(f"out of date: {args.out_dir / (name + '.schema.json')}", file=sys.stderr)
        return 1 if bad else 0
    for path in generate(args.out_dir):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
