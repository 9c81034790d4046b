#!/bin/bash
# The texture filter on textured_fall, 256², 2 threads, at n x n (visibility positions x
# temporal samples per pixel) for n = 4 and 16: render_seconds of bilinear and nearest;
# the difference bilinear − nearest with the same samples (seed 0): the filter's own
# difference plus noise that shrinks with n; and each filter's noise, as the RMSE
# between seeds 0 and 7 (√2 × one render's noise).
cd "$(dirname "$0")/../.."
NEW=./target/release/staa; T=${TMPDIR:-/tmp}/staa-shading; mkdir -p $T
python3 benches/shading/make_texture.py
F=benches/shading/textured_fall.toml
NEAREST=(--set 'materials.wood.albedo.filter="nearest"')
secs() { python3 -c "import json; print(json.load(open('$1'))['phases']['render_seconds'])"; }
for n in 4 16; do
  C=(--set render.visibility_samples=$n --set render.shading_samples=$n)
  for seed in 0 7; do
    $NEW render $F --res 256x256 --threads 2 -q -o $T/b$seed.exr --stats $T/b$seed.json "${C[@]}" --seed $seed
    $NEW render $F --res 256x256 --threads 2 -q -o $T/n$seed.exr --stats $T/n$seed.json "${C[@]}" "${NEAREST[@]}" --seed $seed
  done
  echo "$n x $n: seconds bilinear $(secs $T/b0.json) $(secs $T/b7.json), nearest $(secs $T/n0.json) $(secs $T/n7.json)"
  echo "   bilinear vs nearest (seed 0): $($NEW diff $T/b0.exr $T/n0.exr | tail -1)"
  echo "   bilinear seed 0 vs 7: $($NEW diff $T/b0.exr $T/b7.exr | tail -1)"
  echo "   nearest seed 0 vs 7: $($NEW diff $T/n0.exr $T/n7.exr | tail -1)"
done
