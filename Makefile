# MotionNet: `make demo` and `make test` work on a fresh machine (they run `make setup` first).
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup demo test lint bench extension clean

setup: $(STAMP)

$(STAMP): pyproject.toml requirements.lock
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) tools/pinned_requirements.py > $(VENV)/requirements.txt
	$(PY) -m pip install --quiet -r $(VENV)/requirements.txt -c requirements.lock
	$(PY) tools/pinned_requirements.py models > $(VENV)/models.txt
	$(PY) -m pip install --quiet --no-deps -r $(VENV)/models.txt
	touch $(STAMP)

demo: setup
	$(PY) -m motionnet_addon demo --out demo_out

lint: setup
	$(PY) -m ruff check .

test: setup lint
	$(PY) -m pytest -q

bench: setup
	for b in bench/*.py; do echo "# $$b"; $(PY) $$b || exit 1; done

# One zip per platform (Linux x86-64, Windows x64, macOS arm64) in dist/, wheels bundled:
# downloads them into wheels/ and rewrites the manifest's platforms/wheels lists.
extension: setup
	$(PY) tools/build_extension.py --wheels wheels --out dist --update-manifest

clean:
	rm -rf $(VENV) dist wheels demo_out
