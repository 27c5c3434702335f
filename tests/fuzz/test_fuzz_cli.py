"""A property-based fuzzer over the command line and over mutated stores, bundles and maps.

Every case must end in one of two ways: exit 0 with its outputs written, or exit 2 with one line
on stderr and no traceback. Either way nothing outside the named outputs changes (inputs, the
user's own files) and no temporary folder is left behind. Mutated data runs in a child process
under a memory limit and a time limit, so a hang or a runaway allocation fails the case; every
kind of mutation is run at least once (an explicit example each), then drawn ones.

Set ``BTFQUILT_FUZZ_EXAMPLES`` to run more cases than the suite's default, and
``BTFQUILT_FUZZ_REPORT=FILE`` to write the outcome counts as JSON.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import io
import itertools
import json
import os
import shutil
import signal
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from btfquilt.cli import main

from .children import ForkServer

pytestmark = pytest.mark.slow

EXAMPLES = int(os.environ.get("BTFQUILT_FUZZ_EXAMPLES", "0"))
#: Seconds and bytes of address space one mutated-data case may use.
CASE_SECONDS = 60
CASE_MEMORY = 6 * 2**30

OUTCOMES: Counter[str] = Counter()


def _report() -> None:
    out = os.environ.get("BTFQUILT_FUZZ_REPORT")
    if out and OUTCOMES:
        Path(out).write_text(json.dumps(dict(sorted(OUTCOMES.items())), indent=1) + "\n")


atexit.register(_report)


def _fuzz_settings(default: int) -> settings:
    return settings(
        max_examples=EXAMPLES or default,
        deadline=None,
        derandomize=True,  # the suite is deterministic; more examples come from EXAMPLES
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


# -- inputs, built once --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def inputs(pebbles16_paper, tmp_path_factory) -> Path:
    """A store, a bundle with a map in it, a separate map and an image, in one folder."""
    import numpy as np
    from PIL import Image

    d = tmp_path_factory.mktemp("fuzz-inputs")
    for name in ("S.btf.zarr", "v.btfc"):
        shutil.copytree(pebbles16_paper / name, d / name)
    for where in (["-o", str(d / "m.qmap.npz")], []):  # a map file, then the bundle's own
        synthesize = ["synthesize", str(d / "v.btfc"), *where, "--size", "32", "--patch", "8"]
        assert main(synthesize) == 0
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 256, (24, 24, 3), dtype=np.uint8)).save(d / "photo.png")
    return d


def _snapshot(root: Path) -> dict[str, str]:
    """Every path under ``root``: a file's SHA-256, or what else it is."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = "link:" + os.readlink(p)
        elif p.is_dir():
            out[rel] = "dir"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "special"
    return out


@contextlib.contextmanager
def _sandbox(inputs: Path):
    """A fresh folder with links to the inputs, a user's folder of notes and an existing PNG."""
    with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
        d = Path(tmp)
        for p in inputs.iterdir():
            (shutil.copytree if p.is_dir() else shutil.copy)(p, d / p.name)
        (d / "mine" / "sub").mkdir(parents=True)
        (d / "mine" / "notes.txt").write_text("the user's own notes\n")
        (d / "old.png").write_bytes((inputs / "photo.png").read_bytes())
        yield d


# -- the command line ------------------------------------------------------------------------------

HOSTILE_NUMBERS = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "99999999999", "abc", ""]
OUTPUTS = [
    "new.png",
    "new",
    "mine",
    "mine/sub",
    "old.png",
    "S.btf.zarr",
    "v.btfc",
    "S.btf.zarr/data",
    "missing/x.png",
    "/dev/full",
]


def _numbers(*valid: str) -> st.SearchStrategy[str]:
    return st.sampled_from([*valid, *HOSTILE_NUMBERS])


def _option(name: str, values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.just([]), values.map(lambda v: [name, v]))


def _command(
    head: list[str], *options: st.SearchStrategy[list[str]]
) -> st.SearchStrategy[list[str]]:
    return st.tuples(*options).map(lambda parts: head + [a for p in parts for a in p])


OUT = st.sampled_from(OUTPUTS)
FORCE = st.sampled_from([[], ["--force"]])
SEED = _option("--seed", _numbers("0", "3", "4294967295", "4294967296"))
QUILT = (
    _option("--size", st.sampled_from(["24", "32x16", "0", "-5", "70000", "axb", "1e3"])),
    _option("--patch", _numbers("8", "12", "100")),
    _option("--overlap", _numbers("2", "4", "7", "8")),
    _option("--rule", st.sampled_from(["seam", "paper", "efros-freeman", "bogus"])),
    _option("--tolerance", _numbers("0.1")),
    _option("--p", _numbers("0.5")),
    _option("--candidates", _numbers("1", "4")),
    SEED,
    st.sampled_from([[], ["--tileable"]]),
)

COMMANDS = st.one_of(
    _command(["info", "S.btf.zarr"], st.sampled_from([[], ["--json"]])),
    _command(
        ["info"], st.sampled_from(["v.btfc", "m.qmap.npz", "mine", "photo.png"]).map(lambda p: [p])
    ),
    _command(
        ["preview"],
        st.sampled_from([["S.btf.zarr"], ["v.btfc"], ["mine"]]),
        OUT.map(lambda o: ["-o", o]),
        FORCE,
        _option("--cell", _numbers("16", "32")),
    ),
    _command(
        ["quilt-image", "photo.png"],
        OUT.map(lambda o: ["-o", o]),
        FORCE,
        _option("--seams", OUT),
        *QUILT,
    ),
    _command(
        ["synthesize", "v.btfc"],
        OUT.map(lambda o: ["-o", o]),
        FORCE,
        *QUILT,
        _option("--max-theta", _numbers("30", "90", "-10")),
        _option("--channels", _numbers("4")),
        _option("--preview", OUT),
    ),
    _command(
        ["render", "v.btfc"],
        OUT.map(lambda o: ["-o", o]),
        FORCE,
        st.just(["--size", "32x24"]),
        _option("--mesh", st.sampled_from(["plane", "sphere", "photo.png", "mine", "x"])),
        _option("--exposure", _numbers("1", "2.5")),
        _option("--uv-scale", _numbers("2")),
        _option(
            "--light",
            st.sampled_from(
                ["0,3,0", "2,3,3:30", "1e308,1,1", "nan,1,1", "1,1", "1,1,1:-4", "1,1,1:1:2,2"]
            ),
        ),
        _option("--qmap", st.sampled_from(["m.qmap.npz", "photo.png", "mine"])),
    ),
    _command(
        ["compress", "S.btf.zarr"],
        OUT.map(lambda o: ["-o", o]),
        FORCE,
        st.just(["--preset", "paper", "--no-holdout"]),
        _option("--light-order", _numbers("2", "3")),
        _option("--regularization", _numbers("1e-4")),
        _option("--scheduler", st.sampled_from(["threads", "nonsense", "tcp://127.0.0.1:1"])),
    ),
    _command(
        ["sample", "--material"],
        st.sampled_from([["pebbles"], ["nope"]]),
        OUT.map(lambda o: ["-o", o]),
        FORCE,
        st.just(["--supersample", "1"]),
        _option("--size", _numbers("8", "70000")),
        _option(
            "--directions",
            st.sampled_from(["uniform-5", "uniform-100000000", "uniform-0", "ubo9999"]),
        ),
        SEED,
    ),
    _command(
        ["export", "v.btfc", "--html"],
        OUT.map(lambda o: [o]),
        FORCE,
        _option("--qmap", st.sampled_from(["m.qmap.npz", "photo.png"])),
    ),
    _command(
        ["demo", "-o"],
        OUT.map(lambda o: [o]),
        FORCE,
        st.sampled_from(
            [
                ["--frames", "-1"],
                ["--size", "0"],
                ["--patch", "nan"],
                ["--output-size", "-3"],
                ["--render-size", "0"],
            ]
        ),
    ),
)


def _outputs(argv: list[str]) -> set[str]:
    """The paths a command names as outputs."""
    named = {
        "-o",
        "--output",
        "--seams",
        "--preview",
        "--html",
        "--map",
        "--turntable",
        "--single-file",
    }
    return {b for a, b in itertools.pairwise(argv) if a in named}


def _touched_only(before: dict[str, str], after: dict[str, str], outputs: set[str]) -> list[str]:
    """Paths that changed and are neither an output nor inside one."""

    def allowed(rel: str) -> bool:
        return any(rel == o or rel.startswith(o.rstrip("/") + "/") for o in outputs)

    keys = set(before) | set(after)
    return sorted(k for k in keys if before.get(k) != after.get(k) and not allowed(k))


def _one_line_error(err: str) -> bool:
    lines = [s for s in err.splitlines() if s.strip()]
    if "Traceback" in err:
        return False
    errors = [s for s in lines if "error:" in s]
    return len(errors) == 1 and all(s.startswith(("usage:", " ", "btfquilt")) for s in lines)


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


@pytest.mark.filterwarnings("ignore")
@_fuzz_settings(60)
@given(argv=COMMANDS)
def test_every_command_line_exits_cleanly(inputs, argv):
    with _sandbox(inputs) as d:
        before = _snapshot(d)
        cwd = Path.cwd()
        err = io.StringIO()
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(CASE_SECONDS)
        try:
            os.chdir(d)
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                try:
                    code = main(argv)
                except SystemExit as e:  # argparse
                    code = e.code if isinstance(e.code, int) else 2
        except _Timeout:
            pytest.fail(f"{argv}: still running after {CASE_SECONDS} s")
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
            os.chdir(cwd)
        after = _snapshot(d)
        OUTCOMES[f"cli exit {code}"] += 1
        assert code in (0, 2), (argv, err.getvalue())
        if code == 2:
            assert _one_line_error(err.getvalue()), (argv, err.getvalue())
            assert before == after, (argv, _touched_only(before, after, set()))
        else:
            assert not _touched_only(before, after, _outputs(argv)), argv
        assert not [k for k in after if k.endswith(".tmp") or ".old-" in k], argv


# -- mutated data ---------------------------------------------------------------------------------

MUTATIONS = ["truncate", "flip", "delete", "empty", "folder", "devzero", "fifo", "outside", "nest"]
READERS = {
    "S.btf.zarr": [
        ["info", "--verify", "S.btf.zarr"],
        ["compress", "S.btf.zarr", "-o", "out.btfc", "--preset", "paper", "--no-holdout"],
    ],
    "v.btfc": [
        ["render", "v.btfc", "-o", "out.png", "--size", "32x24"],
        ["synthesize", "v.btfc", "-o", "out.qmap.npz", "--size", "24", "--patch", "8"],
        ["export", "v.btfc", "--html", "site"],
    ],
    "m.qmap.npz": [
        ["render", "v.btfc", "--qmap", "m.qmap.npz", "-o", "out.png", "--size", "32x24"]
    ],
}


def _members(root: Path) -> list[str]:
    if root.is_file():
        return [""]
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def _mutate(target: Path, how: str, at: float) -> bool:
    """Damage ``target`` (a file); True if what a reader sees is certainly corrupt."""
    size = target.stat().st_size
    if how == "truncate":
        target.write_bytes(target.read_bytes()[: int(size * at)])
        return True
    if how == "flip":
        data = bytearray(target.read_bytes())
        i = min(int(size * at), size - 1)
        data[i] ^= 0x5A
        target.write_bytes(bytes(data))
        return target.suffix not in (".json", ".npz")  # a flip in text may stay valid
    target.unlink()
    if how == "empty":
        target.touch()
    elif how == "folder":
        target.mkdir()
    elif how == "devzero":
        target.symlink_to("/dev/zero")
    elif how == "fifo":
        os.mkfifo(target)
    elif how == "outside":
        elsewhere = Path(tempfile.gettempdir()) / "btfquilt-fuzz-elsewhere"
        elsewhere.write_bytes(b"x" * 64)
        target.symlink_to(elsewhere)
    elif how == "nest":
        target.write_text("[" * 100_000 + "]" * 100_000)
    return True


@pytest.fixture(scope="module")
def children():
    """Where the mutated-data cases run: one child process each (see children.py)."""
    with ForkServer({**os.environ, "NUMBA_NUM_THREADS": "1"}) as server:
        yield server


#: One case of each mutation, over every input and several readers.
EVERY_MUTATION = [
    ("S.btf.zarr", 0, "truncate", 0.5, 1),
    ("v.btfc", 1, "flip", 0.3, 0),
    ("m.qmap.npz", 0, "delete", 0.0, 0),
    ("v.btfc", 2, "empty", 0.0, 2),
    ("S.btf.zarr", 3, "folder", 0.0, 0),
    ("v.btfc", 0, "devzero", 0.0, 1),
    ("S.btf.zarr", 1, "fifo", 0.0, 0),
    ("m.qmap.npz", 0, "outside", 0.0, 0),
    ("v.btfc", 3, "nest", 0.0, 2),
]
assert sorted(how for _, _, how, _, _ in EVERY_MUTATION) == sorted(MUTATIONS)


def _every_mutation(test):
    for data, member, how, at, reader in reversed(EVERY_MUTATION):
        test = example(data=data, member=member, how=how, at=at, reader=reader)(test)
    return test


@pytest.mark.filterwarnings("ignore")
@_fuzz_settings(24)
@given(
    data=st.sampled_from(sorted(READERS)),
    member=st.integers(0, 10_000),
    how=st.sampled_from(MUTATIONS),
    at=st.floats(0.0, 0.999),
    reader=st.integers(0, 10),
)
@_every_mutation
def test_mutated_data_is_an_error_not_a_result(inputs, children, data, member, how, at, reader):
    with _sandbox(inputs) as d:
        members = _members(d / data)
        rel = members[member % len(members)]
        target = d / data / rel if rel else d / data
        certain = _mutate(target, how, at)
        argv = READERS[data][reader % len(READERS[data])]
        before = _snapshot(d)
        run = children.run(argv, d, CASE_SECONDS, CASE_MEMORY)
        if run.returncode is None:
            pytest.fail(f"{data}/{rel} {how}: {argv} still running after {CASE_SECONDS} s")
        after = _snapshot(d)
        OUTCOMES[f"mutated {how} exit {run.returncode}"] += 1
        case = (data, rel, how, argv, run.stderr[-2000:])
        assert run.returncode in (0, 2), case
        if run.returncode == 2:
            assert _one_line_error(run.stderr), case
            assert before == after, case
        else:
            assert not certain or _is_unread(data, rel, argv), case
            assert not _touched_only(before, after, _outputs(argv)), case


def _is_unread(data: str, rel: str, argv: list[str]) -> bool:
    """Members a command may leave unread, so damage to them need not stop it."""
    if data == "v.btfc" and rel == "quilting_map.bin" and "synthesize" in argv:
        return True  # synthesize makes a new map; the bundle's own is not read
    return False
