"""Plane Poiseuille flow (Morris, Fox & Zhu 1997) with both schemes: errors, orders, speed.

    python validation/poiseuille.py [--schemes wcsph,constrained] [--resolutions 10,20,40,80]
                                    [--t-end 1.0] [--sweep key=v1,v2] [--set key=value] [--jobs 1]

Writes validation/results/poiseuille/ (runs/, sweep.csv, pareto/convergence/cost.png,
table.md, summary.json, profiles.csv).  Measures: relative L2 error of v_x at t = 0.02,
0.1 and 1 s against the series solution of ``consph.analysis.analytic.poiseuille``.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import channel_profiles

if __name__ == "__main__":
    sys.exit(channel_profiles.main("poiseuille", sys.argv[1:]))
