# ctest driver: install the build tree into a scratch prefix, build examples/cpp against it with
# find_package(supsafe CONFIG), and run the example. Invoked with -DBUILD_DIR -DSOURCE_DIR -DGENERATOR
# -DEIGEN_DIR (the Eigen the library was built with, so the consumer finds the same one).
set(prefix "${BUILD_DIR}/_install_test/prefix")
set(example_build "${BUILD_DIR}/_install_test/example")
file(REMOVE_RECURSE "${BUILD_DIR}/_install_test")

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message("${out}")
endfunction()

run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
# Benchmark helpers are not API: they stay out of the installed headers.
if(EXISTS "${prefix}/include/supsafe/latency.hpp")
  message(FATAL_ERROR "the installed headers carry latency.hpp (a benchmark helper)")
endif()
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/cpp" -B "${example_build}" -G "${GENERATOR}"
    "-DCMAKE_PREFIX_PATH=${prefix}" "-DEigen3_DIR=${EIGEN_DIR}" -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build "${example_build}")
run("${example_build}/supervised_loop")
# The map/kernel driver: C++-loaded map (PGM), kernel built here, the Python-recorded decisions reproduced.
run("${example_build}/kernel_driver" "${SOURCE_DIR}/examples/data/lab17/lab17.yaml"
    "${SOURCE_DIR}/examples/data/lab17/recording.csv" --kernel "${BUILD_DIR}/_install_test/lab17.kernel"
    --build paper --rate 0 --check)
# The recording was made with the paper kernel: checking it with the robust one is refused, in one
# line and with exit 2, before anything is built.
execute_process(COMMAND "${example_build}/kernel_driver" "${SOURCE_DIR}/examples/data/lab17/lab17.yaml"
    "${SOURCE_DIR}/examples/data/lab17/recording.csv" --build robust --rate 0 --check
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 2 OR NOT err MATCHES "recorded|recording was made with the paper kernel")
  message(FATAL_ERROR "kernel_driver --build robust --check: expected exit 2 naming the paper kernel, got ${rc}\n${out}\n${err}")
endif()
