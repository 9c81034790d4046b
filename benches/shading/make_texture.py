#!/usr/bin/env python3
"""Writes wood.png (64 x 64 RGB, 8-bit sRGB): smooth rings with a fine grain, the
texture of textured_fall.toml. Pure Python (zlib), deterministic."""
import math, struct, zlib, sys, os

W = H = 64
rows = []
for y in range(H):
    row = bytearray([0])  # filter: none
    for x in range(W):
        u, v = (x + 0.5) / W, (y + 0.5) / H
        r = math.hypot(u - 0.3, v - 0.4) * 9.0 + 0.6 * math.sin(7.0 * u + 3.0 * v)
        ring = 0.5 + 0.5 * math.sin(2 * math.pi * r)
        grain = ((x * 7919 + y * 104729) % 17) / 16.0
        l = 0.25 + 0.55 * ring + 0.12 * grain
        rgb = (l, 0.75 * l + 0.05, 0.45 * l)
        row += bytes(min(255, max(0, round(c * 255))) for c in rgb)
    rows.append(bytes(row))

def chunk(kind, data):
    c = struct.pack(">I", len(data)) + kind + data
    return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 2, 0, 0, 0))
png += chunk(b"IDAT", zlib.compress(b"".join(rows), 9)) + chunk(b"IEND", b"")
out = os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), "wood.png")
open(out, "wb").write(png)
