# Linux aarch64 (FMI 3 aarch64-linux) with Debian's cross GCC
# (apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross):
#   cmake -S fmu_src -B build-aarch64 -DCMAKE_TOOLCHAIN_FILE=fmu_src/toolchains/aarch64-linux-gnu.cmake ...
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(SR_TRIPLE aarch64-linux-gnu)
find_program(CMAKE_C_COMPILER NAMES ${SR_TRIPLE}-gcc)
if(NOT CMAKE_C_COMPILER)
  message(FATAL_ERROR "no ${SR_TRIPLE} C compiler found (see validation/build.py for the Debian package)")
endif()
set(CMAKE_FIND_ROOT_PATH /usr/${SR_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
