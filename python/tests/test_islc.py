"""The `islc` Python package: check, verify, open_results (xarray), and the README's example."""

import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
from xarray.core import indexing

import islc

REPO = pathlib.Path(__file__).resolve().parents[2]
CROSSING = REPO / "examples" / "crossing_2d.isl"
MERGE = REPO / "examples" / "dubins_merge.isl"
T_INTERSECTION = REPO / "examples" / "t_intersection.isl"


@pytest.fixture(scope="session")
def crossing(tmp_path_factory):
    out = tmp_path_factory.mktemp("crossing") / "out"
    report = islc.verify(CROSSING, grid="x=21,y=21", accuracy="low", out=out, cache=False)
    return report, out


@pytest.fixture(scope="session")
def merge(tmp_path_factory):
    out = tmp_path_factory.mktemp("merge") / "out"
    report = islc.verify(MERGE, grid={"x": 11, "y": 11, "theta": 8}, accuracy="low", out=out, cache=False)
    return report, out


def test_check_returns_diagnostics_as_dicts(tmp_path):
    # The examples check clean; the sampling fixture has one warning (W0108: its 0.42 m sampling
    # sweep is most of B's safety distance), given as a dict like every diagnostic.
    assert islc.check(MERGE) == []
    assert islc.check(CROSSING) == []
    (w,) = islc.check(REPO / "tests" / "ui" / "check" / "ok_lint_sampling.isl")
    assert w["code"] == "W0108" and w["severity"] == "warning", w
    bad = tmp_path / "bad.isl"
    bad.write_text("// x\nset s = x in [0, 1] m ∧ y ≤ 2 s;\n", encoding="utf-8")
    ds = islc.check(str(bad))
    assert ds, "unknown names and a unit mismatch"
    d = ds[0]
    assert set(d) >= {"code", "severity", "title", "message", "labels", "notes", "help"}
    assert d["severity"] == "error" and d["code"].startswith("E0")
    (primary,) = [l for l in d["labels"] if l["primary"]]
    assert primary["file"] == str(bad) and primary["line"] == 2
    # Columns count characters; `utf16` is the LSP position.
    text = bad.read_text(encoding="utf-8").split("\n")[1]
    assert text[primary["column"] - 1 :].startswith(bad.read_bytes()[primary["start"] : primary["end"]].decode())
    with pytest.raises(OSError):
        islc.check(tmp_path / "missing.isl")


def test_verify_returns_the_report_and_writes_the_results(crossing):
    report, out = crossing
    assert report["results_dir"] == str(out)
    assert json.loads((out / "report.json").read_text())["vehicles"] == report["vehicles"]
    assert [v["name"] for v in report["vehicles"]] == ["A", "B"]
    assert report["exit_code"] in (0, 3)
    assert report["exit_code"] == (0 if all(v["feasible"] for v in report["vehicles"]) else 3)
    grid = {a["name"]: a["count"] for a in report["grid"]}
    assert grid == {"x": 21, "y": 21} and report["grid_overridden"] is True
    # accuracy="low", raised to high: B avoids A's corridor (W0506), and the report says so.
    assert report["scheme"]["space"] == "weno3" and report["scheme"]["accuracy_asked"] == "low"
    assert "W0506" in [d["code"] for d in report["diagnostics"]], report["diagnostics"]
    assert report["cache"]["enabled"] is False
    assert isinstance(report["diagnostics"], list)


def test_verify_errors(tmp_path):
    bad = tmp_path / "bad.isl"
    bad.write_text("vehicle V: nosuch {}\n", encoding="utf-8")
    with pytest.raises(islc.IslcError) as e:
        islc.verify(bad, cache=False, out=tmp_path / "o")
    assert e.value.diagnostics and e.value.diagnostics[0]["severity"] == "error"
    assert "bad.isl" in str(e.value)
    with pytest.raises(ValueError, match="accuracy"):
        islc.verify(CROSSING, accuracy="fast", cache=False)
    with pytest.raises(ValueError, match="grid"):
        islc.verify(CROSSING, grid="q=3", cache=False, out=tmp_path / "o")
    with pytest.raises(OSError):
        islc.verify(tmp_path / "missing.isl")


def test_open_results_has_named_unit_annotated_coordinates(crossing):
    _, out = crossing
    ds = islc.open_results(out)
    m = json.loads((out / "manifest.json").read_text())
    assert list(ds.sizes) == ["t", "x", "y"]
    np.testing.assert_array_equal(ds["t"].values, m["times"])
    assert ds["t"].attrs["units"] == "s"
    for a in m["axes"]:
        c = ds[a["name"]]
        assert c.attrs["units"] == a["unit"] == "m"
        np.testing.assert_allclose(c.values, np.linspace(*a["bounds"], a["count"]))
    # One variable per saved tube and vehicle, and the x–y regions.
    want = {f"{e['kind']}_{e['vehicle']}" for e in m["tubes"]}
    assert want <= set(ds.data_vars) and {"satisfaction_A", "satisfaction_B", "corridor_A", "road"} <= set(ds.data_vars)
    for e in m["tubes"]:
        v = ds[f"{e['kind']}_{e['vehicle']}"]
        assert v.dims == ("t", "x", "y") and v.attrs["vehicle"] == e["vehicle"] and v.attrs["kind"] == e["kind"]
        np.testing.assert_array_equal(v.values, np.load(out / e["file"]))
    assert ds["road"].dims == ("x", "y")
    assert ds.attrs["vehicles"] == ["A", "B"]


def test_open_results_is_lazy(crossing, tmp_path):
    _, src = crossing
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    ds = islc.open_results(out)
    v = ds["satisfaction_A"]
    assert isinstance(v.variable._data, indexing.LazilyIndexedArray)
    # Nothing was read at open: a file replaced afterwards is what a read sees.
    f = out / "A.satisfaction.npy"
    a = np.load(f)
    np.save(f, a + 1.0)
    np.testing.assert_array_equal(v.isel(t=3).values, a[3] + 1.0)
    # Slices read through the memory map only what they select.
    np.testing.assert_array_equal(v.sel(x=0.0, method="nearest").isel(t=slice(0, 5)).values, (a + 1.0)[:5, 10, :])
    # A file that does not match the manifest is an error, not garbage.
    np.save(f, a[:2])
    with pytest.raises(ValueError, match="manifest"):
        ds["satisfaction_A"].values


def test_periodic_axes_and_xy_projections(merge):
    report, out = merge
    ds = xr.open_dataset(out, engine="islc")
    assert list(ds.sizes) == ["t", "x", "y", "theta"]
    th = ds["theta"]
    assert th.attrs["units"] == "rad" and th.attrs["periodic"] == 1
    # On a periodic axis the upper bound is not a node.
    np.testing.assert_allclose(th.values, -np.pi + 2 * np.pi * np.arange(8) / 8)
    assert ds["satisfaction_M"].dims == ("t", "x", "y", "theta")
    xy = [n for n in ds.data_vars if n.endswith("_xy")]
    assert xy and all(ds[n].dims == ("t", "x", "y") for n in xy)
    assert {v["name"] for v in report["vehicles"]} == {"M", "R", "S"}


def test_readme_example_plots_a_slice(crossing, tmp_path):
    """The README's notebook-style example, verbatim between its markers."""
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    code = readme.split("<!-- python-example -->")[1].split("```python")[1].split("```")[0]
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        os.symlink(REPO / "examples", tmp_path / "examples")
        exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    png = tmp_path / "slice.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_to_zarr_round_trips_through_open_zarr(merge, tmp_path):
    zarr = pytest.importorskip("zarr")
    _, out = merge
    store = tmp_path / "merge.zarr"
    back = islc.to_zarr(out, store)
    ds = islc.open_results(out)
    g = zarr.open_group(str(store), mode="r")
    assert g.metadata.zarr_format == 3
    a = g["satisfaction_M"]
    assert a.chunks == (1, 11, 11, 8)  # one chunk per time row
    assert a.compressors and "zstd" in type(a.compressors[0]).__name__.lower()
    reopened = xr.open_zarr(store, consolidated=False)
    for z in (back, reopened):
        assert set(z.data_vars) == set(ds.data_vars)
        for c in ("t", "x", "y", "theta"):
            np.testing.assert_array_equal(z[c].values, ds[c].values)
            assert z[c].attrs["units"] == ds[c].attrs["units"]
        assert z["theta"].attrs["periodic"] == 1
        for n in ds.data_vars:
            assert z[n].dims == ds[n].dims and z[n].attrs["vehicle" if "vehicle" in ds[n].attrs else "kind"]
            np.testing.assert_array_equal(z[n].values, ds[n].values)
        assert z.attrs["vehicles"] == ["M", "R", "S"]
    with pytest.raises(Exception):
        islc.to_zarr(out, store)  # an existing store is not overwritten


def test_open_results_refuses_what_the_cli_refuses(crossing, tmp_path):
    # The manifest is untrusted: no file outside the directory, no vehicle that is a path, and
    # a FIFO in place of a `.npy` raises at once (it used to block for ever).
    _, out = crossing
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    text = (bad / "manifest.json").read_text()

    def rename_vehicle(m):
        # Everywhere, so that the manifest stays consistent and only the name is wrong.
        old = m["vehicles"][0]
        m["vehicles"][0] = "../../x"
        for entry in m["tubes"] + m.get("regions", []):
            if entry.get("vehicle") == old:
                entry["vehicle"] = "../../x"

    edits = [
        lambda m: m["tubes"][0].update(file="../base/x.npy"),
        lambda m: m["tubes"][0].update(file="/etc/passwd"),
        rename_vehicle,
    ]
    for edit in edits:
        m = json.loads(text)
        edit(m)
        (bad / "manifest.json").write_text(json.dumps(m))
        with pytest.raises(OSError, match="plain"):
            islc.open_results(bad)
    (bad / "manifest.json").write_text(text)
    npy = bad / json.loads(text)["tubes"][0]["file"]
    npy.unlink()
    os.mkfifo(npy)
    with pytest.raises(OSError, match="regular file"):
        islc.open_results(bad)


def test_grid_keys_must_be_axis_names(tmp_path):
    # `{"x=5,y": 7}` was read as `x=5,y=7`.
    with pytest.raises(ValueError, match="axis name"):
        islc.verify(CROSSING, grid={"x=5,y": 7}, cache=False, out=tmp_path / "o")
    with pytest.raises(ValueError, match="whole number"):
        islc.verify(CROSSING, grid={"x": 5.5, "y": 5}, cache=False, out=tmp_path / "o")


def test_verify_refuses_a_run_past_its_memory_budget_as_the_cli_does(tmp_path):
    # islc.verify skipped the memory budget `islc verify` enforces (E0406): a grid too large
    # for memory was allocated until the machine ran out.
    with pytest.raises(islc.IslcError) as e:
        islc.verify(CROSSING, grid="x=21,y=21", max_memory="1K", cache=False, out=tmp_path / "o")
    # As the CLI prints them: the check's warnings for the grid that is solved (W0106 on this
    # coarse one), then the refusal.
    codes = [d["code"] for d in e.value.diagnostics]
    assert codes[-1] == "E0406" and [c for c in codes if c.startswith("E")] == ["E0406"], codes
    assert "W0106" in codes, codes
    with pytest.raises(islc.IslcError) as e:
        islc.verify(CROSSING, grid="x=20001,y=20001", cache=False, out=tmp_path / "o")
    codes = [d["code"] for d in e.value.diagnostics]
    assert codes[-1] == "E0406" and [c for c in codes if c.startswith("E")] == ["E0406"], codes
    with pytest.raises(ValueError, match="max_memory"):
        islc.verify(CROSSING, max_memory="lots", cache=False, out=tmp_path / "o")


def test_ctrl_c_stops_a_run_before_its_next_pass(tmp_path):
    # Ctrl-C was ignored until the whole run ended (85 s in the report). t_intersection at
    # --grid-scale 0.6 runs nine passes of one to a few seconds each: SIGINT after the first
    # has started must raise KeyboardInterrupt before the run ends, so no report is written.
    out = tmp_path / "out"
    code = (
        "import islc, sys\n"
        f"islc.verify({str(T_INTERSECTION)!r}, grid_scale=0.6, cache=False, out={str(out)!r})\n"
        "print('finished')\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    assert p.poll() is None, p.communicate()
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    stopped_after = time.monotonic() - sent
    assert p.returncode != 0 and "KeyboardInterrupt" in stderr, (p.returncode, stdout, stderr)
    assert "finished" not in stdout
    assert not (out / "report.json").exists(), "the run went on to its end"
    assert stopped_after < 30, stopped_after
