find_package(GTest REQUIRED)
file(GLOB SUPSAFE_CPP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/*.cpp)
add_executable(supsafe_tests ${SUPSAFE_CPP_TESTS})
target_link_libraries(supsafe_tests PRIVATE supsafe::supsafe GTest::gtest GTest::gtest_main)
# White-box tests of the library's private parts (the table cache and its byte codec).
target_include_directories(supsafe_tests PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_compile_definitions(supsafe_tests PRIVATE
  SUPSAFE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
include(GoogleTest)
gtest_discover_tests(supsafe_tests DISCOVERY_TIMEOUT 60)

if(SUPSAFE_BUILD_PYTHON)
  # One ctest runs both languages: pytest against the build tree.
  add_test(NAME pytest
    COMMAND ${Python_EXECUTABLE} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/python
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${CMAKE_BINARY_DIR}/python"
    TIMEOUT 3000)
endif()

# The installed package works for a consumer: install, build examples/cpp against it, run it.
add_test(NAME install_and_build_example
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DGENERATOR=${CMAKE_GENERATOR} -DEIGEN_DIR=${Eigen3_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/install_example.cmake)
set_tests_properties(install_and_build_example PROPERTIES TIMEOUT 600)

# The umbrella header names every public header.
add_test(NAME umbrella_header_complete
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/umbrella_header.cmake)

if(SUPSAFE_BUILD_PYTHON)
  # The Python twin of the C++ example runs against the build tree.
  add_test(NAME python_example_supervised_loop
    COMMAND ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python/supervised_loop.py
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_example_supervised_loop PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${CMAKE_BINARY_DIR}/python" TIMEOUT 600)
  # The Python twin of the C++ kernel_driver (install_example.cmake runs that one): the same map, the
  # kernel built here (the file removed first, so it is built, not loaded), the recorded decisions
  # reproduced.
  set(_kernel_driver_file "${CMAKE_BINARY_DIR}/python_example_lab17.kernel")
  add_test(NAME python_example_kernel_driver_clean COMMAND ${CMAKE_COMMAND} -E rm -f "${_kernel_driver_file}")
  set_tests_properties(python_example_kernel_driver_clean PROPERTIES FIXTURES_SETUP python_kernel_driver)
  add_test(NAME python_example_kernel_driver
    COMMAND ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python/kernel_driver.py
            ${PROJECT_SOURCE_DIR}/examples/data/lab17/lab17.yaml ${PROJECT_SOURCE_DIR}/examples/data/lab17/recording.csv
            --kernel "${_kernel_driver_file}" --build paper --rate 0 --check
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_example_kernel_driver PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${CMAKE_BINARY_DIR}/python" TIMEOUT 600
    FIXTURES_REQUIRED python_kernel_driver)
endif()
