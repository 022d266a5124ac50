# Drivers built against the *installed* supsafe package: the test that the export works.
cmake_minimum_required(VERSION 3.18)
project(supsafe_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(supsafe 0.2 CONFIG REQUIRED)
add_executable(supervised_loop supervised_loop.cpp)
target_link_libraries(supervised_loop PRIVATE supsafe::supsafe)
# Loads a map (yaml + PGM) and a kernel file, supervises recorded scans/poses at a fixed rate.
add_executable(kernel_driver kernel_driver.cpp)
target_link_libraries(kernel_driver PRIVATE supsafe::supsafe)
