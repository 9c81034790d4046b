# Open Job Description job template: render a frame range with staa, each frame
# split into horizontal bands (crop windows) rendered as separate tasks, then one
# merge task per frame that assembles the bands into the full frame, bit for bit.
#
# Check and run it locally with the reference CLI (pip install openjd-cli):
#   openjd check docs/farm/staa-job.yaml
#   openjd run docs/farm/staa-job.yaml -p Scene=$PWD/scenes/checker_fall.toml \
#       -p OutputDir=$PWD/renders -p Frames=1-2 -p Tiles=2 -p Width=512 -p Height=512
# Any scheduler that speaks OpenJD (e.g. AWS Deadline Cloud) takes it unchanged.
# See docs/FARM.md.
specificationVersion: jobtemplate-2023-09
name: "staa {{Param.Frames}}"
description: >
  Renders the frames Frames of Scene at Width x Height with staa, every frame in
  Tiles horizontal bands (staa render --crop), then merges the bands of each frame
  (staa merge) into OutputDir/NAME.####.exr.

parameterDefinitions:
  - name: Scene
    type: PATH
    objectType: FILE
    dataFlow: IN
    description: The staa scene file (TOML).
  - name: OutputDir
    type: PATH
    objectType: DIRECTORY
    dataFlow: OUT
    description: Where the frames go; band files go to OutputDir/tiles.
  - name: Name
    type: STRING
    default: frame
    minLength: 1
    description: File name stem of the frames, NAME.####.exr.
  - name: Frames
    type: STRING
    default: "1-10"
    description: Frame range in OpenJD range syntax (1-10, 1-10:2, 1,5,9).
  - name: Tiles
    type: INT
    default: 4
    minValue: 1
    maxValue: 1024
    description: Horizontal bands per frame; each is one task.
  - name: Width
    type: INT
    default: 512
    minValue: 1
  - name: Height
    type: INT
    default: 512
    minValue: 1
    description: Must be at least Tiles.
  - name: Staa
    type: STRING
    default: staa
    description: The staa executable (a name on PATH or an absolute path).

steps:
  - name: Render
    parameterSpace:
      taskParameterDefinitions:
        - name: Frame
          type: INT
          range: "{{Param.Frames}}"
        - name: Tile
          type: INT
          range: "1-{{Param.Tiles}}"
    script:
      embeddedFiles:
        - name: render
          type: TEXT
          data: |
            set -euo pipefail
            staa="{{Param.Staa}}"
            frame={{Task.Param.Frame}}
            tile={{Task.Param.Tile}}
            tiles={{Param.Tiles}}
            width={{Param.Width}}
            height={{Param.Height}}
            # Band `tile` (1-based) of `tiles`: rows y0 <= y < y1.
            y0=$(( (tile - 1) * height / tiles ))
            y1=$(( tile * height / tiles ))
            mkdir -p "{{Param.OutputDir}}/tiles"
            exec "$staa" render "{{Param.Scene}}" --res "${width}x${height}" \
                --frames "$frame" --crop "0,$y0,$width,$y1" \
                -o "{{Param.OutputDir}}/tiles/{{Param.Name}}.####.tile$tile-of-$tiles.exr"
      actions:
        onRun:
          command: bash
          args: ["{{Task.File.render}}"]
          cancelation:
            mode: NOTIFY_THEN_TERMINATE
            notifyPeriodInSeconds: 30

  - name: Merge
    dependencies:
      - dependsOn: Render
    parameterSpace:
      taskParameterDefinitions:
        - name: Frame
          type: INT
          range: "{{Param.Frames}}"
    script:
      embeddedFiles:
        - name: merge
          type: TEXT
          data: |
            set -euo pipefail
            staa="{{Param.Staa}}"
            tiles={{Param.Tiles}}
            f=$(printf %04d {{Task.Param.Frame}})
            parts=()
            for ((t = 1; t <= tiles; t++)); do
                parts+=("{{Param.OutputDir}}/tiles/{{Param.Name}}.$f.tile$t-of-$tiles.exr")
            done
            exec "$staa" merge "${parts[@]}" -o "{{Param.OutputDir}}/{{Param.Name}}.$f.exr"
      actions:
        onRun:
          command: bash
          args: ["{{Task.File.merge}}"]
