"""``compliantctl plants``: list the shipped plant files."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import PlantFileError
from ..io.plant_file import read_plant


def shipped_plants_dir() -> Path:
    """The ``plants/`` folder of the source tree (plant files are not package data);
    for a non-editable install, the ``plants/`` folder of the working directory."""
    source_tree = Path(__file__).resolve().parents[2] / "plants"
    return source_tree if source_tree.is_dir() else Path.cwd() / "plants"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plants", help="list the shipped plant files")
    p.add_argument("--dir", type=Path, default=None, help="folder to list (default: the shipped plants/)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folder = args.dir or shipped_plants_dir()
    files = sorted(folder.glob("*.toml"))
    if not files:
        print(f"no plant files in {folder}")
        return 0
    width = max(len(str(f)) for f in files)
    for f in files:
        try:
            spec = read_plant(f)
            print(f"{str(f):<{width}}  {spec.builder:<26}  {spec.description}")
        except PlantFileError as exc:
            print(f"{str(f):<{width}}  (not loadable: {exc})")
    return 0
