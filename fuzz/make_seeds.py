#!/usr/bin/env python3
"""Writes the seed corpora of both fuzz targets (fuzz/corpus/<target>/) from the
shipped scenes, the test fixtures and a few hand-written scenes that use every key of
the format. Run from anywhere; it overwrites the seeds it writes and leaves the files
the fuzzer added alone. See fuzz/README.md."""
import os, re, struct, zlib, glob, shutil
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
P = os.path.join(root, "fuzz/corpus/scene_parse")
L = os.path.join(root, "fuzz/corpus/scene_load")

def png(w, h, color_type, depth, rows, palette=None):
    def chunk(t, d):
        c = struct.pack(">I", len(d)) + t + d
        return c + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
    raw = b"".join(b"\0" + r for r in rows)
    out = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, color_type, 0, 0, 0))
    if palette:
        out += chunk(b"PLTE", palette)
    return out + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")

rgb = png(2, 2, 2, 8, [bytes([255, 0, 0, 0, 255, 0]), bytes([0, 0, 255, 128, 128, 128])])
grey16 = png(1, 2, 0, 16, [b"\xff\xff", b"\x00\x00"])
pal2 = png(3, 1, 3, 2, [bytes([0b00011000])], palette=bytes([0, 0, 0, 255, 255, 255, 255, 0, 0]))
ga = png(1, 1, 4, 8, [b"\x80\xff"])

RICH = '''background = [0.1, 0.2, 0.3]
[render]
width = 16
height = 8
method = "stochastic"
spp = 4
visibility_samples = 2
shading_samples = 3
visibility_adaptive = 4
visibility_contrast = 0.2
shading_adaptive = 2
shading_contrast = [0.4, 0.3, 0.6]
seed = 7
pixel_filter = { type = "mitchell", width = 4 }
temporal_filter = { curve = [[0, 0], [0.5, 1], [0.5, 2], [1, 0]] }
instant_time = 0.25
accel = "bvh"
tile_size = 8
[shutter]
open = -0.5
close = 0.5
[camera]
fov = 40
position = [0, 1, 5]
look_at = [0, 0, 0]
up = [0, 1, 0]
motion_segments = 2
[[camera.keys]]
time = -0.5
[[camera.keys]]
time = 0.5
position = [1, 1, 5]
look_at = [1, 0, 0]
up = [0.1, 1, 0]
[materials.floor]
albedo = { checker = { cell = 0.5, offset = [1, 1], even = 0.8, odd = [0.2, 0.1, 0.0] } }
specular = { color = 0.04, exponent = 64 }
[materials."my mat"]
albedo = 0.3
[[objects]]
name = "floor"
shape = { quad = { size = [4, 4] } }
material = "floor"
rotate = { axis = [1, 0, 0], angle = -90 }
casts_shadows = false
[[objects]]
name = "box"
shape = { box = { min = [-0.5, 0, -0.5], max = [0.5, 1, 0.5], face_uvs = true } }
material = { albedo = [0.9, 0.5, 0.1] }
motion_segments = 4
scale = [1, 2, 1]
[[objects.keys]]
time = -0.5
translate = [0, 0, 0]
rotate = { axis = [0, 1, 0], angle = 0 }
[[objects.keys]]
time = 0
scale = 1
[[objects.keys]]
time = 0.5
translate = [1, 0, 0]
rotate = { axis = [0, 1, 0], angle = 270 }
[[objects]]
name = "ball"
shape = { sphere = { radius = 0.5, rings = 4, sectors = 6 } }
material = "my mat"
translate = [-1, 0.5, 0]
scale = [-1, 1, 1]
[[lights]]
type = "sun"
name = "key"
direction = [0, 1, 1]
irradiance = 3.14159
color = [1, 0.9, 0.8]
[[lights]]
type = "point"
position = [0, 3, 0]
intensity = 10
casts_shadows = false
motion_segments = 2
[[lights.keys]]
time = -0.5
intensity = 5
[[lights.keys]]
time = 0.5
position = [1, 3, 0]
[[lights]]
type = "spot"
position = [0, 0, 3]
axis = [0, 0, -1]
half_angle = 14.036
intensity = 113.1
[[lights.keys]]
time = 0
axis = [0, 0.1, -1]
[output]
path = "out.exr"
aovs = ["Z", "motion", "id", "coverage", "samples", "depth", "z"]
'''

SETS = '''#--set render.spp=64
#--set render.pixel_filter.width=2
#--set objects.0.motion_segments=4
#--set objects.1.keys.1.rotate.angle=180
#--set lights.0.color=[1, 0.5, 0.5]
#--set materials."my mat".albedo=0.3
#--set render.method=instantaneous
#--set camera.keys.0.position=[0, 0, 4]
'''

def w(d, name, data):
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

# scene_parse: the shipped scenes, every fixture scene, and a few richer ones.
for f in sorted(glob.glob(root + "/scenes/*.toml") + glob.glob(root + "/tests/fixtures/*/*.toml")):
    shutil.copy(f, os.path.join(P, os.path.basename(os.path.dirname(f)) + "_" + os.path.basename(f)))
w(P, "rich.toml", RICH)
w(P, "rich_sets.toml", RICH + SETS)
w(P, "sets_only.toml", "[render]\nspp = 4\n[[objects]]\nshape = { quad = { size = [1, 1] } }\n" + SETS +
  "#--set render.spp.deeper=1\n#--set objects.5.name=x\n#--set render..spp=1\n")
w(P, "empty.toml", "")
w(P, "tent.toml", '[render]\ntemporal_filter = "tent"\npixel_filter = { type = "gaussian" }\n')

# scene_load: scenes with OBJ and PNG sections.
OBJ_QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"
OBJ_QUAD2 = "v 0 0 0.5\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0.2 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"
OBJ_OTHER = "# other diagonal\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 4\nf 2 3 4\n"
OBJ_NEG = "o x\ng y\ns 1\nusemtl m\nv 0 0 0 1 0.5 0.5 0.5\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\nvn 0 0 1\nf -3/1/1 -2/2/1 -1/3/1\nf 1/4/1 3/3/1 2/2/1\nl 1 2\np 1\n"
OBJ_BROKEN = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 7\n"
CAM = "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n[render]\nwidth = 8\nheight = 8\n"
LIGHT = '[[lights]]\ntype = "sun"\ndirection = [0, 0, 1]\n'
def obj_section(t): return "#--- obj\n" + t
w(L, "mesh.txt", CAM + '[[objects]]\nshape = { mesh = "m0.obj" }\n' + LIGHT + obj_section(OBJ_QUAD))
w(L, "mesh_neg.txt", CAM + '[[objects]]\nshape = { mesh = "m0.obj" }\nscale = [-1, 1, 1]\n' + obj_section(OBJ_NEG))
w(L, "mesh_broken.txt", CAM + '[[objects]]\nname = "broken"\nshape = { mesh = "m0.obj" }\n' + obj_section(OBJ_BROKEN))
w(L, "deform.txt", CAM + '[[objects]]\nname = "sheet"\nmotion_segments = 4\ntranslate = [0, 0, -3]\n'
  'deform = [\n  { time = 0.0, mesh = "m0.obj" },\n  { time = 0.5, mesh = "m1.obj" },\n  { time = 1.0, mesh = "m0.obj" },\n]\n'
  + LIGHT + obj_section(OBJ_QUAD) + obj_section(OBJ_QUAD2))
w(L, "deform_mismatch.txt", CAM + '[[objects]]\nname = "cloth"\ndeform = [\n  { time = 0, mesh = "m0.obj" },\n  { time = 1, mesh = "m1.obj" },\n]\n'
  + obj_section("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n") + obj_section(OBJ_OTHER))
tex = CAM + '[materials.wood]\nalbedo = { texture = "t.png" }\n[[objects]]\nshape = { mesh = "m0.obj" }\nmaterial = "wood"\n' + \
      '[[objects]]\nname = "q"\nshape = { quad = { size = [1, 1] } }\nmaterial = { albedo = { texture = "t.png" } }\n' + LIGHT + obj_section(OBJ_QUAD)
for name, p in [("rgb", rgb), ("grey16", grey16), ("palette", pal2), ("grey_alpha", ga)]:
    w(L, "texture_%s.txt" % name, tex.encode() + b"\n#--- png\n" + p)
w(L, "rich.txt", RICH.replace('path = "out.exr"', 'path = "o.exr"') + SETS + "[[objects]]\nname = \"m\"\nshape = { mesh = \"m0.obj\" }\n" + obj_section(OBJ_NEG))
for f in ["checker_fall", "door_swing", "spot_sweep"]:
    shutil.copy(root + "/scenes/%s.toml" % f, os.path.join(L, f + ".txt"))
w(L, "moving_camera.txt", "[camera]\nmotion_segments = 2\n[[camera.keys]]\ntime = 0\nposition = [0, 0, 0]\n"
  "[[camera.keys]]\ntime = 1\nposition = [1, 0, 0]\nlook_at = [1, 0, -1]\n"
  "[[objects]]\nshape = { mesh = \"m0.obj\" }\nmotion_segments = 3\n"
  "[[objects.keys]]\ntime = 0\ntranslate = [0, 0, -5]\n[[objects.keys]]\ntime = 1\ntranslate = [0, 3, -5]\n"
  "[[objects]]\nname = \"still\"\nshape = { sphere = { radius = 1, rings = 3, sectors = 4 } }\nmotion_segments = 5\ntranslate = [0, 0, -5]\n"
  + obj_section(OBJ_QUAD))

# Every bad fixture scene with the OBJ files it names, as scene_load inputs.
for f in sorted(glob.glob(root + "/tests/fixtures/bad/*.toml")):
    scene = open(f, "rb").read()
    objs = sorted(set(re.findall(rb'"([a-z_0-9]+\.obj)"', scene)))[:4]
    out = scene
    for i, o in enumerate(objs):
        out = out.replace(b'"' + o + b'"', b'"m%d.obj"' % i)
    for o in objs:
        p = os.path.join(root, "tests/fixtures/bad", o.decode())
        if os.path.exists(p):
            out += b"\n#--- obj\n" + open(p, "rb").read()
    w(L, "fixture_" + os.path.basename(f)[:-5] + ".txt", out)
