"""The built-in loops shipped as LLVM IR (hsmc.sim.shipped_loops): current, used only where
they are what numba would compile, and the same bits as numba's loop."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# every stage of the board's pipeline and the exception check, as the numba route's test has them
from test_kernel_cache import BOARD, assert_an_exception_inside_is_raised_by_numbas_loop

from hsmc import control, files, systems
from hsmc.sim import batch, compose, kernel_cache, shipped_loops, simulate, warmup
from hsmc.sim.batch import run_batch
from hsmc.sim.disturbance import make
from hsmc.sim.kernel import kernel_affine

PEND = systems.get("pendubot")
REPO = Path(__file__).resolve().parents[2]
SAME = not shipped_loops.mismatch(shipped_loops.read_index()["made_with"])
needs_same = pytest.mark.skipif(
    not SAME or kernel_cache._c_compiler() is None,
    reason="the shipped loops serve other versions than these ("
    + "; ".join(shipped_loops.mismatch(shipped_loops.read_index()["made_with"]))
    + "), or no C compiler",
)


def _pieces(plant=PEND, dist="paper-sin"):
    spec = control.REGISTRY["pfl-smc"]
    return kernel_affine(plant.affine_kernel), spec.law, spec.advance, make(dist).piece


@pytest.fixture
def library(tmp_path, monkeypatch):
    """The ahead-of-time library built afresh in ``tmp_path`` (numba's own files stay in the
    suite's kernel cache, compiled once)."""
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", True)
    real = kernel_cache._aot_paths

    def paths(stem):
        name, so, manifest = real(stem)
        return name, tmp_path / so.name, tmp_path / manifest.name

    monkeypatch.setattr(kernel_cache, "_aot_paths", paths)
    monkeypatch.setattr(kernel_cache, "_times_file", lambda: tmp_path / "compile-times.json")
    compose.build.cache_clear()
    yield tmp_path
    compose.build.cache_clear()


def _numbas(monkeypatch):
    """From here on, numba's loop (the library turned off)."""
    monkeypatch.setenv("HSMC_AOT", "0")
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    compose.build.cache_clear()


def test_every_shipped_loop_is_the_one_the_current_sources_give():
    # the keys only (the IR itself: `python -m hsmc.sim.warmup --check`, in CI)
    index = shipped_loops.read_index()
    by_system = {e["system"]: e for e in index["loops"]}
    plants = warmup.shipped_plants()
    assert len(plants) == 16 and sorted(by_system) == sorted(p.name for p in plants)
    for plant in plants:
        text, modules = kernel_cache.generated_text(*_pieces(plant))
        entry = by_system[plant.name]
        assert entry["key"] == kernel_cache.library_key(text, modules), plant.name
        assert (shipped_loops.FOLDER / entry["file"]).is_file()
    # and constraints.txt installs the versions they were made with
    pins = {}
    for line in (REPO / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[name.strip()] = version.strip()
    made = index["made_with"]
    assert pins == {"numba": made["numba"], "llvmlite": made["llvmlite"],
                    "numpy": made["numpy"] + ".*"}  # fmt: skip


def test_find_takes_only_what_the_index_vouches_for(tmp_path, monkeypatch):
    folder = tmp_path / "loops"
    shutil.copytree(shipped_loops.FOLDER, folder)
    monkeypatch.setattr(shipped_loops, "FOLDER", folder)
    monkeypatch.setattr(shipped_loops, "INDEX", folder / "index.json")
    index = shipped_loops.read_index()
    entry = next(e for e in index["loops"] if e["system"] == "pendubot")
    here = shipped_loops.environment()
    monkeypatch.setattr(shipped_loops, "environment", lambda: dict(index["made_with"]))
    found = shipped_loops.find(entry["key"])
    assert found is not None and found[1] == entry["entry"] and found[2] == "pendubot built-in laws"
    assert found[1] in found[0] and "_20at_200x" not in found[0]  # numbered, not addresses
    assert shipped_loops.find("0" * 64) is None  # not shipped
    # made with other versions than this process runs: not used, and said what differs
    other = {**index["made_with"], "numba": "0.1.0"}
    monkeypatch.setattr(shipped_loops, "environment", lambda: other)
    assert shipped_loops.find(entry["key"]) is None
    assert shipped_loops.mismatch(index["made_with"]) == [
        f"numba 0.1.0 (made with {index['made_with']['numba']})"
    ]
    assert warmup.ship(check=True) == 1  # --check refuses before making anything
    monkeypatch.setattr(shipped_loops, "environment", lambda: dict(index["made_with"]))
    # a file changed by one byte: not the recorded one
    path = folder / entry["file"]
    good = path.read_bytes()
    data = bytearray(good)
    data[100] ^= 1
    path.write_bytes(bytes(data))
    assert shipped_loops.find(entry["key"]) is None
    path.write_bytes(good)
    # sizes bounded before reading and while unpacking: the file within the bound, its IR
    # not; then the file itself over it
    packed, unpacked = len(good), len(shipped_loops.read_ir(entry))
    monkeypatch.setattr(files, "CACHE_BYTES", (packed + unpacked) // 2)
    assert shipped_loops.find(entry["key"]) is None
    monkeypatch.setattr(files, "CACHE_BYTES", packed - 1)
    assert shipped_loops.find(entry["key"]) is None
    monkeypatch.setattr(files, "CACHE_BYTES", unpacked)
    assert shipped_loops.find(entry["key"])[0] == shipped_loops.read_ir(entry)
    # an entry naming a file outside the folder is not read (the right bytes there)
    (tmp_path / entry["file"]).write_bytes(good)
    index["loops"][0]["file"] = "../" + entry["file"]
    (folder / "index.json").write_text(json.dumps(index))
    assert shipped_loops.find(index["loops"][0]["key"]) is None
    (folder / "index.json").write_text("[1, 2]")  # not hsmc's index
    assert shipped_loops.read_index() == {"made_with": {}, "loops": []}
    assert set(here) == {"numba", "llvmlite", "numpy", "python", "platform", "machine"}


def test_addresses_and_the_module_in_names_are_normalized_and_nothing_else():
    key = "f245433d071e0b7c55a2c4d71718c933"
    ir = (
        "@f_20at_200x7f00aa_3e = global double 0x400921FB54442D18\n"
        f"call @g_20at_200x7f00bb_3e(@f_20at_200x7f00aa_3e) ; 0x7f00cc 42hsmc_loop_{key}4loop\n"
    )
    assert shipped_loops.normalized(ir) == (
        "@f_20at_201_3e = global double 0x400921FB54442D18\n"
        f"call @g_20at_202_3e(@f_20at_201_3e) ; 0x7f00cc 42hsmc_loop_{'0' * 32}4loop\n"
    )


@needs_same
def test_the_library_from_the_shipped_ir_gives_numbas_bits(library, monkeypatch, capfd):
    from hsmc.systems import mechanical

    monkeypatch.setattr(mechanical, "_SAID", set())
    capfd.readouterr()
    loop = kernel_cache.load_loop(*_pieces())
    assert loop is not None
    err = capfd.readouterr().err
    assert err.startswith("hsmc: compiling the pendubot built-in laws kernel once from its "
                          "shipped IR, about 1 s (") and err.count("\n") == 1, err  # fmt: skip
    (manifest,) = library.glob("*.aot.json")
    assert json.loads(manifest.read_text())["from"] == "shipped"
    assert json.loads((library / "compile-times.json").read_text())["shipped"] > 0
    runs = []
    for name in ("pfl-smc", "smc-smc", "lqr", "switching", "classic-hsmc"):
        limits = control.REGISTRY[name].limits  # told the board's limit, where it takes one
        ctrl = control.get(name, PEND, **(dict(u_max=3.0, anti_windup=True) if limits else {}))
        x0 = list(control.paper_x0("pendubot", name))
        runs.append((ctrl, x0, dict(t_final=1.0, disturbance="paper-sin")))
        runs.append((ctrl, x0, dict(t_final=1.0, control_period=2e-3, imperfections=BOARD,
                                    disturbance=make("constant", d1=0.2))))  # fmt: skip
    shipped = [simulate(PEND, c, x0, dt=1e-3, **kw) for c, x0, kw in runs]
    assert ("aot", kernel_cache._named(*_pieces())[1]) in kernel_cache._LOADED
    assert_an_exception_inside_is_raised_by_numbas_loop(loop, monkeypatch)
    _numbas(monkeypatch)
    jit = [simulate(PEND, c, x0, dt=1e-3, **kw) for c, x0, kw in runs]
    statuses = {a.status for a in shipped}
    assert len(statuses) > 1, statuses  # outcomes of more than one kind
    for a, b in zip(shipped, jit, strict=True):
        assert a.status == b.status and a.reason == b.reason
        arrays = [k for k, v in vars(b).items() if isinstance(v, np.ndarray)]
        assert {"t", "x", "u"} <= set(arrays), arrays
        for name in arrays:  # (what the law saw, the command, with a board)
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert a.summary() == b.summary()


@needs_same
def test_batch_cases_on_the_library_in_threads_give_numbas_numbers(library, monkeypatch):
    # four Python threads at once on the library: each call's arrays held until it returns
    # (freed before it, another thread's arrays took their memory: wrong numbers)
    monkeypatch.setattr(batch, "_threads", lambda: 4)
    ctrl = control.get("smc-smc", PEND)
    rng = np.random.default_rng(3)
    x0 = rng.uniform([-0.3, -1, -0.3, -1], [0.3, 1, 0.3, 1], (48, 4))
    args = dict(t_final=2.0, dt=1e-3, vector=False, disturbance="paper-sin")
    built = []
    monkeypatch.setattr(batch, "over_loop", lambda loop: built.append(loop) or
                        compose.over_loop(loop))  # fmt: skip
    shipped = run_batch(PEND, ctrl, x0, **args)
    assert len(built) == 1  # the cases ran on the library
    _numbas(monkeypatch)
    jit = run_batch(PEND, ctrl, x0, **args)
    assert len(built) == 1
    counts = shipped.counts()
    assert counts["converged"] > 0 and counts["diverged"] + counts["singular"] > 0, counts
    np.testing.assert_array_equal(shipped.status, jit.status)
    np.testing.assert_array_equal(shipped.final, jit.final)
    np.testing.assert_array_equal(shipped.metrics_vector, jit.metrics_vector)


@needs_same
def test_compile_ahead_leaves_out_the_loops_that_are_shipped(tmp_path, monkeypatch):
    # an empty cache: nothing left out for being compiled already
    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    jobs = [(_pieces(systems.get(n)), print, ()) for n in ("pendubot", "furuta")]
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", True)
    started = kernel_cache.start_compiling(jobs, workers=2)
    assert started.jobs == 0 and started.wait() == 0  # nothing for numba to compile
    # a library process (no library built): numba compiles both, in workers
    monkeypatch.setattr(kernel_cache, "BUILD_AOT", False)
    started = kernel_cache.start_compiling(jobs, workers=2)
    assert started.jobs == 2 and started.wait() == 2


@needs_same
def test_a_first_simulate_builds_its_loop_from_the_shipped_ir_without_numba(tmp_path):
    env = {**os.environ, "HSMC_CACHE_DIR": str(tmp_path)}
    cli = "import sys; from hsmc.cli import main; sys.argv = ['hsmc', *sys.argv[1:]]; main()"
    res = subprocess.run([sys.executable, "-c", cli, "simulate", "pendubot", "--json"],
                         capture_output=True, text=True, env=env)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "pendubot built-in laws kernel once from its shipped IR" in res.stderr
    code = (
        "import sys; from hsmc import control, sim, systems;"
        "p = systems.get('furuta'); c = control.get('smc-smc', p);"
        "from hsmc.sim import kernel_cache; kernel_cache.BUILD_AOT = True;"
        "t = sim.simulate(p, c, [0.1, 0, 0.1, 0], t_final=0.5, dt=1e-3);"
        "print(t.status, 'numba' in sys.modules)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-1] == "False"  # built and run without importing numba
    assert "furuta built-in laws kernel once from its shipped IR" in res.stderr


def test_the_path_in_numbas_pickled_exceptions_is_made_relative():
    import hashlib
    import pickle

    raised = (ValueError, ("too big",), ("impl", "/opt/x/site-packages/numba/np/a.py", 7))
    data = pickle.dumps(raised, protocol=4)
    sha = hashlib.sha1(data).hexdigest()
    ir = (
        f"@.const.pickledata.{sha} = internal constant [{len(data)} x i8] "
        f'c"{shipped_loops._text_of(data)}"\n'
        f"@.const.pickledata.{sha}.sha1 = internal constant [20 x i8] "
        f'c"{shipped_loops._text_of(hashlib.sha1(data).digest())}"\n'
        f"@.const.picklebuf.{sha} = internal constant {{ ptr, i32, ptr, ptr, i32 }} {{ ptr "
        f"@.const.pickledata.{sha}, i32 {len(data)}, ptr @.const.pickledata.{sha}.sha1, "
        "ptr null, i32 0 }\n"
        f"  store ptr @.const.picklebuf.{sha}, ptr %excinfo, align 8\n"
    )
    assert shipped_loops._bytes_of(shipped_loops._text_of(data)) == data
    out = shipped_loops.normalized(ir, roots=["/", "/opt/x", "/opt/x/site-packages/"])
    fixed = (ValueError, ("too big",), ("impl", "numba/np/a.py", 7))
    new = pickle.dumps(fixed, protocol=4)
    new_sha = hashlib.sha1(new).hexdigest()
    # the constant, its SHA-1, the record that points at both (with the new size), its use
    assert sha not in out and out.count(new_sha) == 6
    assert f"@.const.pickledata.{new_sha}, i32 {len(new)}, ptr" in out
    (m,) = list(shipped_loops._PICKLE.finditer(out))
    assert pickle.loads(shipped_loops._bytes_of(m.group("data"))) == fixed
    assert f'c"{shipped_loops._text_of(hashlib.sha1(new).digest())}"' in out
    assert shipped_loops.normalized(ir) == ir  # without roots: left as it is


def test_ship_writes_what_it_made_and_check_finds_each_difference(tmp_path, monkeypatch, capsys):
    # the modules as made (here: the shipped ones, read back; making them takes minutes)
    import lzma

    index, real = shipped_loops.read_index(), shipped_loops.FOLDER
    by_system = {e["system"]: e for e in index["loops"]}

    def made(job):
        e = by_system[job[0] + ("+losses" if job[1] else "")]
        ir = lzma.decompress((real / e["file"]).read_bytes()).decode()
        return {"key": e["key"], "entry": e["entry"], "ir": ir}

    monkeypatch.setattr(warmup, "_make", made)
    plants = [systems.get("pendubot"), systems.get("tora")]  # two of them: quicker
    monkeypatch.setattr(warmup, "shipped_plants", lambda: plants)
    folder = tmp_path / "loops"
    folder.mkdir()
    (folder / "gone.ll.xz").write_bytes(b"an old loop")  # hsmc's kind of file: replaced
    (folder / "notes.txt").write_text("not hsmc's")  # left alone
    monkeypatch.setattr(shipped_loops, "FOLDER", folder)
    monkeypatch.setattr(shipped_loops, "INDEX", folder / "index.json")
    assert warmup.ship() == 0
    assert "wrote 2 loops" in capsys.readouterr().out
    assert not (folder / "gone.ll.xz").exists() and (folder / "notes.txt").exists()
    written = shipped_loops.read_index()
    assert written["made_with"] == shipped_loops.environment()
    assert [e["key"] for e in written["loops"]] == [by_system[p.name]["key"] for p in plants]
    assert [e["sha256"] for e in written["loops"]] == [by_system[p.name]["sha256"] for p in plants]
    assert warmup.ship(check=True) == 0
    # a file not the one its entry records
    (folder / "tora.ll.xz").write_bytes(lzma.compress(b"define void @f() { ret void }"))
    assert warmup.ship(check=True) == 1
    assert "tora (its file)" in capsys.readouterr().out
    # a module the sources now make otherwise
    assert warmup.ship() == 0
    monkeypatch.setattr(warmup, "_make", lambda job: {**made(job), "ir": made(job)["ir"] + " "})
    assert warmup.ship(check=True) == 1
    out = capsys.readouterr().out
    assert "the shipped loops of pendubot, tora are not the ones" in out
