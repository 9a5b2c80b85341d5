# The two commands a user needs: `make demo` and `make test`. Both install what is missing first.
PYTHON := .venv/bin/python
BUILD  := build
NETNS  := scripts/in_netns.sh

.PHONY: all install build demo test grid bench clean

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

test: build
	$(NETNS) sh -c 'cd $(BUILD) && ctest --output-on-failure'
	$(NETNS) $(PYTHON) -m pytest -q tests

# Per-stage time of a localiser step at 20000 particles (bench/README.md).
bench: build
	$(BUILD)/aerloc_bench

# Recompute the demo area's descriptor grid after retraining (models/map.onnx changed).
grid: install
	$(PYTHON) -m train.grid --area demo --models models --out demo/grid.bin

clean:
	rm -rf $(BUILD) out
