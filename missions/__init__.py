"""Mission files, the runner, the ``uavsense`` command line, experiments and reports.

The only package that wires :mod:`autonomy`, :mod:`lattice_sim` and
:mod:`mavlink_bridge` together.
"""
