import OpenEXR, Imath, numpy as np, glob, sys, json, os
FT = Imath.PixelType(Imath.PixelType.FLOAT)
def read(p):
    f = OpenEXR.InputFile(p); dw = f.header()['dataWindow']
    w, h = dw.max.x-dw.min.x+1, dw.max.y-dw.min.y+1
    return np.stack([np.frombuffer(f.channel(c, FT), dtype=np.float32).reshape(h, w) for c in 'RGB']), f
def write(p, rgb):
    h, w = rgb.shape[1:]
    hdr = OpenEXR.Header(w, h); hdr['channels'] = {c: Imath.Channel(FT) for c in 'RGB'}
    o = OpenEXR.OutputFile(p, hdr); o.writePixels({c: rgb[i].astype(np.float32).tobytes() for i, c in enumerate('RGB')}); o.close()
if sys.argv[1] == 'make':
    out = {}
    for name in ['checker_fall', 'spot_sweep', 'door_swing']:
        a, _ = read(glob.glob(f'target/staa-bench-cache/{name}-*-1.exr')[0])
        b, _ = read(glob.glob(f'target/staa-bench-cache/{name}-*-2.exr')[0])
        write(f'target/target-error-refs/{name}.exr', 0.5*(a+b))
        out[name] = float(np.mean((a-b)**2)/4)
    json.dump(out, open('target/target-error-refs/noise.json', 'w'))
    print(out)
else:
    # measure IMG NAME: rmse corrected
    img, f = read(sys.argv[2]); name = sys.argv[3]
    ref, _ = read(f'target/target-error-refs/{name}.exr')
    noise = json.load(open('target/target-error-refs/noise.json'))[name]
    raw = float(np.mean((img-ref)**2))
    print(f'raw {raw**0.5:.3e} corrected {max(0,raw-noise)**0.5:.3e} (ref noise {noise**0.5:.2e})')
