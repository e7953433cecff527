"""A non-editable install (a wheel) gives a working ``rig`` outside the checkout (issue 7)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_installs_subpackages_and_models(tmp_path):
    wheel_dir, target = tmp_path / "wheel", tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                    "-q", "-w", str(wheel_dir), str(ROOT)], check=True, capture_output=True,
                   timeout=300)
    wheels = list(wheel_dir.glob("*.whl"))
    assert len(wheels) == 1
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheels[0])], check=True, capture_output=True, timeout=300)
    assert (target / "rig" / "models" / "muscle.xml").is_file()
    assert (target / "rig" / "cli" / "twitch.py").is_file()
    # run from an empty folder: the installed package, not the checkout, must be imported
    env = {k: v for k, v in os.environ.items() if k not in ("RIG_MODELS_DIR", "PYTHONPATH")}
    env["PYTHONPATH"] = str(target)
    code = ("import sys, rig; from rig.cli import main; print(rig.__file__, file=sys.stderr); "
            "sys.exit(main(['twitch', '--duration', '0.05', '--json', '--quiet']))")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith(str(target))
    assert json.loads(r.stdout)["peak_force_N"] > 0
