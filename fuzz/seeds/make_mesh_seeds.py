#!/usr/bin/env python3
"""Writes the seed inputs of the mesh_load fuzz target into fuzz/corpus/mesh_load/:
small valid OBJ, glTF (base64 buffers) and GLB files. Run from the repository root."""
import base64, json, os, struct

out = "fuzz/corpus/mesh_load"
os.makedirs(out, exist_ok=True)

def put(name, data):
    with open(os.path.join(out, "seed-" + name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

tetra_v = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
tetra_f = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
cube_v = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
cube_q = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
cube_f = [t for q in cube_q for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]

def obj(vs, fs, extra=""):
    s = "# seed\no mesh\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in vs)
    return s + extra + "".join("f " + " ".join(str(i + 1) for i in f) + "\n" for f in fs)

put("tetra.obj", obj(tetra_v, tetra_f))
put("cube-quads.obj", obj(cube_v, cube_q))
# Texture coordinates, normals, negative indices, groups, a w coordinate.
put("cube-vt-vn.obj",
    "mtllib cube.mtl\ng cube\n" + "".join(f"v {x} {y} {z}\n" for x, y, z in cube_v)
    + "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nusemtl red\ns 1\n"
    + "".join(f"f {q[0]+1}/1/1 {q[1]+1}/2/1 {q[2]+1}//1 {q[3]+1}/3\n" for q in cube_q)
    + "v 0.5 0.5 2 1\nf -1 -9 -8\nl 1 2\np 3\n")
# A truncated copy of spot: its first 150 faces, with the vertices they use, renumbered.
spot = open("scenes/models/spot.obj").read().splitlines()
verts = [l for l in spot if l.startswith("v ")]
faces = [[int(w.split("/")[0]) for w in l.split()[1:]] for l in spot if l.startswith("f ")][:150]
used = sorted({i for f in faces for i in f})
new = {old: k + 1 for k, old in enumerate(used)}
put("spot-truncated.obj", "".join(verts[i - 1] + "\n" for i in used)
    + "".join("f " + " ".join(str(new[i]) for i in f) + "\n" for f in faces))

def gltf(vs, fs, mode=4, glb=False, nodes=None, indices=True, idx_type=5125):
    pos = b"".join(struct.pack("<3f", *v) for v in vs)
    fmt = {5121: "B", 5123: "H", 5125: "I"}[idx_type]
    idx = b"".join(struct.pack("<" + fmt, i) for f in fs for i in f)
    while len(idx) % 4:
        idx += b"\0"
    buf = pos + idx
    lo = [min(v[k] for v in vs) for k in range(3)]
    hi = [max(v[k] for v in vs) for k in range(3)]
    prim = {"attributes": {"POSITION": 0}, "mode": mode}
    if indices:
        prim["indices"] = 1
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes or [{"mesh": 0}],
        "meshes": [{"primitives": [prim]}],
        "buffers": [{"byteLength": len(buf)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos), "target": 34962},
            {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx), "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(vs), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": idx_type, "count": sum(len(f) for f in fs), "type": "SCALAR"},
        ],
    }
    if not glb:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(buf).decode()
        return json.dumps(doc)
    j = json.dumps(doc).encode()
    while len(j) % 4:
        j += b" "
    total = 12 + 8 + len(j) + 8 + len(buf)
    return (b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(j)) + b"JSON" + j
            + struct.pack("<I", len(buf)) + b"BIN\0" + buf)

put("tetra.gltf", gltf(tetra_v, tetra_f))
put("tetra.glb", gltf(tetra_v, tetra_f, glb=True))
put("cube.glb", gltf(cube_v, cube_f, glb=True, idx_type=5123))
put("cube-u8.gltf", gltf(cube_v, cube_f, idx_type=5121))
put("tetra-unindexed.gltf", gltf([tetra_v[i] for f in tetra_f for i in f], [], indices=False))
put("strip.gltf", gltf([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), (0, 2, 0)], [(0, 1, 2, 3, 4)], mode=5))
put("fan.glb", gltf([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1, 2, 3)], mode=6, glb=True))
# Node transforms: a parent with a matrix, children with TRS (one mirrored).
put("tetra-nodes.gltf", gltf(tetra_v, tetra_f, nodes=[
    {"children": [1, 2], "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1]},
    {"mesh": 0, "translation": [0, 2, 0], "rotation": [0, 0.7071068, 0, 0.7071068]},
    {"mesh": 0, "scale": [-1, 1, 1]},
]))
