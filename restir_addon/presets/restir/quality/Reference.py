# RESTIR quality preset "Reference". The values live in one place:
# restir_addon/operators.py QUALITY_PRESETS (this file only applies them).
import bpy

bpy.ops.restir.apply_preset(preset='REFERENCE')
