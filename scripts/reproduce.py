"""Reproduce the thesis's experiments on our scenes (staged, cached, resumable).

    .venv/bin/python scripts/reproduce.py                        # everything (many hours)
    .venv/bin/python scripts/reproduce.py --stages=data,ablation # some stages
    .venv/bin/python scripts/reproduce.py --preset=laptop        # 10 starts/scene, 100k RL steps
    .venv/bin/python scripts/reproduce.py --preset=quick         # the same on the tiny scene

See ``lab/reproduce.py`` and the README's results section.
"""

import sys

from lab.reproduce import main

if __name__ == "__main__":
    sys.exit(main())
