"""The Python package against the command line (the same numbers, bitwise), against LaPy's FEM
matrices (built from the same float64 positions), and on bad input. Run after `pip install ./python`
and `cargo build --release` (the test command of the README does both)."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import specunion

REPO = Path(__file__).resolve().parents[2]
CLI = REPO / "target" / "release" / "specunion"
PEER = REPO / "tests" / "data" / "peer"
MESHES = ["hemisphere.off", "disk.off", "bumpy_cap.off", "icosphere.off", "bumpy_torus.off", "two_components.off"]
VIEWS = [REPO / "examples" / "reconstruct" / "front.ply", REPO / "examples" / "reconstruct" / "back.ply"]


def cli(*args: str) -> dict:
    assert CLI.exists(), f"{CLI}: build the binary first (cargo build --release)"
    out = subprocess.run([str(CLI), *args], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def read_off(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """An OFF file's positions (float64, as written) and triangles, read here, not by the library."""
    lines = [line for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]
    n, f, _ = map(int, lines[1].split())
    v = np.array([[float(x) for x in line.split()[:3]] for line in lines[2:2 + n]])
    t = np.array([[int(x) for x in line.split()[1:4]] for line in lines[2 + n:2 + n + f]])
    return v, t


# Every test mesh and the test cloud under three recipes (a cloud has lumped mass only: refused
# alike, test_bad_input_raises).
CASES = [(name, flags) for name in MESHES + ["robust_cloud.xyz"]
         for flags in [(), ("--bc", "neumann", "--mass", "consistent"), ("-k", "30")]
         if not (name.endswith(".xyz") and "consistent" in flags)]


@pytest.mark.parametrize("name,flags", CASES)
def test_the_package_gives_the_commands_spectrum(name, flags):
    want = cli("spectrum", "--format", "json", *flags, str(PEER / name))
    kwargs = {"k": 30} if "-k" in flags else {"bc": "neumann", "mass": "consistent"} if flags else {}
    got = specunion.spectrum_file(PEER / name, **kwargs)
    assert got.eigenvalues.dtype == np.float64
    np.testing.assert_allclose(got.eigenvalues, want["eigenvalues"], rtol=1e-12, atol=0)
    assert got.report["vertices"] == want["vertices"] and got.report["laplacian"] == want["laplacian"]


def test_arrays_and_files_agree_and_vectors_follow_the_input():
    v, t = read_off(PEER / "hemisphere.off")
    from_file = specunion.spectrum_file(PEER / "hemisphere.off")
    from_arrays = specunion.spectrum(v, t.astype(np.int32))
    np.testing.assert_array_equal(from_arrays.eigenvalues, from_file.eigenvalues)
    # With vectors the solver's tolerance is 1e-8 (1e-7 without): compared with the file's alike.
    evals, evecs = specunion.spectrum(v, t, vectors=True)
    np.testing.assert_array_equal(evals, specunion.spectrum_file(PEER / "hemisphere.off", vectors=True).eigenvalues)
    assert evecs.shape == (len(v), 20)
    # M-orthonormal (the lumped mass of every vertex; boundary rows are 0 under Dirichlet).
    _, m = specunion.laplacian(v, t)
    np.testing.assert_allclose(evecs.T @ (m @ evecs), np.eye(20), atol=1e-6)
    # Eigenpairs: S φ = λ M φ on the interior rows.
    s, _ = specunion.laplacian(v, t)
    interior = np.abs(evecs).sum(axis=1) > 0
    residual = (s @ evecs - (m @ evecs) * evals)[interior]
    assert np.abs(residual).max() < 1e-5 * evals.max()


@pytest.mark.parametrize("name", MESHES)
@pytest.mark.parametrize("mass,lump", [("lumped", True), ("consistent", False)])
def test_the_operators_are_lapys(name, mass, lump):
    """LaPy 1.7's stiffness and mass of the same positions, to 1e-12 relative (LaPy's own OFF reader
    keeps float32 positions, so both are built here from the file's float64 numbers)."""
    import lapy  # python/requirements-test.txt
    v, t = read_off(PEER / name)
    peer = lapy.Solver(lapy.TriaMesh(v, t), lump=lump)
    s, m = specunion.laplacian(v, t, mass=mass)
    assert isinstance(s, sp.csr_matrix) and s.shape == peer.stiffness.shape
    assert abs(s - peer.stiffness).max() <= 1e-12 * abs(peer.stiffness).max()
    assert abs(m - peer.mass).max() <= 1e-12 * abs(peer.mass).max()


def test_dirichlet_drops_the_boundary_rows():
    v, t = read_off(PEER / "disk.off")
    full = specunion.laplacian(v, t)
    inner = specunion.laplacian(v, t, bc="dirichlet")
    assert inner.stiffness.shape[0] < full.stiffness.shape[0]
    rows = inner.rows
    np.testing.assert_array_equal(inner.stiffness.toarray(), full.stiffness[rows][:, rows].toarray())


def test_union_chain_and_localize_are_the_commands():
    want = cli("union", "-q", "--format", "json", *map(str, VIEWS))
    got = specunion.union(*VIEWS)
    np.testing.assert_array_equal(got["eigenvalues"], want["eigenvalues"])
    np.testing.assert_array_equal(got["interval"]["upper"], want["upper"])
    # From spectra computed in Python: the same union.
    a, b = (specunion.spectrum_file(p) for p in VIEWS)
    np.testing.assert_array_equal(specunion.union(a, b)["eigenvalues"], want["eigenvalues"])

    parts = [*VIEWS, PEER / "disk.off"]
    want = cli("chain", "-q", "--format", "json", "--order", "area", *map(str, parts))
    got = specunion.chain(parts, order="area")
    np.testing.assert_array_equal(got["eigenvalues"], want["eigenvalues"])

    want = cli("chain", "-q", "--format", "json", "--route", "whole-body", *map(str, VIEWS))
    np.testing.assert_array_equal(specunion.complete(VIEWS)["eigenvalues"], want["eigenvalues"])

    part = REPO / "examples" / "localize" / "part_a.ply"
    want = cli("localize", "-q", "--format", "json", str(part))
    got = specunion.localize([part])
    np.testing.assert_allclose(got["probabilities"], want["probabilities"], rtol=0, atol=1e-7)
    assert got["template_vertices"].shape[0] == len(got["probabilities"])


def test_batches_keep_the_good_files_and_the_index_finds_them(tmp_path):
    bad = tmp_path / "bad.off"
    bad.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")
    out = specunion.spectrum_files([PEER / "disk.off", bad, PEER / "hemisphere.off"], jobs=2)
    assert isinstance(out[1], specunion.SpecunionError) and "bad.off" in str(out[1])
    assert isinstance(out[0], specunion.Spectrum) and isinstance(out[2], specunion.Spectrum)

    # Arrays in a batch: the same spectra as one by one; a bad shape costs only itself.
    v, t = read_off(PEER / "disk.off")
    many = specunion.spectra([(v, t), (v, t + len(v)), v], jobs=2)
    np.testing.assert_array_equal(many[0].eigenvalues, specunion.spectrum(v, t).eigenvalues)
    assert isinstance(many[1], specunion.SpecunionError) and "shape 1" in str(many[1])
    np.testing.assert_array_equal(many[2].eigenvalues, specunion.spectrum(v).eigenvalues)

    db = specunion.Index(tmp_path / "shapes.db")
    added = db.add([PEER / n for n in MESHES[:4]], label="peer", jobs=2)
    assert [s for _, s in added] == ["added"] * 4 and len(db) == 4
    assert [s for _, s in db.add(PEER / "disk.off")] == ["exists"]
    best = db.query(PEER / "disk.off", top=2)["matches"][0]
    assert best["path"].endswith("disk.off") and best["distance"] < 1e-12
    assert [p for _, p in db.remove(str((PEER / "disk.off").resolve()))][0].endswith("disk.off")
    assert len(db) == 3


def test_bad_input_raises():
    v, t = read_off(PEER / "disk.off")
    with pytest.raises(specunion.SpecunionError, match=r"\(n, 3\)"):
        specunion.spectrum(v[:, :2], t)
    with pytest.raises(specunion.SpecunionError, match="negative index"):
        specunion.spectrum(v, -t)
    with pytest.raises(specunion.SpecunionError, match="refers to vertex 2603"):
        specunion.spectrum(v, t + len(v))
    with pytest.raises(specunion.SpecunionError, match="bc must be"):
        specunion.spectrum(v, t, bc="robin")
    with pytest.raises(specunion.SpecunionError, match="no/such.off"):
        specunion.spectrum_file("no/such.off")
    with pytest.raises(specunion.SpecunionError, match="lumped mass only"):
        specunion.spectrum_file(PEER / "robust_cloud.xyz", mass="consistent")
    with pytest.raises(specunion.SpecunionError, match="non-manifold"):
        specunion.spectrum_file(PEER / "robust_nonmanifold.off")
    with pytest.raises(specunion.SpecunionError, match="two or more parts"):
        specunion.chain([PEER / "disk.off"])
