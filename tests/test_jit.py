"""numba's disk cache: an edit reaches every kernel depending on it; composed loops stay cached."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest

import delta_arc
from delta_arc import _jit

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


# --- the composed loop: compiled once per plant, then loaded in every process --------------------

# Runs the scenario's ARC and each given controller kind for 10 ms; prints their peak torques.
# The closed-form model keeps the model's kernel small to compile (what is checked is the cache).
RUNS = """
import json, sys
import delta_arc as da
base = da.load_scenario("paper").with_overrides(
    {"run.duration": 0.01, "controller.nominal_model": "lumped"}
)
peaks = {}
for spec in [None, *map(json.loads, sys.argv[1:])]:
    s = base if spec is None else base.with_overrides(spec)
    peaks[json.dumps(spec)] = da.run(s).summary["max_abs_torque_nm"]
print(json.dumps(peaks))
"""


def run_controllers(cache: Path, *specs: dict) -> tuple[dict, list[str]]:
    """Runs `RUNS` in a new process with its own user cache: the peaks and numba's cache log."""
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "NUMBA_DEBUG_CACHE": "1"}
    env.pop("NUMBA_CACHE_DIR", None)
    argv = [sys.executable, "-c", RUNS, *(json.dumps(s) for s in specs)]
    out = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    return json.loads(lines[-1]), [line for line in lines if line.startswith("[cache]")]


def cache_files(*roots: Path) -> set[Path]:
    return {p for root in roots for p in root.rglob("*.nb[ic]")}


def test_one_loop_serves_every_controller_and_an_edit_recompiles_only_the_edited_kernel(tmp_path):
    user = tmp_path / "user" / "user_smc.py"
    user.parent.mkdir()
    shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "sliding_mode.py", user)
    kind = {"controller.kind": f"{user}:SlidingMode"}
    doubled = {**kind, "controller.k": 24.0}
    cache = tmp_path / "cache"
    composed = cache / "delta_arc" / "numba" / "composed"
    first, log = run_controllers(cache, kind, doubled)  # compiles the loop and the user's step
    saved = [line for line in log if "data saved" in line]
    assert sum(str(composed) in line for line in saved) == 1  # one loop for both controllers
    assert any(str(user.parent) in line for line in saved)  # the user's kernel, beside its file

    roots = (cache, user.parent, PACKAGE)
    before = cache_files(*roots)
    again, log = run_controllers(cache, kind, doubled)
    assert again == first  # same process inputs, same peaks
    assert cache_files(*roots) == before  # a warm run adds no cache file
    assert not [line for line in log if "saved" in line]
    loaded = [line for line in log if "data loaded" in line and str(composed) in line]
    assert len(loaded) == 1  # the loop of the built-in ARC and of the user's controller, from disk

    text = user.read_text()  # the user doubles the switching gain in the kernel's own code
    old = "lam, k, phi = params[0], params[1], params[2]"
    user.write_text(text.replace(old, "lam, k, phi = params[0], 2.0 * params[1], params[2]"))
    edited, log = run_controllers(cache, kind)
    saved = [line for line in log if "data saved" in line]
    assert saved and all(str(user.parent) in line for line in saved)  # the user's kernel only
    loaded = [line for line in log if "data loaded" in line and str(composed) in line]
    assert len(loaded) == 1  # the loop did not depend on the user's file
    spec = json.dumps(kind)
    assert edited[spec] == first[json.dumps(doubled)] != first[spec]  # k = 2 x 12 in the code
    assert edited["null"] == first["null"]


def test_stale_compositions_are_pruned_to_the_most_recent(tmp_path, monkeypatch):

    monkeypatch.setattr(_jit, "composed_dir", lambda: tmp_path / "composed")
    monkeypatch.setattr(_jit, "MAX_COMPOSED", 2)
    monkeypatch.setattr(_jit, "PRUNE_GRACE_S", 0.0)
    module = tmp_path / "parts.py"
    module.write_text(
        "import numba\n"
        + "".join(f"@numba.njit\ndef part{i}(x):\n    return x + {i}\n" for i in range(3))
    )
    spec = importlib.util.spec_from_file_location("parts_for_pruning", module)
    parts = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(parts)

    def loop_over(part):
        def total(n):
            s = 0
            for i in range(n):
                s += part(i)
            return s

        return _jit.compose(total)

    results = []
    for i in range(3):
        fn = loop_over(getattr(parts, f"part{i}"))
        results.append(fn(3))
        stamp = time.time() - 100 + i  # oldest first
        for path in (tmp_path / "composed").glob(f"{fn.py_func.__module__}*"):
            os.utime(path, (stamp, stamp))
    assert results == [3, 6, 9]
    kept = {p.stem for p in (tmp_path / "composed").glob("composed_*.py")}
    assert len(kept) == 2 and fn.py_func.__module__ in kept  # the last two compositions
    assert {p.name.split(".")[0] for p in (tmp_path / "composed").iterdir()} == kept


def test_a_composed_kernel_gets_one_final_pass_and_its_callees_numbas_two(tmp_path, monkeypatch):
    monkeypatch.setattr(_jit, "composed_dir", lambda: tmp_path / "composed")
    once: list[str] = []
    real = _jit._optimise_once

    def spy(library):
        once.append(library.name)
        return real(library)

    monkeypatch.setattr(_jit, "_optimise_once", spy)
    module = tmp_path / "parts_once.py"
    module.write_text("import numba\n@numba.njit\ndef part(x):\n    return 2 * x + 1\n")
    spec = importlib.util.spec_from_file_location("parts_once", module)
    parts = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(parts)
    part = parts.part

    def total(n):
        s = 0
        for i in range(n):
            s += part(i)
        return s

    fn = _jit.compose(total)
    assert fn.py_func.__module__.startswith("composed_")
    assert fn(4) == total(4) == 16  # compiled, and the same as the closure in Python
    assert once == ["total"]  # the composed kernel alone took the one pass, not its callee
    assert part.overloads  # which numba compiled (with its own two passes) beside it
    assert real(object()) is False  # a numba without these attributes: its own two passes
    assert not _jit._is_composed(object())


def test_a_closure_over_something_else_than_kernels_still_compiles_in_the_process():
    import numpy as np

    table = np.arange(4.0)

    def lookup(i):
        return table[i]

    fn = _jit.compose(lookup)
    assert fn(2) == 2.0 and not fn.py_func.__module__.startswith("composed_")


# --- a first compile on two cores: the costliest kernel compiled in a child process -------------

ELSEWHERE = """
import json, numba
from numba import types
from delta_arc._jit import compile_elsewhere, wait_elsewhere
from delta_arc.dynamics.plants.mujoco import closure_error
sig = (types.float64[::1], types.int64[::1])
child = compile_elsewhere(closure_error, sig)
started = child is not None
wait_elsewhere(child)
closure_error.compile(sig)
print(json.dumps({
    "started": started, "child_status": None if child is None else child.returncode,
    "hits": closure_error.stats.cache_hits[sig],
    "again": compile_elsewhere(closure_error, sig) is not None,
}))
"""


def run_elsewhere(tmp_path: Path, choice: str) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / choice), "DELTA_ARC_PRECOMPILE": choice}
    out = subprocess.run(
        [sys.executable, "-c", ELSEWHERE], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_kernel_compiled_elsewhere_is_loaded_from_the_cache_not_compiled_again(tmp_path):
    forced = run_elsewhere(tmp_path, "1")  # a fresh cache: the child compiles, this loads
    assert forced == {"started": True, "child_status": 0, "hits": 1, "again": False}
    off = run_elsewhere(tmp_path, "0")  # another fresh cache, nothing started: compiled here
    assert off == {"started": False, "child_status": None, "hits": 0, "again": False}


def test_compile_elsewhere_declines_what_it_cannot_help():
    import numba
    from numba import types

    from delta_arc._jit import compile_elsewhere, wait_elsewhere
    from delta_arc.dynamics.plants.mujoco import closure_error

    @numba.njit
    def outside(x):  # not the package's: the child could not import it by name
        return x

    assert compile_elsewhere(outside, (types.float64,)) is None
    sig = (types.float64[::1], types.int64[::1])
    closure_error.compile(sig)
    assert compile_elsewhere(closure_error, sig) is None  # compiled here already
    wait_elsewhere(None)  # nothing to wait for


# The runner's side of it, in a process of its own (what this process compiled or loaded before
# would blur which signature the block calls): a new composition (a fresh per-user cache), the
# child replaced by a stand-in that records what it is asked. Prints what was asked, the order
# of the compiles and whether the block called the model's kernel with the asked signature.
BESIDE = """
import json
import delta_arc as da
from delta_arc import _jit, _native
from delta_arc.sim import runner

asked, order = [], []

class Child:
    def wait(self):
        order.append("wait")

def elsewhere(dispatcher, sig):
    asked.append((dispatcher, sig))
    order.append("child")
    return Child()

native = _native.NativeKernel.__init__
def traced_native(self, dispatcher, args):
    order.append(dispatcher.py_func.__name__)
    native(self, dispatcher, args)

signature = runner._CompiledEngine._signature
def traced_signature(self, terms_type):
    order.append("block")
    return signature(self, terms_type)

precheck = runner._Run._precheck_path
def traced_precheck(self):
    order.append("precheck")
    precheck(self)

_jit.compile_elsewhere, _native.NativeKernel.__init__ = elsewhere, traced_native
runner._CompiledEngine._signature = traced_signature
_jit.has_disk_cache = lambda dispatcher: False  # as on a new machine, for the model's kernel
runner._Run._precheck_path = traced_precheck
s = da.load_scenario("paper").with_overrides(
    {"run.duration": 0.01, "controller.nominal_model": "lumped"}
)
summary = da.run(s).summary
(terms, sig), = asked
print(json.dumps({"order": order, "asked": terms.py_func.__name__,
                  "called_with_it": list(terms.overloads) == [sig],
                  "diverged": summary["diverged"]}))
"""


def test_a_first_run_hands_the_child_its_models_kernel_with_the_signature_the_block_uses(
    tmp_path,
):
    """The runner asks for the model's kernel with the signature the block calls it with.

    On a first run (no cache of the model's kernel), once, as soon as the model exists: before
    the rest of the set-up (the path's check, the plant); it compiles the controller's kernel
    and the block meanwhile, and takes the model's kernel (from the child's cache entry) last.
    """
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}  # a new composition: its first compile
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run(
        [sys.executable, "-c", BESIDE], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == {
        "order": ["child", "precheck", "arc_step", "block", "wait", "lumped_model_terms"],
        "asked": "lumped_model_terms",
        "called_with_it": True,
        "diverged": False,
    }


def test_a_set_up_that_refuses_the_scenario_stops_the_models_compile(monkeypatch):
    events = []

    class Child:
        def kill(self):
            events.append("kill")

        def wait(self):
            events.append("wait")

    monkeypatch.setattr(_jit, "has_disk_cache", lambda dispatcher: False)
    monkeypatch.setattr(_jit, "compile_elsewhere", lambda d, sig: events.append("child") or Child())
    s = delta_arc.load_scenario("paper").with_overrides(
        {"trajectory.descent": 0.2, "run.duration": 2.0, "controller.nominal_model": "lumped"}
    )
    with pytest.raises(delta_arc.UnreachablePath):
        delta_arc.run(s)
    assert events == ["child", "kill", "wait"]


def test_the_disk_cache_check_is_a_stat_of_numbas_index():
    from delta_arc.dynamics.nominal.lumped import LumpedNominal, lumped_model_terms

    form = LumpedNominal().compiled()
    mass, cor, grav = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    form.terms(np.full(3, 0.3322), np.zeros(3), form.fparams, form.iparams, mass, cor, grav)
    assert _jit.has_disk_cache(lumped_model_terms)  # compiled or loaded: its index is on disk
    assert not _jit.has_disk_cache(numba.njit(lambda x: x))  # no disk cache at all


# --- one machine code per kernel: the Python paths pass the argument kinds the loop does ---------


def test_read_only_inputs_from_python_reuse_the_kernels_machine_code():
    # An observation's arrays are read-only views, and numba types a read-only array apart from
    # a writable one: each kernel below would compile a second time (0.4 to 2 s) for them.
    from delta_arc.control import ARC, ARCParameters, Observation
    from delta_arc.control import arc as arc_module
    from delta_arc.dynamics import uncertainty
    from delta_arc.dynamics.nominal import LumpedNominal, lumped
    from delta_arc.robot import kinematics
    from delta_arc.robot.geometry import HOME_DELTA
    from delta_arc.sim import sensing
    from delta_arc.sim.scenario import SensingSettings

    model = LumpedNominal()
    scalar = model.geometry.scalar()
    arc = ARC(model, ARCParameters(rho_hat0=0.3))
    q, rate = np.full(3, HOME_DELTA) + [0.02, -0.01, 0.03], np.array([0.1, -0.2, 0.3])

    def frozen(a):
        a = np.array(a, dtype=float)
        a.setflags(write=False)
        return a

    def results(kind):
        stage = sensing.Sensing(SensingSettings(), 1e-3, seed=0)
        p, rows = scalar.forward(kind(q))
        scalar.check(kind(q), frozen(rows))
        o = Observation(0.0, kind(q), kind(rate), kind(q + 0.01), kind(rate), kind(rate))
        return (
            model.terms(kind(q), kind(rate)),
            p,
            scalar.jacobians(kind(q), kind(rate)),
            stage.measure(kind(q), kind(rate), np.zeros(3)),
            arc.parts(o),
        )

    kernels = (
        lumped.lumped_terms,
        kinematics.forward,
        kinematics.jacobians,
        kinematics.workspace_status,
        sensing.sense,
        arc_module.arc_parts,
        uncertainty.joint_load,
    )
    writable = results(lambda a: np.array(a, dtype=float))
    compiled = {k.py_func.__name__: len(k.signatures) for k in kernels}
    read_only = results(frozen)
    assert {k.py_func.__name__: len(k.signatures) for k in kernels} == compiled
    np.testing.assert_equal(read_only, writable)
