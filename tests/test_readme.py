"""The README's Python example runs as printed (it is the engine's documentation)."""
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_engine_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README.md has no python example"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out.split("\n")
    assert out[0].startswith("True")          # the pour settled
    assert (tmp_path / "pile.h5").exists() and (tmp_path / "pile.vtp").exists()
    angle = float(out[1].split()[0])
    assert 5.0 < angle < 45.0
