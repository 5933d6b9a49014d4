# Host build of the portable core and its tests: make -C firmware test
# (the sketch itself is built with the Arduino IDE or avr-g++, see README.md).
CXX ?= g++
CXXFLAGS ?= -std=c++11 -O2 -Wall -Wextra -Werror -pedantic -fno-exceptions -fno-rtti \
            -ffp-contract=off
PYTHON ?= $(abspath ../.venv/bin/python)

CORE_SRC := core/cobs.cpp core/crc16.cpp core/protocol.cpp core/board.cpp
CORE_HDR := $(wildcard core/*.h)
BUILD := build

.PHONY: test vectors avr clean

test: $(BUILD)/test_core
	$(BUILD)/test_core

$(BUILD)/test_core: test/test_core.cpp $(CORE_SRC) $(CORE_HDR) test/pid_vectors.h test/protocol_vectors.h
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -Icore -Itest -o $@ test/test_core.cpp $(CORE_SRC)

# Regenerate the C++ headers from labkit (PID) and from vectors/protocol.json.
vectors:
	cd .. && $(PYTHON) firmware/test/make_pid_vectors.py
	$(PYTHON) test/make_protocol_header.py

# Compile-check the core for the ATmega328P if avr-g++ exists (no upload).
AVR_CXX ?= avr-g++
avr:
	@command -v $(AVR_CXX) >/dev/null || { echo "avr-g++ not found: see README.md"; exit 1; }
	@mkdir -p $(BUILD)/avr
	for f in $(CORE_SRC); do \
	  $(AVR_CXX) -std=gnu++11 -Os -mmcu=atmega328p -DF_CPU=16000000UL -Wall -Wextra -Werror \
	    -fno-exceptions -fno-rtti -ffp-contract=off -c $$f -o $(BUILD)/avr/$$(basename $$f .cpp).o || exit 1; \
	done
	avr-size $(BUILD)/avr/*.o

clean:
	rm -rf $(BUILD)
