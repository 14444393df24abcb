# Any target of zig's clang (the ziglang package; no system cross compiler needed), used where
# the platform's cross GCC is not installed or CC=zig (validation/fmu/toolchain.py writes the
# compiler wrapper and passes -DSR_ZIG_SYSTEM=Linux|Windows -DSR_ZIG_PROCESSOR=aarch64|x86_64
# with -DCMAKE_C_COMPILER=<wrapper>, -DCMAKE_AR, -DCMAKE_RANLIB)
set(CMAKE_SYSTEM_NAME ${SR_ZIG_SYSTEM})
set(CMAKE_SYSTEM_PROCESSOR ${SR_ZIG_PROCESSOR})
# the compiler checks' projects get the same system
set(CMAKE_TRY_COMPILE_PLATFORM_VARIABLES SR_ZIG_SYSTEM SR_ZIG_PROCESSOR)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
