"""Independent check of a BVH file written by duet, with the `bvhio` reader from PyPI.

Usage: check_bvh_bvhio.py FILE.bvh EXPECTED.json TOLERANCE

EXPECTED.json holds {"frames": {"<frame>": {"<joint>": [x, y, z], ...}, ...}}: world positions
that duet computed for some frames. The script loads FILE.bvh with bvhio, poses the hierarchy at
each listed frame and prints the largest position difference; it exits 1 when that exceeds
TOLERANCE, 2 when bvhio is missing.
"""

import json
import sys


def main() -> int:
    try:
        import bvhio
    except ImportError:
        print("bvhio is not installed (pip install bvhio)", file=sys.stderr)
        return 2
    path, expected_path, tolerance = sys.argv[1], sys.argv[2], float(sys.argv[3])
    with open(expected_path) as f:
        expected = json.load(f)["frames"]
    root = bvhio.readAsHierarchy(path)
    joints = {joint.Name: joint for joint, _, _ in root.layout()}
    worst = 0.0
    checked = 0
    for frame, positions in expected.items():
        root.loadPose(int(frame), recursive=True)
        for name, want in positions.items():
            got = joints[name].PositionWorld
            err = max(abs(got[i] - want[i]) for i in range(3))
            worst = max(worst, err)
            checked += 1
    print(f"bvhio: {checked} joint positions over {len(expected)} frames, max difference {worst:.3g}")
    return 0 if worst <= tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
