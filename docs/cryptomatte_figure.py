#!/usr/bin/env python3
"""Extracts one object's Cryptomatte matte from a staa EXR the way a compositor
does (manifest name -> ID float -> sum of the ranks holding that ID) and writes a
PNG: the beauty (sRGB) on the left, the matte on the right.

    staa render scenes/turntable.glb --frames 12 --res 480x270 --aov cryptomatte \
        --set shutter.close=2 -o /tmp/tt.####.exr
    python3 docs/cryptomatte_figure.py /tmp/tt.0012.exr Cube docs/img/cryptomatte_cube.png

Needs the OpenEXR and numpy Python modules.
"""
import json, struct, sys, zlib
import numpy as np
import OpenEXR

exr, name, out = sys.argv[1:4]
f = OpenEXR.File(exr)
h, ch = f.header(), f.channels()
key = next(k.split("/")[1] for k, v in h.items() if k.endswith("/name") and v == "CryptoObject")
manifest = json.loads(h["cryptomatte/%s/manifest" % key])
target = np.frombuffer(bytes.fromhex(manifest[name]), dtype=">f4").astype(np.float32)[0]
matte = 0
for layer in sorted(n for n in ch if n.startswith("CryptoObject")):
    px = np.asarray(ch[layer].pixels, dtype=np.float32)
    for i, c in ((0, 1), (2, 3)):
        matte = matte + np.where(px[..., i] == target, px[..., c], 0)
rgb = np.asarray(ch["RGBA"].pixels, dtype=np.float32)[..., :3]
srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(np.maximum(rgb, 0), 1 / 2.4) - 0.055)
left = (np.clip(srgb, 0, 1) * 255 + 0.5).astype(np.uint8)
right = np.repeat((np.clip(matte, 0, 1) * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=-1)
img = np.concatenate([left, np.full((left.shape[0], 4, 3), 255, np.uint8), right], axis=1)
raw = b"".join(b"\0" + row.tobytes() for row in img)
chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", img.shape[1], img.shape[0], 8, 2, 0, 0, 0))
png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
open(out, "wb").write(png)
print("%s: matte of %s, max %.3f, %d partly covered pixels" % (out, name, matte.max(), int(((matte > 0) & (matte < 1)).sum())))
