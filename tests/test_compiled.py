"""The compiled kernel (numba, optional): the numpy kernel's law to 1e-12 per step.

Runs with and without numba: the tests that need it skip without it, the numba-absent
ones hide it in a subprocess. Per step both kernels start from the same state (the numpy
kernel's, copied into the compiled one), so that the comparison is of one step.
"""

import json
import os
import re
import subprocess
import sys
import textwrap
import warnings
from typing import Any

import numpy as np
import pytest
from blindness import run_blind
from neural_reference import jacobians

from rnc.control.neural import NeuralConfig, NeuralController
from rnc.control.neural.backend import BACKGROUND_ENV, KERNEL_ENV, kernel_report, make_kernel
from rnc.control.neural.kernel import KernelFallbackWarning
from rnc.exceptions import ConfigError, SingularJacobianError

try:
    import numba
except ImportError:
    HAVE_NUMBA = False
else:
    HAVE_NUMBA = bool(numba.__version__)

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed (rnc[fast])")
# One worker compiles the cache fixture once for the whole module.
pytestmark = pytest.mark.xdist_group("numba_compile")

STATE = ("w1", "w2", "dw1", "dw2", "u_prev", "x_prev", "u_dot", "x_dot", "u_nc")
TOLERANCE = 1e-12
DT = 1e-3


def kernels(d, m, batch, limit, **config):
    """The same law twice: numpy and compiled (batch: 4 members with different constants)."""
    count = 4 if batch else 1
    configs = [NeuralConfig(hidden=m, seed=s, psi=1.0 + s, damping=[1e-3, 0.0][s % 2],
                            u_dot_time_constant=0.02 * (s + 1), x_dot_time_constant=0.01 * s,
                            lambda1=10.0 + s, **config) for s in range(count)]
    effort = None if limit is None else np.full((count, d) if batch else d, limit)
    made = [make_kernel(d, configs if batch else configs[0], strict=False,
                        effort_limit=effort, kernel=kernel)
            for kernel in ("numpy", "numba")]
    assert [k.name for k in made] == ["numpy", "numba"]
    return made


def arm(array, b, batch):
    """Member b of a batch's array, or the one arm's array."""
    return array[b] if batch else array


def close(reference, value, what):
    reference, value = np.asarray(reference), np.asarray(value)
    assert np.array_equal(np.isnan(reference), np.isnan(value)), what
    finite = np.isfinite(reference)
    scale = max(1.0, float(np.abs(reference[finite]).max(initial=0.0)))
    error = float(np.abs(reference[finite] - value[finite]).max(initial=0.0))
    assert error <= TOLERANCE * scale, (what, error / scale)


def rate_bound(kernel, q, v, batch):
    """Per arm: how far two correct routes' W_dot may differ, relative to max(1, |W_dot|).

    Two round-offs are amplified: the solve's, by cond(J J^T + damping I) (J J^T is
    near-singular where the paper's single hidden output crosses 0, as in
    test_neural.py), and tanh's last bit (numpy's SIMD tanh and the C library's, numba's,
    differ by one ulp), by 1 / (1 - h^2) at a saturated hidden neuron.
    """
    eps = np.finfo(float).eps
    bounds = []
    for b in range(len(q) if batch else 1):
        w1, w2 = arm(kernel.w1, b, batch), arm(kernel.w2, b, batch)
        x = np.concatenate([arm(q, b, batch), arm(v, b, batch)])
        jac = jacobians(w1, w2, x)[0]
        damping = float(np.atleast_1d(kernel.damping)[b])
        cond = np.linalg.cond(jac @ jac.T + damping * np.eye(len(w2.T)))
        slope = max(float((1.0 - np.tanh(x @ w1) ** 2).min()), eps)
        bounds.append(max(TOLERANCE, 10 * eps * (cond + 1.0 / slope)))
    return bounds


@needs_numba
@pytest.mark.parametrize("batch", [False, True], ids=["one-arm", "batch"])
@pytest.mark.parametrize("m", [1, 2, 8])
@pytest.mark.parametrize("limit", [None, 3.0], ids=["free", "saturating"])
def test_compiled_step_is_the_numpy_step(batch, m, limit):
    """From the same state, one step of each kernel, along a closed loop (a damped
    pendulum per joint, noisy): U, U_NC, V, the U_dot and X_dot estimates agree to 1e-12
    (relative); W_dot to its conditioning (:func:`rate_bound`), 1e-12 when well posed.
    """
    d = 3
    numpy_kernel, compiled = kernels(d, m, batch, limit)
    rng = np.random.default_rng(m + 10 * batch)
    shape = (4, d) if batch else (d,)
    q, v, q_ref = rng.normal(0, 0.5, shape), np.zeros(shape), rng.normal(0, 0.5, shape)
    applied = None
    saturated = 0
    for k in range(400):
        for name in STATE:
            getattr(compiled, name)[...] = getattr(numpy_kernel, name)
        compiled.lyapunov[...] = numpy_kernel.lyapunov
        compiled.t_prev = numpy_kernel.t_prev
        args = (k * DT, q, v, q_ref, np.zeros(shape), applied)
        u = numpy_kernel.step(*args)
        close(u, compiled.step(*args), f"U at step {k}")
        for name in ("u_nc", "u_dot", "x_dot", "u_prev", "x_prev", "lyapunov"):
            close(getattr(numpy_kernel, name), getattr(compiled, name), f"{name} at step {k}")
        bounds = rate_bound(numpy_kernel, q, v, batch)
        for b, bound in enumerate(bounds):
            ours, theirs = (np.concatenate([arm(law.dw1, b, batch).ravel(),
                                            arm(law.dw2, b, batch).ravel()])
                            for law in (numpy_kernel, compiled))
            scale = max(1.0, float(np.abs(ours).max()))
            assert np.abs(ours - theirs).max() <= bound * scale, (k, b, bound)
        # Anti-windup: the law is told the torque the actuators applied.
        applied = u if limit is None else np.clip(u, -limit, limit)
        saturated += int(np.any(np.abs(u) >= limit)) if limit is not None else 0
        v = v + DT * (applied - 2.0 * v - 9.81 * np.sin(q) + rng.normal(0, 0.5, shape))
        q = q + DT * v
    assert (saturated > 0) == (limit is not None)


@needs_numba
@pytest.mark.parametrize("m", [1, 8])
def test_compiled_runs_alone_as_numpy_does(m):
    """Left to run on their own for 3 s of that loop, the two kernels stay within 1e-12
    (m = 8) and 1e-9 (m = 1: J J^T near-singular where the one hidden output crosses 0
    amplifies the round-off, as between rnc's law and the reference route; measured 1e-10).
    """
    bound = 1e-12 if m == 8 else 1e-9
    numpy_kernel, compiled = kernels(3, m, True, 5.0)
    rng = np.random.default_rng(0)
    q = {kernel: rng.normal(0, 0.3, (4, 3)) for kernel in ("numpy", "numba")}
    q["numba"] = q["numpy"].copy()
    v = {kernel: np.zeros((4, 3)) for kernel in q}
    q_ref = rng.normal(0, 0.3, (4, 3))
    for k in range(3000):
        noise = rng.normal(0, 0.5, (4, 3))
        for kernel, law in (("numpy", numpy_kernel), ("numba", compiled)):
            u = law.step(k * DT, q[kernel], v[kernel], q_ref, np.zeros((4, 3)))
            v[kernel] = v[kernel] + DT * (u - 2.0 * v[kernel] - 9.81 * np.sin(q[kernel])
                                          + noise)
            q[kernel] = q[kernel] + DT * v[kernel]
    scale = max(1.0, float(np.abs(q["numpy"]).max()))
    assert np.abs(q["numpy"] - q["numba"]).max() <= bound * scale
    for name in ("w1", "u_nc", "lyapunov"):
        reference = np.asarray(getattr(numpy_kernel, name))
        error = np.abs(reference - np.asarray(getattr(compiled, name))).max()
        assert error <= bound * max(1.0, float(np.abs(reference).max())), name


@needs_numba
def test_singular_members_are_nan_as_with_numpy():
    """J J^T singular (h = 0, no damping): a batch member's rates turn NaN in both kernels;
    one strict arm raises in both."""
    configs = [NeuralConfig(damping=0.0), NeuralConfig(damping=1e-3)]
    for kernel in ("numpy", "numba"):
        batch = make_kernel(3, configs, strict=False, kernel=kernel)
        batch.w1[...] = 0.0
        batch.step(0.0, np.ones((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
        assert np.isnan(batch.dw2[0]).all() and np.isfinite(batch.dw2[1]).all(), kernel
        one = make_kernel(3, configs[0], kernel=kernel)
        one.w1[...] = 0.0
        with pytest.raises(SingularJacobianError):
            one.step(0.0, np.ones(3), np.zeros(3), np.zeros(3), np.zeros(3))


@needs_numba
def test_controller_checks_inputs_as_before():
    """The compiled route checks the step's inputs itself; the errors are Controller's."""
    ctrl = NeuralController(3, kernel="numba")
    assert ctrl.kernel.name == "numba"
    zeros = np.zeros(3)
    with pytest.raises(ConfigError, match="q must have 3 values"):
        ctrl.step(0.0, np.zeros(2), zeros, zeros, zeros)
    with pytest.raises(ConfigError, match="v must be finite"):
        ctrl.step(0.0, zeros, np.array([0.0, np.nan, 0.0]), zeros, zeros)
    with pytest.raises(ConfigError, match="a_ref must be finite"):
        ctrl.step(0.0, zeros, zeros, zeros, zeros, np.full(3, np.inf))
    with pytest.raises(ConfigError, match="u_applied must have 3 values"):
        ctrl.step(0.0, zeros, zeros, zeros, zeros, None, np.zeros(4))
    reference = NeuralController(3, kernel="numpy")
    # Lists, integers, read-only and strided arrays all run, as with numpy.
    frozen = np.ones(3)
    frozen.flags.writeable = False
    inputs: list[tuple[Any, ...]] = [([0.1, 0.2, 0.3], [0, 0, 0], frozen, np.zeros(6)[::2]),
              (np.ones(3), np.zeros(3), np.ones(3), np.zeros(3))]
    for k, (q, v, q_ref, v_ref) in enumerate(inputs):
        u = ctrl.step(k * DT, q, v, q_ref, v_ref, None, None if k == 0 else np.ones(3))
        expected = reference.step(k * DT, q, v, q_ref, v_ref, None,
                                  None if k == 0 else np.ones(3))
        np.testing.assert_allclose(u, expected, rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="time must increase"):
        ctrl.step(DT, zeros, zeros, zeros, zeros)
    np.testing.assert_allclose(ctrl.weights, reference.weights, rtol=0, atol=1e-12)
    assert ctrl.lyapunov == pytest.approx(reference.lyapunov, rel=1e-12)


def test_kernel_choice(monkeypatch):
    """RNC_NEURAL_KERNEL and the kernel argument choose; auto is numba when it imports."""
    monkeypatch.setenv(KERNEL_ENV, "numpy")
    assert NeuralController(3).kernel.name == "numpy"
    assert kernel_report()["kernel"] == "numpy"
    monkeypatch.setenv(KERNEL_ENV, "auto")
    assert NeuralController(3).kernel.name == ("numba" if HAVE_NUMBA else "numpy")
    assert NeuralController(3, kernel="numpy").kernel.name == "numpy"
    monkeypatch.setenv(KERNEL_ENV, "fortran")
    with pytest.raises(ConfigError, match="kernel must be one of auto, numpy, numba"):
        NeuralController(3)


@needs_numba
def test_compile_failure_falls_back_to_numpy(monkeypatch):
    """numba present but the compilation failing: a warning, and the numpy kernel."""
    from rnc.control.neural import _compiled

    def fail(self):
        raise RuntimeError("no compiler today")

    monkeypatch.delenv(KERNEL_ENV, raising=False)
    monkeypatch.setattr(_compiled, "BROKEN", None)
    monkeypatch.setattr(_compiled.CompiledKernel, "_first_call", fail)
    with pytest.warns(KernelFallbackWarning, match="no compiler today"):
        ctrl = NeuralController(3)
    assert ctrl.kernel.name == "numpy"
    assert kernel_report()["kernel"] == "numpy"
    assert "no compiler today" in kernel_report()["reason"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once: the next ones fall back quietly
        assert NeuralController(3).kernel.name == "numpy"
    with pytest.raises(ConfigError, match="no compiler today"):  # numba asked for: no
        NeuralController(3, kernel="numba")


@needs_numba
def test_cache_key_covers_the_law_sources():
    """numba's disk cache checks only the cached function's file; the entry points carry a
    hash of law.py, kernel.py and _compiled.py in their closure, which numba's cache key
    includes, so that an edit of the law recompiles."""
    from rnc.control.neural import _compiled

    cells = [cell.cell_contents for cell in _compiled._ARMS.py_func.__closure__]
    assert cells == [_compiled._fingerprint()]


HIDE_NUMBA = """
    class Hide(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("numba", "llvmlite"):
                raise ImportError(f"hidden: {name}")
    sys.meta_path.insert(0, Hide())
"""

HIDDEN = """
    from rnc.control.neural import NeuralController
    from rnc.control.neural.backend import kernel_report
    from rnc.exceptions import ConfigError
    ctrl = NeuralController(3)
    ctrl.step(0.0, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))
    torque = ctrl.step(1e-3, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))
    try:
        NeuralController(3, kernel="numba")
        forced = None
    except ConfigError as error:
        forced = str(error)
    u = {"kernel": ctrl.kernel.name, "report": kernel_report()["kernel"], "forced": forced,
         "u": torque.tolist()}
"""


def test_runs_with_numba_absent():
    """numba hidden: the controller imports and runs on numpy alone, as before."""
    result = run_blind(HIDDEN, kernel="auto", setup=HIDE_NUMBA)
    assert set(result["top"]) <= {"numpy", "rnc"}, result["top"]
    out = result["u"]
    assert out["kernel"] == out["report"] == "numpy"
    assert "pip install 'rnc[fast]'" in out["forced"]
    reference = NeuralController(3, kernel="numpy")
    reference.step(0.0, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3))
    np.testing.assert_array_equal(
        out["u"], reference.step(1e-3, np.zeros(3), np.zeros(3), np.ones(3), np.zeros(3)))
    assert "WARNING" not in result["stderr"].upper()


BLIND_COMPILED = """
    from rnc.control.neural import NeuralController
    ctrl = NeuralController(3)
    u = [ctrl.kernel.name, ctrl.step(0.0, np.zeros(3), np.zeros(3), np.ones(3),
                                     np.zeros(3)).tolist()]
"""


@needs_numba
def test_compiled_route_is_blind_to_the_model():
    """With numba, the controller loads numba (which it alone may grow) and, beyond it,
    what it loads without it: no model library, no other package."""
    # What numba loads to compile anything is counted before the controller.
    result = run_blind(BLIND_COMPILED, kernel="auto",
                       setup="import numba\nnumba.njit(lambda x: x + 1.0)(np.zeros(1))\n")
    assert result["u"][0] == "numba"
    assert result["forbidden"] == []
    assert set(result["top"]) <= {"numpy", "rnc", "numba", "llvmlite"}, result["top"]
    assert set(result["rnc"]) <= {
        "rnc", "rnc.exceptions", "rnc.budgets", "rnc.control",
        "rnc.control.controller",
        "rnc.control.gains", "rnc.control.neural", "rnc.control.neural.config",
        "rnc.control.neural.law", "rnc.control.neural.kernel",
        "rnc.control.neural.controller", "rnc.control.neural._compiled",
        "rnc.control.neural.backend",
        "rnc.control.neural._cache"}, result["rnc"]


FIRST_CALL = textwrap.dedent("""
    import json
    from rnc.control.neural import NeuralController
    from rnc.control.neural.backend import kernel_report
    kernel = NeuralController(3).kernel.name
    print(json.dumps({"kernel": kernel, **kernel_report()}))
""")


#: The one variant every kernel compiles (with effort limits or without: inf).
VARIANT = "neural law"


SLOW_LOAD = textwrap.dedent("""
    import time
    from rnc.control.neural import _cache
    original = _cache._CacheFile._load_data
    def slow(self, name):
        time.sleep(1.5)  # a loaded machine: reading the cache takes longer than a second
        return original(self, name)
    _cache._CacheFile._load_data = slow
""")


def _first_call(root, umask=None, prelude="", background=False):
    """A new process builds a controller with its cache in ``root``: (report, stderr).

    ``background``: as the rnc command does (a cache miss compiles in a background process).
    """
    env = {**{k: v for k, v in os.environ.items() if k not in (KERNEL_ENV, BACKGROUND_ENV)},
           "NUMBA_CACHE_DIR": str(root), **({BACKGROUND_ENV: "1"} if background else {})}
    done = subprocess.run([sys.executable, "-c", prelude + FIRST_CALL], capture_output=True,
                          text=True,
                          check=True, env=env,
                          preexec_fn=None if umask is None else (lambda: os.umask(umask)))
    return json.loads(done.stdout), done.stderr


def _lines(stderr):
    return [line for line in stderr.splitlines() if line.strip()]


#: How long the background compile may take on a loaded machine [s].
COMPILE_TIMEOUT = 1800


@pytest.fixture(scope="module")
def compiled_cache(tmp_path_factory):
    """A cache filled once, as the rnc command fills it, under umask 000: a first process
    runs numpy and starts the background compile, a second one finds it running; then the
    fixture waits for it. (root, the first report and stderr, the second's)."""
    import time

    from rnc.control.neural._cache import LOCK_NAME

    root = tmp_path_factory.mktemp("numba") / "cache"
    first = _first_call(root, umask=0, background=True)
    meanwhile = _first_call(root, background=True)
    deadline = time.monotonic() + COMPILE_TIMEOUT
    while (root / LOCK_NAME).exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not (root / LOCK_NAME).exists(), "the background compile did not end"
    return root, first, meanwhile


def _copy(compiled_cache, tmp_path):
    """A copy of the filled cache (modes kept) and its one folder of files."""
    import shutil

    root = tmp_path / "cache"
    shutil.copytree(compiled_cache[0], root)
    (folder,) = [p for p in root.iterdir() if p.is_dir()]
    return root, folder


@needs_numba
def test_compilation_is_cached_on_disk_privately(compiled_cache, tmp_path):
    """A fresh cache, as the rnc command meets it: the first process runs numpy and says
    once that numba compiles in the background; a second one meanwhile starts no other
    compile; the background process compiles the law, says so in its log, and the
    next process loads them, silently. Made under umask 000, the folders are 0700 and the
    files 0600 all the same."""
    from rnc.control.neural._cache import LOG_NAME

    root, (first, stderr), (meanwhile, stderr_meanwhile) = compiled_cache
    assert first["kernel"] == "numpy" and first["compile"] == {}
    (line,) = _lines(stderr)
    pid = re.search(r"process (\d+), log ", line).group(1)
    assert line == ("rnc: the neural law runs on numpy this time: numba compiles it in the "
                    "background once this command ends, for the next runs (once per machine, "
                    f"about a minute on an idle machine; process {pid}, log {root / LOG_NAME})")
    assert first["reason"] == "not compiled yet: " + line.split(": ", 2)[2]
    assert meanwhile["kernel"] == "numpy"
    assert _lines(stderr_meanwhile) == [
        "rnc: the neural law runs on numpy this time: numba's background compile of it is "
        f"under way (process {pid}, log {root / LOG_NAME})"]
    assert (root / LOG_NAME).read_text().splitlines() == [
        f"rnc: compiling the neural law with numba; once per machine, then cached in {root} "
        "(about a minute)"]
    folders = [root, *(p for p in root.rglob("*") if p.is_dir())]
    files = [p for p in root.rglob("*") if p.is_file()]
    assert any(p.suffix == ".nbi" for p in files) and any(p.suffix == ".nbc" for p in files)
    assert {p.stat().st_mode & 0o777 for p in folders} == {0o700}
    assert {p.stat().st_mode & 0o777 for p in files} == {0o600}
    copy, _ = _copy(compiled_cache, tmp_path)
    for background in (True, False):
        second, stderr = _first_call(copy, background=background)
        assert second["compile"][VARIANT]["cache"] == "hit" and second["kernel"] == "numba"
        assert _lines(stderr) == []  # the notice comes with a compilation only
    # With effort limits or without: one compiled signature, loaded.
    limited, stderr = _first_call(copy, prelude=LIMITED_CALL)
    assert limited["kernel"] == "numba" and list(limited["compile"]) == [VARIANT]
    assert limited["compile"][VARIANT]["cache"] == "hit"
    assert _lines(stderr) == []
    slow, stderr = _first_call(copy, prelude=SLOW_LOAD)
    assert slow["compile"][VARIANT]["cache"] == "hit" and slow["compile"][VARIANT]["seconds"] > 1.5
    assert _lines(stderr) == []  # however long the loading takes


@needs_numba
@pytest.mark.parametrize("what", ["folder", "file"])
def test_a_cache_others_can_write_is_refused(compiled_cache, tmp_path, what):
    """The folder (or a file in it) writable by others: nothing is loaded, numpy runs, and
    one line names what and why."""
    root, folder = _copy(compiled_cache, tmp_path)
    index = next(folder.glob("*.nbi"))
    target = folder if what == "folder" else index
    target.chmod(0o777 if what == "folder" else 0o602)
    report, stderr = _first_call(root)
    assert report["kernel"] == "numpy" and report["compile"] == {}
    (line,) = _lines(stderr)
    mode = "group and others (mode 0777)" if what == "folder" else "others (mode 0602)"
    assert line == (f"rnc: not loading the compiled neural law from its cache: {target} is "
                    f"writable by {mode} (remove {folder}, or set NUMBA_CACHE_DIR to a folder "
                    "of your own); the neural law runs on numpy")
    assert report["reason"] in line


@needs_numba
def test_a_planted_index_is_never_unpickled_from_a_shared_folder(compiled_cache, tmp_path):
    """What the check prevents: an index whose unpickling runs code, in a folder others can
    write (as numba's in-tree cache is under umask 000), is not read."""
    import pickle

    import numba

    root, folder = _copy(compiled_cache, tmp_path)
    marker = tmp_path / "ran"
    index = next(folder.glob("*.nbi"))

    class Planted:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    index.write_bytes(pickle.dumps(numba.__version__) + pickle.dumps(Planted()))
    index.chmod(0o600)
    folder.chmod(0o733)
    report, stderr = _first_call(root)
    assert report["kernel"] == "numpy" and "writable by group and others" in stderr
    assert not marker.exists()


#: Stops a process at its first cache miss, after the load, before numba compiles: what
#: follows a miss (compiling, caching, loading next time) is the fixture's to check.
STOP_AT_MISS = textwrap.dedent("""
    import json, os, sys
    from rnc.control.neural import _cache
    original = _cache.TrustedCache.load_overload
    def load_then_stop(self, sig, target_context):
        loaded = original(self, sig, target_context)
        if loaded is None:
            print(json.dumps({"miss": True}))
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
        return loaded
    _cache.TrustedCache.load_overload = load_then_stop
""")


#: A controller with effort limits (the same compiled variant), reported; the process ends.
LIMITED_CALL = textwrap.dedent("""
    import json, os, sys
    import numpy as np
    from rnc.control.neural import NeuralController
    from rnc.control.neural.backend import kernel_report
    kernel = NeuralController(3, effort_limit=np.full(3, 10.0)).kernel.name
    print(json.dumps({"kernel": kernel, **kernel_report()}))
    sys.stdout.flush()
    os._exit(0)
""")


@needs_numba
def test_a_damaged_cache_file_is_deleted_said_once_and_read_as_a_miss(compiled_cache, tmp_path):
    """A data file cut short: deleted, said once with its name, and a cache miss, which
    compiles and caches as a fresh cache's miss does (the fixture compiles one)."""
    root, folder = _copy(compiled_cache, tmp_path)
    (data,) = folder.glob("*.nbc")  # the one compiled variant
    size = data.stat().st_size
    with data.open("r+b") as handle:
        handle.truncate(size // 3)
    report, stderr = _first_call(root, prelude=STOP_AT_MISS)
    assert report == {"miss": True}
    (line,) = _lines(stderr)
    assert line.startswith(f"rnc: removed a damaged cache file of the compiled neural law, "
                           f"{data} (UnpicklingError: ")
    assert line.endswith("; compiling it again (about a minute, once)")
    assert not data.exists()
    assert list(folder.glob("*.nbi"))  # only the damaged data file went, not the index


@needs_numba
def test_untrusted_says_why(tmp_path, monkeypatch):
    """The checks themselves: owner, group and other write, links; sticky folders above."""
    from rnc.control.neural._cache import make_private, untrusted

    root = tmp_path / "a" / "root"
    folder = root / "leaf"
    make_private(folder)
    assert {p.stat().st_mode & 0o777 for p in (tmp_path / "a", root, folder)} == {0o700}
    assert untrusted(folder, root) is None
    assert untrusted(tmp_path / "missing", root) is None  # nothing to load
    (folder / "x.nbi").write_bytes(b"")
    (folder / "x.nbi").chmod(0o620)
    assert untrusted(folder, root) == f"{folder / 'x.nbi'} is writable by its group (mode 0620)"
    (folder / "x.nbi").chmod(0o600)
    (folder / "y.nbi").symlink_to(folder / "x.nbi")
    assert untrusted(folder, root) == f"{folder / 'y.nbi'} is a symbolic link"
    (folder / "y.nbi").unlink()
    root.chmod(0o770)
    assert "is writable by its group" in untrusted(folder, root)
    root.chmod(0o700)
    (tmp_path / "a").chmod(0o777)  # above the root: others may write it only if sticky
    assert untrusted(folder, root) == (f"{tmp_path / 'a'} is writable by group and others "
                                       "(mode 0777)")
    (tmp_path / "a").chmod(0o1777)
    assert untrusted(folder, root) is None
    (tmp_path / "a").chmod(0o755)
    uid = os.stat(folder).st_uid
    monkeypatch.setattr(os, "geteuid", lambda: uid + 1)
    assert untrusted(folder, root) == (f"{folder / 'x.nbi'} is owned by uid {uid}, not this "
                                       f"user (uid {uid + 1})")


@needs_numba
def test_a_background_compile_runs_detached_once(tmp_path, monkeypatch):
    """The launcher alone, on a stand-in command: a detached process (its own session)
    holding the lock with its id, none other started while it runs, the lock released at
    its end (a new one then starts), a stale lock (an ended process) replaced."""
    import time

    from rnc.control.neural import _cache

    root = tmp_path / "cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(root))
    monkeypatch.setattr(_cache, "cache_root", lambda: root)
    marker = tmp_path / "ended"
    script = ("import os, pathlib, time, sys\n"
              "from rnc.control.neural import _cache\n"
              f"_cache.cache_root = lambda: pathlib.Path({str(root)!r})\n"
              "print(os.getsid(0), flush=True)\n"
              f"while not pathlib.Path({str(marker)!r}).exists(): time.sleep(0.05)\n"
              "_cache.release()\n")
    command = [sys.executable, "-c", script]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    said = _cache.compile_in_background(command, tmp_path, env)
    pid = int(re.search(r"process (\d+),", said).group(1))
    assert said.startswith("numba compiles it in the background once this command ends")
    assert (root / _cache.LOCK_NAME).read_text().strip() == str(pid)
    assert (root / _cache.LOCK_NAME).stat().st_mode & 0o777 == 0o600
    assert (root / _cache.LOG_NAME).stat().st_mode & 0o777 == 0o600
    again = _cache.compile_in_background(command, tmp_path, env)
    assert again == (f"numba's background compile of it is under way (process {pid}, log "
                     f"{root / _cache.LOG_NAME})")
    marker.touch()
    deadline = time.monotonic() + 60
    while (root / _cache.LOCK_NAME).exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not (root / _cache.LOCK_NAME).exists()
    assert (root / _cache.LOG_NAME).read_text().strip() == str(pid)  # its own session
    os.waitpid(pid, 0)
    (root / _cache.LOCK_NAME).write_text(f"{pid}\n")  # an ended process's: stale
    (root / _cache.LOCK_NAME).chmod(0o600)
    marker.unlink()
    said = _cache.compile_in_background(command, tmp_path, env)
    assert said.startswith("numba compiles it in the background")
    assert int(re.search(r"process (\d+),", said).group(1)) != pid
    marker.touch()


@needs_numba
def test_the_background_compile_waits_for_the_command_to_end(tmp_path, monkeypatch):
    """It returns when the process ends (reaped here, as a shell reaps a command), and
    after ``most`` seconds whatever; the lock's time is kept fresh while it waits."""
    import subprocess
    import threading
    import time

    from rnc.control.neural import _cache

    monkeypatch.setattr(_cache, "cache_root", lambda: tmp_path)
    lock = tmp_path / _cache.LOCK_NAME
    lock.write_text("1\n")
    os.utime(lock, (0, 0))
    command = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(0.6)"])
    threading.Thread(target=command.wait, daemon=True).start()
    start = time.monotonic()
    _cache.wait_for(command.pid, poll=0.02, most=60)
    assert command.poll() is not None  # returned once it had ended, not before
    assert time.monotonic() - start < 30
    assert lock.stat().st_mtime > 1e9  # touched while it waited
    start = time.monotonic()
    _cache.wait_for(os.getpid(), poll=0.02, most=0.3)  # this process never ends here
    assert 0.3 <= time.monotonic() - start < 10


@needs_numba
def test_a_lock_not_of_this_user_or_too_old_is_stale(tmp_path):
    from rnc.control.neural import _cache

    lock = tmp_path / _cache.LOCK_NAME
    lock.write_text(f"{os.getpid()}\n")
    lock.chmod(0o600)
    assert _cache._running(lock) == os.getpid()  # a live process
    lock.chmod(0o622)
    assert _cache._running(lock) is None  # others could have written it
    lock.chmod(0o600)
    old = time_now = __import__("time").time()
    os.utime(lock, (old, time_now - _cache.STALE_LOCK_SECONDS - 1))
    assert _cache._running(lock) is None
    os.utime(lock, (old, time_now - _cache.STALE_LOCK_SECONDS + 60))
    assert _cache._running(lock) == os.getpid()
    lock.write_text("garbage")
    assert _cache._running(lock) is None
