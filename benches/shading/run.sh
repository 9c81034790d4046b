#!/bin/bash
# Issue 12 item 4, side by side on one machine: render_seconds (median of 3, 256², 2
# threads) of a baseline binary BASE (default: the one before the change, built from
# a1dd800) and of this tree's binary, on the three paper scenes and textured_fall; then
# the texture filter's bias: RMSE of bilinear against nearest at a converged setting.
# Usage: BASE=/path/to/old/staa bash benches/shading/run.sh
cd "$(dirname "$0")/../.."
NEW=./target/release/staa; BASE=${BASE:?set BASE to the baseline staa binary}; T=${TMPDIR:-/tmp}/staa-shading; mkdir -p $T
python3 benches/shading/make_texture.py
NEAREST=(--set 'materials.wood.albedo.filter="nearest"')
secs() { python3 -c "import json; print(json.load(open('$1'))['phases']['render_seconds'])"; }
med() { python3 -c "import sys,statistics; print('%.3f' % statistics.median(map(float, sys.argv[1:])))" "$@"; }
for s in checker_fall spot_sweep door_swing textured_fall; do
  f=scenes/$s.toml; [ -f $f ] || f=benches/shading/$s.toml
  b=(); n=(); nn=()
  for rep in 1 2 3; do
    $BASE render $f --res 256x256 --threads 2 -q -o $T/b.exr --stats $T/b.json; b+=($(secs $T/b.json))
    $NEW render $f --res 256x256 --threads 2 -q -o $T/n.exr --stats $T/n.json; n+=($(secs $T/n.json))
    if [ $s = textured_fall ]; then
      $NEW render $f --res 256x256 --threads 2 -q -o $T/nn.exr --stats $T/nn.json "${NEAREST[@]}"; nn+=($(secs $T/nn.json))
    fi
  done
  same=$($NEW diff $T/b.exr $T/n.exr | tail -1)
  echo "$s: base $(med ${b[@]}) s, new $(med ${n[@]}) s (${b[*]} | ${n[*]}); base vs new: $same"
  python3 -c "import json; d=json.load(open('$T/n.json')); import sys
def find(d,k):
  if isinstance(d,dict):
    for kk,v in d.items():
      if kk==k: return v
      r=find(v,k)
      if r is not None: return r
print('   new shadow_rays_cast', find(d,'shadow_rays_cast'), 'skipped', find(d,'shadow_rays_skipped'))"
  if [ $s = textured_fall ]; then
    echo "   new nearest $(med ${nn[@]}) s (${nn[*]}); base (nearest) vs new nearest: $($NEW diff $T/b.exr $T/nn.exr | tail -1)"
  fi
done
bash benches/shading/filter.sh
