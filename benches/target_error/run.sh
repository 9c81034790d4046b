#!/bin/bash
# Side by side, 256², 2 threads, per paper scene: render_seconds and the measured RMSE
# (the reference's own noise subtracted) against the bench's cached 2048-spp reference
# (run `staa bench --suites error --reference-spp 2048` once first), and the estimate.
#   bash benches/target_error/run.sh                      # the default configurations
#   bash benches/target_error/run.sh "--target-error 0.008" "--method stochastic --spp 64"
# A configuration of "default" is the scene with no sample setting at all. STAA=BINARY
# runs another build (default ./target/release/staa).
cd "$(dirname "$0")/../.."; mkdir -p target/target-error-refs /tmp/t; python3 benches/target_error/ref.py make >/dev/null
if [ $# -eq 0 ]; then
  set -- "--method stochastic --spp 64" "--method stochastic --spp 256" default "--target-error 0.004" "--target-error 0.002"
fi
for s in checker_fall spot_sweep door_swing; do
  for cfg in "$@"; do
    flags=$cfg; [ "$cfg" = default ] && flags=
    # shellcheck disable=SC2086
    "${STAA:-./target/release/staa}" render scenes/$s.toml --res 256x256 $flags -o /tmp/t/ttr.exr --stats /tmp/t/ttr.json --threads 2 -q --reference target/target-error-refs/$s.exr
    python3 -c "
import json; d=json.load(open('/tmp/t/ttr.json')); n=json.load(open('target/target-error-refs/noise.json'))['$s']
m=d['measured_rmse']; e=d.get('estimated_rmse'); print('$s'.ljust(13), '$cfg'.ljust(30), 'render_seconds %6.2f'%d['phases']['render_seconds'], 'rmse %.2e'%max(0,m*m-n)**0.5, 'estimated', '%.2e'%e if e else '-')"
  done
done
