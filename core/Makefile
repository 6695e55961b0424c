# The cstsim C core on its own: the static library and the C test programs,
# with the flags of flags.mk (the one place they are set).
#
#   make -C core                 build/libcstsim.a
#   make -C core test            the C tests, optimised and under ASan/UBSan
#   make -C core test-fmu FMU_SOURCES=dir
#                                the FMU adapter's driver against the sources/
#                                of an exported FMU (unzipped into dir)
#   make -C core clean
#
# BUILD=dir puts everything elsewhere (the Python tests build into their own
# temporary folders).

include flags.mk

CC ?= cc
BUILD ?= build
SOURCES := $(wildcard src/*.c)
TESTS := tests/test_core.c tests/test_api.c tests/test_support.c
HEADERS := $(wildcard include/*.h include/*.def src/*.h)
OBJECTS := $(SOURCES:src/%.c=$(BUILD)/%.o)
CORE_FLAGS = $(CST_STD) $(CST_WARNINGS) -Iinclude -Isrc

.PHONY: all test test-fmu clean

all: $(BUILD)/libcstsim.a

$(BUILD):
	mkdir -p $@

$(BUILD)/%.o: src/%.c $(HEADERS) flags.mk | $(BUILD)
	$(CC) $(CORE_FLAGS) $(CST_OPTIMIZE) -c $< -o $@

$(BUILD)/libcstsim.a: $(OBJECTS)
	$(AR) rcs $@ $^

# the tests of the library as built
$(BUILD)/test_core: $(TESTS) tests/test_support.h $(BUILD)/libcstsim.a
	$(CC) $(CORE_FLAGS) $(CST_OPTIMIZE) $(TESTS) $(BUILD)/libcstsim.a $(CST_TEST_LIBS) -o $@

# the same tests, the core compiled with them under the sanitizers
$(BUILD)/test_core_sanitize: $(TESTS) tests/test_support.h $(SOURCES) $(HEADERS) flags.mk | $(BUILD)
	$(CC) $(CORE_FLAGS) $(CST_SANITIZE) $(TESTS) $(SOURCES) $(CST_TEST_LIBS) -o $@

test: $(BUILD)/test_core $(BUILD)/test_core_sanitize
	cd $(BUILD) && ./test_core > test_core.out && tail -n 1 test_core.out
	cd $(BUILD) && ./test_core_sanitize > test_core_sanitize.out && tail -n 1 test_core_sanitize.out

test-fmu: | $(BUILD)
	@test -n "$(FMU_SOURCES)" || { echo "set FMU_SOURCES to the sources/ of an exported FMU"; exit 2; }
	$(CC) $(CST_STD) $(CST_WARNINGS) $(CST_SANITIZE) -I$(FMU_SOURCES) -Ifmi/include \
	    tests/test_fmu_adapter.c $(wildcard $(FMU_SOURCES)/*.c) $(CST_TEST_LIBS) -o $(BUILD)/test_fmu_adapter
	cd $(BUILD) && ./test_fmu_adapter > test_fmu_adapter.out && tail -n 1 test_fmu_adapter.out

clean:
	rm -rf $(BUILD)
