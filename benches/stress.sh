#!/usr/bin/env bash
# The 4K production stress benchmark (docs/STRESS.md, scenes/stress/README.md).
#
#   benches/stress.sh [--res WxH] [--threads N] [--accel embree|bvh] [--out DIR]
#                     [--scale S] [--repeat N] [--tag TEXT] [--no-build]
#                     [--no-shortcuts] [--target-error E] [--doc FILE]
#
# Builds staa (release), generates the scene into DIR (default target/stress),
# renders it with the analytic method and the fixed default counts (1 visibility
# position, 8 adaptive ones at contrast: `--target-error 0`, what docs/STRESS.md was
# measured with; --target-error E renders to that error target instead, E = 0.005 the
# renderer's default for a scene without sample counts) under `/usr/bin/time -v`
# (peak RSS) with `--stats` (per-phase seconds and counters), and prints one Markdown table row per render, also appended to
# DIR/results.md. Defaults: 3840x2160, 2 threads, Embree, 1 render.
# --no-shortcuts passes staa's flag (to measure the exact shortcuts). With
# --doc FILE (docs/STRESS.md for the record) it also writes FILE: machine,
# command, the scene's make-up, the table and a per-phase profile of this run.
#
# The goals (docs/STRESS.md): <= 5 minutes wall and <= 4 GiB peak memory on 2 cores.
# A benchmark, not a test: it fails only when a step fails, never on the numbers.
set -euo pipefail
cd "$(dirname "$0")/.."
args="$*"

res=3840x2160
threads=2
accel=embree
out=target/stress
scale=1
repeat=1
tag=""
build=1
doc=""
extra=()
target=0
while [ $# -gt 0 ]; do
    case "$1" in
        --res) res=$2; shift 2 ;;
        --threads) threads=$2; shift 2 ;;
        --accel) accel=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --scale) scale=$2; shift 2 ;;
        --repeat) repeat=$2; shift 2 ;;
        --tag) tag=$2; shift 2 ;;
        --no-build) build=0; shift ;;
        --no-shortcuts) extra+=(--no-shortcuts); tag="${tag:+$tag, }no shortcuts"; shift ;;
        --target-error) target=$2; tag="${tag:+$tag, }target $2"; shift 2 ;;
        --doc) doc=$2; shift 2 ;;
        -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
        *) echo "stress.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
done

if [ "$build" = 1 ]; then
    cargo build --release --quiet
fi
staa=target/release/staa
python3 scenes/stress/generate.py --out "$out" --scale "$scale" >"$out.gen.log" 2>&1 || { cat "$out.gen.log" >&2; exit 1; }
mv "$out.gen.log" "$out/generate.log"

results="$out/results.md"
header='| when | tag | res | accel | threads | load avg (1/5/15 min) before | wall s | peak RSS MiB | load s | accel build s | render s | write s | candidates / vis. sample | vis. samples / non-bg px | shading samples / non-bg px | objects | triangles |'
if [ ! -f "$results" ]; then
    echo "$header" >"$results"
    echo '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|' >>"$results"
fi
echo "$header"

stems=()
rm -f "$out/this-run.md.tmp"
for i in $(seq 1 "$repeat"); do
    stem="$out/stress-$res-$accel-t$threads-$i${extra:+-noshortcuts}"
    stems+=("$stem")
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    /usr/bin/time -v -o "$stem.time" "$staa" render "$out/stress.toml" --res "$res" --threads "$threads" \
        --accel "$accel" --stats "$stem.json" -o "$stem.exr" --quiet --target-error "$target" ${extra[@]+"${extra[@]}"}
    row=$(python3 - "$stem.json" "$stem.time" "$res" "$accel" "$threads" "$load" "$tag" <<'PY'
import json, sys, time
stats_path, time_path, res, accel, threads, load, tag = sys.argv[1:8]
s = json.load(open(stats_path))
rss_kib = 0
for line in open(time_path):
    if "Maximum resident set size" in line:
        rss_kib = int(line.rsplit(":", 1)[1])
c = s["counters"]
p = s["phases"]
vis = c.get("visibility_samples", 0.0)
nonbg = c.get("nonbg_pixels", 0.0)
def ratio(a, b):
    return "%.2f" % (a / b) if b else "-"
print("| %s | %s | %s | %s | %s | %s | %.1f | %.0f | %.2f | %.2f | %.1f | %.2f | %s | %s | %s | %d | %d |" % (
    time.strftime("%Y-%m-%d %H:%M"), tag or "-", res, accel, threads, load.replace(" ", " / "),
    s["wall_seconds"], rss_kib / 1024.0, p["load_seconds"], p["accel_build_seconds"], p["render_seconds"],
    p["write_seconds"], ratio(c.get("candidates", 0.0), vis),
    ratio(c.get("nonbg_visibility_samples", 0.0), nonbg), ratio(c.get("nonbg_shading_samples", 0.0), nonbg),
    s["objects"], s["triangles"]))
PY
)
    echo "$row"
    echo "$row" >>"$results"
    echo "$row" >>"$out/this-run.md.tmp"
done
mv "$out/this-run.md.tmp" "$out/this-run.md"

if [ -n "$doc" ]; then
    python3 - "$doc" "$out" "$scale" "$args" "$header" "${stems[@]}" <<'PY'
import json, os, platform, sys, time
doc, out, scale, args, header = sys.argv[1:6]
stems = sys.argv[6:]
def cpu():
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor()
gen = open(os.path.join(out, "generate.log")).read().strip()
body = open(os.path.join(out, "this-run.md")).read().strip().splitlines()
lines = [
    "# The 4K production stress frame",
    "",
    "Generated by `benches/stress.sh` on %s: do not edit, rerun it." % time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    "Machine: %s, %d logical CPUs, %s." % (cpu(), os.cpu_count(), platform.platform()),
    "",
    "Command: `bash benches/stress.sh%s`" % (" " + args if args else ""),
    "",
    "Goals: at most 5 minutes wall and 4 GiB peak memory on 2 cores, analytic method,",
    "default adaptive settings. Wall time is the whole process (load, accelerator",
    "build, render, EXR write); peak RSS from `/usr/bin/time -v`.",
    "",
    "## The scene (`scenes/stress/generate.py`, scale %s)" % scale,
    "",
    "```",
    gen,
    "```",
    "",
    "## Renders",
    "",
    header,
    "|" + "---|" * (header.count("|") - 1),
    *body,
    "",
    "## Profile",
    "",
    "Phase seconds are summed over the worker threads (CPU seconds, not wall);",
    "counts are totals over the frame.",
    "",
]
for stem in stems:
    s = json.load(open(stem + ".json"))
    c = s["counters"]
    v = max(c.get("visibility_samples", 0.0), 1.0)
    lines += ["### `%s`" % os.path.basename(stem), "", "| quantity | total | per visibility sample |", "|---|---|---|"]
    for k in ["seconds.candidates", "seconds.coverage", "seconds.depth", "seconds.shading", "seconds.aov"]:
        lines.append("| %s (CPU s) | %.1f | %.2f µs |" % (k, c.get(k, 0.0), 1e6 * c.get(k, 0.0) / v))
    for k in ["visibility_samples", "candidates", "moving_coverage_solves", "static_coverage_tests", "back_faces_skipped",
              "occluded_skipped", "visible_spans", "depth_solves", "nonbg_pixels", "nonbg_visibility_samples",
              "nonbg_shading_samples"]:
        lines.append("| %s | %.0f | %.2f |" % (k, c.get(k, 0.0), c.get(k, 0.0) / v))
    lines.append("")
open(doc, "w").write("\n".join(lines) + "\n")
print("stress.sh: wrote %s" % doc, file=sys.stderr)
PY
fi
echo "stress.sh: stats in $out/stress-$res-$accel-t$threads-*.json, table in $results" >&2
