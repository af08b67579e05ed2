# The two set-up commands of the README:
#   make demo   installs what is missing, builds (release), runs the main job on the built-in scene
#   make test   installs what is missing, builds (release), checks formatting, runs every test
PRESET ?= release
JOBS ?= $(shell nproc)
OUT ?= out/demo
BUILD := build/$(PRESET)

.PHONY: demo test deps build format format-check test-asan test-tsan bench clean

deps:
	@bash scripts/install-deps.sh

# SEMFUSE_WERROR=ON (set by .ci/run) is passed only when given, so that a later build without it
# keeps the cached value instead of reconfiguring and rebuilding everything.
build: deps
	cmake --preset $(PRESET) $(if $(SEMFUSE_WERROR),-DSEMFUSE_WERROR=$(SEMFUSE_WERROR))
	cmake --build --preset $(PRESET) -j $(JOBS)

demo: build
	$(BUILD)/semfuse demo --out $(OUT) --overwrite

test: build format-check
	ctest --preset $(PRESET) -j $(JOBS)

format:
	@git ls-files '*.cpp' '*.hpp' | xargs clang-format -i

format-check:
	@bash scripts/check-format.sh

test-asan:
	$(MAKE) test PRESET=asan-ubsan

test-tsan:
	$(MAKE) test PRESET=tsan

bench: build
	$(BUILD)/semfuse bench --out out/bench

clean:
	rm -rf build
