# ffdrive: the two commands a newcomer needs.
#   make demo   install what is missing, build the host tree, run the paper's experiment
#   make test   install what is missing, build every tree, run every test label but bench
SHELL := /bin/bash
JOBS ?= $(shell nproc)
PRESETS := host host-asan m4f m3

.PHONY: demo test deps build bench format $(addprefix build-,$(PRESETS))

deps:
	@scripts/install-deps.sh

# A static pattern rule: GNU make applies no implicit (pattern) rule to a phony target, so a
# plain `build-%:` rule would leave every phony build-<preset> with nothing to do.
$(addprefix build-,$(PRESETS)): build-%: deps
	@echo "build: tree build/$* (preset $*)"
	cmake --preset $* >/dev/null
	cmake --build --preset $* -j $(JOBS)

build: $(addprefix build-,$(PRESETS))

# The demo needs two programs of the host tree: it builds those (incrementally), then runs.
DEMO_TARGETS := ffdrive-sim ffdrive-ident
demo: deps
	@echo "demo: building $(DEMO_TARGETS) in build/host (preset host, Release)"
	cmake --preset host >/dev/null
	cmake --build --preset host -j $(JOBS) --target $(DEMO_TARGETS)
	scripts/demo.sh

# One CTest run over all four trees, so the summary line at the end counts every test.
test: deps
	@for p in $(PRESETS); do \
	  cmake --preset $$p >/dev/null && cmake --build --preset $$p -j $(JOBS) || exit 1; \
	done
	@printf '# Aggregates the build trees for one CTest run (written by make test).\nsubdirs(%s)\n' \
	  "$(PRESETS)" > build/CTestTestfile.cmake
	cd build && ctest -LE bench -j $(JOBS) --output-on-failure --timeout 1800

bench: deps build-host build-m4f build-m3
	scripts/bench.sh

format:
	scripts/check-format.sh . --fix
