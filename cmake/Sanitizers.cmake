# Sanitizer and fuzzing builds (issue 14). Included by the top-level CMakeLists.txt before any
# target is defined, so the flags reach the library, the C++ tests and the fuzz targets alike.
#
#   -DSUPSAFE_SANITIZE=address,undefined   ASan + UBSan (gcc or clang)
#   -DSUPSAFE_SANITIZE=thread              TSan (gcc or clang)
#   -DSUPSAFE_BUILD_FUZZERS=ON             libFuzzer targets in fuzz/ (clang only; combine with
#                                          SUPSAFE_SANITIZE=address,undefined)
#
# The pybind11 module is not built with sanitizers: a sanitized extension would need the sanitizer
# runtime preloaded into the Python interpreter, and the Python tests do not exercise the C++ code
# any differently from the C++ tests.

set(SUPSAFE_SANITIZE "" CACHE STRING "Sanitizers for the library and C++ tests: '', 'address,undefined' or 'thread'")
set_property(CACHE SUPSAFE_SANITIZE PROPERTY STRINGS "" "address,undefined" "address" "undefined" "thread")
option(SUPSAFE_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)

if(SUPSAFE_SANITIZE OR SUPSAFE_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    message(FATAL_ERROR "SUPSAFE_SANITIZE / SUPSAFE_BUILD_FUZZERS need gcc or clang, not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(SUPSAFE_BUILD_PYTHON)
    message(STATUS "supsafe: sanitizer/fuzzer build: SUPSAFE_BUILD_PYTHON forced OFF")
    set(SUPSAFE_BUILD_PYTHON OFF CACHE BOOL "Build the pybind11 module supsafe._core" FORCE)
  endif()
endif()

if(SUPSAFE_SANITIZE)
  string(REPLACE "," ";" _supsafe_sanitizers "${SUPSAFE_SANITIZE}")
  foreach(_s IN LISTS _supsafe_sanitizers)
    if(NOT _s MATCHES "^(address|undefined|thread|leak)$")
      message(FATAL_ERROR "SUPSAFE_SANITIZE: unknown sanitizer '${_s}' (address, undefined, thread, leak)")
    endif()
  endforeach()
  if("thread" IN_LIST _supsafe_sanitizers AND "address" IN_LIST _supsafe_sanitizers)
    message(FATAL_ERROR "SUPSAFE_SANITIZE: thread and address cannot be combined")
  endif()
  set(_supsafe_flags "-fsanitize=${SUPSAFE_SANITIZE}" -fno-omit-frame-pointer -g)
  if("undefined" IN_LIST _supsafe_sanitizers)
    # A UBSan report fails the run instead of printing and going on. gcc leaves float-cast-overflow
    # out of -fsanitize=undefined; a double too large for the int it is cast to is UB all the same.
    list(APPEND _supsafe_flags -fno-sanitize-recover=all -fsanitize=float-cast-overflow)
  endif()
  add_compile_options(${_supsafe_flags})
  add_link_options(${_supsafe_flags})
  message(STATUS "supsafe: sanitizers ${SUPSAFE_SANITIZE}")
endif()

if(SUPSAFE_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SUPSAFE_BUILD_FUZZERS needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage instrumentation everywhere; only the fuzz targets link libFuzzer's main().
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
