"""The README's commands and code, as written."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _setup_commands():
    cmds = [line.strip() for line in README.splitlines() if line.strip().startswith("python3 -m venv")]
    assert len(cmds) == 2, cmds
    return cmds


def test_python_snippet_runs_and_gives_the_sampled_impulse():
    code = re.findall(r"```python\n(.*?)```", README, re.S)
    assert code
    ns = {}
    exec(compile(code[0], "README.md", "exec"), ns)
    res = ns["res"]
    # the pulse of 8 on [0, 2.5] sampled by the trapezoidal rule at h = 0.1: 8 (2.5 + h/2)
    assert np.allclose(res.linear_momentum[-1], [8 * 2.55, 0, 0], atol=1e-7)


def test_ci_runs_the_readme_test_command():
    test_cmd = _setup_commands()[1]
    ci = (ROOT / ".ci" / "run").read_text()
    for part in ('pip install -e ".[test]"', "python -m pytest -q"):
        assert part in test_cmd and part in ci


def test_main_job_command_runs(tmp_path):
    main = _setup_commands()[0].split("&&")[-1].split()
    assert main[:2] == ["gebeam", "example"]
    out = subprocess.run([sys.executable, "-m", "gebeam", *main[1:]], cwd=tmp_path,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("completed: ")  # the run summary, as `gebeam run` prints it
    # everything in a folder of its own, which the command makes: nothing beside it
    folder = main[main.index("-o") + 1]
    assert [p.name for p in tmp_path.iterdir()] == [folder.rstrip("/")]
    written = list((tmp_path / folder).iterdir())
    assert any(p.suffix == ".h5" for p in written) and any(p.suffix == ".toml" for p in written)
    assert any(p.suffix == ".png" for p in written) and any(p.suffix == ".gif" for p in written)
