# Footfall: `make demo` bakes the stairs sample headlessly, `make test` runs the suite on every
# supported Blender. Both set themselves up: a virtual environment per pinned bpy wheel.

PYTHON ?= python3
BLENDER_VERSIONS := 4.2.23 4.5.4 5.0.1
DEMO_VERSION := 5.0.1
VENV := .venv
OUT := out

venv_python = $(VENV)/bpy-$(1)/bin/python
SRC := $(shell git ls-files '*.py' blender_manifest.toml 2>/dev/null)

.PHONY: demo test build bench quality clean help
.DEFAULT_GOAL := help

help:
	@echo "make demo   - build the stairs sample, bake it headless, write $(OUT)/ (baked .blend, report, picture)"
	@echo "make test   - run the test suite on bpy $(BLENDER_VERSIONS)"
	@echo "make build  - validate and build dist/footfall-<version>.zip"
	@echo "make bench  - time Footfall against Blender's constraint bake (prints medians)"
	@echo "make quality - bake 60 seeded random scenes and the motion capture, print the measures per terrain"
	@echo "make clean  - remove $(VENV)/, dist/ and $(OUT)/"

# One environment per Blender version; the marker file records a complete install.
$(VENV)/bpy-%/.installed: requirements/test.txt
	$(PYTHON) -m venv $(VENV)/bpy-$*
	$(call venv_python,$*) -m pip install --quiet --disable-pip-version-check "bpy==$*" -r requirements/test.txt
	touch $@

$(VENV)/bpy-$(DEMO_VERSION)/.installed-demo: $(VENV)/bpy-$(DEMO_VERSION)/.installed requirements/demo.txt
	$(call venv_python,$(DEMO_VERSION)) -m pip install --quiet --disable-pip-version-check -r requirements/demo.txt
	touch $@

test: $(foreach v,$(BLENDER_VERSIONS),$(VENV)/bpy-$(v)/.installed)
	@set -e; for v in $(BLENDER_VERSIONS); do \
	  echo "=== Blender $$v ==="; \
	  $(VENV)/bpy-$$v/bin/python -m pytest tests -q -p no:cacheprovider; \
	done

demo: $(VENV)/bpy-$(DEMO_VERSION)/.installed-demo
	$(call venv_python,$(DEMO_VERSION)) tools/demo.py --output-dir $(OUT)

bench: $(VENV)/bpy-$(DEMO_VERSION)/.installed
	cd tools && ../$(call venv_python,$(DEMO_VERSION)) bench.py

quality: $(VENV)/bpy-$(DEMO_VERSION)/.installed
	cd tools && ../$(call venv_python,$(DEMO_VERSION)) quality.py

build: $(VENV)/bpy-$(DEMO_VERSION)/.installed
	$(call venv_python,$(DEMO_VERSION)) tools/extension.py build --output-dir dist

clean:
	rm -rf $(VENV) dist $(OUT)
