#!/usr/bin/env python3
"""A faceted ball (a UV sphere of 24 rings x 48 sectors = 2256 flat triangles, no
vertex normals) rolling 160 degrees while it slides in front of a backdrop, under a
sun and a point light: a dense moving caster over a static receiver, and a convex
flat-shaded moving object with many faces. Writes target/faceted_ball/{ball.obj,
faceted_ball.toml}; see the README next to this file."""
import math, os
out = os.path.join(os.path.dirname(__file__), '..', '..', 'target', 'faceted_ball')
os.makedirs(out, exist_ok=True)
R, S = 24, 48
v = [(0, -0.8, 0)]
for r in range(1, R):
    th = math.pi * r / R
    for k in range(S):
        ph = 2 * math.pi * k / S
        v.append((0.8 * math.sin(th) * math.cos(ph), -0.8 * math.cos(th), 0.8 * math.sin(th) * math.sin(ph)))
v.append((0, 0.8, 0))
at = lambda r, k: 1 + (r - 1) * S + k % S
top = len(v) - 1
f = []
for k in range(S):
    f.append((0, at(1, k), at(1, k + 1)))
    for r in range(1, R - 1):
        f.append((at(r, k), at(r + 1, k + 1), at(r, k + 1)))
        f.append((at(r, k), at(r + 1, k), at(r + 1, k + 1)))
    f.append((at(R - 1, k), top, at(R - 1, k + 1)))
with open(os.path.join(out, 'ball.obj'), 'w') as o:
    for p in v:
        o.write('v %.7f %.7f %.7f\n' % p)
    for a, b, c in f:
        o.write('f %d %d %d\n' % (a + 1, b + 1, c + 1))
with open(os.path.join(out, 'faceted_ball.toml'), 'w') as o:
    o.write('''background = 0
[render]
width = 128
height = 128
method = "analytic"
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[[objects]]
name = "backdrop"
shape = { quad = { size = [8, 8] } }
translate = [0, 0, -2]
material = { albedo = 0.5 }
[[objects]]
name = "ball"
shape = { mesh = "ball.obj" }
material = { albedo = 0.8 }
motion_segments = 8
[[objects.keys]]
time = 0
translate = [-0.8, 0, 0]
rotate = { axis = [0.2, 1, 0.3], angle = 0 }
[[objects.keys]]
time = 1
translate = [0.8, 0.2, 0]
rotate = { axis = [0.2, 1, 0.3], angle = 160 }
[[lights]]
type = "sun"
direction = [1, 0.5, 1]
irradiance = 3.0
[[lights]]
type = "point"
position = [-2, 1.5, 2]
intensity = 8.0
''')
print(os.path.join(out, 'faceted_ball.toml'))
