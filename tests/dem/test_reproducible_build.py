"""Same seed, same bits, whether the kernels were compiled in the process or loaded from the
cache.

One lab-test run (the reduced seed box, cut short: clumps, walls, type-A rolling
friction, the sink) in a subprocess with an empty Numba cache, which compiles every kernel,
then the same run in a subprocess that loads that cache: every response and every final
position must be equal to the bit.  They were not while the kernels were compiled with
``fastmath``: its reassociation and contraction let LLVM round a function differently when it
was optimized inside its caller (in a compiling process) than when the caller called the
cached copy (in a loading process).
"""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

_RUN = textwrap.dedent("""
    import json, sys
    import numpy as np
    import numba
    numba.set_num_threads(2)
    from dem.labtests import SeedBox
    r = SeedBox(fidelity="reduced", flow_time_cap=0.3, fill_time_cap=0.2).run({}, seed=3)
    np.save(sys.argv[1], r.snapshot["positions"])
    step = [m for n, m in sys.modules.items() if n.startswith("seedcal_step_")][0]
    print(json.dumps({"responses": {k: float(v) for k, v in r.responses.items()},
                      "hits": sum(step.advance.stats.cache_hits.values()),
                      "misses": sum(step.advance.stats.cache_misses.values())}))
""")


def _run(tmp_path, name):
    env = dict(os.environ)
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), SEEDCAL_KERNEL_DIR=str(tmp_path / "kernels"),
               PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""),
               OMP_WAIT_POLICY="PASSIVE")
    out = tmp_path / f"{name}.npy"
    p = subprocess.run([sys.executable, "-c", _RUN, str(out)], env=env, cwd=ROOT,
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1]), np.load(out)


def test_a_compiling_and_a_cache_loading_process_give_the_same_bits(tmp_path):
    cold, pos_cold = _run(tmp_path, "cold")
    warm, pos_warm = _run(tmp_path, "warm")
    assert cold["misses"] >= 1 and cold["hits"] == 0      # the first compiled the step kernel
    assert warm["hits"] >= 1 and warm["misses"] == 0      # the second loaded it
    assert warm["responses"] == cold["responses"]
    assert np.array_equal(pos_cold, pos_warm)
    assert np.isfinite(pos_cold).all() and len(pos_cold) > 100
