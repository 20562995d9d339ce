"""A SynthHouse rendering worker: ``python -m sb3_infonav.scenes.synthhouse.build_worker OUT``.

:func:`sb3_infonav.scenes.synthhouse.dataset.generate_dataset` starts these as plain subprocesses of
this module, never through ``multiprocessing``: a spawned multiprocessing worker re-imports the
caller's ``__main__``, which in an unguarded script or ``python -c`` runs the caller's code (and its
``gym.make``) again and deadlocks on the dataset lock.

Protocol: one JSON job a line on stdin, ``{"spec": HouseSpec fields, "config": SynthHouseConfig
fields}``; one JSON line on stdout per finished house, ``{"name": ..., "num_states": ...}``. The worker
exits at the end of stdin, so it also ends when the process that started it dies.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m sb3_infonav.scenes.synthhouse.build_worker OUT_DIR  (JSON jobs on stdin)", file=sys.stderr)
        return 2
    from sb3_infonav.scenes.synthhouse.dataset import HouseSpec, build_house
    from sb3_infonav.scenes.synthhouse.generator import SynthHouseConfig

    out = Path(argv[0])
    parent = os.getppid()

    def builder_alive() -> bool:
        # a killed builder's temporary directory belongs to no one: write nothing more there
        return os.getppid() == parent and out.is_dir()

    for line in sys.stdin:
        if not line.strip():
            continue
        job = json.loads(line)
        config = dict(job["config"])
        config["modalities"] = tuple(config["modalities"])
        name, n = build_house(HouseSpec(**job["spec"]), SynthHouseConfig(**config), out, keep=builder_alive)
        sys.stdout.write(json.dumps({"name": name, "num_states": n}) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
