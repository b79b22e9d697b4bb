# The two commands of the README. Each one installs what is missing and builds first.
#   make demo   render the bundled many-light demo scene -> out/demo.exr, out/demo.png
#   make test   run the whole test suite (C++ unit tests + pytest)
.PHONY: demo test setup bench sanitize reference-noise

setup:
	bash tools/setup.sh

demo: setup
	.venv/bin/python tools/demo.py

test: setup
	bash tools/run_tests.sh

# make bench: ~45 min on 2 cores, writes docs/benchmarks.md, docs/bench/*.png and docs/settings.md's
# generated section. BENCH_ARGS e.g. "--quick" or "--scenes-dir DIR" (public .blend files).
bench: setup
	.venv/bin/python bench/run.py $(BENCH_ARGS)

# make reference-noise: ~10 min; Reference mode against Cycles at equal samples on the public .blend
# files of build/public_scenes -> docs/reference-noise.md (issue 10's goal).
reference-noise: setup
	.venv/bin/python bench/reference_noise.py $(REFERENCE_NOISE_ARGS)

# make sanitize: ASan + UBSan build of the core (build/asan), its C++ unit tests, then tests/native
# against the sanitized module; any sanitizer report fails (docs/testing.md, section 11).
# SANITIZE_ARGS replaces the pytest arguments, e.g. SANITIZE_ARGS='tests/restir -m "not slow"'.
# Needs what tools/setup.sh provides but does not rebuild the installed module.
sanitize:
	bash tools/run_sanitize.sh $(SANITIZE_ARGS)
