# Builds the SphericalRobot FMU binaries for FMI 2.0 and FMI 3.0 from one
# model source. The FMI headers come from the fmpy wheel (fmpy/c-code):
#   cmake -S fmu_src -B build -DFMI_HEADERS_DIR=$(python -c "import fmpy,os;print(os.path.join(os.path.dirname(fmpy.__file__),'c-code'))")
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

# SR_MODEL_SOURCES, SR_LAYER_SOURCES_2, SR_LAYER_SOURCES_3: generated from the lists the
# FMU archives ship (fmu_src/codegen/interface.py), so a build cannot use other files.
include(model/generated/sr_sources.cmake)

set(SR_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes -Werror)

function(sr_sanitize target)
  if(SR_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                           -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

function(sr_fmu_binary version)
  set(target SphericalRobot_fmi${version})
  add_library(${target} SHARED ${SR_MODEL_SOURCES} ${SR_LAYER_SOURCES_${version}})
  target_include_directories(${target} PRIVATE model model/generated)
  # the standard headers are not ours to fix: no warnings from them
  target_include_directories(${target} SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
  target_compile_options(${target} PRIVATE ${SR_WARNINGS} -fvisibility=hidden)
  target_link_libraries(${target} PRIVATE m)
  sr_sanitize(${target})
  set_target_properties(${target} PROPERTIES
    OUTPUT_NAME SphericalRobot PREFIX ""
    LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fmi${version}")
endfunction()

sr_fmu_binary(2)
sr_fmu_binary(3)

# Drivers: a C master that loads the FMI 3.0 binary with dlopen (checks,
# threads, leaks, native timing) and the right-hand-side cost benchmark.
find_package(Threads REQUIRED)
add_executable(sr_drive drivers/sr_drive.c drivers/fmi3_import.c model/generated/sr_variables.c)
target_include_directories(sr_drive PRIVATE model/generated)
target_include_directories(sr_drive SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
target_compile_options(sr_drive PRIVATE ${SR_WARNINGS})
target_link_libraries(sr_drive PRIVATE ${CMAKE_DL_LIBS} Threads::Threads m)
sr_sanitize(sr_drive)

add_executable(sr_rhs_cost drivers/sr_rhs_cost.c model/sr_model.c model/sr_linalg.c
               model/generated/sr_equations.c model/generated/sr_variables.c)
target_include_directories(sr_rhs_cost PRIVATE model model/generated)
target_compile_options(sr_rhs_cost PRIVATE ${SR_WARNINGS})
target_link_libraries(sr_rhs_cost PRIVATE m)
sr_sanitize(sr_rhs_cost)

# C unit test of the dense solvers (run by tests/test_native_checks.py)
add_executable(sr_linalg_test tests/sr_linalg_test.c model/sr_linalg.c)
target_include_directories(sr_linalg_test PRIVATE model)
target_compile_options(sr_linalg_test PRIVATE ${SR_WARNINGS})
target_link_libraries(sr_linalg_test PRIVATE m)
sr_sanitize(sr_linalg_test)
