"""The lab: experiment drivers, sweeps, probes and one-off comparisons built on the library.

``lab`` imports ``uav_lerobot``; nothing under ``uav_lerobot/`` or the two LeRobot plugins imports
``lab`` (``tests/test_lab_boundary.py``). Its entry points run from a checkout:
``python scripts/reproduce.py`` (the thesis reproduction), ``python lab/sweep_shield.py``,
``python lab/compare_evals.py``, ``python lab/compare_with_pilot.py`` and
``python lab/probe_memoryless_pilots.py``.
"""
