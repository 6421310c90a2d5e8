"""Start-up: where the numba cache lives, a cold start on a shared cache, the one line a cold start logs."""

import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: a driver's first moves in a fresh process: the default stepper from rest, then its compile events
DRIVER = """
import json
from numba.core import event
with event.install_recorder('numba:compile') as rec:
    import numpy as np
    from flop_ros.model import Manipulator, ModuleParams, RitzDynamics
    dyn = RitzDynamics(Manipulator([ModuleParams.stiff_flop()]))
    for _ in range(20):
        dyn.step(1e-3, [60e3, 0.0, 0.0])
print(json.dumps({'q': [x.hex() for x in dyn.q.tolist()], 'compiles': sum(e.is_start for _, e in rec.buffer)}))
"""


def _env(**values):
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env.update(values)
    return env


def test_cache_dir_is_keyed_by_the_model_sources_under_the_user_cache_dir(tmp_path):
    code = 'from numba.core import config; import flop_ros.model._cache as c; print(config.CACHE_DIR, c.source_hash())'
    out = subprocess.run([sys.executable, '-c', code], env=_env(XDG_CACHE_HOME=str(tmp_path)), cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == str(tmp_path / 'flop_ros' / 'numba' / out[1]) and len(out[1]) == 12
    given = subprocess.run([sys.executable, '-c', code], env=_env(NUMBA_CACHE_DIR=str(tmp_path / 'mine')), cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    assert given[0] == str(tmp_path / 'mine')  # NUMBA_CACHE_DIR, when set, wins


def test_processes_starting_together_on_a_cold_cache_share_it_intact(tmp_path):
    """Two drivers compile side by side into one empty cache; a third loads it without compiling, and all agree."""
    env = _env(NUMBA_CACHE_DIR=str(tmp_path / 'cache'))
    cold = [subprocess.Popen([sys.executable, '-c', DRIVER], env=env, cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [p.communicate(timeout=600) for p in cold]
    assert [p.returncode for p in cold] == [0, 0], [err for _, err in outputs]
    warm = subprocess.run([sys.executable, '-c', DRIVER], env=env, cwd=ROOT, capture_output=True, text=True,
                          timeout=600, check=True)
    results = [json.loads(out) for out, _ in outputs] + [json.loads(warm.stdout)]
    assert all(r['compiles'] > 0 for r in results[:2]) and results[2]['compiles'] == 0
    assert results[0]['q'] == results[1]['q'] == results[2]['q']
    for _, err in outputs:  # a cold start says once that it compiles, and where to
        assert err.count('compiling the numba kernels') == 1 and str(tmp_path / 'cache') in err
    assert 'compiling' not in warm.stderr
    assert not list((tmp_path / 'cache').rglob('*.tmp.*'))  # no half-written cache file left behind
