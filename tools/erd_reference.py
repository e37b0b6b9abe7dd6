#!/usr/bin/env python3
"""Pinocchio's view of every example-robot-data URDF, for fgdyn's test that loads them all.

Writes tests/reference/example_robot_data.json: for each URDF of the example-robot-data
package (path relative to its robots/ folder), whether Pinocchio loads it as a fixed-base
model (pin.buildModelFromUrdf, no root joint) and, if it does, its DoF, joint names in
Pinocchio's order, the mass of every joint's body (links merged over fixed joints), the moving
mass (every body but the universe) and the mass fixed to the universe.

Usage (pin and example-robot-data from pip, e.g. in a venv):
    pip install pin==4.1.0 example-robot-data==6.0.0
    python3 tools/erd_reference.py [OUT.json]
"""
import json
import os
import sys
from importlib import metadata

import pinocchio as pin


def robots_dir():
    """example-robot-data's robots/ folder (installed by pip under cmeel.prefix)."""
    for entry in sys.path:
        d = os.path.join(entry, "cmeel.prefix", "share", "example-robot-data", "robots")
        if os.path.isdir(d):
            return d
    sys.exit("example-robot-data is not installed (pip install example-robot-data)")


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(__file__), "..", "tests", "reference", "example_robot_data.json")
    root = robots_dir()
    files = sorted(
        os.path.relpath(os.path.join(d, f), root)
        for d, _, fs in os.walk(root) for f in fs if f.endswith(".urdf"))
    models = []
    for rel in files:
        entry = {"file": rel}
        try:
            m = pin.buildModelFromUrdf(os.path.join(root, rel))
        except Exception as e:  # Pinocchio refuses it: recorded, not compared
            # (no path of this machine in the committed file)
            msg = str(e).replace(os.path.join(root, ""), "")
            entry["pinocchio_error"] = msg.splitlines()[0][:200]
            models.append(entry)
            continue
        masses = [float(m.inertias[j].mass) for j in range(1, m.njoints)]
        entry.update({
            "nq": int(m.nq),
            "nv": int(m.nv),
            "joints": [str(m.names[j]) for j in range(1, m.njoints)],
            "body_masses": masses,
            "moving_mass": float(sum(masses)),
            "universe_mass": float(m.inertias[0].mass),
        })
        models.append(entry)
    doc = {
        "generator": "tools/erd_reference.py",
        "pinocchio": pin.__version__,
        "example_robot_data": metadata.version("example-robot-data"),
        "loaded_by": "pinocchio.buildModelFromUrdf(path) (fixed base, no root joint)",
        "models": models,
    }
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    loaded = sum(1 for e in models if "nv" in e)
    print(f"{out}: {len(models)} URDFs, {loaded} loaded by Pinocchio {pin.__version__}")


if __name__ == "__main__":
    main()
