# RESTIR native core.
#   restir_core      static library (-O3): core < accel < scene < restir < render
#   _restir_native   nanobind module (bindings/ only), linked to restir_core
#   restir_tests     GoogleTest binary (RESTIR_BUILD_TESTS=ON), run through ctest
#
# Embree: headers from EMBREE4_INCLUDE_DIR (fetched by tools/setup.sh), library = the
# libembree4.so.4 inside the bpy wheel, i.e. the very library Blender loads (docs/embree.md).
cmake_minimum_required(VERSION 3.18)
project(restir_native LANGUAGES CXX)

option(RESTIR_BUILD_PYTHON "Build the nanobind module" OFF)
option(RESTIR_BUILD_TESTS "Build the C++ unit tests" ON)
option(RESTIR_SANITIZE "Build with ASan+UBSan (incl. float-cast-overflow)" OFF)
option(RESTIR_NATIVE_ARCH "Compile for the build machine's CPU (-march=native)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)

# ---- Embree 4 -------------------------------------------------------------------------------
if(NOT EMBREE4_INCLUDE_DIR)
  set(EMBREE4_INCLUDE_DIR "$ENV{EMBREE4_INCLUDE_DIR}")
endif()
if(NOT EMBREE4_INCLUDE_DIR)
  set(EMBREE4_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../.deps/embree4/include")
endif()
if(NOT EXISTS "${EMBREE4_INCLUDE_DIR}/embree4/rtcore.h")
  message(FATAL_ERROR "Embree 4 headers not found in '${EMBREE4_INCLUDE_DIR}' (run tools/setup.sh)")
endif()
if(NOT BPY_LIB_DIR)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import importlib.util, os; s = importlib.util.find_spec('bpy'); print(os.path.join(os.path.dirname(s.origin), 'lib'))"
    OUTPUT_VARIABLE BPY_LIB_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _bpy_rc)
endif()
if(NOT EXISTS "${BPY_LIB_DIR}/libembree4.so.4")
  message(FATAL_ERROR "libembree4.so.4 not found in bpy's lib dir '${BPY_LIB_DIR}'")
endif()
add_library(embree4 SHARED IMPORTED)
set_target_properties(embree4 PROPERTIES
  IMPORTED_LOCATION "${BPY_LIB_DIR}/libembree4.so.4"
  IMPORTED_SONAME "libembree4.so.4"
  INTERFACE_INCLUDE_DIRECTORIES "${EMBREE4_INCLUDE_DIR}")
# libembree4 needs libtbb.so.12 and libsycl.so.8 from the same folder at link time.
set(RESTIR_LINK_DIR_FLAGS "-Wl,-rpath-link,${BPY_LIB_DIR}")

# ---- Flags ----------------------------------------------------------------------------------
add_library(restir_flags INTERFACE)
target_compile_options(restir_flags INTERFACE -Wall -Wextra -Wno-unused-parameter -O3
  -fno-math-errno -fno-trapping-math)
if(RESTIR_NATIVE_ARCH)
  target_compile_options(restir_flags INTERFACE -march=native)
else()
  target_compile_options(restir_flags INTERFACE -march=x86-64-v2)
endif()
if(RESTIR_SANITIZE)
  set(_san -fsanitize=address,undefined,float-cast-overflow,float-divide-by-zero -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_compile_options(restir_flags INTERFACE ${_san})
  target_link_options(restir_flags INTERFACE ${_san})
endif()

find_package(Threads REQUIRED)

file(GLOB_RECURSE RESTIR_CORE_SOURCES CONFIGURE_DEPENDS
  "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/core/*.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/scene/*.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/accel/*.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/restir/*.cpp"
  "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/render/*.cpp")
list(FILTER RESTIR_CORE_SOURCES EXCLUDE REGEX "_test\\.cpp$")

add_library(restir_core STATIC ${RESTIR_CORE_SOURCES})
target_include_directories(restir_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/src")
target_link_libraries(restir_core PUBLIC embree4 Threads::Threads restir_flags)
target_link_options(restir_core PUBLIC ${RESTIR_LINK_DIR_FLAGS})
set_target_properties(restir_core PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

if(RESTIR_BUILD_PYTHON)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
  find_package(nanobind CONFIG REQUIRED)
  file(GLOB RESTIR_BIND_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/bindings/*.cpp")
  # NOMINSIZE: nanobind defaults to -Os; the binding layer is thin but keep it -O3 like the core.
  nanobind_add_module(_restir_native NB_STATIC NOMINSIZE ${RESTIR_BIND_SOURCES})
  target_link_libraries(_restir_native PRIVATE restir_core)
  if(NOT RESTIR_SANITIZE AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
    # A manylinux_2_28 module (bindings/glibc_compat.cpp, docs/install.md): libstdc++ linked in
    # and hidden (no GLIBCXX requirement, no clash with the host process's libstdc++), libgcc kept
    # shared (its static form needs glibc 2.35's _dl_find_object), and the few newer glibc
    # symbols sent to older versions.
    target_link_options(_restir_native PRIVATE -static-libstdc++ -Wl,--exclude-libs,ALL
                        -Wl,--wrap=exp -Wl,--wrap=pthread_create -Wl,--wrap=pthread_join
                        -Wl,--wrap=pthread_detach -Wl,--wrap=arc4random)
  endif()
  # Installed at site-packages top level; bpy's libraries sit in site-packages/bpy/lib. Inside
  # Blender libembree4.so.4 is already loaded and the loader reuses it by soname.
  set_target_properties(_restir_native PROPERTIES INSTALL_RPATH "$ORIGIN/bpy/lib" BUILD_WITH_INSTALL_RPATH ON)
  install(TARGETS _restir_native LIBRARY DESTINATION .)
endif()

if(RESTIR_BUILD_TESTS)
  find_package(GTest REQUIRED)
  file(GLOB_RECURSE RESTIR_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/restir/*_test.cpp")
  add_executable(restir_tests ${RESTIR_TEST_SOURCES})
  target_link_libraries(restir_tests PRIVATE restir_core GTest::gtest GTest::gtest_main)
  set_target_properties(restir_tests PROPERTIES BUILD_RPATH "${BPY_LIB_DIR}")
  enable_testing()
  include(GoogleTest)
  gtest_discover_tests(restir_tests DISCOVERY_TIMEOUT 60)
endif()
