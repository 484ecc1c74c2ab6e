"""The time loop of the reduced models, compiled from C (``engine = "compiled"``).

The Python :class:`~fe_frog.coupler.Coupler` costs about 20 µs per implicit stage
whatever the heat model: the stage bookkeeping, the body's Newton and the friction law
run in the interpreter (``benchmarks/profile_reduced.py``). For the diagonal heat models
(modal, lumped) every stage is a few dozen floating-point operations, so the same
algorithm in C (``loop.c``, next to this module) runs at a few hundred nanoseconds per
stage.

This module is that algorithm, not an approximation of it: the same stages (backward
Euler or SDIRK2, the resolvent heat stage of :mod:`fe_frog.models.base`), the same
safeguarded Newton of :meth:`fe_frog.body.RigidBody.solve_stage` on the coupled body
stage, the same maximum-principle monitor with the backward-Euler redo, the same
compensated energy sums, milestones, runaway and step-too-large diagnoses. It gives the
Python coupler's results to round-off (``tests/test_compiled.py``).

What it covers is what a fast parameter study needs, and a scene asking for more is
rejected with the reason (:func:`unsupported`): fixed steps of ``be`` or ``sdirk2``,
regularized friction with the Stribeck (43) or Coulomb law, the force drive, implicit
coupling, and loads h_T, h_F that are constants or ``"step"``. Set-valued friction (event
location), adaptivity, the velocity drive and the exponential schemes stay with the
Python engine.

Between output milestones the loop runs compiled; at each milestone it hands the
accepted steps back as :class:`~fe_frog.coupler.StepInfo`, and the coupler's state
(``state()``, checkpoints, restart) is the Python coupler's own.

The loop is built with cffi and the system C compiler, the same tools DOLFINx's form
JIT uses, on first use, and kept in :func:`cache_dir` (``$FE_FROG_CACHE``, default
``$XDG_CACHE_HOME/fe_frog``). Where it cannot be built, ``engine = "auto"`` falls back to
the Python loop and says why in the summary; ``engine = "compiled"`` is an error.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

from fe_frog.body import D_MIN, StepTooLarge
from fe_frog.coupler import _SNAPSHOT_SCALARS, MP_RTOL, Coupler, RunStopped, StepInfo
from fe_frog.parameters import ParameterError
from fe_frog.scene import Scene
from fe_frog.timestepping import SDIRK2

__all__ = [
    "CompiledCoupler", "available", "cache_dir", "check_supported", "unavailable_reason",
    "unsupported",
]  # fmt: skip

#: scheme codes of the kernel
_SCHEMES = {"be": 0, "sdirk2": 1}
#: status codes of the kernel
OK, MILESTONE, FULL, DONE, STEP_TOO_LARGE, RUNAWAY, NON_FINITE, DT_UNDERFLOW = range(8)
_ROWS = 4096  #: steps handed back per kernel call at most

#: the C source of the loop, next to this module
SOURCE = Path(__file__).with_name("loop.c")
_CDEF = """
int fe_frog_run(double *xn, double *xp, int n, double *Sn, double *Sp, double *ctl,
                double *mp, long *cnt, const double *lam, const double *beta,
                const double *sx, const double *wx, const double *prm, const double *lp,
                double *out, int out_rows, double *sbuf, double *res);
"""
#: flags: no floating-point contraction (FMA), so every operation rounds as in Python
CFLAGS = ["-O2", "-ffp-contract=off", "-fno-fast-math"]
_LIB: tuple | None = None
_LIB_ERROR: str | None = None


def cache_dir() -> Path:
    """Where the compiled loop is kept: $FE_FROG_CACHE, else $XDG_CACHE_HOME/fe_frog."""
    if os.environ.get("FE_FROG_CACHE"):
        return Path(os.environ["FE_FROG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fe_frog"


def _library():
    """(ffi, lib) of the compiled loop: built with cffi on first use, then cached on disk.

    The file name carries a hash of the source, the cffi and Python versions and the
    flags, so a changed source is rebuilt. Ranks that build at the same time each build
    in their own directory and move the result into place atomically.
    """
    global _LIB, _LIB_ERROR
    if _LIB is not None or _LIB_ERROR is not None:
        return _LIB
    try:
        import cffi

        src = SOURCE.read_text()
        tag = "|".join([src, cffi.__version__, sys.version, platform.machine(), *CFLAGS])
        name = "_fe_frog_loop_" + hashlib.sha256(tag.encode()).hexdigest()[:16]
        cache = cache_dir()
        found = sorted(cache.glob(name + ".*so")) if cache.is_dir() else []
        if found:
            path = found[0]
        else:
            cache.mkdir(parents=True, exist_ok=True)
            ffi = cffi.FFI()
            ffi.cdef(_CDEF)
            ffi.set_source(name, src, extra_compile_args=CFLAGS, libraries=["m"])
            with tempfile.TemporaryDirectory(dir=cache) as tmp:
                built = Path(ffi.compile(tmpdir=tmp, verbose=False))
                path = cache / built.name
                os.replace(built, path)
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        _LIB = (mod.ffi, mod.lib)
    except Exception as exc:  # no compiler, no cffi, unwritable cache: say which
        _LIB_ERROR = f"{type(exc).__name__}: {exc}".strip()[:300]
    return _LIB


def available() -> bool:
    """True when the compiled loop can be built (or was) on this machine."""
    return _library() is not None


def unavailable_reason() -> str:
    """Why :func:`available` is False."""
    _library()
    return f"the compiled loop could not be built ({_LIB_ERROR}); it needs cffi and a C compiler"


def _load_code(value) -> tuple[float, float] | None:
    """(kind, value) of a load the loop evaluates: 0 = constant, 1 = step; else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return 0.0, float(value)
    if isinstance(value, str) and value.strip() == "step":
        return 1.0, 1.0
    return None


def check_supported(values: dict) -> None:
    """Raise a :class:`ParameterError` naming every key the compiled loop cannot run."""
    why = unsupported(values)
    if why:
        raise ParameterError("engine = 'compiled' cannot run this scene: " + "; ".join(why))


def unsupported(values: dict) -> list[str]:
    """Why a scene (its resolved values) cannot run on the compiled loop ([] if it can)."""
    v = values
    why = []
    if v["model"] not in ("modal", "lumped", "auto"):
        why.append(f"model = {v['model']!r} (the compiled loop runs 'modal' and 'lumped')")
    if v["scheme"] not in _SCHEMES:
        why.append(f"scheme = {v['scheme']!r} (allowed: {sorted(_SCHEMES)})")
    if v["adaptive"]:
        why.append("adaptive = true (fixed steps only)")
    if v["friction"] != "regularized":
        why.append(
            f"friction = {v['friction']!r} (regularized only; events need the Python engine)"
        )
    if v["drive"] != "force":
        why.append(f"drive = {v['drive']!r} (force drive only)")
    if v["coupling"] != "implicit":
        why.append(f"coupling = {v['coupling']!r} (implicit only)")
    if v["law"] not in ("stribeck", "coulomb"):
        why.append(f"law = {v['law']!r} (stribeck or coulomb)")
    for key in ("h_T", "h_F"):
        if _load_code(v[key]) is None:
            why.append(f"{key} = {v[key]!r} (a number or 'step')")
    return why


class CompiledCoupler(Coupler):
    """A :class:`~fe_frog.coupler.Coupler` whose :meth:`evolve` runs compiled.

    Everything else (the initial state, ``info``, ``state``/``set_state``, checkpoints,
    ``describe``) is the Python coupler's, on the same diagonal backend.
    """

    def __init__(self, comm, scene: Scene, thermal) -> None:
        check_supported(scene.values)
        lib = _library()
        if lib is None:
            raise ParameterError("engine = 'compiled': " + unavailable_reason())
        super().__init__(comm, scene, thermal)
        self._ffi, self._lib = lib
        v = scene.values
        th = thermal
        fr = scene.friction
        law = fr.law
        if law.name == "coulomb":
            lp = [1.0, law.fc, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        else:
            lp = [0.0, law.F0, law.fmin, law.b1, law.b2, law.b3, law.vmin, law._f_at_vmin]
        hT, hF = _load_code(v["h_T"]), _load_code(v["h_F"])
        self._lp = np.array(lp)
        self._prm = np.array([
            self.Bi, self.gamma, self.eps1, self.m0, fr.v_star, fr.eps0, self.runaway_p,
            MP_RTOL, hT[0], hT[1], hF[0], hF[1], SDIRK2.gamma, D_MIN,
        ])  # fmt: skip
        self._arrays = (
            np.ascontiguousarray(th.lam, dtype=float),
            np.ascontiguousarray(th.beta, dtype=float),
            np.ascontiguousarray(th.sx, dtype=float),
            np.ascontiguousarray(th.wx, dtype=float),
        )
        self._scheme = _SCHEMES[v["scheme"]]
        self._out = np.empty((_ROWS, 12))
        self._sbuf = np.empty((_ROWS, thermal.vector().size + 17))
        self._res = np.zeros(8)
        self._cnt = np.zeros(3, dtype=np.int64)

    def _pointers(self, *arrays) -> list:
        """C pointers to the (contiguous) arrays; the arrays must outlive the call."""
        fb = self._ffi.from_buffer
        return [fb("long[]" if a.dtype == np.int64 else "double[]", a) for a in arrays]

    def describe(self) -> dict:  # noqa: D102
        d = super().describe()
        d["engine"] = "compiled (C, cffi): the Python coupler's algorithm, fixed steps"
        d.pop("engine_why", None)
        return d

    def evolve(self, tau_end: float | None = None, output_dtau: float | None = None):
        """As :meth:`Coupler.evolve`; the steps between milestones run compiled.

        The coupler's state is the Python coupler's at every milestone and at the end. A
        consumer that stops early (``break``) leaves it at the last step it received.
        """
        v = self.scene.values
        tau_end = v["tau_end"] if tau_end is None else tau_end
        out_dt = v["output_dtau"] if output_dtau is None else output_dtau
        k_next = math.floor(self.tau / out_dt + 1e-9) + 1
        n = self.now.theta.size
        Sn = np.array([getattr(self.now, k) for k in _SNAPSHOT_SCALARS])
        Sp = np.array([getattr(self.prev, k) for k in _SNAPSHOT_SCALARS])
        mp = np.array([self._mp_lo, self._mp_hi])
        cnt = self._cnt
        ctl = np.array([self.tau, k_next, out_dt, tau_end, self.dt_next,
                        self.controller.dt_min, self.E0, self._scheme])  # fmt: skip
        out, res, sbuf = self._out, self._res, self._sbuf
        x_now, x_prev = self.now.theta, self.prev.theta
        args = self._pointers(x_now, x_prev, Sn, Sp, ctl, mp, cnt, *self._arrays, self._prm,
                              self._lp, out, sbuf, res)  # fmt: skip
        run = self._lib.fe_frog_run
        while True:
            start = (x_now.copy(), Sn.copy(), self.counters.steps,
                     self.counters.extra.get("monotone_fallbacks", 0))  # fmt: skip
            cnt[:] = 0
            res[7] = 0.0
            status = run(args[0], args[1], n, *args[2:14], _ROWS, args[14], args[15])
            rows = int(cnt[2])
            self._sync(Sn, Sp, mp, float(ctl[0]), start[2] + int(cnt[0]), start[3] + int(cnt[1]))
            self.body.newton_iterations += int(res[7])
            j = -1
            try:
                for j, o in enumerate(out[:rows].tolist()):  # noqa: B007 - used below
                    yield StepInfo(
                        tau=o[0], z=o[1], zdot=o[2], p=o[3], theta_wall=o[4], F=o[5],
                        friction_force=o[6], applied_force=o[7], stick=False, dt=o[8],
                        energy_residual=o[9], milestone=o[10] == 1.0,
                    )  # fmt: skip
            except GeneratorExit:  # the consumer stopped at row j: the state of that step
                if j < rows - 1:
                    self._rewind(j, start, n)
                raise
            if status in (MILESTONE, FULL):
                continue
            if status == DONE:
                return
            self._stop(status)

    def _sync(self, Sn, Sp, mp, tau: float, steps: int, fallbacks: int) -> None:
        """The Python coupler's state from the kernel's (θ vectors are shared)."""
        for k, name in enumerate(_SNAPSHOT_SCALARS):
            setattr(self.now, name, float(Sn[k]))
            setattr(self.prev, name, float(Sp[k]))
        self.tau = tau
        self._mp_lo, self._mp_hi = float(mp[0]), float(mp[1])
        self.counters.steps = steps
        if fallbacks:
            self.counters.extra["monotone_fallbacks"] = fallbacks
        self.dt_prev = None

    def _rewind(self, j: int, start, n: int) -> None:
        """Back to the state after row j of the last kernel call (prev: the row before)."""
        theta0, S0, steps0, fb0 = start
        b = self._sbuf[j]
        if j == 0:
            self.prev.theta[:] = theta0
            Sp = S0
        else:
            self.prev.theta[:] = self._sbuf[j - 1, :n]
            Sp = self._sbuf[j - 1, n : n + 15]
        self.now.theta[:] = b[:n]
        self._sync(b[n : n + 15], Sp, b[n + 15 : n + 17], float(self._out[j, 0]),
                   steps0 + j + 1, fb0 + int(self._out[j, 11]))  # fmt: skip

    def _stop(self, status: int) -> None:
        now = self.now
        if status == STEP_TOO_LARGE:
            code, w = int(self._res[6]), float(self._res[0])
            if code == 1:  # RigidBody.solve_stage's own diagnoses, by the loop's code
                exc = StepTooLarge.not_converged(int(self._res[5]), w)
            elif code == 2:
                exc = StepTooLarge.inadmissible(w)
            else:
                exc = StepTooLarge.heating_too_fast(self._res[2], w, self._res[1])
            raise RunStopped("step-too-large", f"at tau = {self.tau:.6g}: {exc}")
        if status == NON_FINITE:
            self._check_finite(now)
        if status == DT_UNDERFLOW:
            raise self._dt_underflow(float(self._res[0]))
        if status == RUNAWAY:
            raise self._runaway(now.p, now.zd, now.F)
        raise RunStopped("non-finite", f"compiled loop stopped with status {status}")
