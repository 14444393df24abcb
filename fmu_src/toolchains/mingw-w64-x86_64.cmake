# Windows x86_64 (FMI 2 win64, FMI 3 x86_64-windows) with Debian's MinGW-w64
# (apt-get install gcc-mingw-w64-x86-64):
#   cmake -S fmu_src -B build-win64 -DCMAKE_TOOLCHAIN_FILE=fmu_src/toolchains/mingw-w64-x86_64.cmake ...
set(CMAKE_SYSTEM_NAME Windows)
set(CMAKE_SYSTEM_PROCESSOR x86_64)
set(SR_TRIPLE x86_64-w64-mingw32)
# the win32-threads variant when installed: it needs no winpthread at all
find_program(CMAKE_C_COMPILER NAMES ${SR_TRIPLE}-gcc-win32 ${SR_TRIPLE}-gcc)
if(NOT CMAKE_C_COMPILER)
  message(FATAL_ERROR "no ${SR_TRIPLE} C compiler found (see validation/build.py for the Debian package)")
endif()
set(CMAKE_RC_COMPILER ${SR_TRIPLE}-windres)
set(CMAKE_FIND_ROOT_PATH /usr/${SR_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# libgcc linked in: the DLL needs only what every Windows has (KERNEL32, msvcrt)
set(CMAKE_SHARED_LINKER_FLAGS_INIT "-static-libgcc")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-static-libgcc -static")
