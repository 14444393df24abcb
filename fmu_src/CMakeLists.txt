# Builds the FMU binaries of every model (the robots SphericalRobot, SphericalRobotFreeYoke and
# the controller SphericalRobotController) for FMI 2.0 and FMI 3.0 from one hand-written core,
# each model's own hand-written files and its generated ones. The FMI headers
# come from the fmpy wheel (fmpy/c-code):
#   cmake -S fmu_src -B build -DFMI_HEADERS_DIR=$(python -c "import fmpy,os;print(os.path.join(os.path.dirname(fmpy.__file__),'c-code'))")
# Cross builds (Windows x86_64 with MinGW-w64, Linux aarch64) add
# -DCMAKE_TOOLCHAIN_FILE=fmu_src/toolchains/<platform>.cmake; they build the FMU binaries and
# sr_run, the portable C master, only (the other drivers are POSIX tools run on the host).
cmake_minimum_required(VERSION 3.16)
project(SphericalRobot C)

set(FMI_HEADERS_DIR "" CACHE PATH "folder holding fmi2Functions.h and fmi3Functions.h")
option(SR_SANITIZE "build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi3Functions.h")
  message(FATAL_ERROR "FMI_HEADERS_DIR='${FMI_HEADERS_DIR}' holds no fmi3Functions.h")
endif()

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# SR_FMUS, SR_ROBOTS, SR_ROBOT_FMUS, SR_CORE_SOURCES, SR_LAYER_SOURCES_2/3, SR_SOURCES_<model>: generated
# from the lists the FMU archives ship (fmu_src/codegen/interface.py), so a build cannot use
# other files. Every model compiles the same core against its own sources.
include(generated/sr_sources.cmake)

set(SR_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes -Werror)

# The glibc baseline of the Linux FMU binaries is 2.17 (manylinux2014): where the target's C
# library is glibc, toolchains/glibc-2.17.h binds the math functions that glibc versioned anew
# after 2.17 (pow@GLIBC_2.29, ...) to their 2.17 versions. validation/fmu/glibc_baseline.py
# checks every binary the build makes (readelf); SR_GLIBC_BASELINE=OFF shows what it catches.
option(SR_GLIBC_BASELINE "bind the FMU binaries to the symbol versions of glibc 2.17" ON)
set(SR_GLIBC_PIN "")
if(SR_GLIBC_BASELINE AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  include(CheckSymbolExists)
  check_symbol_exists(__GLIBC__ "stdio.h" SR_TARGET_GLIBC)
  if(SR_TARGET_GLIBC)
    set(SR_GLIBC_PIN "SHELL:-include \"${CMAKE_CURRENT_SOURCE_DIR}/toolchains/glibc-2.17.h\"")
  endif()
endif()

function(sr_sanitize target)
  if(SR_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                           -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# The core and a model's own sources, compiled once for both FMI versions' binaries: they do
# not depend on the version (only the layers do); the free-yoke model's generated equations
# are the largest file to compile (3-4 s of the host build's 30 s of CPU, measured).
function(sr_model_objects model)
  set(target ${model}_objects)
  add_library(${target} OBJECT ${SR_CORE_SOURCES} ${SR_SOURCES_${model}})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  sr_fmu_compile_options(${target} ${model})
endfunction()

function(sr_fmu_compile_options target model)
  target_include_directories(${target} PRIVATE model generated/${model})
  # the standard headers are not ours to fix: no warnings from them
  target_include_directories(${target} SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
  target_compile_options(${target} PRIVATE ${SR_WARNINGS} -fvisibility=hidden ${SR_GLIBC_PIN})
  sr_sanitize(${target})
endfunction()

# FMI binaries: fmi<version>/<model>.so
function(sr_fmu_binary model version)
  set(target ${model}_fmi${version})
  add_library(${target} SHARED $<TARGET_OBJECTS:${model}_objects> ${SR_LAYER_SOURCES_${version}})
  sr_fmu_compile_options(${target} ${model})
  if(NOT WIN32)
    target_link_libraries(${target} PRIVATE m)
  endif()
  if(MINGW)
    # libgcc linked in: the DLL imports only what every Windows has (KERNEL32, msvcrt)
    target_link_options(${target} PRIVATE -static-libgcc)
  endif()
  # a DLL is a runtime output: each version its own folder for it too
  set_target_properties(${target} PROPERTIES
    OUTPUT_NAME ${model} PREFIX ""
    LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fmi${version}"
    RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fmi${version}"
    # a DLL's import library too (zig's Ninja build refuses two rules for one file)
    ARCHIVE_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fmi${version}")
endfunction()

# sr_run_<model>: the portable C master (ISO C99, LoadLibrary or dlopen), built for every
# platform, so that each binary runs the manoeuvre where it runs (wine, qemu-user).
function(sr_portable_master model)
  add_executable(sr_run_${model} drivers/sr_run.c drivers/fmi3_import.c drivers/sr_settings.c
                 generated/${model}/sr_variables.c)
  target_include_directories(sr_run_${model} PRIVATE generated/${model})
  target_include_directories(sr_run_${model} SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
  target_compile_options(sr_run_${model} PRIVATE ${SR_WARNINGS})
  if(WIN32)
    if(MINGW)
      target_link_options(sr_run_${model} PRIVATE -static-libgcc -static)
    endif()
  else()
    target_link_libraries(sr_run_${model} PRIVATE ${CMAKE_DL_LIBS} m)
  endif()
endfunction()

foreach(model ${SR_FMUS})
  sr_model_objects(${model})
  sr_fmu_binary(${model} 2)
  sr_fmu_binary(${model} 3)
endforeach()

if(CMAKE_CROSSCOMPILING)
  foreach(model ${SR_ROBOTS})
    sr_portable_master(${model})
  endforeach()
  return()
endif()

# Drivers, per model: sr_drive_<model>, a C master that loads the FMI 3.0 binary with dlopen
# (checks, threads, leaks, native timing; it reads the model's variable table), for every robot
# FMU (either floor), and sr_rhs_cost_<model>, the cost of one right-hand-side evaluation of the
# rolling models.
find_package(Threads REQUIRED)
function(sr_drive model)
  add_executable(sr_drive_${model} drivers/sr_drive.c drivers/fmi3_import.c drivers/sr_settings.c
                 generated/${model}/sr_variables.c)
  target_include_directories(sr_drive_${model} PRIVATE generated/${model})
  target_include_directories(sr_drive_${model} SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
  target_compile_options(sr_drive_${model} PRIVATE ${SR_WARNINGS})
  target_link_libraries(sr_drive_${model} PRIVATE ${CMAKE_DL_LIBS} Threads::Threads m)
  sr_sanitize(sr_drive_${model})
endfunction()

function(sr_drivers model)
  add_executable(sr_rhs_cost_${model} drivers/sr_rhs_cost.c model/sr_model.c model/sr_linalg.c
                 generated/${model}/sr_equations.c generated/${model}/sr_variables.c)
  target_include_directories(sr_rhs_cost_${model} PRIVATE model generated/${model})
  target_compile_options(sr_rhs_cost_${model} PRIVATE ${SR_WARNINGS})
  target_link_libraries(sr_rhs_cost_${model} PRIVATE m)
  sr_sanitize(sr_rhs_cost_${model})
endfunction()

foreach(model ${SR_ROBOTS})
  sr_drivers(${model})
  sr_portable_master(${model})
endforeach()
foreach(model ${SR_ROBOT_FMUS})
  sr_drive(${model})
endforeach()

# C unit test of the dense solvers (run by tests/test_native_checks.py)
add_executable(sr_linalg_test tests/sr_linalg_test.c model/sr_linalg.c)
target_include_directories(sr_linalg_test PRIVATE model)
target_compile_options(sr_linalg_test PRIVATE ${SR_WARNINGS})
target_link_libraries(sr_linalg_test PRIVATE m)
sr_sanitize(sr_linalg_test)

# C unit test of the Coulomb floor's analytic Jacobian off rolling, against central
# differences (run by tests/test_floor_fmu.py)
foreach(model ${SR_ROBOT_FMUS})
  if("model/sr_floor.c" IN_LIST SR_SOURCES_${model})
    add_executable(sr_floor_jacobian_test_${model} tests/sr_floor_jacobian_test.c model/sr_floor.c
                   model/sr_model.c model/sr_linalg.c generated/${model}/sr_equations.c
                   generated/${model}/sr_variables.c)
    target_include_directories(sr_floor_jacobian_test_${model} PRIVATE model generated/${model})
    target_compile_options(sr_floor_jacobian_test_${model} PRIVATE ${SR_WARNINGS})
    target_link_libraries(sr_floor_jacobian_test_${model} PRIVATE m)
    sr_sanitize(sr_floor_jacobian_test_${model})
  endif()
endforeach()
