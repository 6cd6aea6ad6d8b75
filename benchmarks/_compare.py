"""Run a benchmark script on another tree (e.g. the pre-refactor commit).

``baseline(script, tree)`` runs ``python script --json`` with
``PYTHONPATH=tree`` in ``tree`` and returns the JSON it prints last, so that
a benchmark can show its numbers beside the baseline's, measured in the
same session.
"""

import json
import os
import subprocess
import sys


def baseline(script: str, tree: str):
    env = dict(os.environ, PYTHONPATH=tree)
    out = subprocess.run([sys.executable, script, "--json"], env=env, cwd=tree,
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])
