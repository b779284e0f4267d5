"""The Rust binary through the content-hash cache (skipped when the binary has not been built)."""

import numpy as np
import pytest

from specunion_train.spectra import SpectrumCache, default_backend, find_binary, submesh
from test_masks import icosphere

try:
    find_binary()
    HAVE_BINARY = True
except FileNotFoundError:
    HAVE_BINARY = False


BACKENDS = ["binary"] + (["package"] if default_backend() == "package" else [])


@pytest.mark.skipif(not HAVE_BINARY, reason="specunion binary not built")
@pytest.mark.parametrize("backend", BACKENDS)
def test_cache_and_units(tmp_path, backend):
    v, f = icosphere(3)
    cap = submesh(v, f, v[f].mean(axis=1)[:, 2] > 0.0)
    cache = SpectrumCache(tmp_path, jobs=1, backend=backend)
    lam, lam2 = cache.compute([cap, (cap[0] * 2.0, cap[1])])
    assert cache.computed == 2 and len(lam) == 20 and (np.diff(lam) >= 0).all()
    np.testing.assert_allclose(lam2, lam / 4.0, rtol=1e-8)  # (mesh units)^-2
    again = SpectrumCache(tmp_path, jobs=1).compute([cap])[0]  # read back from the cache file
    np.testing.assert_array_equal(again, lam)
    assert 1.8 < lam[0] < 2.3  # a unit hemisphere has λ1 = 2 (a coarse, ragged one: about that)


@pytest.mark.skipif(not HAVE_BINARY, reason="specunion binary not built")
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_refused_mesh_gets_a_nan_row_and_the_others_their_spectra(tmp_path, backend):
    v, f = icosphere(3)
    cap = submesh(v, f, v[f].mean(axis=1)[:, 2] > 0.0)
    broken = (np.zeros((3, 3)), np.array([[0, 1, 2]], dtype=np.int32))  # one degenerate face: no unknowns
    cache = SpectrumCache(tmp_path, jobs=1, backend=backend)
    lam, error = cache.compute_or_nan([cap, broken, cap])
    assert error and np.isnan(lam[1]).all()
    np.testing.assert_array_equal(lam[0], cache.compute([cap])[0])
    np.testing.assert_array_equal(lam[2], lam[0])
    fine, none = cache.compute_or_nan([cap])
    assert none is None and np.isfinite(fine).all()


@pytest.mark.skipif("package" not in BACKENDS, reason="the Python package is not installed")
def test_both_backends_give_the_same_spectra_bitwise(tmp_path):
    v, f = icosphere(3)
    cap = submesh(v, f, v[f].mean(axis=1)[:, 2] > 0.0)
    by = {b: SpectrumCache(tmp_path / b, jobs=1, backend=b).compute([cap])[0] for b in ("binary", "package")}
    np.testing.assert_array_equal(by["binary"], by["package"])
