# The compiled core (hopper_pin/engine/_core), built by scikit-build-core from pyproject.toml against the
# Pinocchio that the `pin` wheel installs (its cmeel prefix) plus cmeel-eigen and
# cmeel-urdfdom-headers. Where a dependency is missing, the core is skipped with a warning and
# hopper-pin runs on its Python path.
cmake_minimum_required(VERSION 3.18)
project(hopper_pin_core LANGUAGES NONE)

# The bundled robot files, inside the installed package (hopper_pin.model.files.robots_dir).
install(DIRECTORY robots/ DESTINATION hopper_pin/robots)

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(WARNING "hopper-pin: no C++ compiler found: the compiled core is not built; "
                  "hopper-pin runs on its Python path")
  return()
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

if(DEFINED ENV{HOPPER_PIN_PYTHON_ONLY} AND NOT "$ENV{HOPPER_PIN_PYTHON_ONLY}" STREQUAL "0")
  message(WARNING "hopper-pin: HOPPER_PIN_PYTHON_ONLY is set: the compiled core is not built")
  return()
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module)
if(NOT Python_FOUND)
  message(WARNING "hopper-pin: Python development headers not found: the compiled core is not built; "
                  "hopper-pin runs on its Python path")
  return()
endif()
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import cmeel, sys; sys.stdout.write(cmeel.__path__[0] + '.prefix')"
  OUTPUT_VARIABLE CMEEL_PREFIX RESULT_VARIABLE CMEEL_RC ERROR_QUIET)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE NANOBIND_RC ERROR_QUIET)
if(NOT CMEEL_RC EQUAL 0 OR NOT NANOBIND_RC EQUAL 0)
  message(WARNING "hopper-pin: the pin wheel (cmeel) or nanobind is not importable at build time: "
                  "the compiled core is not built; hopper-pin runs on its Python path")
  return()
endif()
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(nanobind CONFIG QUIET)
find_package(pinocchio CONFIG QUIET)
if(NOT nanobind_FOUND OR NOT pinocchio_FOUND)
  message(WARNING "hopper-pin: Pinocchio's CMake package (in ${CMEEL_PREFIX}, needs cmeel-eigen and "
                  "cmeel-urdfdom-headers) or nanobind not found: the compiled core is not built; "
                  "hopper-pin runs on its Python path")
  return()
endif()
message(STATUS "hopper-pin: compiled core against Pinocchio ${pinocchio_VERSION} in ${CMEEL_PREFIX}")

# NOMINSIZE: nanobind's default -Os makes Pinocchio's calls about 10x slower.
set(CORE_SOURCES core.cpp body.cpp body.hpp dop853.hpp dop853_tables.hpp small_lu.hpp springs.hpp)
nanobind_add_module(_core NOMINSIZE hopper_pin/engine/_core/core.cpp hopper_pin/engine/_core/body.cpp)
target_link_libraries(_core PRIVATE pinocchio::pinocchio_default)
target_include_directories(_core PRIVATE hopper_pin/engine/_core)
# The sources' fingerprint (in CORE_SOURCES' order, as hopper_pin.engine.compiled.SOURCES): the
# module refuses a core built from other sources than the ones beside it (an editable install
# whose C++ changed since it was built). Configured again whenever they change, so that an
# incremental build cannot keep a stale one.
set(CORE_SHAS "")
foreach(name IN LISTS CORE_SOURCES)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS hopper_pin/engine/_core/${name})
  file(SHA256 "${CMAKE_CURRENT_SOURCE_DIR}/hopper_pin/engine/_core/${name}" sha)
  string(APPEND CORE_SHAS "${sha}")
endforeach()
string(SHA256 CORE_SOURCE_SHA "${CORE_SHAS}")
target_compile_definitions(_core PRIVATE HOPPER_CORE_SOURCE="${CORE_SOURCE_SHA}")
# The wheel's libraries, found from site-packages/hopper_pin/engine/ at run time.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib" BUILD_RPATH "${CMEEL_PREFIX}/lib")
install(TARGETS _core LIBRARY DESTINATION hopper_pin/engine)
