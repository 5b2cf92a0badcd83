"""README's two commands: the main job and the test command that .ci/run executes."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_opens_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    assert "fireswarm mission" in blocks[0]
    assert "pip install" in blocks[0]
    assert "pytest" in blocks[1] and '".[test]"' in blocks[1]
    assert text.index("<!-- test-command") < text.index(blocks[1])


def test_ci_runs_the_readme_test_command_verbatim():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    script = (ROOT / ".ci" / "run").read_text()
    extract = re.search(r"cmd=\$\((awk .*?README\.md)\)", script).group(1)
    got = subprocess.run(["bash", "-c", extract], cwd=ROOT, capture_output=True, text=True)
    assert got.stdout.strip() == blocks[1].strip()
