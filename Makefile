# The two commands of the README: `make demo` and `make test`. Each installs what it needs.
# `make check` is the edit loop (no install); `make test-all` is `make test` with the studies' full
# cases. What each runs, the markers and the times: docs/tests.md.
PY ?= python3
SCENE ?= assets/scenes/courtyard/scene.toml
APT_PKGS = libegl1 libgl1 libgl1-mesa-dri libegl-mesa0 libosmesa6 libglfw3 xvfb libllvm19
# the renderer tests run again through OSMesa (docs/gl.md): shot, the shading twins, the deferred passes
OSMESA_TESTS = tests/test_viewer_shot.py tests/test_shading.py tests/test_deferred.py tests/test_occlusion.py \
	tests/test_viewer_render.py tests/test_sun_layer.py
# pytest's worker processes (pytest-xdist): one a core; JOBS=1 runs in one process. One BLAS thread a
# process: the workers are the parallelism, and OpenBLAS's spinning threads only contend with them.
JOBS ?= auto
PYTEST = OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -q
XDIST = -n $(JOBS) --dist worksteal

.PHONY: demo test test-all check install system-deps lint scenes

system-deps:
	@if ! dpkg -s $(APT_PKGS) >/dev/null 2>&1; then \
		echo "installing system packages: $(APT_PKGS)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(APT_PKGS) >/dev/null; \
	fi

install: system-deps
	$(PY) -m pip install -q -e ".[test]"

demo: install
	$(PY) -m dirlight demo $(SCENE)

test: install lint
	$(PY) assets/check_scenes.py
	$(PYTEST) $(XDIST) -m "not full"
	DIRLIGHT_GL=osmesa $(PYTEST) $(XDIST) -m "not full" $(OSMESA_TESTS)

test-all: install lint
	$(PY) assets/check_scenes.py
	$(PYTEST) $(XDIST)
	DIRLIGHT_GL=osmesa $(PYTEST) $(XDIST) $(OSMESA_TESTS)

check: lint
	$(PY) assets/check_scenes.py
	$(PYTEST) --fast

lint:
	$(PY) -m ruff check baker viewer dirlight lab tests assets
	lint-imports

scenes:
	$(PY) assets/make_scenes.py
