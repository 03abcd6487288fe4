"""numba's disk cache: an edit in any kernel file reaches every kernel that calls it."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import delta_arc

PACKAGE = Path(delta_arc.__file__).resolve().parent

# Lumped G at home: lumped_terms (dynamics/nominal/lumped.py) calls jacobians
# (robot/kinematics.py), another file. Reports whether its machine code came from the cache.
PROBE = """
import json, numpy as np
from delta_arc.dynamics.nominal.lumped import LumpedNominal, lumped_terms
g = LumpedNominal().terms(np.full(3, 0.3322), np.zeros(3)).gravity
print(json.dumps({"g": g.tolist(), "hits": sum(lumped_terms.stats.cache_hits.values())}))
"""


def probe(root: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "XDG_CACHE_HOME": str(root / "cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run(
        [sys.executable, "-c", PROBE],
        env=env,
        cwd=root,  # "python -c" puts the working directory first on sys.path
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_an_edited_kernel_in_another_file_is_recompiled_not_loaded_stale(tmp_path):
    shutil.copytree(PACKAGE, tmp_path / "delta_arc", ignore=shutil.ignore_patterns("__pycache__"))
    first = probe(tmp_path)
    again = probe(tmp_path)
    assert again == {**first, "hits": again["hits"]} and again["hits"] >= 1  # cached the 2nd time
    kinematics = tmp_path / "delta_arc" / "robot" / "kinematics.py"
    text = kinematics.read_text()
    marker = "    return STATUS_OK\n"
    jacobians_end = text.index(marker, text.index("def jacobians("))
    edited = text[:jacobians_end] + "    jac[2, 0] += 1.0\n" + text[jacobians_end:]
    kinematics.write_text(edited)  # only the callee's file changes
    after = probe(tmp_path)
    assert after["hits"] == 0  # not loaded from the cache
    moving_weight = (0.3 + 1.5 * 0.2) * 9.8  # G_0 gains (mo + 3/2 mp) g x 1
    assert abs(after["g"][0] - first["g"][0] - moving_weight) < 1e-9
    assert after["g"][1:] == first["g"][1:]
