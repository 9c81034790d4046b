#!/usr/bin/env python3
"""Generates the 4K production stress scene (scenes/stress/README.md).

    python3 scenes/stress/generate.py [--out target/stress] [--scale 1.0]

Writes OUT/stress.toml and the OBJ files it references (a terrain, the
deformation keys of the flags and of the blob) into OUT, which is not committed.
Everything comes from one fixed-seed generator (splitmix64 implemented here, so
the output does not depend on the Python version): the same arguments always
give byte-identical files. Standard library only.

`--scale` multiplies the number of objects of every kind and the mesh
resolutions (by its square root), for quick smoke tests of the pipeline; the
benchmark uses 1.0. With the default scale the scene has over a million
triangles; the script prints the exact counts.
"""

import argparse
import math
import os
import sys

SEED = 0x5354_4141_5354_5245  # "STAASTRE"
MASK = (1 << 64) - 1


class Rng:
    """splitmix64: a tiny, well-mixed, version-independent generator."""

    def __init__(self, seed):
        self.state = seed & MASK

    def next_u64(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    def uniform(self, lo=0.0, hi=1.0):
        return lo + (hi - lo) * ((self.next_u64() >> 11) * (1.0 / (1 << 53)))

    def choice(self, seq):
        return seq[self.next_u64() % len(seq)]

    def unit(self):
        while True:
            v = [self.uniform(-1, 1) for _ in range(3)]
            n = math.sqrt(sum(x * x for x in v))
            if 0.1 < n <= 1.0:
                return [x / n for x in v]


def num(x):
    """A float as short deterministic TOML/OBJ text (6 decimals, no -0)."""
    s = "%.6f" % x
    s = s.rstrip("0").rstrip(".")
    if s in ("-0", ""):
        s = "0"
    return s


def vec(v):
    return "[" + ", ".join(num(x) for x in v) + "]"


# ---------------------------------------------------------------------------
# OBJ writers

def write_obj(path, positions, triangles, normals=None, header=""):
    lines = []
    if header:
        lines.append("# " + header)
    for p in positions:
        lines.append("v %s %s %s" % (num(p[0]), num(p[1]), num(p[2])))
    if normals is not None:
        for n in normals:
            lines.append("vn %s %s %s" % (num(n[0]), num(n[1]), num(n[2])))
        for a, b, c in triangles:
            lines.append("f %d//%d %d//%d %d//%d" % (a + 1, a + 1, b + 1, b + 1, c + 1, c + 1))
    else:
        for a, b, c in triangles:
            lines.append("f %d %d %d" % (a + 1, b + 1, c + 1))
    with open(path, "w", newline="\n") as f:
        f.write("\n".join(lines))
        f.write("\n")


def grid_triangles(nx, ny):
    """Two counter-clockwise (seen from +Z of the (x, y) grid) triangles per cell."""
    tris = []
    row = nx + 1
    for j in range(ny):
        for i in range(nx):
            a = j * row + i
            b = a + 1
            c = a + row + 1
            d = a + row
            tris.append((a, b, c))
            tris.append((a, c, d))
    return tris


def terrain(path, n, size_x, z_near, z_far, rng):
    """A height field over x in [-size_x/2, size_x/2], z in [z_far, z_near]: sums of
    a few random sinusoids, low near the camera's centre line. Smooth normals."""
    waves = [(rng.uniform(0.05, 0.25), rng.uniform(0, 2 * math.pi), rng.uniform(0.05, 0.4), rng.uniform(0, 2 * math.pi))
             for _ in range(6)]

    def h(x, z):
        y = 0.0
        for fx, px, fz, pz in waves:
            y += 0.25 * math.sin(fx * x + px) * math.cos(fz * z + pz)
        # Rising at the far end and at the sides: a valley.
        y += 0.002 * x * x + 0.0015 * max(0.0, -z - 10.0) ** 2
        return y

    positions = []
    normals = []
    for j in range(n + 1):
        # Row j = 0 is the far edge; grid (x, y) maps to world (x, -z) so the
        # triangles face +Y.
        z = z_far + (z_near - z_far) * j / n
        for i in range(n + 1):
            x = -size_x / 2 + size_x * i / n
            y = h(x, z)
            e = 1e-3
            dx = (h(x + e, z) - h(x - e, z)) / (2 * e)
            dz = (h(x, z + e) - h(x, z - e)) / (2 * e)
            nn = [-dx, 1.0, -dz]
            ln = math.sqrt(sum(c * c for c in nn))
            positions.append((x, y, z))
            normals.append([c / ln for c in nn])
    # Row-major with z increasing along rows: (i, j) -> (x right, z towards the
    # camera); counter-clockwise seen from +Y means (a, d, c), (a, c, b).
    tris = []
    row = n + 1
    for j in range(n):
        for i in range(n):
            a = j * row + i
            b = a + 1
            c = a + row + 1
            d = a + row
            tris.append((a, d, c))
            tris.append((a, c, b))
    write_obj(path, positions, tris, normals, "staa stress scene: terrain %dx%d" % (n, n))
    return len(tris)


def flag_keys(out, name, nx, ny, width, height, amp, waves, phase, times):
    """A waving flag in its local (x, y) plane, attached at x = 0: one OBJ per key."""
    tris = grid_triangles(nx, ny)
    files = []
    for k, t in enumerate(times):
        positions = []
        for j in range(ny + 1):
            y = height * j / ny
            for i in range(nx + 1):
                x = width * i / nx
                s = x / width
                z = amp * s * math.sin(2 * math.pi * (waves * s - 1.5 * t) + phase + 0.6 * y)
                positions.append((x, y, z))
        fname = "%s_k%d.obj" % (name, k)
        write_obj(os.path.join(out, fname), positions, tris, None, "staa stress scene: flag %s key %d" % (name, k))
        files.append(fname)
    return files, len(tris)


def blob_keys(out, rings, sectors, radius, times, rng):
    """A pulsing, wobbling sphere without seams (shared seam and pole vertices),
    one OBJ per key, smooth normals from the displaced surface."""
    bumps = [(rng.unit(), rng.uniform(2.0, 6.0), rng.uniform(0, 2 * math.pi)) for _ in range(5)]
    # Vertices: north pole, rings-1 rows of `sectors`, south pole.
    def direction(i, j):
        theta = math.pi * i / rings
        phi = 2 * math.pi * j / sectors
        return (math.sin(theta) * math.sin(phi), math.cos(theta), math.sin(theta) * math.cos(phi))

    dirs = [(0.0, 1.0, 0.0)]
    for i in range(1, rings):
        for j in range(sectors):
            dirs.append(direction(i, j))
    dirs.append((0.0, -1.0, 0.0))
    south = len(dirs) - 1

    def vid(i, j):
        if i == 0:
            return 0
        if i == rings:
            return south
        return 1 + (i - 1) * sectors + (j % sectors)

    tris = []
    for i in range(rings):
        for j in range(sectors):
            a, b, c, d = vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)
            if i + 1 < rings:
                tris.append((a, b, c))
            if i > 0:
                tris.append((a, c, d))

    files = []
    for k, t in enumerate(times):
        def r_of(d):
            r = radius * (1.0 + 0.08 * math.sin(2 * math.pi * t))
            for axis, freq, ph in bumps:
                c = sum(x * y for x, y in zip(axis, d))
                r += radius * 0.06 * math.sin(freq * c + ph + 2 * math.pi * t)
            return r

        positions = [tuple(x * r_of(d) for x in d) for d in dirs]
        # Area-weighted vertex normals of the displaced surface.
        acc = [[0.0, 0.0, 0.0] for _ in positions]
        for a, b, c in tris:
            pa, pb, pc = positions[a], positions[b], positions[c]
            u = [pb[m] - pa[m] for m in range(3)]
            v = [pc[m] - pa[m] for m in range(3)]
            n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
            for vi in (a, b, c):
                for m in range(3):
                    acc[vi][m] += n[m]
        normals = []
        for n in acc:
            ln = math.sqrt(sum(x * x for x in n)) or 1.0
            normals.append([x / ln for x in n])
        fname = "blob_k%d.obj" % k
        write_obj(os.path.join(out, fname), positions, tris, normals, "staa stress scene: blob key %d" % k)
        files.append(fname)
    return files, len(tris)


# ---------------------------------------------------------------------------
# The scene

class Scene:
    def __init__(self):
        self.parts = []
        self.triangles = 0
        self.objects = 0
        self.kinds = {}

    def add(self, text):
        self.parts.append(text)

    def obj(self, kind, tris, lines):
        self.objects += 1
        self.triangles += tris
        n, t = self.kinds.get(kind, (0, 0))
        self.kinds[kind] = (n + 1, t + tris)
        self.add("[[objects]]\n" + "\n".join(lines) + "\n")


def sphere_tris(rings, sectors):
    return 2 * sectors * (rings - 1)


SHUTTER = 0.5  # [shutter] close: the fraction of a frame the shutter sees


def segments_for(angle_per_frame):
    """Motion segments for a spin: at most 22.5 degrees per segment over the
    shutter, a power of two (so every count divides 128 and is divisible by the
    camera's 2), at least 2."""
    k = 2
    while k < 128 and abs(angle_per_frame) * SHUTTER / k > 22.5:
        k *= 2
    return k


def generate(out, scale, width, height):
    os.makedirs(out, exist_ok=True)
    rng = Rng(SEED)
    res = math.sqrt(scale)

    def count(n):
        return max(1, int(round(n * scale)))

    def resn(n, lo):
        return max(lo, int(round(n * res)))

    sc = Scene()
    sc.add("""# The staa 4K production stress scene. GENERATED by scenes/stress/generate.py
# (seed 0x%x, scale %s): do not edit, regenerate. See scenes/stress/README.md.

background = [0.32, 0.42, 0.58]

[render]
width = %d
height = %d
method = "analytic"
# No sample counts: rendered as is, the renderer's default applies (target-error
# mode, target_error = 0.005). benches/stress.sh renders it with --target-error 0,
# the fixed defaults docs/STRESS.md was measured with: visibility_samples = 1,
# visibility_adaptive = 8, visibility_contrast = 0.1, shading_samples = 1.

# A 180-degree shutter: keys are per frame (scene times 0 and 1), the shutter
# sees the first half of the frame.
[shutter]
open = 0.0
close = 0.5

[camera]
fov = 50
position = [-0.8, 2.6, 16.0]
look_at = [0.0, 1.2, 0.0]
motion_segments = 2
[[camera.keys]]
time = 0.0
[[camera.keys]]
time = 1.0
position = [0.9, 2.3, 15.0]
look_at = [0.4, 1.0, 0.0]

# A static sun and a moving, brightening then dimming point light: both cast shadows.
[[lights]]
type = "sun"
name = "sun"
direction = [0.45, 1.0, 0.35]
irradiance = 2.2
color = [1.0, 0.96, 0.9]

[[lights]]
type = "point"
name = "flare"
position = [-7.0, 6.0, 5.0]
intensity = 30
color = [1.0, 0.75, 0.45]
motion_segments = 4
[[lights.keys]]
time = 0.0
[[lights.keys]]
time = 0.25
position = [0.0, 7.5, 3.0]
intensity = 140
[[lights.keys]]
time = 0.5
position = [7.0, 5.5, 5.0]
intensity = 45

[materials.ground]
albedo = { checker = { cell = 1.0, even = 0.45, odd = 0.25 } }
[materials.rod]
albedo = [0.9, 0.85, 0.2]
[materials.blob]
albedo = [0.6, 0.15, 0.1]
specular = { color = 0.3, exponent = 40 }
""" % (SEED, num(scale), width, height))

    palette = [
        (0.8, 0.2, 0.2), (0.2, 0.7, 0.3), (0.2, 0.35, 0.85), (0.85, 0.65, 0.15),
        (0.7, 0.3, 0.75), (0.15, 0.7, 0.7), (0.9, 0.9, 0.9), (0.35, 0.35, 0.35),
    ]
    for i, (r, g, b) in enumerate(palette):
        sc.add("[materials.check%d]\nalbedo = { checker = { cell = 0.25, even = %s, odd = %s } }\n"
               % (i, vec((r, g, b)), vec((0.15 * r + 0.05, 0.15 * g + 0.05, 0.15 * b + 0.05))))
        sc.add("[materials.plain%d]\nalbedo = %s\n" % (i, vec((r, g, b))))
        sc.add("[materials.shiny%d]\nalbedo = %s\nspecular = { color = 0.2, exponent = 64 }\n" % (i, vec((r, g, b))))

    # 1. Terrain: static in the world (it moves in render space with the camera).
    n_terrain = resn(256, 8)
    tris = terrain(os.path.join(out, "terrain.obj"), n_terrain, 90.0, 14.0, -70.0, rng)
    sc.obj("terrain", tris, ['name = "terrain"', 'shape = { mesh = "terrain.obj" }', 'material = "ground"'])

    # 2. Spinning, translating checkered spheres: many motion segments.
    n_spin = count(240)
    rings, sectors = resn(24, 3), resn(48, 4)
    for i in range(n_spin):
        radius = rng.uniform(0.25, 0.8)
        p0 = (rng.uniform(-13, 13), rng.uniform(0.6, 7.5), rng.uniform(-22, 4))
        v = (rng.uniform(-1.2, 1.2), rng.uniform(-0.6, 0.6), rng.uniform(-1.0, 1.0))
        p1 = tuple(a + b for a, b in zip(p0, v))
        axis = rng.unit()
        # Degrees per frame: mostly rolling-ball rates, a few fast spinners.
        angle = rng.choice([60.0, 90.0, 120.0, 180.0, 240.0, 360.0, 360.0, 720.0]) * rng.choice([1.0, -1.0])
        k = segments_for(angle)
        sc.obj("spinning spheres", sphere_tris(rings, sectors), [
            'name = "spinner%d"' % i,
            "shape = { sphere = { radius = %s, rings = %d, sectors = %d } }" % (num(radius), rings, sectors),
            'material = "check%d"' % (i % len(palette)),
            "motion_segments = %d" % k,
            "translate = %s" % vec(p0),
            "rotate = { axis = %s, angle = 0 }" % vec(axis),
            "[[objects.keys]]\ntime = 0.0",
            "[[objects.keys]]\ntime = 1.0\ntranslate = %s\nrotate = { axis = %s, angle = %s }" % (vec(p1), vec(axis), num(angle)),
        ])

    # 3. Translating cubes (one segment each), some falling fast.
    n_cubes = count(1500)
    for i in range(n_cubes):
        s = rng.uniform(0.08, 0.3)
        p0 = (rng.uniform(-16, 16), rng.uniform(0.2, 9.0), rng.uniform(-35, 6))
        fall = rng.uniform(0, 1) < 0.3
        v = (rng.uniform(-0.5, 0.5), -rng.uniform(1.0, 3.0) if fall else rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5))
        p1 = tuple(a + b for a, b in zip(p0, v))
        axis = rng.unit()
        sc.obj("translating cubes", 12, [
            'name = "cube%d"' % i,
            "shape = { box = { min = %s, max = %s } }" % (vec((-s, -s, -s)), vec((s, s, s))),
            'material = "plain%d"' % (i % len(palette)),
            "translate = %s" % vec(p0),
            "rotate = { axis = %s, angle = %s }" % (vec(axis), num(rng.uniform(0, 90))),
            "[[objects.keys]]\ntime = 0.0",
            "[[objects.keys]]\ntime = 1.0\ntranslate = %s" % vec(p1),
        ])

    # 4. Deforming flags on static poles: 4 animations shared by many flags.
    variants = []
    flag_times = [0.0, SHUTTER / 2, SHUTTER]
    fx, fy = resn(64, 4), resn(48, 3)
    for vi in range(4):
        files, ftris = flag_keys(out, "flag%d" % vi, fx, fy, 2.4, 1.5, rng.uniform(0.2, 0.45),
                                 rng.uniform(1.0, 2.5), rng.uniform(0, 2 * math.pi), flag_times)
        variants.append((files, ftris))
    n_flags = count(24)
    for i in range(n_flags):
        files, ftris = variants[i % len(variants)]
        base = (-14 + 28 * (i + 0.5) / n_flags, 0.0, rng.uniform(-30, -6))
        yaw = rng.uniform(-40, 40)
        sc.obj("deforming flags", ftris, [
            'name = "flag%d"' % i,
            "deform = [\n" + ",\n".join('  { time = %s, mesh = "%s" }' % (num(t), f) for t, f in zip(flag_times, files)) + ",\n]",
            'material = "check%d"' % (i % len(palette)),
            "motion_segments = 2",
            "translate = %s" % vec((base[0], 3.0, base[2])),
            "rotate = { axis = [0, 1, 0], angle = %s }" % num(yaw),
        ])
        sc.obj("flag poles", 12, [
            'name = "pole%d"' % i,
            "shape = { box = { min = [-0.04, 0, -0.04], max = [0.04, 4.6, 0.04] } }",
            'material = "plain7"',
            "translate = %s" % vec((base[0], 0.0, base[2])),
            "rotate = { axis = [0, 1, 0], angle = %s }" % num(yaw),
        ])

    # 5. A large deforming blob (5 deformation keys, 4 segments).
    times = [0.0, 0.25, 0.5, 0.75, 1.0]
    files, btris = blob_keys(out, resn(160, 4), resn(320, 6), 1.6, times, rng)
    sc.obj("deforming blob", btris, [
        'name = "blob"',
        "deform = [\n" + ",\n".join('  { time = %s, mesh = "%s" }' % (num(t), f) for t, f in zip(times, files)) + ",\n]",
        'material = "blob"',
        "motion_segments = 4",
        "translate = [3.5, 2.2, -4.0]",
        "[[objects.keys]]\ntime = 0.0",
        "[[objects.keys]]\ntime = 1.0\ntranslate = [2.8, 2.5, -3.6]",
    ])

    # 6. Thin fast objects: rods shooting across the frame, and spinning blades.
    n_rods = count(80)
    for i in range(n_rods):
        length = rng.uniform(1.5, 5.0)
        w = rng.uniform(0.003, 0.012)
        p0 = (rng.uniform(-18, 18), rng.uniform(0.5, 8.0), rng.uniform(-15, 8))
        d = rng.unit()
        speed = rng.uniform(4.0, 12.0)
        p1 = (p0[0] + speed * d[0], p0[1] + 0.3 * speed * d[1], p0[2] + 0.5 * speed * d[2])
        axis = rng.unit()
        sc.obj("thin fast rods", 12, [
            'name = "rod%d"' % i,
            "shape = { box = { min = %s, max = %s } }" % (vec((-length / 2, -w, -w)), vec((length / 2, w, w))),
            'material = "rod"',
            "motion_segments = 4",
            "translate = %s" % vec(p0),
            "rotate = { axis = %s, angle = %s }" % (vec(axis), num(rng.uniform(0, 180))),
            "[[objects.keys]]\ntime = 0.0",
            "[[objects.keys]]\ntime = 1.0\ntranslate = %s\nrotate = { axis = %s, angle = %s }"
            % (vec(p1), vec(axis), num(rng.uniform(0, 180) + rng.uniform(10, 60))),
        ])
    n_blades = count(6)
    for i in range(n_blades):
        c = (-10 + 20 * (i + 0.5) / n_blades, rng.uniform(4.0, 7.0), rng.uniform(-12, -2))
        axis = (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 1.0)
        angle = 1080.0 * (1 if i % 2 else -1)  # per frame: 540 degrees in the shutter
        sc.obj("spinning blades", 12, [
            'name = "blade%d"' % i,
            "shape = { box = { min = [-1.8, -0.06, -0.008], max = [1.8, 0.06, 0.008] } }",
            'material = "shiny%d"' % (i % len(palette)),
            "motion_segments = 64",
            "translate = %s" % vec(c),
            "rotate = { axis = %s, angle = 0 }" % vec(axis),
            "[[objects.keys]]\ntime = 0.0",
            "[[objects.keys]]\ntime = 1.0\nrotate = { axis = %s, angle = %s }" % (vec(axis), num(angle)),
        ])

    # 7. Objects passing each other in depth: two trains of spheres on nearly the
    # same lines of sight, one coming towards the camera, one going away; keyed
    # over the shutter so that they pass each other in the middle of it.
    n_pairs = count(12)
    tr, ts = resn(32, 3), resn(64, 4)
    for i in range(n_pairs):
        x = -9 + 18 * (i + 0.5) / n_pairs
        y = rng.uniform(1.0, 4.5)
        for side, (z0, z1) in enumerate([(-9.0, -1.0), (-1.0, -9.0)]):
            off = 0.25 * (1 if side else -1)
            sc.obj("depth-crossing spheres", sphere_tris(tr, ts), [
                'name = "train%d_%s"' % (i, "in" if side == 0 else "out"),
                "shape = { sphere = { radius = %s, rings = %d, sectors = %d } }" % (num(rng.uniform(0.5, 0.9)), tr, ts),
                'material = "shiny%d"' % ((i + side) % len(palette)),
                # 8 units along the line of sight in one shutter: one segment's
                # swept boxes would each span the whole path (see docs/STRESS.md).
                "motion_segments = 8",
                "translate = %s" % vec((x + off, y + off, z0)),
                "[[objects.keys]]\ntime = 0.0",
                "[[objects.keys]]\ntime = %s\ntranslate = %s" % (num(SHUTTER), vec((x - off, y - off, z1))),
            ])

    # 8. Static pillars and crates (static in the world).
    n_static = count(40)
    for i in range(n_static):
        h = rng.uniform(1.0, 6.0)
        w = rng.uniform(0.2, 0.6)
        p = (rng.uniform(-20, 20), 0.0, rng.uniform(-45, -10))
        sc.obj("static pillars", 12, [
            'name = "pillar%d"' % i,
            "shape = { box = { min = %s, max = %s } }" % (vec((-w, -0.5, -w)), vec((w, h, w))),
            'material = "plain%d"' % (i % len(palette)),
            "translate = %s" % vec(p),
        ])

    with open(os.path.join(out, "stress.toml"), "w", newline="\n") as f:
        f.write("\n".join(sc.parts))
    return sc


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join("target", "stress"), help="output folder (default target/stress)")
    ap.add_argument("--scale", type=float, default=1.0, help="object-count multiplier (default 1.0)")
    ap.add_argument("--res", default="3840x2160", help="render.width x render.height written into the scene")
    args = ap.parse_args(argv)
    if not (args.scale > 0 and math.isfinite(args.scale)):
        ap.error("--scale must be a positive number")
    try:
        w, h = (int(x) for x in args.res.lower().split("x"))
    except ValueError:
        ap.error("--res must be WIDTHxHEIGHT")
    sc = generate(args.out, args.scale, w, h)
    print("wrote %s: %d objects, %d triangles" % (os.path.join(args.out, "stress.toml"), sc.objects, sc.triangles))
    for kind, (n, t) in sc.kinds.items():
        print("  %-24s %5d objects %9d triangles" % (kind, n, t))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
