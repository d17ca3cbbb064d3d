"""Proof that a compiled controller kind is one new module plus one row (issue 23).

    python tools/new_kind_check.py [DURATION]

Copies the package, its experiments/ and assets/ into a temporary folder, adds there
`control/pd_copy.py` (control/pd.py with its names made its own: the fields of
`ControllerParams` are one record for all kinds, so each field name once) and one row of
`interfaces.KIND_TABLE` (pd's, named pd_copy), and nothing else. It then runs, in that copy
with a fresh NUMBA_CACHE_DIR, `puma-contact run --set controller=pd_copy` and
`--set controller=pd` (default 1 s each) and checks that the two summaries say the same and
that every recorded array is equal (np.array_equal). It prints what it edited and the
result; it exits 1 if they differ. A cold compile takes about 20-100 s.
"""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PD_ROW_START = '    KindSpec(\n        "pd",\n'  # pd's row in interfaces.KIND_TABLE, copied from there
ROW_END = "\n    ),\n"


def new_kind(package: Path) -> list[str]:
    """Add the module and the row to the copied package; return what was done."""
    pd = (package / "control" / "pd.py").read_text()
    module = pd.replace("pd_kp", "pd_copy_kp").replace("pd_kd", "pd_copy_kd").replace("config.pd.", "config.pd_copy.")
    (package / "control" / "pd_copy.py").write_text(module)
    interfaces = package / "interfaces.py"
    text = interfaces.read_text()
    if PD_ROW_START not in text:
        raise SystemExit("interfaces.py no longer starts pd's row as this script knows it: update PD_ROW_START")
    start = text.index(PD_ROW_START)
    end = text.index(ROW_END, start) + len(ROW_END)
    row = text[start:end].replace('"pd"', '"pd_copy"').replace("control.pd", "control.pd_copy")
    interfaces.write_text(text[:end] + row + text[end:])
    return [
        "added control/pd_copy.py: control/pd.py with pd_kp, pd_kd, config.pd. renamed pd_copy_kp, ...",
        "added one row to interfaces.KIND_TABLE: pd's, named pd_copy, with the module puma_contact.control.pd_copy",
    ]


def run(folder: Path, controller: str, duration: float, env: dict[str, str]) -> tuple[list[str], dict]:
    out = folder / f"{controller}.mcap"
    command = [sys.executable, "-m", "puma_contact", "run", "--set", f"controller={controller}"]
    command += ["--duration", str(duration), "--out", str(out)]
    proc = subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(command[2:])} failed ({proc.returncode}):\n{proc.stderr}")
    code = (
        "import pickle, sys; from puma_contact.recording.readback import read_recording; "
        "sys.stdout.buffer.write(pickle.dumps(read_recording(sys.argv[1]).arrays()))"
    )
    arrays = subprocess.run([sys.executable, "-c", code, str(out)], env=env, capture_output=True, check=True).stdout
    # The summary's lines, without the wall time and the names that differ by design.
    lines = [
        line.replace(controller, "KIND")
        for line in proc.stdout.splitlines()
        if " wall " not in line and "recording:" not in line and "->" not in line
    ]
    return lines, pickle.loads(arrays)


def main(argv: list[str]) -> int:
    duration = float(argv[0]) if argv else 1.0
    with tempfile.TemporaryDirectory(prefix="new_kind_check-") as tmp:
        root = Path(tmp)
        shutil.copytree(
            ROOT / "src" / "puma_contact", root / "src" / "puma_contact", ignore=shutil.ignore_patterns("__pycache__")
        )
        for data in ("experiments", "assets"):
            shutil.copytree(ROOT / data, root / data)
        for line in new_kind(root / "src" / "puma_contact"):
            print(line)
        env = os.environ | {"PYTHONPATH": str(root / "src"), "NUMBA_CACHE_DIR": str(root / "numba-cache")}
        copy_summary, copy_arrays = run(root, "pd_copy", duration, env)
        pd_summary, pd_arrays = run(root, "pd", duration, env)
        same_summary = copy_summary == pd_summary
        same_arrays = copy_arrays.keys() == pd_arrays.keys() and all(
            np.array_equal(copy_arrays[k], pd_arrays[k]) for k in pd_arrays
        )
        ticks = len(pd_arrays["t"])
        print("\n".join(line.replace("KIND", "pd_copy") for line in copy_summary[:2]))  # its run: and status: lines
        print(f"summary of pd_copy == summary of pd: {same_summary} ({len(pd_summary)} lines)")
        print(f"recorded arrays np.array_equal: {same_arrays} ({len(pd_arrays)} arrays, {ticks} ticks)")
        if not same_summary:
            print("\n".join(sorted(set(copy_summary) ^ set(pd_summary))))
        return 0 if same_summary and same_arrays else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
