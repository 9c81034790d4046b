#!/bin/bash
# Side by side, 256², 2 threads: stochastic 256 spp vs --target-error 0.004 / 0.002; render_seconds and measured RMSE vs the bench reference.
cd "$(dirname "$0")/../.."; mkdir -p target/target-error-refs /tmp/t; python3 benches/target_error/ref.py make >/dev/null
for s in checker_fall spot_sweep door_swing; do
  for cfg in "--method stochastic --spp 256" "--target-error 0.004" "--target-error 0.002"; do
    ./target/release/staa render scenes/$s.toml --res 256x256 $cfg -o /tmp/t/ttr.exr --stats /tmp/t/ttr.json --threads 2 -q --reference target/target-error-refs/$s.exr
    python3 -c "
import json; d=json.load(open('/tmp/t/ttr.json')); n=json.load(open('target/target-error-refs/noise.json'))['$s']
m=d['measured_rmse']; print('$s', '$cfg'.ljust(28), 'render_seconds %.2f'%d['phases']['render_seconds'], 'rmse %.2e'%max(0,m*m-n)**0.5, 'est', d.get('estimated_rmse'))"
  done
done
