"""RESTIR benchmarks (make bench): bench/run.py runs bench/measure.py per scene and writes the docs."""

# The quality presets every scene is measured with, and the F12 repeats per preset.
PRESETS = ("FAST", "MEDIUM", "HIGH")
REPEATS = 3
# Scene order of the run and the public files it reads (bench/scenes.py builds them).
ORDER = ["park", "fair", "showroom", "interior", "lanterns", "city", "cornell"]
PUBLIC_FILES = {"city": "city_night_procedural.blend", "cornell": "rtsl_cornell_emissive.blend"}
