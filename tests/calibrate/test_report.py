"""The report: saved content rebuilds into HTML with embedded figures and Markdown; a real
browser (headless Chromium from Debian's packages) decodes every figure."""
import re
import shutil
import subprocess

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from calibrate.errors import UserError  # noqa: E402
from calibrate.report import Figure, Section, Table, build_report, figure_png, save_sections  # noqa: E402


def _content(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [1, 0, 2], "o-")
    fig2, ax2 = plt.subplots()
    ax2.contourf([[0, 1], [1, 2]])
    sections = [
        Section("Study", paragraphs=["A test study <with> markup & symbols."],
                tables=[Table("Design", pd.DataFrame({"run": [1, 2], "A": [0.2, 0.3], "angle": [24.1, float("nan")]}))]),
        Section("Fits", blocks=["Source  SS  df\nModel  30.41  9"],
                figures=[Figure("line", "a line", figure_png(fig)), Figure("contour", "a contour", figure_png(fig2))]),
    ]
    save_sections(tmp_path, "Report <title>", sections)
    return build_report(tmp_path)


def test_report_html_and_markdown(tmp_path):
    h, m = _content(tmp_path)
    text = h.read_text()
    assert text.count("data:image/png;base64,") == 2
    assert "&lt;with&gt; markup &amp; symbols" in text and "<with>" not in text
    assert "<td>24.1</td>" in text
    md = m.read_text()
    assert "| run | A | angle |" in md and "![a line](report/figures/line.png)" in md
    # rebuilt from the saved content alone
    h.unlink()
    h2, _ = build_report(tmp_path)
    assert h2.read_text() == text


def test_report_without_content_is_a_named_error(tmp_path):
    with pytest.raises(UserError, match="calibrate run"):
        build_report(tmp_path)


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.mark.skipif(_chromium() is None, reason="needs Chromium (Debian package chromium)")
def test_report_renders_its_figures_in_a_browser(tmp_path):
    h, _ = _content(tmp_path)
    out = subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                          "--virtual-time-budget=5000", "--dump-dom", h.resolve().as_uri()],
                         capture_output=True, text=True, timeout=120)
    found = re.search(r'data-figures-rendered="(\d+)/(\d+)"', out.stdout)
    assert found, out.stderr[-2000:]
    assert found.group(1) == found.group(2) == "2"
    shot = tmp_path / "shot.png"
    subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                    "--window-size=1200,1600", f"--screenshot={shot}", h.resolve().as_uri()],
                   capture_output=True, timeout=120)
    from PIL import Image
    img = Image.open(shot).convert("L")
    assert img.size == (1200, 1600)
    lo, hi = img.getextrema()
    assert hi - lo > 100          # not a blank page


def test_the_report_names_the_fidelity_a_study_gave():
    """A study's `fidelity: full` is the lab test's full preset, not a reduction."""
    from calibrate.pipeline import _fidelity_text

    assert _fidelity_text({}) == "the lab test's defaults"
    assert _fidelity_text({"fidelity": "full"}) == "the lab test's full preset"
    assert "preset 'reduced', reduced" in _fidelity_text({"fidelity": "reduced"})
    assert _fidelity_text({"time_step_fraction": 0.4}) == "settings stated by the study (below)"
