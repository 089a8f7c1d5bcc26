"""Every study shipped in studies/ passes `calibrate check` (schema, units, ranges, data
files, the lab test built from its settings)."""
from pathlib import Path

import pytest

from calibrate.cli import main

STUDIES = sorted((Path(__file__).resolve().parents[2] / "studies").glob("*.yaml"))


def test_the_shipped_studies_are_there():
    names = {p.stem for p in STUDIES}
    assert {"quickstart", "cottonseed_stacking", "cottonseed_crush", "coated_cottonseed_repose",
            "studyA_published_tables", "drop_restitution"} <= names


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_shipped_study_checks(path, capsys):
    assert main(["check", str(path)]) == 0
    assert f"{path}: OK" in capsys.readouterr().out
