"""Seeded fuzzing of everything a user types: scene files and ``--set`` values.

Several hundred garbled TOML documents, odd paths and ``--set`` values go through the
CLI's entry function :func:`fe_frog.cli.main` in this process (no subprocess per case).
For every case:

- the exit status is 0 (accepted) or 2 (rejected); argparse's own exit is caught. A
  real run of accepted input may also stop with a diagnosis of the physics (status 3,
  e.g. ``step-too-large`` for a wall temperature of -3e5), with complete files;
- nothing escapes as an exception, and nothing prints a traceback;
- a rejected input prints one ``fe-frog: error:`` line and writes nothing (the working
  directory and the ``--out`` directory are unchanged);
- it returns within :data:`CASE_SECONDS` (an interval timer turns a hang into a failure
  instead of a stuck test; expressions are bounded by construction, see
  :mod:`fe_frog.core.expressions`).

Accepted scenes are resolved with ``fe-frog scene``, which runs nothing, and its output
must load back. A subset runs ``fe-frog run`` for real, made short by overrides given
after the fuzzed ones (the later ``--set`` wins): the lumped model, five steps of 0.01,
no fields, plots or checkpoints; an accepted run must leave a complete summary.

The generator is :class:`random.Random` with a fixed seed, so a failure is reproducible;
the failing argv is printed. Serial only: the interval timer is per process, and the
cases exercise validation, which is identical on every rank.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time
import traceback
from pathlib import Path

import pytest

from fe_frog.cli import main
from fe_frog.config.scene import SPEC, Scene, builtin_scenes
from fe_frog.core.expressions import FUNCTIONS

pytestmark = pytest.mark.serial

SEED = 20261216
#: Garbled scene files, --set cases (resolved by `fe-frog scene`) and real short runs.
N_TOML, N_SET, N_RUN = 330, 220, 40
#: Wall-clock bound of one case [s]; the slowest measured case takes about 0.05 s.
CASE_SECONDS = 5.0
#: Overrides that make any accepted run short; given after the fuzzed --set values.
SHORT_RUN = [
    'model="lumped"', 'engine="python"', "tau_end=0.05", "dt=0.01", "adaptive=false",
    "fields=false", "plots=false", "checkpoint=false", "output_dtau=0.05", "series_dtau=0",
    "dt_min=1e-12", "runaway_p=1e6",
]  # fmt: skip

_SCENE_DIR = Path(__file__).resolve().parents[1] / "fe_frog" / "config" / "scenes"


class _Hang(Exception):
    """Raised by the interval timer when a case exceeds :data:`CASE_SECONDS`."""


def _on_alarm(signum, frame):
    raise _Hang(f"no return within {CASE_SECONDS} s")


# ------------------------------------------------------------------------ generators
def _number(rng: random.Random) -> str:
    pool = [
        "0", "-0", "1", "-1", "0.5", "2", "400", "1e-300", "1e300", "1e400", "-1e400",
        "inf", "-inf", "nan", "+nan", "1_000", "0x1F", "0o17", "0b101", "3.", ".5", "1e",
        "9" * 40, "-" + "9" * 40, "9" * 5000, "1e-400", "5e-324", "1.7976931348623157e308",
    ]  # fmt: skip
    if rng.random() < 0.5:
        return rng.choice(pool)
    return repr(rng.choice([1, -1]) * 10 ** rng.uniform(-12, 12))


def _formula(rng: random.Random, var: str, depth: int = 0) -> str:
    """A random formula: mostly well formed, sometimes huge, undefined or forbidden."""
    r = rng.random()
    if depth > 4 or r < 0.25:
        return rng.choice([
            var, var, "tau", "x", "y", "pi", "e", "0", "1", "2.5", "1e308", "10**7",
            "(10**7)**(10**6)", "9**9**9", "2**-1074", "10**400", "1" + "0" * 400, "True",
        ])  # fmt: skip
    if r < 0.55:
        op = rng.choice(["+", "-", "*", "/", "%", "**", "<", ">=", "//", "&", "=="])
        return f"({_formula(rng, var, depth + 1)} {op} {_formula(rng, var, depth + 1)})"
    if r < 0.8:
        fn = rng.choice([*FUNCTIONS, "print", "__import__", "eval", "open"])
        args = ", ".join(_formula(rng, var, depth + 1) for _ in range(rng.choice([0, 1, 1, 2, 3])))
        return f"{fn}({args})"
    if r < 0.87:
        return (f"({_formula(rng, var, depth + 1)} if {_formula(rng, var, depth + 1)} "
                f"else {_formula(rng, var, depth + 1)})")  # fmt: skip
    return rng.choice([
        "-" + _formula(rng, var, depth + 1), "x.real", "[1, 2]", "lambda: 1", "'a'",
        "().__class__", "(" * 250 + "1" + ")" * 250, "-" * 3000 + "1", "1 +", "sin(",
        "x if x", "f'{x}'", "{1: 2}", "x[0]", "x @ x", "not x", "x and 1", "1 < x < 2",
        "exp(x=1)", "min(x)", "max(x, 1, 2)", "(-1)**0.5", "log(-1)", "sqrt(-" + var + ")",
    ])  # fmt: skip


def _string(rng: random.Random, var: str) -> str:
    """A TOML string value (quoted) holding a formula, a keyword or garbage."""
    body = rng.choice([
        _formula(rng, var), _formula(rng, var), "step", " step ", "", "lumped", "modal", "fe",
        "set-valued", "velocity", "sdirk2", "etd2", "table", "no-such.csv", "/etc/passwd",
        "\\u0000", "\\uD800", "\\xff", "é", "\\n",
    ])  # fmt: skip
    body = body.replace("\\", "\\\\") if not body.startswith("\\u") else body
    quotes = ['"{}"', "'{}'", '"""{}"""', '"{}'] if rng.random() < 0.2 else ['"{}"']
    return rng.choice(quotes).format(body.replace('"', "'"))


def _value(rng: random.Random, var: str = "tau") -> str:
    """The text of one TOML value."""
    r = rng.random()
    if r < 0.4:
        return _number(rng)
    if r < 0.75:
        return _string(rng, var)
    return rng.choice([
        "true", "false", "[]", '["series"]', '["fields", "foo"]', "[1, 2]", "[[[1]]]",
        "{}", "{a = 1}", "1979-05-27T07:32:00Z", "07:32:00", "[" * 3000 + "]" * 3000,
        "{rtol = 1e-3}", "trues", "[1,", "=", "",
    ])  # fmt: skip


def _key(rng: random.Random) -> str:
    name = rng.choice(list(SPEC))
    r = rng.random()
    if r < 0.1:  # a typo
        i = rng.randrange(len(name))
        name = name[:i] + rng.choice("aeiouxz_") + name[i + 1 :]
    elif r < 0.15:
        name = rng.choice(["", " ", "groups.eps1", "bogus.eps1", "a.b.c", "é", "1", '"eps1"'])
    return name


def _var_of(key: str) -> str:
    return "x" if key == "theta0" else "tau"


def _garble_toml(rng: random.Random, base: str) -> bytes:
    """A scene document with 1-4 mutations at the line, token and byte level."""
    lines = base.splitlines()
    for _ in range(rng.randint(1, 4)):
        r = rng.random()
        i = rng.randrange(len(lines) + 1)
        if r < 0.35:  # a new or changed key, possibly in the wrong section
            key = _key(rng)
            lines.insert(i, f"{key} = {_value(rng, _var_of(key))}")
        elif r < 0.5 and lines:  # change the value of an existing line
            j = rng.randrange(len(lines))
            if "=" in lines[j]:
                key = lines[j].split("=", 1)[0].strip()
                lines[j] = f"{key} = {_value(rng, _var_of(key))}"
        elif r < 0.6:
            lines.insert(i, rng.choice([
                "[groups]", "[time]", "[bogus]", "[groups", "[[groups]]", "[groups.sub]",
                "[accuracy]", "[]", "[model]\n[model]", "accuracy = {rtol = 1e-3}",
            ]))  # fmt: skip
        elif r < 0.7 and len(lines) > 1:  # swap or drop lines
            j = rng.randrange(len(lines))
            k = rng.randrange(len(lines))
            lines[j], lines[k] = lines[k], lines[j]
            if rng.random() < 0.5:
                del lines[j]
        elif r < 0.8 and lines:  # duplicate a line (a key given twice)
            lines.insert(i, rng.choice(lines))
        else:
            break  # byte-level below
    raw = "\n".join(lines).encode()
    if rng.random() < 0.3:
        for _ in range(rng.randint(1, 3)):
            k = rng.randrange(len(raw) + 1)
            junk = rng.choice([b"\xff", b"\xfe", b"\x00", b"\x80", b"\xc3\x28", b"\xed\xa0\x80",
                               bytes([rng.randrange(256)]), b"\r", b"\t", b"\x1b[31m"])  # fmt: skip
            cut = rng.choice([0, 0, 1, rng.randrange(20)])
            raw = raw[:k] + junk + raw[k + cut :]
    if rng.random() < 0.05:
        raw = raw[: rng.randrange(len(raw) + 1)]  # truncated
    if rng.random() < 0.03:
        raw = rng.choice([b"\xff\xfe", b"\xfe\xff", b"\xef\xbb\xbf"]) + raw  # BOMs
    return raw


def _set_value(rng: random.Random, key: str) -> str:
    var = _var_of(key)
    r = rng.random()
    if r < 0.6:
        return _value(rng, var)
    if r < 0.8:  # a bare (unquoted) formula or word: read as a string
        return _formula(rng, var)
    return rng.choice(["400\nBi = 3", "1 # comment", " 5 ", "'''a\nb'''", "\x00", "[1, 2",
                       "${HOME}", "; rm -rf /", "=", "==1"])  # fmt: skip


def _physics_set(rng: random.Random) -> list[str]:
    """1-3 --set values for a real run: mostly in range, sometimes not."""
    plausible = {
        "eps1": lambda: f"{rng.uniform(1, 2000):.6g}", "Bi": lambda: f"{rng.uniform(0, 20):.6g}",
        "m0": lambda: f"{rng.uniform(0, 0.3):.6g}", "gamma": lambda: f"{rng.uniform(0.1, 5):.6g}",
        "zdot0": lambda: f"{rng.uniform(-50, 50):.6g}", "z0": lambda: f"{rng.uniform(-1, 1):.3g}",
        "h_F": lambda: '"' + _formula(rng, "tau") + '"', "h_T": lambda: _number(rng),
        "theta0": lambda: '"' + _formula(rng, "x") + '"',
        "friction": lambda: rng.choice(['"set-valued"', '"regularized"', '"frozen"']),
        "scheme": lambda: rng.choice(['"be"', '"bdf2"', '"sdirk2"', '"etd1"', '"etd2"', '"rk4"']),
        "eps0": lambda: rng.choice(["1e-2", "1e-6", "0", "2"]),
        "drive": lambda: rng.choice(['"force"', '"velocity"']),
        "zdot_drive": lambda: '"' + _formula(rng, "tau") + '"',
        "law": lambda: rng.choice(['"coulomb"', '"stribeck"', '"table"']),
        "coupling": lambda: rng.choice(['"fixed-point"', '"staggered"', '"implicit"']),
    }  # fmt: skip
    keys = rng.sample(sorted(plausible), rng.randint(1, 3))
    if rng.random() < 0.2 and keys[0] != "drive":
        keys += ["drive"]  # with a zdot_drive sometimes
    return [f"{k}={plausible[k]()}" for k in keys]


# ------------------------------------------------------------------------ the harness
class _Harness:
    """Runs cases through ``main`` and collects every violation."""

    def __init__(self, capsys, cwd: Path) -> None:
        self.capsys = capsys
        self.cwd = cwd
        self.failures: list[str] = []
        self.codes: dict[int, int] = {}
        self.slowest = (0.0, "")
        self.n = 0

    def call(
        self, argv: list[str], *, out: Path | None = None, diagnosed_ok: bool = False
    ) -> tuple[int | None, str, str]:
        """Run one case; ``diagnosed_ok``: a run may also stop with a diagnosis (status 3)."""
        before = sorted(os.listdir(self.cwd))
        self.n += 1
        code = None
        t0 = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, CASE_SECONDS)
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: unknown option, missing argument
            code = exc.code
        except _Hang as exc:
            self.failures.append(f"{argv!r}: {exc}")
        except Exception:  # the point: nothing may escape
            self.failures.append(f"{argv!r}: raised\n{traceback.format_exc()}")
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        wall = time.perf_counter() - t0
        self.slowest = max(self.slowest, (wall, repr(argv)[:200]))
        cap = self.capsys.readouterr()
        self.codes[code] = self.codes.get(code, 0) + 1
        where = repr(argv)[:600]
        if code not in ((0, 2, 3) if diagnosed_ok else (0, 2)):
            self.failures.append(f"{where}: exit status {code!r}; stderr: {cap.err[-800:]}")
        if "Traceback" in cap.err or "Traceback" in cap.out:
            self.failures.append(f"{where}: printed a traceback:\n{cap.err[-1500:]}")
        if code == 2:
            lines = [ln for ln in cap.err.splitlines() if ln.strip()]
            ours = bool(lines) and lines[-1].startswith("fe-frog: error:")
            usage = bool(lines) and lines[0].startswith("usage: fe-frog")  # argparse
            if not (ours and len(lines) == 1) and not usage:
                self.failures.append(f"{where}: not one error line: {cap.err[-800:]!r}")
            if out is not None and out.exists():
                self.failures.append(f"{where}: rejected, but wrote {out}")
        if sorted(os.listdir(self.cwd)) != before and out is None:
            self.failures.append(f"{where}: wrote into the working directory")
        return code, cap.out, cap.err


def test_fuzz_cli_input(capsys, tmp_path, monkeypatch):
    """No input ends in a traceback, a hang, a status other than 0/2, or stray output."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)  # a default --out (results/...) would land here and be seen
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    try:
        _fuzz(capsys, tmp_path, cwd)
    finally:
        signal.signal(signal.SIGALRM, previous)


def _fuzz(capsys, tmp_path: Path, cwd: Path) -> None:
    """The four families of cases; asserts at the end, after every case ran."""
    rng = random.Random(SEED)
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    h = _Harness(capsys, cwd)
    t_start = time.perf_counter()

    bases = [(_SCENE_DIR / f"{n}.toml").read_text() for n in builtin_scenes()]
    bases += [Scene.default().to_toml(), "[groups]\neps1 = 400\n", "eps1 = 400\nBi = 3\n"]

    # 1. garbled scene documents through `fe-frog scene`; an accepted one must load back
    accepted = 0
    for k in range(N_TOML):
        path = inputs / f"s{k}.toml"
        path.write_bytes(_garble_toml(rng, rng.choice(bases)))
        code, out, _ = h.call(["scene", str(path)])
        if code == 0:
            accepted += 1
            again = inputs / f"s{k}_resolved.toml"
            again.write_text(out)
            code2, out2, _ = h.call(["scene", str(again)])
            if code2 != 0 or out2.splitlines()[1:] != out.splitlines()[1:]:
                h.failures.append(f"{path}: `fe-frog scene` output does not load back the same")

    # 2. paths that are not scene files
    (inputs / "empty.toml").write_bytes(b"")
    (inputs / "blank.toml").write_bytes(b" \n\t\n")
    (inputs / "utf16.toml").write_bytes("eps1 = 400\n".encode("utf-16"))
    (inputs / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (inputs / "latin1.toml").write_bytes("# café\neps1 = 400\n".encode("latin-1"))
    (inputs / "adir.toml").mkdir()
    os.mkfifo(inputs / "fifo.toml")  # opening it would block: it must not be opened
    (inputs / "huge.toml").write_bytes(b"#" * (17 * 2**20))
    paths = ["empty.toml", "blank.toml", "utf16.toml", "binary.toml", "latin1.toml", "adir.toml",
             "fifo.toml", "huge.toml", "missing.toml", "empty.toml/x", "a\x00b",
             "x" * 5000]  # fmt: skip
    for name in paths:
        code, _, _ = h.call(["scene", str(inputs / name)])
        if code != 2:
            h.failures.append(f"scene file {name[:40]!r} accepted (status {code})")

    # 3. --set values through `fe-frog scene`
    for _ in range(N_SET):
        argv = ["scene"]
        for _ in range(rng.randint(1, 3)):
            key = _key(rng)
            argv += ["--set", f"{key}={_set_value(rng, key)}"]
        if rng.random() < 0.05:
            argv.insert(rng.randrange(1, len(argv) + 1), rng.choice(["--set", "--bogus", "-x"]))
        h.call(argv)

    # 4. real runs, made short by the overrides after the fuzzed values
    ran = 0
    for k in range(N_RUN):
        out = cwd / f"run{k}"
        sets = _physics_set(rng)
        if rng.random() < 0.25:
            key = _key(rng)
            sets.append(f"{key}={_set_value(rng, key)}")
        argv = ["run", "--out", str(out), "--no-progress"]
        for s in [*sets, *SHORT_RUN]:
            argv += ["--set", s]
        code, _, _ = h.call(argv, out=out, diagnosed_ok=True)
        if code in (0, 3):
            ran += code == 0
            summary = out / "summary.json"
            status = json.loads(summary.read_text())["status"] if summary.is_file() else None
            if (status == "completed") != (code == 0) or status is None:
                h.failures.append(f"{argv!r}: status {code}, but summary.json says {status}")

    total = time.perf_counter() - t_start
    print(f"fuzz: {h.n} cases in {total:.1f} s, statuses {h.codes}, scenes accepted {accepted}, "
          f"runs completed {ran}, slowest {h.slowest[0]:.3f} s: {h.slowest[1]}")  # fmt: skip
    assert not h.failures, f"{len(h.failures)} violations; first:\n" + "\n".join(h.failures[:5])
    assert h.n >= 500
    # the generator must reach both sides and the real runs (else it tests little)
    assert accepted >= 30 and h.codes.get(2, 0) >= 200 and ran >= 10, h.codes
    # no bound on the total: a hang is caught per case (CASE_SECONDS), and speed is not a
    # test's business (the total is printed above)
