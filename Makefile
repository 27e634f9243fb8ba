# The two commands of the README: `make demo` and `make test`. Each installs what it needs.
PY ?= python3
SCENE ?= assets/scenes/courtyard/scene.toml
APT_PKGS = libegl1 libgl1 libgl1-mesa-dri libegl-mesa0 libosmesa6 libglfw3 xvfb libllvm19
# the renderer tests run again through OSMesa (docs/gl.md): shot, the shading twins, the deferred passes
OSMESA_TESTS = tests/test_viewer_shot.py tests/test_shading.py tests/test_deferred.py tests/test_occlusion.py \
	tests/test_viewer_render.py tests/test_sun_layer.py

.PHONY: demo test install system-deps lint scenes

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
	$(PY) -m pytest -q
	DIRLIGHT_GL=osmesa $(PY) -m pytest -q $(OSMESA_TESTS)

lint:
	$(PY) -m ruff check baker viewer dirlight tests assets

scenes:
	$(PY) assets/make_scenes.py
