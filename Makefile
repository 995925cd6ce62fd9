# Every target installs what it needs on a fresh Debian machine (Python 3.11, root).
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
APT_PKGS := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 libimage-exiftool-perl chromium
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: all setup apt demo test lint typecheck pytest fuzz bench clean

all: test

apt:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

setup: apt $(STAMP)

demo: setup
	$(VENV)/bin/orbitscan fly --out runs/demo

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: setup
	$(VENV)/bin/mypy

pytest: setup
	$(VENV)/bin/pytest

test: lint typecheck pytest

# The fuzz suite's long profile: hundreds of new hostile command lines per verb (tests/fuzz/;
# `make test` runs its quick seeded profile). ORBITSCAN_FUZZ_EXAMPLES=N sets the count.
fuzz: setup
	ORBITSCAN_FUZZ=long $(VENV)/bin/pytest -q tests/fuzz

bench: setup
	for f in benchmarks/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache
