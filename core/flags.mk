# Compiler flags of the cstsim C core: the one place they are set.
#
# Plain "NAME = value" lines (and comments), so that both make and Python read
# them: core/Makefile includes this file, and cstsim._cflags reads it for the
# cffi build (setup.py, src/cstsim/_build_core.py), the C tests
# (tests/cbuild.py) and the FMU export.

# the language, and every warning an error, for every build of the core's own
# sources (library, cffi module, C tests, FMU)
CST_STD = -std=c11
CST_WARNINGS = -Wall -Wextra -Wpedantic -Werror
CST_OPTIMIZE = -O2
CST_LIBS = -lm

# cffi's generated wrapper includes Python.h and casts between function and
# object pointers, which ISO C does not allow: it is compiled apart, with these
CST_WRAPPER_WARNINGS = -Wall -Wextra

# a shared library (the FMU), and the core's symbols hidden inside a shared
# library (cstsim._core, the FMU): only what is marked for export leaves it
# (the module's init function, the FMU's fmi2 functions), and the core's own
# calls from file to file are direct, without the detour of symbol
# interposition (12 % fewer instructions per run of cst-start through the
# Python module)
CST_SHARED = -shared -fPIC
CST_VISIBILITY = -fvisibility=hidden

# the C test programs: AddressSanitizer with UBSan, ThreadSanitizer
CST_SANITIZE = -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -pthread
CST_THREAD_SANITIZE = -O1 -g -fsanitize=thread -pthread
CST_TEST_LIBS = -lm -pthread
