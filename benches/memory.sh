#!/usr/bin/env bash
# Peak memory of staa render per input byte of TOML and per pixel of the frame
# (the figures of scenes/README.md, "Limits").
#
#   benches/memory.sh [parse|frame|all] [--out DIR] [--no-build]
#
# parse: generates scene files of about 8 and 31 MiB that stress the parser in
#   different ways (many small objects, one long array of numbers, comment lines,
#   many objects with an unknown key at the end) and prints the peak RSS of
#   `staa render` on each (`/usr/bin/time -f %M`), the peak of an empty scene and
#   the peak per input byte above it.
# frame: renders a trivial scene (one quad, 1 sample per pixel, box filter) at
#   1024² and 2048², per method, with the default channels and with every AOV
#   (motion, id, coverage, samples, both Cryptomatte layers; error with the
#   analytic method's target-error mode), and prints the peak RSS difference
#   divided by the pixel difference: the bytes each pixel of the frame costs; and
#   with the default channels, --heatmap and --preview.
#
# A measurement, not a test: it fails only when a step fails, never on the numbers.
set -euo pipefail
cd "$(dirname "$0")/.."

what=all
out=target/memory
build=1
while [ $# -gt 0 ]; do
    case "$1" in
        parse|frame|all) what=$1; shift ;;
        --out) out=$2; shift 2 ;;
        --no-build) build=0; shift ;;
        *) echo "usage: benches/memory.sh [parse|frame|all] [--out DIR] [--no-build]" >&2; exit 2 ;;
    esac
done
[ "$build" = 1 ] && cargo build --release --quiet
staa=$PWD/target/release/staa
mkdir -p "$out"

# Peak RSS in KiB of `staa render ARGS...` (its exit status is ignored: a scene
# refused at its last line measures parsing).
peak() {
    /usr/bin/time -f %M -o "$out/time.txt" "$staa" render "$@" --quiet >/dev/null 2>"$out/stderr.txt" || true
    tail -n 1 "$out/time.txt"
}

head_toml() {
    cat <<'EOF'
[render]
width = 8
height = 8
spp = 1
[camera]
position = [0, 0, 4]
look_at = [0, 0, 0]
EOF
}

# gen KIND BYTES FILE: a scene of about BYTES bytes.
gen() {
    local kind=$1 bytes=$2 file=$3
    {
        head_toml
        case $kind in
            objects)
                # 89 bytes per object.
                awk -v n=$((bytes / 89)) 'BEGIN { for (i = 0; i < n; i++)
                    printf "[[objects]]\nname = \"o%07d\"\nshape = { quad = { size = [1, 1] } }\ntranslate = [0, 0, -1]\n", i }' ;;
            zeros)
                echo "background = [0, 0, 0]"
                echo "[output]"
                awk -v n=$((bytes / 2)) 'BEGIN { printf "junk = ["; for (i = 0; i < n; i++) printf "0,"; print "0]" }' ;;
            comments)
                awk -v n=$((bytes / 2)) 'BEGIN { for (i = 0; i < n; i++) print "#" }' ;;
            unknown)
                awk -v n=$((bytes / 89)) 'BEGIN { for (i = 0; i < n; i++)
                    printf "[[objects]]\nname = \"o%07d\"\nshape = { quad = { size = [1, 1] } }\ntranslate = [0, 0, -1]\n", i
                    print "bogus = 1" }' ;;
        esac
    } >"$file"
}

if [ "$what" = parse ] || [ "$what" = all ]; then
    head_toml >"$out/empty.toml"
    base=$(peak "$out/empty.toml" -o "$out/o.exr")
    echo "parse: empty scene peak ${base} KiB"
    printf '| input | bytes | peak RSS (MiB) | bytes of peak per input byte (above the empty scene) |\n| --- | --- | --- | --- |\n'
    # 8 MiB, and 31 MiB: just under the 32 MiB limit (MAX_SCENE_BYTES).
    for mb in 8 31; do
        for kind in objects zeros comments unknown; do
            f="$out/$kind-$mb.toml"
            gen "$kind" $((mb << 20)) "$f"
            size=$(stat -c %s "$f")
            kib=$(peak "$f" -o "$out/o.exr")
            awk -v k="$kind" -v s="$size" -v p="$kib" -v b="$base" \
                'BEGIN { printf "| %s | %d | %.0f | %.1f |\n", k, s, p / 1024, (p - b) * 1024 / s }'
            rm -f "$f"
        done
    done
    # Over the limit: refused after reading 32 MiB + 1 byte, nothing parsed.
    f="$out/over.toml"
    gen comments $((33 << 20)) "$f"
    kib=$(peak "$f" -o "$out/o.exr")
    awk -v s="$(stat -c %s "$f")" -v p="$kib" 'BEGIN { printf "| comments, over the limit (refused) | %d | %.0f | |\n", s, p / 1024 }'
    rm -f "$f"
fi

if [ "$what" = frame ] || [ "$what" = all ]; then
    cat >"$out/quad.toml" <<'EOF'
[render]
spp = 1
visibility_samples = 1
pixel_filter = { type = "box", width = 1 }
[camera]
position = [0, 0, 4]
look_at = [0, 0, 0]
[[objects]]
name = "plane"
shape = { quad = { size = [2, 2] } }
[[objects.keys]]
time = 0
translate = [0, 0.5, 0]
[[objects.keys]]
time = 1
translate = [0, -0.5, 0]
[[lights]]
type = "sun"
direction = [0, 0, 1]
irradiance = 3.14159
EOF
    all=motion,id,coverage,samples,cryptomatte,cryptomatte_material
    printf '| method | channels | peak 1024² (MiB) | peak 2048² (MiB) | bytes per pixel |\n| --- | --- | --- | --- | --- |\n'
    for method in analytic stochastic; do
        for set in default all side; do
            extra=()
            label="R G B A Z"
            if [ "$set" = side ]; then
                extra=(--heatmap "$out/h.png" --preview "$out/p.png")
                label="R G B A Z, --heatmap, --preview"
            fi
            if [ "$set" = all ]; then
                extra=(--aov "$all")
                label="every AOV"
                if [ "$method" = analytic ]; then
                    # The error AOV needs target-error mode; a target so loose that
                    # one round of samples meets it.
                    extra=(--aov "$all,error" --target-error 1e30)
                fi
            fi
            a=$(peak "$out/quad.toml" --method $method --res 1024x1024 "${extra[@]}" -o "$out/o.exr")
            b=$(peak "$out/quad.toml" --method $method --res 2048x2048 "${extra[@]}" -o "$out/o.exr")
            awk -v m=$method -v l="$label" -v a="$a" -v b="$b" \
                'BEGIN { printf "| %s | %s | %.0f | %.0f | %.1f |\n", m, l, a / 1024, b / 1024, (b - a) * 1024 / (3 * 1048576) }'
        done
    done
fi
