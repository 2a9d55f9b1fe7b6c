# Footfall: `make demo` bakes the stairs sample headlessly, `make test` runs the suite on every
# tested Blender. Both set themselves up: a virtual environment per bpy wheel, each made with the
# Python that wheel is built for.

# The Blender lines tested, each at its newest patch: 4.2 LTS, 4.5 LTS and 5.0, whose bpy wheels
# are built for Python 3.11, and 5.2 LTS and 5.3, built for Python 3.13. (5.1, 4.3 and 4.4 are
# superseded within their series. Python 3.12 has no bpy wheel at all.)
PYTHONS := 3.11 3.13
blender_3.11 := 4.2.23 4.5.18 5.0.1
blender_3.13 := 5.2.4 5.3.1
BLENDER_VERSIONS := $(foreach p,$(PYTHONS),$(blender_$(p)))
WHEEL_PYTHONS := Blender's bpy wheels need Python 3.11 (Blender 4.2 to 5.0) or 3.13 (5.1 and later)

# The interpreters. PYTHON311= and PYTHON313= name them; otherwise each is found on PATH or in
# pyenv's versions folder (tools/python.sh). PYTHON= picks the one `make demo`, `bench`,
# `quality` and `build` use, and so their Blender (default: the newest that can run here); it
# also stands for PYTHON311= or PYTHON313=, by its version, where that is not given.
PYTHON ?=
PYTHON311 ?=
PYTHON313 ?=
VENV := .venv
OUT := out

venv_python = $(VENV)/bpy-$(1)/bin/python
python_of = $(firstword $(foreach p,$(PYTHONS),$(if $(filter $(1),$(blender_$(p))),$(p))))

.PHONY: demo test build bench quality clean help
.DEFAULT_GOAL := help

help:
	@echo "make demo   - build the stairs sample, bake it headless, write $(OUT)/ (baked .blend, report, picture)"
	@echo "make test   - run the test suite on bpy $(BLENDER_VERSIONS)"
	@echo "make build  - validate and build dist/footfall-<version>.zip"
	@echo "make bench  - time Footfall against Blender's constraint bake (ratios of interleaved pairs, memory)"
	@echo "make quality - bake 60 seeded random scenes, the motion capture and the fixed scenes of the README's Quality section, print the measures"
	@echo "make clean  - remove $(VENV)/, dist/ and $(OUT)/"
	@echo "Python 3.11 runs Blender $(blender_3.11), Python 3.13 runs $(blender_3.13); both are found on PATH"
	@echo "or in pyenv's versions, or named: PYTHON311=..., PYTHON313=...; PYTHON=... picks demo, bench, quality and build's"

# --- Interpreters: found and checked before anything is created ------------------------------
# (Only for goals that make environments: `make help` and `make clean` need no Python.)

# $(call stop_unless_python,CMD,NAME,NEED,EXAMPLE,X.Y...): one line and stop, unless CMD (given
# as NAME=CMD) is one of the Pythons X.Y and can create a virtual environment.
stop_unless_python = $(eval why := $(shell sh tools/python.sh check '$(1)' '$(2)' "$(3)" "$(4)" $(5)))$(if $(why),$(error $(why)))

# $(call resolve,X.Y): python_X.Y, the interpreter of Python X.Y, or nothing where none is found.
define resolve
ifneq ($$(PYTHON$(subst .,,$(1))),)
  $$(call stop_unless_python,$$(PYTHON$(subst .,,$(1))),PYTHON$(subst .,,$(1)),Blender $$(blender_$(1)) need Python $(1),make test PYTHON$(subst .,,$(1))=python$(1),$(1))
  python_$(1) := $$(PYTHON$(subst .,,$(1)))
else ifeq ($$(python_given),$(1))
  python_$(1) := $$(PYTHON)
else
  python_$(1) := $$(shell sh tools/python.sh find $(1))
endif
endef

# $(call test_or_skip,X.Y): on a user's machine, the lines of a Python not found are skipped with
# one line; CI (CI=true) tests every line.
define test_or_skip
ifeq ($$(python_$(1)),)
  ifeq ($$(CI),true)
    $$(error No Python $(1) found on PATH or in pyenv's versions: CI tests every line, and Blender $$(blender_$(1)) need Python $(1); install it, or pass PYTHON$(subst .,,$(1))=/path/to/python$(1))
  endif
  $$(info footfall: no Python $(1) on PATH or in pyenv's versions: skipping Blender $$(blender_$(1)) (install Python $(1), or pass PYTHON$(subst .,,$(1))=/path/to/python$(1)))
endif
endef

no_python = No Python 3.11 or 3.13 found on PATH or in pyenv's versions: $(WHEEL_PYTHONS); install one, or pass one, e.g. make $(firstword $(MAKECMDGOALS)) PYTHON=/path/to/python3.11

ifneq ($(filter-out help clean,$(or $(MAKECMDGOALS),$(.DEFAULT_GOAL))),)
  ifneq ($(PYTHON),)
    $(call stop_unless_python,$(PYTHON),PYTHON,$(WHEEL_PYTHONS),make demo PYTHON=python3.11,$(PYTHONS))
    python_given := $(shell sh tools/python.sh version '$(PYTHON)')
  endif
  $(foreach p,$(PYTHONS),$(eval $(call resolve,$(p))))

  # demo, bench, quality and build: the newest Blender the interpreters allow.
  demo_python := $(or $(python_given),$(lastword $(foreach p,$(PYTHONS),$(if $(python_$(p)),$(p)))))
  DEMO_VERSION := $(lastword $(blender_$(demo_python)))
  ifneq ($(filter demo bench quality build,$(MAKECMDGOALS)),)
    ifeq ($(DEMO_VERSION),)
      $(error $(no_python))
    endif
    $(info footfall: Blender $(DEMO_VERSION) (its bpy wheel) on Python $(demo_python), $(python_$(demo_python)))
  endif

  ifneq ($(filter test,$(MAKECMDGOALS)),)
    $(foreach p,$(PYTHONS),$(eval $(call test_or_skip,$(p))))
    TEST_VERSIONS := $(foreach p,$(PYTHONS),$(if $(python_$(p)),$(blender_$(p))))
    ifeq ($(TEST_VERSIONS),)
      $(error $(no_python))
    endif
  endif
endif

# --- Environments ------------------------------------------------------------------------------

# One environment per Blender version, made by its Python; the marker file records a complete
# install. pip shows its progress: a bpy wheel is 350 to 430 MB to download.
.SECONDEXPANSION:
$(VENV)/bpy-%/.installed: requirements/test.txt requirements/python$$(call python_of,$$*).txt
	@echo "footfall: setting up $(VENV)/bpy-$*/ with Python $(call python_of,$*) ($(python_$(call python_of,$*))):" \
	  "bpy $* (about 400 MB to download and 1.1 GB installed, unless it is there already), numpy and the test tools"
	[ -x $(call venv_python,$*) ] || $(python_$(call python_of,$*)) -m venv $(VENV)/bpy-$*
	$(call venv_python,$*) -m pip install --progress-bar on --disable-pip-version-check \
	  "bpy==$*" -r requirements/python$(call python_of,$*).txt -r requirements/test.txt
	touch $@

$(VENV)/bpy-%/.installed-demo: $(VENV)/bpy-%/.installed requirements/demo.txt
	@echo "footfall: adding matplotlib to $(VENV)/bpy-$*/ for the demo's picture, a download of about 10 MB"
	$(call venv_python,$*) -m pip install --progress-bar on --disable-pip-version-check -r requirements/demo.txt
	touch $@

# --- Goals -------------------------------------------------------------------------------------

test: $(foreach v,$(TEST_VERSIONS),$(VENV)/bpy-$(v)/.installed)
	@failed=; for v in $(TEST_VERSIONS); do \
	  echo "=== Blender $$v ==="; \
	  $(VENV)/bpy-$$v/bin/python -m pytest tests -q -p no:cacheprovider || failed="$$failed $$v"; \
	done; \
	if [ -n "$$failed" ]; then echo "footfall: the suite failed on Blender$$failed"; exit 1; fi

demo: $(VENV)/bpy-$(DEMO_VERSION)/.installed-demo
	$(call venv_python,$(DEMO_VERSION)) tools/demo.py --output-dir $(OUT)

bench: $(VENV)/bpy-$(DEMO_VERSION)/.installed
	cd tools && $(abspath $(call venv_python,$(DEMO_VERSION))) bench.py

quality: $(VENV)/bpy-$(DEMO_VERSION)/.installed
	cd tools && $(abspath $(call venv_python,$(DEMO_VERSION))) quality.py

build: $(VENV)/bpy-$(DEMO_VERSION)/.installed
	$(call venv_python,$(DEMO_VERSION)) tools/extension.py build --output-dir dist

clean:
	rm -rf $(VENV) dist $(OUT)
