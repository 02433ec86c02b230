"""controller/native.py builds a C source once into the cache, atomically, falls back to a
temporary folder, and says why when it cannot; the compiled damped solve (solvers/dls.py,
damped_solve.c) equals its Python twin bit for bit."""

from __future__ import annotations

import gc
import shutil
import tempfile
import weakref

import numpy as np
import pytest

from controller import native
from controller.solvers import dls
from controller.timing import step as path_step


def test_the_compiled_damped_solve_equals_its_python_twin_bit_for_bit(monkeypatch):
    if native._compiler() is None:
        pytest.skip("no C compiler here: only the Python solve runs")
    fallbacks = []
    least_squares = dls.DampedSolve._singular

    def spy(self, *args):
        fallbacks.append(self.native)
        return least_squares(self, *args)

    monkeypatch.setattr(dls.DampedSolve, "_singular", spy)
    c, p = dls.DampedSolve(), dls.DampedSolve(native_ok=False)
    assert c.native and not p.native, native.reason.get("damped_solve")
    rng = np.random.default_rng(3)
    Js = [np.zeros((6, 6)), np.zeros((6, 6))]  # two sets of arrays, alternated: the bound addresses follow
    vs, outs_c, outs_p = [np.zeros(6), np.zeros(6)], [np.zeros(6), np.zeros(6)], [np.zeros(6), np.zeros(6)]
    singular = 0
    for k in range(400):
        j = k % 2
        J = rng.normal(size=(6, 6))
        lam2 = float(rng.choice([0.0, 1e-4, 2.5e-3, 0.09]))
        if k % 5 == 0:  # rank 4 and no damping: a zero pivot, least squares
            J[4:] = 0.0
            lam2 = 0.0
            singular += 1
        Js[j][...] = J
        vs[j][...] = rng.normal(size=6)
        c.kernel(Js[j], vs[j], lam2, outs_c[j])
        p.kernel(Js[j], vs[j], lam2, outs_p[j])
        np.testing.assert_array_equal(outs_c[j], outs_p[j], err_msg=f"case {k}")
        # the definition, independently: J^T (J J^T + lam2 I)^+ v
        want = J.T @ np.linalg.lstsq(J @ J.T + lam2 * np.eye(6), vs[j], rcond=None)[0]
        np.testing.assert_allclose(outs_c[j], want, rtol=1e-6, atol=1e-9 * max(1.0, np.abs(want).max()))
    assert singular == 80 and fallbacks == [True, False] * 80


def test_arrays_the_compiled_solve_cannot_take_go_through_python():
    if native._compiler() is None:
        pytest.skip("no C compiler here")
    c, p = dls.DampedSolve(), dls.DampedSolve(native_ok=False)
    J = np.asfortranarray(np.random.default_rng(4).normal(size=(6, 6)))  # not C-contiguous
    v = np.random.default_rng(5).normal(size=6)
    a, b = np.zeros(6), np.zeros(6)
    c.kernel(J, v, 1e-3, a)
    p.kernel(J, v, 1e-3, b)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a, J.T @ np.linalg.solve(J @ J.T + 1e-3 * np.eye(6), v), rtol=1e-9)


def test_the_library_is_built_once_into_the_cache_and_reused(tmp_path, monkeypatch):
    if native._compiler() is None:
        pytest.skip("no C compiler here")
    cache = tmp_path / "cache"
    monkeypatch.setenv("RRC_CACHE_DIR", str(cache))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.setattr(native, "_loaded", {})
    assert native.load(path_step.SOURCE) is not None
    built = sorted(cache.iterdir())
    assert len(built) == 1 and built[0].name.startswith("step-") and built[0].suffix == ".so"  # no temporary left
    stamp = built[0].stat().st_mtime_ns
    monkeypatch.setattr(native, "_loaded", {})
    assert native.load(path_step.SOURCE) is not None
    assert sorted(cache.iterdir()) == built and built[0].stat().st_mtime_ns == stamp
    assert not (tmp_path / "tmp").exists()


def test_an_unwritable_cache_falls_back_to_the_temporary_directory(tmp_path, monkeypatch):
    if native._compiler() is None:
        pytest.skip("no C compiler here")
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv("RRC_CACHE_DIR", str(blocker / "rrc"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.setattr(native, "_loaded", {})
    assert native.load(path_step.SOURCE) is not None
    built = list((tmp_path / "tmp").glob("rrc-*/step-*.so"))
    assert len(built) == 1


def test_a_failing_compiler_falls_back_to_python_and_says_why(tmp_path, monkeypatch):
    monkeypatch.setenv("RRC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.setenv("CC", "false")  # exists, and fails
    monkeypatch.setattr(native, "_loaded", {})
    monkeypatch.setattr(native, "reason", {})
    assert native.load(path_step.SOURCE) is None
    assert "failed" in native.reason["step"] and "false" in native.reason["step"]
    assert list(tmp_path.iterdir()) == []  # nothing half-written left behind
    assert not dls.DampedSolve().native




def test_a_missing_source_is_reported_not_raised(tmp_path, monkeypatch):
    monkeypatch.setattr(native, "_loaded", {})
    monkeypatch.setattr(native, "reason", {})
    assert native.load(tmp_path / "gone.c") is None
    assert native.reason["gone"] == f"{tmp_path / 'gone.c'} not found"


def test_a_compiled_kernel_keeps_its_scratch_alive_without_its_solver():
    """adaptive.py keeps only `DampedSolve().kernel`: the arrays the compiled call writes into
    must live as long as the kernel."""
    if native._compiler() is None:
        pytest.skip("no C compiler here")
    solver = dls.DampedSolve()
    assert solver.native
    A = weakref.ref(solver.A)
    kernel = solver.kernel
    del solver
    gc.collect()
    assert A() is not None
    junk = [np.full((6, 6), 7.0) for _ in range(1000)]  # would reuse freed memory
    J, v, out = np.random.default_rng(8).normal(size=(6, 6)), np.ones(6), np.zeros(6)
    kernel(J, v, 0.01, out)
    np.testing.assert_allclose(out, J.T @ np.linalg.solve(J @ J.T + 0.01 * np.eye(6), v), rtol=1e-9)
    assert all(np.all(j == 7.0) for j in junk)


def test_the_compiler_is_cc_when_pythons_own_is_missing_and_none_for_a_missing_CC(monkeypatch):
    if shutil.which("cc") is None:
        pytest.skip("no cc here")
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(native.sysconfig, "get_config_var", lambda key: "no-such-compiler -pthread")
    assert native._compiler() == ["cc"]
    monkeypatch.setenv("CC", "no-such-compiler")  # asked for by name: no silent substitute
    assert native._compiler() is None


def test_the_cache_folder_is_never_relative(monkeypatch, tmp_path):
    monkeypatch.delenv("RRC_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert native.cache_dir() == tmp_path / "xdg" / "rrc"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")  # not absolute: ignored (XDG)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert native.cache_dir() == tmp_path / "home" / ".cache" / "rrc"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setattr(native.os.path, "expanduser", lambda p: p)  # no home: '~' stays '~'
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    assert native.cache_dir() == tmp_path / "tmp" / f"rrc-{native.os.getuid()}"
