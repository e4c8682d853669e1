"""Independent check of a two-character GLB written by `duet convert`, with `pygltflib` from PyPI.

Usage: check_glb_pygltflib.py FILE.glb EXPECTED_DURATION_S

Checks: two skins, each joint a node; one animation whose samplers' inputs end at the expected
duration; every mesh primitive has JOINTS_0 and WEIGHTS_0 whose weights sum to one; the accessor
sizes fit the binary chunk. Exits 0 when all hold, 1 when one fails, 2 when pygltflib is missing.
"""

import struct
import sys


def main() -> int:
    try:
        import pygltflib
    except ImportError:
        print("pygltflib is not installed (pip install pygltflib)", file=sys.stderr)
        return 2
    path, expected = sys.argv[1], float(sys.argv[2])
    gltf = pygltflib.GLTF2().load(path)
    blob = gltf.binary_blob()
    problems = []

    def floats(index):
        accessor = gltf.accessors[index]
        view = gltf.bufferViews[accessor.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
        start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
        count = accessor.count * width
        if start + 4 * count > len(blob):
            problems.append(f"accessor {index} runs past the binary chunk")
            return []
        return struct.unpack_from(f"<{count}f", blob, start)

    if len(gltf.skins) != 2:
        problems.append(f"{len(gltf.skins)} skins, want 2")
    for skin in gltf.skins:
        if any(j >= len(gltf.nodes) for j in skin.joints):
            problems.append(f"skin {skin.name} names a missing node")
    if len(gltf.animations) != 1:
        problems.append(f"{len(gltf.animations)} animations, want 1")
    else:
        ends = [max(floats(s.input)) for s in gltf.animations[0].samplers]
        duration = max(ends) if ends else 0.0
        if abs(duration - expected) > 1e-3:
            problems.append(f"animation lasts {duration} s, want {expected}")
    for mesh in gltf.meshes:
        for primitive in mesh.primitives:
            if primitive.attributes.JOINTS_0 is None or primitive.attributes.WEIGHTS_0 is None:
                problems.append(f"mesh {mesh.name} is not skinned")
                continue
            w = floats(primitive.attributes.WEIGHTS_0)
            worst = max(abs(sum(w[i:i + 4]) - 1.0) for i in range(0, len(w), 4))
            if worst > 1e-3:
                problems.append(f"mesh {mesh.name}: weights sum off by {worst}")
    for p in problems:
        print(p)
    print(f"pygltflib: {len(gltf.skins)} skins, {len(gltf.animations)} animation(s), "
          f"{len(gltf.nodes)} nodes, {len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
