"""``softshape bench --markdown``: the README's speed table with its machine (no timing here)."""

from __future__ import annotations

from softshape.cli.cmd_bench import markdown_bench


def _result():
    machine = {
        "cpu_model": "Test CPU 1.0 GHz",
        "cores": 2,
        "cores_available": 2,
        "platform": "Linux-test",
        "python": "3.11.7",
        "numpy": "2.4.6",
        "scipy": "1.16.0",
        "numba": "0.68.1",
        "softshape": "0.0.0",
        "date_utc": "2026-01-01T00:00:00+00:00",
        "load_1min": 1.25,
    }
    split = {
        "median_s": 2e-4,
        "profiled_s": 3e-4,
        "kernel_s": 1e-4,
        "python_s": 2e-4,
        "python_over_kernel": 2.0,
        "kernel_calls": 5.0,
        "python_unprofiled_over_kernel": 1.0,
    }
    case = {
        "rod": "TPURod",
        "case": 1,
        "bvp_tol": 1e-3,
        "rod_tol_rel": 1e-5,
        "bvp_error_rel": 1e-7,
        "rod_error_rel": 1e-7,
        "bvp_s": 0.04,
        "rod_s": 0.001,
        "ratio": 40.0,
    }
    return {
        "machine": machine,
        "quick": False,
        "rows": [
            {"name": "forward rod, a", "median_s": 3e-4, "n_calls": 9},
            {"name": "inverse ph-eb, b", "median_s": 1.5e-3, "n_calls": 7},
        ],
        "overhead": [{"name": "solve_statics, c", **split}],
        "bvp_ratio": {"accuracy": 1e-6, "ratio": 40.0, "cases": [case]},
    }


def test_markdown_names_the_machine_and_every_row():
    md = markdown_bench(_result())
    first = md.splitlines()[0]
    assert first.startswith("Measured by `softshape bench --markdown` on: Test CPU 1.0 GHz")
    assert "load average 1.25" in first and "numba 0.68.1" in first
    lines = md.splitlines()
    tables = [ln for ln in lines if ln.startswith("| ")]
    # three tables: header + separator + rows
    assert sum(ln.startswith("| ---") for ln in tables) == 3
    for name in ("forward rod, a", "inverse ph-eb, b", "solve_statics, c", "TPURod shape 1"):
        assert sum(name in ln for ln in tables) == 1, name
    row = next(ln for ln in tables if "inverse ph-eb, b" in ln)
    assert row.split("|")[2].strip() == "1.500" and row.split("|")[3].strip() == "7"
    assert "median ratio 40.0" in md
    over = next(ln for ln in tables if "solve_statics, c" in ln).split("|")
    assert [c.strip() for c in over[5:7]] == ["2.00", "1.00"]  # profiled, unprofiled ratio
