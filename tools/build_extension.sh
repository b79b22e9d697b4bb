#!/usr/bin/env bash
# Builds the installable Blender extension: dist/restir-<version>.zip holding the manifest, the
# add-on package and the native core as a linux-x64 CPython 3.11 wheel (Blender 4.2-5.0 run 3.11).
# The wheel links to the libembree4.so.4 that Blender itself loads (docs/embree.md), so it bundles
# no Embree or TBB. Validated with Blender's own extension tool (blender_ext.py, shipped with bpy).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh >/dev/null
PY=.venv/bin/python
STAGE=build/extension
rm -rf "$STAGE" && mkdir -p "$STAGE/wheels" dist
"$PY" -m pip wheel -q --no-build-isolation --no-deps ./native -w "$STAGE/wheels"
whl=$(cd "$STAGE/wheels" && ls restir_native-*.whl)
cp -r restir_addon/. "$STAGE/"
find "$STAGE" -name __pycache__ -prune -exec rm -rf {} +
# The manifest lists the bundled wheel; Blender installs it into its extension site-packages.
sed '/^wheels *=/d' blender_manifest.toml > "$STAGE/blender_manifest.toml"
printf '\nwheels = ["./wheels/%s"]\n' "$whl" >> "$STAGE/blender_manifest.toml"
BLENDER_EXT=$("$PY" -c "import importlib.util, os, bpy; d = os.path.dirname(importlib.util.find_spec(\"bpy\").origin); print(os.path.join(d, bpy.app.version_string[:3], \"scripts/addons_core/bl_pkg/cli/blender_ext.py\"))" 2>/dev/null | tail -1)
"$PY" "$BLENDER_EXT" validate "$STAGE"
"$PY" "$BLENDER_EXT" build --source-dir "$STAGE" --output-dir dist
ls -l dist/*.zip
