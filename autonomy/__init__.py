"""The brain of the stack: belief map, CRF refinement, planners, multi-UAV teams.

Pure numpy/scipy (docs/method.md §1–6). No I/O, no clocks, no MAVLink: every function is
deterministic given its inputs and an ``rng``.
"""
