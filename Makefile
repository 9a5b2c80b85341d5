# The two commands a user needs: `make demo` and `make test`. Both install what is missing first.
PYTHON := .venv/bin/python
BUILD  := build
NETNS  := scripts/in_netns.sh

.PHONY: all install build demo view test grid bench evaluate fuzz clean

all: build

install:
	scripts/install.sh

build: install
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	cmake --build $(BUILD) -j$$(nproc)

# Localise a simulated flight over the demo area: a publisher process sends camera images over
# LCM to aerloc_node, which publishes poses back. Runs in a private network namespace that has a
# multicast route, so it works on any machine without changing its network settings.
demo: build
	$(NETNS) $(PYTHON) -m train.demo --out out/demo
	@echo "  watch a flight live in a browser: make view"

# The demo flight watched live (docs/live_view.md): open http://localhost:$(VIEW_PORT)/ in a browser.
# The flight flies at 2 images per second (100 s) in the private network namespace; its messages
# reach the view, which serves on this host's network, as lcm-logger's stream through a pipe. The
# view keeps showing the end of the flight until Ctrl-C.
VIEW_PORT ?= 8765
view: build
	$(NETNS) sh -c 'lcm-logger -q -f -c "AERLOC_(POSE|ODOMETRY|PARTICLES)" /dev/stdout & logger=$$!; \
	  $(PYTHON) -m train.demo --out out/demo --rate 2 --node-args "--particles-channel AERLOC_PARTICLES" >&2; \
	  kill $$logger' | $(PYTHON) -m train.live_view --area demo --truth out/demo/truth.csv --log-in - --port $(VIEW_PORT)

test: build
	$(NETNS) sh -c 'cd $(BUILD) && ctest --output-on-failure'
	$(NETNS) $(PYTHON) -m pytest -q tests

# Per-stage time of a localiser step at 20000 particles (bench/README.md).
bench: build
	$(BUILD)/aerloc_bench

# Recompute the demo area's descriptor grid after retraining (models/map.onnx changed).
grid: install
	$(PYTHON) -m train.grid --area demo --models models --out demo/grid.bin

# The paper's experiment on the evaluation areas (docs/evaluation.md): builds the three 26 km² areas
# and their grids once (out/eval/cache), flies 300 + 120 trajectories through aerloc_node offline on
# every core, and writes the table and figures to out/eval/paper and docs/results. Resumable.
evaluate: build
	$(PYTHON) -m train.evaluate flights --config python/train/configs/eval/paper.yaml --out out/eval/paper --publish docs/results

# Bounded libFuzzer runs (docs/reliability.md §3, §5): grid reader, image messages, LCM log walker,
# FUZZ_SECONDS each (ASan + UBSan). Installs clang 14 (Debian 12) or 19 (Debian 13) when missing.
FUZZ_SECONDS ?= 60
fuzz: install
	@command -v clang++-14 >/dev/null || command -v clang++-19 >/dev/null || { \
	  v=$$(apt-cache show clang-14 >/dev/null 2>&1 && echo 14 || echo 19); \
	  $$( [ "$$(id -u)" -eq 0 ] || echo sudo ) apt-get install -y clang-$$v libclang-rt-$$v-dev; }
	v=$$(command -v clang++-14 >/dev/null && echo 14 || echo 19); \
	  CC=clang-$$v CXX=clang++-$$v fuzz/run.sh $(FUZZ_SECONDS)

clean:
	rm -rf $(BUILD) out
