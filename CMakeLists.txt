cmake_minimum_required(VERSION 3.18)
# The one place the version is written: pyproject.toml reads it from this line (scikit-build-core
# regex provider), _core.__version__ gets it as SUPSAFE_VERSION, ros2/supsafe_ros follows it (a test
# checks package.xml).
project(supsafe VERSION 0.2.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(SUPSAFE_BUILD_PYTHON "Build the pybind11 module supsafe._core" ON)
option(SUPSAFE_BUILD_TESTS "Build the C++ tests and register the Python tests with ctest" ON)
# SUPSAFE_SANITIZE (address,undefined | thread) and SUPSAFE_BUILD_FUZZERS: see the file.
include(cmake/Sanitizers.cmake)

# Eigen: a system install (libeigen3-dev) or the cmeel-eigen wheel, whose config lives under
# site-packages/cmeel.prefix. Ask the Python that builds us where that is.
find_package(Python 3.8 COMPONENTS Interpreter Development.Module)
if(Python_Interpreter_FOUND)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    OUTPUT_VARIABLE _supsafe_purelib OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_supsafe_purelib)
    list(APPEND CMAKE_PREFIX_PATH "${_supsafe_purelib}/cmeel.prefix")
  endif()
endif()
foreach(_p IN LISTS CMAKE_PREFIX_PATH)
  list(APPEND CMAKE_PREFIX_PATH "${_p}/cmeel.prefix")
endforeach()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# ---- the library ---------------------------------------------------------------------------
# cpp/src/<part>/ folders hold the parts of one concept (kernel_build/).
file(GLOB SUPSAFE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*/*.cpp)
add_library(supsafe ${SUPSAFE_SOURCES})
add_library(supsafe::supsafe ALIAS supsafe)
target_include_directories(supsafe PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:include>)
# dl: dladdr, which finds the file the library is linked into (the table cache's build identity).
target_link_libraries(supsafe PUBLIC Eigen3::Eigen PRIVATE Threads::Threads ${CMAKE_DL_LIBS})
# -fno-math-errno: nothing here reads errno, and it lets sin/cos of one angle become one sincos and
# sqrt inline — about 30 % off the supervisor's rollout. Results are unchanged (same libm routines).
target_compile_options(supsafe PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -fno-math-errno>)
set_target_properties(supsafe PROPERTIES VERSION ${PROJECT_VERSION} EXPORT_NAME supsafe)

# ---- Python module ---------------------------------------------------------------------------
if(SUPSAFE_BUILD_PYTHON)
  find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
  if(NOT pybind11_DIR)
    execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
      OUTPUT_VARIABLE pybind11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  endif()
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB SUPSAFE_BINDINGS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
  pybind11_add_module(_core ${SUPSAFE_BINDINGS})
  target_link_libraries(_core PRIVATE supsafe)
  target_compile_definitions(_core PRIVATE SUPSAFE_VERSION="${PROJECT_VERSION}")
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION supsafe COMPONENT python)
    # Shipped maps: supsafe.track.maps.shipped_maps() finds them at <site-packages>/supsafe/maps.
    install(DIRECTORY maps/ DESTINATION supsafe/maps COMPONENT python)
  else()
    # Build tree: python/supsafe/__init__.py extends its __path__ to ${build}/python/supsafe.
    set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/supsafe)
  endif()
endif()

# ---- install + package config (not in the wheel: the wheel carries only the Python package) ---
if(NOT SKBUILD)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS supsafe EXPORT supsafeTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY cpp/include/supsafe DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT supsafeTargets NAMESPACE supsafe:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/supsafe)
  configure_package_config_file(cmake/supsafeConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/supsafeConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/supsafe)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/supsafeConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/supsafeConfig.cmake
    ${CMAKE_CURRENT_BINARY_DIR}/supsafeConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/supsafe)
endif()

# ---- tests -------------------------------------------------------------------------------------
if(SUPSAFE_BUILD_TESTS AND NOT SKBUILD)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SUPSAFE_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
