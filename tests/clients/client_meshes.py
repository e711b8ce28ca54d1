"""Meshes the client tests write for voxelize to bake (tests/clients/*.py)."""


def box_obj(path, size, lo=(0, 0, 0)):
    """An axis-aligned box [lo, lo + size) as 12 outward-facing triangles."""
    hi = tuple(l + s for l, s in zip(lo, size))
    v = [(x, y, z) for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])]
    faces = [(1, 3, 4), (1, 4, 2), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5),
             (2, 4, 8), (2, 8, 6), (4, 3, 7), (4, 7, 8), (3, 1, 5), (3, 5, 7)]
    with open(path, "w") as f:
        for p in v:
            f.write("v %g %g %g\n" % p)
        for t in faces:
            f.write("f %d %d %d\n" % t)
