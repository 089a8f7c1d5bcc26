"""The surrogates package knows nothing of the DEM or the workflow (STYLE: imports run one way)."""
import ast
from pathlib import Path

import surrogates


def test_surrogates_import_neither_dem_nor_calibrate():
    for path in Path(surrogates.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert name.split(".")[0] not in ("dem", "calibrate"), f"{path.name}: {name}"
