# PainAnim developer commands.  `make demo` and `make test` are all a newcomer needs:
# each creates its virtual environment (pinned in requirements/) when missing.
#   BPY=4.5.15 make test    runs the same tests against the Blender 4.5 LTS module.

BPY    ?= 5.0.1
PYTHON ?= python3.11
VENV   := $(if $(filter 5.0.1,$(BPY)),.venv,.venv-$(BPY))
REQ    := requirements/bpy-$(BPY).txt
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-$(BPY)
VERSION := $(shell sed -n 's/^version *= *"\(.*\)"/\1/p' blender_manifest.toml)
# bpy 4.5 can hang at exit if a class stays registered: never let a run hang CI.
TIMEOUT := timeout -k 30 1500

.PHONY: venv test lint demo bench bench-blender package test-blender clean quality

venv: $(STAMP)

$(STAMP): $(REQ)
	@test -f $(REQ) || { echo "no pinned requirements for bpy $(BPY): add $(REQ)"; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r $(REQ)
	touch $@

test: $(STAMP) lint
	$(TIMEOUT) $(PY) -m pytest tests -q --ignore=tests/real_blender

# ruff (pinned in requirements/, configured in pyproject.toml) over the whole repository.
lint: $(STAMP)
	$(PY) -m ruff check .

demo: $(STAMP)
	$(TIMEOUT) $(PY) tools/demo.py --out out

bench: $(STAMP)
	$(TIMEOUT) $(PY) tools/bench.py

# Every shared walk x the shared reaction clips x (default, left hand, long pain): the
# animator's-eye figures (table) and stick-figure contact sheets in out/quality/.
quality: $(STAMP)
	$(TIMEOUT) $(PY) tools/quality.py --out out/quality

package: $(STAMP)
	mkdir -p dist
	$(PY) $$(find $(VENV)/ -name blender_ext.py -path '*bl_pkg/cli/*' | head -n 1) validate .
	$(PY) $$(find $(VENV)/ -name blender_ext.py -path '*bl_pkg/cli/*' | head -n 1) build --source-dir . --output-dir dist
	@test -f dist/painanim-$(VERSION).zip && echo "dist/painanim-$(VERSION).zip"

# Acceptance tests in real Blender 5.2 LTS (Debian sid root built once in .cache/).
test-blender: package
	PAINANIM_ZIP=dist/painanim-$(VERSION).zip bash tools/real_blender/run.sh

bench-blender: package
	PAINANIM_RB_STEPS=bench PAINANIM_ZIP=dist/painanim-$(VERSION).zip bash tools/real_blender/run.sh

clean:
	rm -rf dist out .pytest_cache
