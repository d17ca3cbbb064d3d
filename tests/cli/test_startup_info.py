"""`info` loads MuJoCo but not numba (issue 24): it prints the model and the nominal terms at
rest through `NominalTerms`, MuJoCo's Python functions, which give what the compiled
`NominalModel.update` gives, bit for bit."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from puma_contact.robot.model import NominalTerms
from puma_contact.robot.nominal import NominalModel

PROBE = """
import json, sys
from puma_contact.cli import main
code = main(["info"])
print(json.dumps({"code": code, "numba": "numba" in sys.modules, "mujoco": "mujoco" in sys.modules}))
"""


def test_info_imports_mujoco_but_not_numba(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=tmp_path, capture_output=True, text=True, timeout=120, check=True
    )
    lines = proc.stdout.splitlines()
    assert json.loads(lines[-1]) == {"code": 0, "numba": False, "mujoco": True}
    assert any(line.startswith("M(q0) [kg m^2]:") for line in lines)


def test_nominal_terms_are_the_compiled_models_unscaled_terms():
    compiled, terms = NominalModel(), NominalTerms()
    rng = np.random.default_rng(24)
    for _ in range(20):
        q, qd = rng.uniform(-1.5, 1.5, 3), rng.uniform(-2.0, 2.0, 3)
        compiled.update(q, qd)
        terms.update(q, qd)
        for name in ("M", "G", "tcp", "jac"):
            assert np.array_equal(getattr(terms, name), getattr(compiled, name)), name
