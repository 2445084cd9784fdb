"""The steady pass's benchmark: both backends on the same table, and what it prints."""
import math

import numpy as np

from tire_terrain_ros.model.kernel import available
from tire_terrain_ros.model.params import TireParams
from tire_terrain_ros.tools.bench_steady import (DEFLECTION_SHARES, SLIP_ANGLES_DEG, SLIPS, format_figures,
                                                 steady_figures)


def test_figures_per_point_for_both_passes_and_backends():
    p = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7)
    f = steady_figures(p, n_points=41, repeats=1)
    assert f["points"] == len(DEFLECTION_SHARES) * len(SLIPS) * len(SLIP_ANGLES_DEG)
    for name in ("planar", "3d", "locked"):
        assert f[f"{name}_numpy_us"] > 0.0 and math.isfinite(f[f"{name}_numpy_us"])
        if available():  # the backends computed the same table: the kernel follows NumPy to rounding
            assert f[f"{name}_kernel_us"] > 0.0
            assert f[f"{name}_kernel_diff"] <= 1e-12
            assert np.isclose(f[f"{name}_numpy_over_kernel"], f[f"{name}_numpy_us"] / f[f"{name}_kernel_us"])
        else:
            assert math.isnan(f[f"{name}_kernel_us"])
    table = format_figures(f).splitlines()
    assert [row.split()[0] for row in table[3:6]] == ["planar", "3-D", "locked"]
    assert "120 points" in table[0] and "41 grid points" in table[0]


def test_figures_of_the_cmu_yawed_table_with_its_locked_rows():
    """The shipped CMU yawed table: all 162 rows (18 locked) and the locked rows alone, both backends agreeing."""
    p = TireParams(radius_m=0.5, spokes=360, k_w_par=2e5, k_w_perp=4e5, k_f_par=3e5, k_f_perp=6e5, mu=0.7)
    f = steady_figures(p, n_points=41, repeats=1)
    assert (f["yawed_points"], f["yawed_locked_points"]) == (162.0, 18.0)
    for name in ("yawed", "yawed_locked"):
        assert f[f"{name}_numpy_us"] > 0.0
        if available():
            assert f[f"{name}_kernel_diff"] <= 1e-12
    table = format_figures(f).splitlines()
    assert table[6].split()[:2] == ["CMU", "yawed"] and table[7].split()[:2] == ["its", "locked"]
    assert "18 of them locked" in table[0]
