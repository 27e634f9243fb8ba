# The two commands of the README: `make demo` and `make test`. Each installs what it needs.
PY ?= python3
SCENE ?= assets/scenes/courtyard/scene.toml
APT_PKGS = libegl1 libgl1 libgl1-mesa-dri libegl-mesa0 libglfw3 xvfb libllvm19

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

test: install
	$(PY) -m pytest -q

lint:
	$(PY) -m ruff check baker viewer dirlight tests assets

scenes:
	$(PY) assets/make_scenes.py
