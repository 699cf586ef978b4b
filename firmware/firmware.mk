# Firmware, simavr harness, native tests and fuzzing (included by the top-level Makefile).
# The firmware is built from the same sources as platformio.ini, with Debian's avr-gcc and
# Arduino core (arduino-core-avr). Outputs go under build/.

.PHONY: firmware sim native-test fuzz

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
FW_OUT := build/firmware
SIM_OUT := build/sim
NATIVE_OUT := build/native
FUZZ_OUT := build/fuzz

DALINK_DIR := firmware/lib/dalink
DALINK_SRC := $(wildcard $(DALINK_DIR)/*.c)
DALINK_HDR := $(wildcard $(DALINK_DIR)/*.h)
FW_SRC := $(wildcard firmware/src/*.cpp)
FW_HDR := $(wildcard firmware/src/*.h)
LEGACY_SRC := $(wildcard firmware/legacy/*.cpp)
SIM_SRC := $(wildcard firmware/sim/*.c)
NATIVE_SRC := $(wildcard tests/native/*.c)
C_SOURCES := $(DALINK_SRC) $(DALINK_HDR) $(FW_SRC) $(FW_HDR) $(LEGACY_SRC) $(SIM_SRC) \
             $(NATIVE_SRC)

# Flags as in platformio.ini; why each is there: docs/sources.md, "Toolchain".
AVR_FLAGS := -mmcu=atmega2560 -DF_CPU=16000000L -DARDUINO=10807 -DARDUINO_AVR_MEGA2560 \
             -DARDUINO_ARCH_AVR -DSERIAL_TX_BUFFER_SIZE=128 -DSERIAL_RX_BUFFER_SIZE=128 -DDECIMAL_DIG=17 \
             -Os -ffunction-sections -fdata-sections -flto
AVR_INC := -I$(ARDUINO_AVR)/cores/arduino -I$(ARDUINO_AVR)/variants/mega
AVR_CFLAGS := $(AVR_FLAGS) -std=gnu11
AVR_CXXFLAGS := $(AVR_FLAGS) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics
AVR_LDFLAGS := $(AVR_FLAGS) -Wl,--gc-sections
OWN_WARN := -Wall -Wextra -Werror

# Build id: the first 8 hex digits of the commit, rewritten only when it changes.
FW_BUILD_ID := $(shell git rev-parse HEAD 2>/dev/null | cut -c1-8)
FW_BUILD_ID := $(if $(FW_BUILD_ID),$(FW_BUILD_ID),0)
$(shell mkdir -p $(FW_OUT) && echo $(FW_BUILD_ID) | cmp -s - $(FW_OUT)/build_id || \
        echo $(FW_BUILD_ID) > $(FW_OUT)/build_id)

# --- the Arduino core, as an archive so only the parts a sketch uses get linked ---
CORE_DIR := $(ARDUINO_AVR)/cores/arduino
CORE_SRC := $(wildcard $(CORE_DIR)/*.c $(CORE_DIR)/*.cpp $(CORE_DIR)/*.S)
CORE_OBJ := $(patsubst $(CORE_DIR)/%,$(FW_OUT)/core/%.o,$(CORE_SRC))

$(FW_OUT)/core/%.c.o: $(CORE_DIR)/%.c
	@mkdir -p $(@D)
	avr-gcc $(AVR_CFLAGS) $(AVR_INC) -c $< -o $@
$(FW_OUT)/core/%.cpp.o: $(CORE_DIR)/%.cpp
	@mkdir -p $(@D)
	avr-g++ $(AVR_CXXFLAGS) $(AVR_INC) -c $< -o $@
$(FW_OUT)/core/%.S.o: $(CORE_DIR)/%.S
	@mkdir -p $(@D)
	avr-gcc $(AVR_FLAGS) -x assembler-with-cpp $(AVR_INC) -c $< -o $@
$(FW_OUT)/core.a: $(CORE_OBJ)
	avr-gcc-ar rcs $@ $^

# --- our sources ---
FW_INC := -I$(DALINK_DIR) -Ifirmware/src
$(FW_OUT)/dalink/%.o: $(DALINK_DIR)/%.c $(DALINK_HDR)
	@mkdir -p $(@D)
	avr-gcc $(AVR_CFLAGS) $(OWN_WARN) $(FW_INC) -c $< -o $@
$(FW_OUT)/src/%.o: firmware/src/%.cpp $(FW_HDR) $(DALINK_HDR) $(FW_OUT)/build_id
	@mkdir -p $(@D)
	avr-g++ $(AVR_CXXFLAGS) $(OWN_WARN) $(AVR_INC) $(FW_INC) \
	    -DDA_BUILD_ID=0x$(FW_BUILD_ID)ul -c $< -o $@
# The same main.cpp at the other exact baud rates, for the benchmark's baud sweep.
$(FW_OUT)/src/main-%.o: firmware/src/main.cpp $(FW_HDR) $(DALINK_HDR) $(FW_OUT)/build_id
	@mkdir -p $(@D)
	avr-g++ $(AVR_CXXFLAGS) $(OWN_WARN) $(AVR_INC) $(FW_INC) \
	    -DDA_BUILD_ID=0x$(FW_BUILD_ID)ul -DBOARD_BAUD=$*ul -c $< -o $@
$(FW_OUT)/legacy/%.o: firmware/legacy/%.cpp
	@mkdir -p $(@D)
	avr-g++ $(AVR_CXXFLAGS) $(OWN_WARN) $(AVR_INC) -c $< -o $@

DALINK_AVR_OBJ := $(patsubst $(DALINK_DIR)/%.c,$(FW_OUT)/dalink/%.o,$(DALINK_SRC))
BOARD_OBJ := $(patsubst firmware/src/%.cpp,$(FW_OUT)/src/%.o,$(filter-out %/main.cpp,$(FW_SRC)))

$(FW_OUT)/dummyarm.elf: $(FW_OUT)/src/main.o $(BOARD_OBJ) $(DALINK_AVR_OBJ) $(FW_OUT)/core.a
	avr-gcc $(AVR_LDFLAGS) $^ -o $@
$(FW_OUT)/dummyarm-%.elf: $(FW_OUT)/src/main-%.o $(BOARD_OBJ) $(DALINK_AVR_OBJ) $(FW_OUT)/core.a
	avr-gcc $(AVR_LDFLAGS) $^ -o $@
$(FW_OUT)/legacy.elf: $(patsubst firmware/legacy/%.cpp,$(FW_OUT)/legacy/%.o,$(LEGACY_SRC)) \
                      $(FW_OUT)/core.a
	avr-gcc $(AVR_LDFLAGS) $^ -o $@
$(FW_OUT)/%.hex: $(FW_OUT)/%.elf
	avr-objcopy -O ihex -R .eeprom $< $@

# Flash is .text + .data (initial values live in flash), RAM is .data + .bss + .noinit.
FW_FLASH_BUDGET := 16384
FW_RAM_BUDGET := 2048
.PRECIOUS: $(FW_OUT)/src/main-%.o
firmware: $(FW_OUT)/dummyarm.elf $(FW_OUT)/dummyarm.hex $(FW_OUT)/dummyarm-250000.elf \
          $(FW_OUT)/dummyarm-1000000.elf $(FW_OUT)/legacy.elf
	@avr-size -A $(FW_OUT)/dummyarm.elf | awk -v fb=$(FW_FLASH_BUDGET) -v rb=$(FW_RAM_BUDGET) \
	  '$$1==".text"||$$1==".data"{f+=$$2} $$1==".data"||$$1==".bss"||$$1==".noinit"{r+=$$2} \
	  END{printf "firmware: flash %d of %d bytes, RAM %d of %d bytes (build id $(FW_BUILD_ID))\n", \
	  f, fb, r, rb; if (f >= fb || r >= rb) {print "firmware: over budget"; exit 1}}'

# --- the simavr harness ---
# Host programs build with clang, which tools/deps.sh installs for the fuzzer anyway.
HOST_CC ?= clang
SIM_CFLAGS := -std=gnu11 -O2 $(OWN_WARN) -Ifirmware/src \
              $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
$(SIM_OUT)/dummyarm-sim: $(SIM_SRC) firmware/src/board_config.h
	@mkdir -p $(@D)
	$(HOST_CC) $(SIM_CFLAGS) $(SIM_SRC) -o $@ -lsimavr -lelf
sim: $(SIM_OUT)/dummyarm-sim

# --- native tests and fuzzing of the protocol library ---
$(NATIVE_OUT)/test_dalink: tests/native/test_dalink.c $(DALINK_SRC) $(DALINK_HDR)
	@mkdir -p $(@D)
	$(HOST_CC) -std=c99 -O1 -g $(OWN_WARN) -fsanitize=address,undefined -fno-sanitize-recover=all \
	    -I$(DALINK_DIR) tests/native/test_dalink.c $(DALINK_SRC) -o $@ -lm
native-test: $(NATIVE_OUT)/test_dalink
	$(NATIVE_OUT)/test_dalink tests/vectors/protocol.txt

FUZZ_SECONDS ?= 8
FUZZ_FLAGS := -std=c99 -O1 -g $(OWN_WARN) -fsanitize=fuzzer,address,undefined \
              -fno-sanitize-recover=all -I$(DALINK_DIR)
$(FUZZ_OUT)/fuzz_%: tests/native/fuzz_%.c $(DALINK_SRC) $(DALINK_HDR)
	@mkdir -p $(@D)
	clang $(FUZZ_FLAGS) $< $(DALINK_SRC) -o $@
# Seeds: every frame of the vector file, one file each.
$(FUZZ_OUT)/seeds: tests/vectors/protocol.txt
	@rm -rf $@ && mkdir -p $@
	python3 -c 'import sys,pathlib; [pathlib.Path(sys.argv[2],f"v{i}").write_bytes(bytes.fromhex(l.split()[1])) for i,l in enumerate(open(sys.argv[1])) if l.strip() and not l.startswith("#")]' $< $@
fuzz: $(FUZZ_OUT)/fuzz_decoder $(FUZZ_OUT)/fuzz_command $(FUZZ_OUT)/seeds
	@for f in decoder command; do \
	  mkdir -p $(FUZZ_OUT)/corpus_$$f; \
	  echo "fuzz: $$f for $(FUZZ_SECONDS) s"; \
	  $(FUZZ_OUT)/fuzz_$$f -max_total_time=$(FUZZ_SECONDS) -print_final_stats=0 \
	    -artifact_prefix=$(FUZZ_OUT)/crash_$$f- $(FUZZ_OUT)/corpus_$$f $(FUZZ_OUT)/seeds \
	    2>$(FUZZ_OUT)/fuzz_$$f.log || { tail -40 $(FUZZ_OUT)/fuzz_$$f.log; exit 1; }; \
	  tail -1 $(FUZZ_OUT)/fuzz_$$f.log; \
	done
