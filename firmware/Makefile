# Host build of the portable core and its tests: make -C firmware test
# (the sketch itself is built with the Arduino IDE or avr-g++, see README.md).
CXX ?= g++
CXXFLAGS ?= -std=c++11 -O2 -Wall -Wextra -Werror -pedantic -fno-exceptions -fno-rtti \
            -ffp-contract=off
PYTHON ?= $(abspath ../.venv/bin/python)

CORE_SRC := core/cobs.cpp core/crc16.cpp core/protocol.cpp core/board.cpp
CORE_HDR := $(wildcard core/*.h)
BUILD := build

.PHONY: test sanitize vectors avr clean host-board avr-sim

test: $(BUILD)/test_core
	$(BUILD)/test_core

TEST_HDR := test/pid_vectors.h test/protocol_vectors.h test/relay_vectors.h test/sweep_vectors.h \
            test/state_feedback_vectors.h

$(BUILD)/test_core: test/test_core.cpp $(CORE_SRC) $(CORE_HDR) $(TEST_HDR)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -Icore -Itest -o $@ test/test_core.cpp $(CORE_SRC)

# The same tests under AddressSanitizer and UndefinedBehaviorSanitizer:
# make -C firmware sanitize
SANITIZE := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g

sanitize: $(BUILD)/test_core_sanitized
	$(BUILD)/test_core_sanitized

$(BUILD)/test_core_sanitized: test/test_core.cpp $(CORE_SRC) $(CORE_HDR) $(TEST_HDR)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) $(SANITIZE) -Icore -Itest -o $@ test/test_core.cpp $(CORE_SRC)

# The core behind a pty/stdio with a simulated plant, for firmware-in-the-loop tests
# (labkit.rig.firmware.FirmwareRig): make -C firmware host-board
host-board: $(BUILD)/labkit_board_host

$(BUILD)/labkit_board_host: host/board_main.cpp $(CORE_SRC) $(CORE_HDR)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -Icore -o $@ host/board_main.cpp $(CORE_SRC) -lm

# The Uno sketch's ELF (make sketch-uno) in simavr behind a pty/stdio, with the motor on
# its PWM pins and the tachometer on A0 (labkit.rig.avrsim.AvrSimRig): make -C firmware avr-sim
# (Debian: apt-get install simavr libsimavr-dev).
CC ?= cc
SIMAVR_INC ?= /usr/include/simavr
avr-sim: $(BUILD)/labkit_avr_board

$(BUILD)/labkit_avr_board: sim/avr_board.c
	@test -f $(SIMAVR_INC)/sim_avr.h || { echo "simavr not installed ($(SIMAVR_INC)/sim_avr.h missing): apt-get install simavr libsimavr-dev"; exit 1; }
	@mkdir -p $(BUILD)
	$(CC) -std=gnu11 -O2 -Wall -Wextra -Werror -I$(SIMAVR_INC) -o $@ sim/avr_board.c -lsimavr -lm

# Regenerate the C++ headers from labkit (PID, relay, state feedback) and from vectors/protocol.json.
vectors:
	cd .. && $(PYTHON) firmware/test/make_pid_vectors.py
	cd .. && $(PYTHON) firmware/test/make_relay_vectors.py
	cd .. && $(PYTHON) firmware/test/make_state_feedback_vectors.py
	cd .. && $(PYTHON) firmware/test/make_sweep_vectors.py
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

# ---- The Arduino sketch for the Uno (ATmega328P) and the Mega (ATmega2560), with Debian's
# gcc-avr, avr-libc and arduino-core-avr (`.ci/run` installs them where apt allows).
ARDUINO  ?= /usr/share/arduino/hardware/arduino/avr
AVR_CC   ?= avr-gcc
SKETCH   := sketch/labkit_rig/labkit_rig.ino
# DECIMAL_DIG: Debian's Arduino core (1.8.x) expects a newer compiler's <float.h> than gcc-avr 5.4.
AVR_FLAGS = -Os -DF_CPU=16000000UL -DARDUINO=10813 -DDECIMAL_DIG=17 -DARDUINO_ARCH_AVR -ffunction-sections \
            -fdata-sections -I$(ARDUINO)/cores/arduino -Icore
ARDUINO_C   := $(wildcard $(ARDUINO)/cores/arduino/*.c)
ARDUINO_CXX := $(wildcard $(ARDUINO)/cores/arduino/*.cpp)

.PHONY: sketch sketch-uno sketch-mega
sketch: sketch-uno sketch-mega

sketch-uno:
	@$(MAKE) --no-print-directory _sketch BOARD=uno MCU=atmega328p VARIANT=standard
sketch-mega:
	@$(MAKE) --no-print-directory _sketch BOARD=mega MCU=atmega2560 VARIANT=mega

_sketch:
	@command -v $(AVR_CXX) >/dev/null || { echo "avr-g++ not found: see README.md"; exit 1; }
	@test -d $(ARDUINO)/cores/arduino || { echo "Arduino core not found at $(ARDUINO)"; exit 1; }
	@rm -rf $(BUILD)/$(BOARD) && mkdir -p $(BUILD)/$(BOARD)
	@for f in $(ARDUINO_C); do $(AVR_CC) -mmcu=$(MCU) $(AVR_FLAGS) -I$(ARDUINO)/variants/$(VARIANT) \
	  -c $$f -o $(BUILD)/$(BOARD)/$$(basename $$f).o || exit 1; done
	@for f in $(ARDUINO_CXX) $(CORE_SRC); do $(AVR_CXX) -mmcu=$(MCU) $(AVR_FLAGS) -std=gnu++11 \
	  -fno-exceptions -fno-threadsafe-statics -I$(ARDUINO)/variants/$(VARIANT) \
	  -c $$f -o $(BUILD)/$(BOARD)/$$(basename $$f).o || exit 1; done
	@$(AVR_CXX) -mmcu=$(MCU) $(AVR_FLAGS) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics \
	  -I$(ARDUINO)/variants/$(VARIANT) -x c++ -include Arduino.h -c $(SKETCH) \
	  -o $(BUILD)/$(BOARD)/sketch.o
	@$(AVR_CC) -mmcu=$(MCU) -Os -Wl,--gc-sections $(BUILD)/$(BOARD)/*.o -o $(BUILD)/$(BOARD)/labkit_rig.elf -lm
	@echo "labkit_rig for the $(BOARD) ($(MCU)):"; avr-size --format=avr --mcu=$(MCU) $(BUILD)/$(BOARD)/labkit_rig.elf | grep -E "Program|Data"
