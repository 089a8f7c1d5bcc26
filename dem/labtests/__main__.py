"""``python -m dem.labtests``: the settings and presets of the four lab tests as the Markdown
tables of docs/labtests.md."""
from dem.labtests.settings import labtests_markdown

print(labtests_markdown(), end="")
