# The two set-up commands of the README:
#   make run    installs what is missing, builds, and opens the editor on the sample person
#   make test   installs what is missing, builds, and runs the whole test suite (ctest)
BUILD ?= build
JOBS ?= $(shell nproc)

.PHONY: deps configure build build-tests debug run test lint bench assets goldens clean

deps:
	@./scripts/install-deps.sh

# Ninja for a new build folder (it compiles a target's sources while the libraries they
# link are still building, where make waits for each library); a folder configured
# before keeps its generator.
GENERATOR = $(if $(wildcard $(BUILD)/CMakeCache.txt),,-G Ninja)
configure: deps
	@cmake -S . -B $(BUILD) $(GENERATOR) -DCMAKE_BUILD_TYPE=Release >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

# What the suite runs, and no more (the benchmarks are make bench's).
build-tests: configure
	@cmake --build $(BUILD) -j $(JOBS) --target facerig facerig_tests facerig_fuzz_replay

# A debug build (-O0 -g, assertions on) in build-debug/ for stepping through in gdb.
debug: deps
	@cmake -S . -B build-debug $(if $(wildcard build-debug/CMakeCache.txt),,-G Ninja) -DCMAKE_BUILD_TYPE=Debug >/dev/null
	@cmake --build build-debug -j $(JOBS)

run: build
	@./scripts/run-editor.sh $(BUILD)/bin/facerig

# The whole suite, then the readers, writers and model tests and the fuzz corpus again under
# AddressSanitizer and UndefinedBehaviorSanitizer (their own build folder, built at low
# priority while the suite runs).
SAN_BUILD ?= build-asan
# The house rules first (seconds, no build): a breach stops the run before the build.
test:
	@./scripts/check-house.sh
	@start=$$(date +%s); $(MAKE) --no-print-directory build-tests && \
	  echo "make test: set-up and build took $$(( $$(date +%s) - start )) s" >&2 && \
	  ./scripts/test-all.sh $(BUILD) $(SAN_BUILD); rc=$$?; \
	  echo "make test: $$(( $$(date +%s) - start )) s in all" >&2; exit $$rc

# clang-tidy with the checks in .clang-tidy over core/, app/ and ui/ (about 10 minutes on
# 2 cores); FILES="core/io/image.cpp ui/panels.cpp" lints just those.
lint:
	@./scripts/install-deps.sh --lint
	@./scripts/lint.sh $(FILES)

bench: build
	@./scripts/run-bench.sh $(BUILD)

# Rebuilds the shipped sample face and layout from the original ICT-FaceKit files.
ICT ?= ../shared/data/ict-face
assets: build
	@$(BUILD)/bin/facerig make-sample --ict $(ICT) --out assets

# Rewrites the golden PNGs of the screenshot tests (tests/golden/) on purpose.
goldens: build
	@FACERIG_UPDATE_GOLDENS=1 $(BUILD)/tests/facerig_tests --gtest_filter='Render.*'

clean:
	rm -rf $(BUILD)
