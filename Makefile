# MotionNet: `make demo` and `make test` work on a fresh machine (they run `make setup` first).
# The development line is Blender 5.3 (bpy 5.3.1) on Python 3.13; tools/find_python.sh finds that
# Python (on PATH, or pyenv's). The other supported lines: `make test-blender BLENDER=5.0`.
PYTHON ?= $(shell tools/find_python.sh 3.13)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# a venv of another Python (an older .venv) is made anew
SAME_PYTHON = -c "import sys; sys.exit(sys.version_info[:2] != tuple(map(int, '$(1)'.split('.'))))"

.PHONY: setup demo test test-blender test-blender-all lint typecheck bench extension clean

setup: $(STAMP)
	$(PY) tools/dev_link.py

$(STAMP): pyproject.toml requirements.lock
	$(PY) $(call SAME_PYTHON,3.13) 2>/dev/null || (rm -rf $(VENV) && $(PYTHON) -m venv $(VENV))
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) tools/pinned_requirements.py requirements > $(VENV)/requirements.txt
	$(PY) -m pip install --quiet -r $(VENV)/requirements.txt -c requirements.lock
	$(PY) tools/pinned_requirements.py models > $(VENV)/models.txt
	$(PY) -m pip install --quiet --no-deps -r $(VENV)/models.txt
	touch $(STAMP)

demo: setup
	$(PY) -m motionnet demo --out demo_out

lint: setup
	$(PY) -m ruff check .

# mypy on the whole package, every function typed (pyproject's [tool.mypy])
typecheck: setup
	$(PY) -m mypy

test: setup lint typecheck
	$(PY) -m pytest -q

# The Blender tests under another supported line (pyproject's [tool.motionnet.blender]), in a venv
# of its own: its Python, its bpy, the other pins from its Python's lock; TESTS=tests runs the
# whole suite there (CI does so on 5.0: Python 3.11, numpy 1.26, OpenCV 4.11). `make
# test-blender-all` runs tests/blender under every line but the development one.
BLENDER ?= 5.0
TESTS ?= tests/blender
LINE_VENV := .venv-blender-$(BLENDER)
LINE_PY_VERSION = $(shell $(PYTHON) tools/pinned_requirements.py --blender $(BLENDER) python)
OTHER_LINES = $(wordlist 2, 99, $(shell $(PYTHON) tools/pinned_requirements.py lines))

$(LINE_VENV)/.installed: pyproject.toml requirements.lock requirements-py311.lock
	$(LINE_VENV)/bin/python $(call SAME_PYTHON,$(LINE_PY_VERSION)) 2>/dev/null || \
	  (rm -rf $(LINE_VENV) && $$(tools/find_python.sh $(LINE_PY_VERSION)) -m venv $(LINE_VENV))
	$(LINE_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LINE_VENV)/bin/python tools/pinned_requirements.py --blender $(BLENDER) requirements \
	  > $(LINE_VENV)/requirements.txt
	$(LINE_VENV)/bin/python tools/pinned_requirements.py --blender $(BLENDER) constraints \
	  > $(LINE_VENV)/constraints.txt
	$(LINE_VENV)/bin/python -m pip install --quiet -r $(LINE_VENV)/requirements.txt \
	  -c $(LINE_VENV)/constraints.txt
	$(LINE_VENV)/bin/python tools/pinned_requirements.py models > $(LINE_VENV)/models.txt
	$(LINE_VENV)/bin/python -m pip install --quiet --no-deps -r $(LINE_VENV)/models.txt
	$(LINE_VENV)/bin/python tools/dev_link.py
	touch $@

test-blender: $(LINE_VENV)/.installed
	$(LINE_VENV)/bin/python tools/dev_link.py
	$(LINE_VENV)/bin/python -m pytest -q -p no:cacheprovider $(TESTS)

test-blender-all:
	for line in $(OTHER_LINES); do $(MAKE) test-blender BLENDER=$$line || exit 1; done

bench: setup
	for b in bench/*.py; do echo "# $$b"; $(PY) $$b || exit 1; done

# One zip per Python of the supported lines (3.13: Blender 5.1-5.3; 3.11: 4.5-5.0) and platform
# (Linux x86-64, Windows x64, macOS arm64) in dist/, each with its wheels (downloaded into wheels/)
# and Blender versions; prints each zip's size.
extension: setup
	$(PY) tools/build_extension.py --wheels wheels --out dist

clean:
	rm -rf $(VENV) .venv-blender-* dist wheels demo_out
